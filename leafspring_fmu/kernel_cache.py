"""The persistent cache of the package's numba kernels, keyed by the content of the code.

numba's own cache sits beside the source (``__pycache__``) or under a folder named after
the source's path, so the same code unpacked into a new folder (every FMU tool unpacks an
FMU into a new temporary folder) compiles again, and a kernel keeps its machine code
when only a module it calls was edited. Here every kernel of a package (this one, or the
copy an FMU carries under its own name) is cached in

    <root>/<package name>/<module folder>/

where ``root`` is ``$LEAFSPRING_FMU_CACHE_DIR`` or the user's cache folder
(``$XDG_CACHE_HOME`` or ``~/.cache``, ``%LOCALAPPDATA%`` on Windows) + ``leafspring_fmu/
kernels``, and an entry is valid only for the exact content of the kernel's module and
of every package module it imports (``source_closure``). Each version of that code has
files of its own (numba's index holds one version's entries; two installed versions of
the package used in turn would otherwise replace each other's), at most
``KEEP_VERSIONS`` per kernel, and at most ``KEEP_PACKAGES`` package folders are kept
(least recently used go first). An unreadable entry (truncated, corrupt) is logged and
compiled again; an unwritable cache folder makes the kernels compile in memory, with one
logged warning. ``compile_lock`` lets the first of several
processes that start at once compile while the others wait and then load its entries.
An FMU carries its package's kernels compiled at build time for any CPU of the
architecture (numba's CPU name ``generic``, ``PORTABLE_CPU``: the instruction set every
x86-64 or arm64 CPU has), in ``resources/kernels`` beside its package (``CARRIED_FOLDER``).
A kernel the machine's cache has no entry of is loaded from there, so an FMU built on
another machine starts without compiling wherever numba and Python are the versions it
was built with (numba keys every entry by its own version and the target triple). The
builds compile those portable kernels into ``<root>/portable`` (``PORTABLE_FOLDER``),
once per code version.
"""
from __future__ import annotations

import contextlib
import glob
import hashlib
import logging
import os
import re
import shutil
import sys
import time
from functools import lru_cache
from pathlib import Path

from numba import __version__ as numba_version
from numba import njit
from numba.core.caching import (CompileResultCacheImpl, FunctionCache, IndexDataCacheFile,
                                _CacheLocator)

from .source_closure import import_closure

CACHE_DIR_VARIABLE = "LEAFSPRING_FMU_CACHE_DIR"
CARRIED_FOLDER = "kernels"     # an FMU's resources/kernels/: its portable kernels
FMU_RESOURCES = "resources"    # the FMU's folder that holds its package and CARRIED_FOLDER
PORTABLE_CPU = "generic"       # numba's CPU name (NUMBA_CPU_NAME) of code for any CPU
PORTABLE_FOLDER = "portable"   # <root>/portable/: the builds' portable kernels, per package
KEEP_PACKAGES = 8              # package folders (code versions) kept per cache root
KEEP_VERSIONS = 3              # code versions of one kernel kept in a package folder
DIGEST_IN_NAME = 16            # hex digits of the code's digest in an entry's file name
LOCK_TIMEOUT_S = 900.0         # longest wait for another process's compile
LOCK_FILE = ".compile.lock"
USED_MARKER = ".last_used"     # touched when a process starts using a package folder

log = logging.getLogger(__name__)
problems: list[str] = []       # cache problems of this process, for the FMU to log
carried_loads: list[str] = []  # kernels this process loaded from an FMU's portable ones


@lru_cache(maxsize=None)
def cache_root() -> Path:
    """The folder that holds the package folders of the kernel cache (read from the
    environment once per process: the kernels' cache paths are set when they are
    defined)."""
    override = os.environ.get(CACHE_DIR_VARIABLE)
    if override:
        return Path(override).expanduser()
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "leafspring_fmu" / "kernels"


def package_root(source_file: Path) -> Path:
    """The top-level package folder of a module file (the highest folder up from it that
    holds an ``__init__.py``)."""
    root = source_file.parent
    while (root.parent / "__init__.py").is_file():
        root = root.parent
    return root


def package_cache_dir(package_dir: Path) -> Path:
    """Where the kernels of the package in ``package_dir`` are cached."""
    return cache_root() / package_dir.name


@lru_cache(maxsize=None)
def source_digest(source_file: Path) -> str:
    """SHA-256 of a module file and of every package file it can import (hex)."""
    root = package_root(source_file)
    files, _ = import_closure(root, [source_file.relative_to(root)])
    digest = hashlib.sha256()
    for rel in files:
        digest.update(rel.as_posix().encode() + b"\0" + (root / rel).read_bytes() + b"\0")
    return digest.hexdigest()


class _ContentKeyedLocator(_CacheLocator):
    """numba cache locator: the package's cache folder, stamped with the digest of the
    kernel's module and of what it imports."""

    def __init__(self, py_func, py_file):
        self._source = Path(py_file).resolve()
        self._py_file = str(self._source)     # numba's name, a str (its warnings need one)
        self._lineno = py_func.__code__.co_firstlineno
        self._root = package_root(self._source)
        self._module_folder = self._source.parent.relative_to(self._root).parts
        self._cache_path = str(package_cache_dir(self._root).joinpath(*self._module_folder))

    def get_cache_path(self):
        return self._cache_path

    def carried_path(self):
        """Where an FMU carries this kernel's portable entries (``CARRIED_FOLDER`` beside
        the package in the FMU's ``resources/``, in the module's folder), or None if the
        package is no FMU's copy that carries them."""
        carried = self._root.parent / CARRIED_FOLDER
        if self._root.parent.name != FMU_RESOURCES or not carried.is_dir():
            return None
        return str(carried.joinpath(*self._module_folder))

    def get_source_stamp(self):
        return source_digest(self._source)

    def get_disambiguator(self):
        """The kernel's line and its code's digest: numba's file names
        ("<module>.<kernel>-<line>-<digest>.py311.nbi"), one set per code version."""
        return f"{self._lineno}-{source_digest(self._source)[:DIGEST_IN_NAME]}"

    @classmethod
    def from_function(cls, py_func, py_file):
        if not os.path.isfile(py_file):
            return None
        locator = cls(py_func, py_file)
        try:
            locator.ensure_cache_path()
        except OSError:
            return None
        return locator


class _KernelCacheImpl(CompileResultCacheImpl):
    _locator_classes = [_ContentKeyedLocator]


class KernelCache(FunctionCache):
    """numba's function cache in the content-keyed folder, and then the portable entries
    the FMU carries (if the package is an FMU's copy); an entry that cannot be read is
    logged, dropped (the machine's) and compiled again."""
    _impl_class = _KernelCacheImpl

    def __init__(self, py_func):
        super().__init__(py_func)
        carried = self._impl.locator.carried_path()
        self._carried = None if carried is None else IndexDataCacheFile(
            carried, self._impl.filename_base, self._impl.locator.get_source_stamp())

    def save_overload(self, sig, data):
        super().save_overload(sig, data)
        with contextlib.suppress(OSError):
            remove_old_versions(Path(self.cache_path), self._impl.filename_base)

    def load_overload(self, sig, target_context):
        try:
            data = super().load_overload(sig, target_context)
        except Exception as exc:       # a truncated or corrupt entry: compile it again
            _problem(f"kernel cache entry of {self._name} in {self.cache_path} is unreadable "
                     f"({exc!r}); it is compiled again")
            with contextlib.suppress(OSError):
                self.flush()
            data = None
        if data is not None:            # this code version was used: it stays longest
            with contextlib.suppress(OSError):
                os.utime(Path(self.cache_path) / f"{self._impl.filename_base}.nbi")
        elif self._carried is not None:
            data = self._load_carried(sig, target_context)
        return data

    def _load_carried(self, sig, target_context):
        """The FMU's portable entry of ``sig`` (None if it has none or it is unreadable,
        said once per process)."""
        codegen = target_context.codegen()
        _, _, code_hashes = self._index_key(sig, codegen)
        key = (sig, portable_magic_tuple(codegen), code_hashes)
        try:
            data = self._carried.load(key)
            if data is not None:
                data = self._impl.rebuild(target_context, data)
        except Exception as exc:
            _problem(f"the FMU's portable kernel {self._name} is unreadable ({exc!r}); "
                     "it is compiled")
            return None
        if data is None:
            _problem_once(f"kernels the FMU carries no portable entry of for numba "
                          f"{numba_version}, Python {sys.version_info.major}."
                          f"{sys.version_info.minor} and {key[1][0]} (an FMU built with other "
                          "versions) are compiled here")
            return None
        carried_loads.append(self._py_func.__qualname__)
        return data


def remove_old_versions(folder: Path, filename_base: str) -> None:
    """Delete the entries of other code versions of the kernel whose numba file name is
    ``filename_base`` ("<module>.<kernel>-<line>-<digest>.py311") in ``folder`` beyond the
    ``KEEP_VERSIONS`` most recently used (written, or loaded: ``KernelCache``); its own
    version stays. Only finished entries ("<stem>.nbi", "<stem>.<n>.nbc"), the index
    first: another process's file being written ("<name>.tmp.<id>") is left alone."""
    kernel = filename_base.partition("-")[0]        # "<module>.<kernel>": no name has a "-"
    python_tag = re.search(r"\.py\d+\w*$", filename_base).group()
    used = {index.name[:-len(".nbi")]: index.stat().st_mtime
            for index in folder.glob(f"{glob.escape(kernel)}-*{python_tag}.nbi")}
    others = sorted((stem for stem in used if stem != filename_base), key=used.get,
                    reverse=True)
    for stem in others[KEEP_VERSIONS - 1:]:
        (folder / f"{stem}.nbi").unlink(missing_ok=True)
        for data in folder.glob(f"{glob.escape(stem)}.*.nbc"):
            data.unlink(missing_ok=True)


def portable_magic_tuple(codegen) -> tuple:
    """numba's codegen key (target triple, CPU name, CPU features) of portable code for the
    architecture of ``codegen``: what a process with NUMBA_CPU_NAME=generic compiles."""
    return (codegen.magic_tuple()[0], PORTABLE_CPU, "")


def portable_cache_root() -> Path:
    """Where the builds compile the portable kernels (a kernel cache root of its own)."""
    return cache_root() / PORTABLE_FOLDER


def cached_njit(**options):
    """A decorator: ``numba.njit(**options)`` with the content-keyed persistent cache."""
    def decorate(py_func):
        dispatcher = njit(**options)(py_func)
        if not hasattr(dispatcher, "enable_caching"):      # NUMBA_DISABLE_JIT
            return dispatcher
        try:
            dispatcher._cache = KernelCache(py_func)
        except RuntimeError:           # no writable cache folder: compile in memory
            folder = package_cache_dir(package_root(Path(py_func.__code__.co_filename).resolve()))
            _problem_once(f"the kernel cache folder {folder} is not writable; kernels are compiled "
                          f"in memory (set {CACHE_DIR_VARIABLE} to a writable folder to keep them)")
        return dispatcher
    return decorate


def _problem(message: str) -> None:
    problems.append(message)
    log.warning(message)


def _problem_once(message: str) -> None:
    if message not in problems:
        _problem(message)


def entry_files(folder: Path, python_tag: str = "") -> dict:
    """The cache entries under ``folder`` (a package's cache folder, or an FMU's
    resources/kernels): {kernel: [its index and data files, relative paths]}, a kernel
    being numba's file stem with its Python tag
    ("assembly.assemble_system-391-3f09c2a1d4e5b678.py311");
    only those of ``python_tag`` ("py311") if given; {} if there is no folder."""
    entries = {}
    for path in sorted(Path(folder).rglob("*.nb[ic]")):
        relative = path.relative_to(folder)
        kernel = re.match(r"(.*\.(py\d+))\.", relative.as_posix())
        if kernel and python_tag in ("", kernel.group(2)):
            entries.setdefault(kernel.group(1), []).append(relative)
    return entries


def compile_lock(package_dir: Path):
    """Hold the package's compile lock (waits while another process compiles its
    kernels; at most ``LOCK_TIMEOUT_S``, then goes on unlocked). Marks the package
    folder as used and removes the least recently used ones beyond ``KEEP_PACKAGES``.
    Cache folder problems never raise: without a lock the kernels still compile."""
    return folder_lock(package_cache_dir(Path(package_dir)))


@contextlib.contextmanager
def folder_lock(folder: Path):
    """``compile_lock`` of the package cache folder ``folder`` (of any cache root)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / USED_MARKER).touch()
        _remove_least_recently_used(folder.parent, keep=folder)
        handle = open(folder / LOCK_FILE, "a+b")
    except OSError as exc:
        _problem_once(f"kernel cache folder {folder}: {exc}; compiling without the lock")
        yield
        return
    with handle:
        locked = _acquire(handle)
        if not locked:
            _problem(f"waited {LOCK_TIMEOUT_S:g} s for another process's compile in {folder}; "
                     "compiling without the lock")
        try:
            yield
        finally:
            if locked:
                _release(handle)


def _acquire(handle) -> bool:
    deadline = time.monotonic() + LOCK_TIMEOUT_S
    while True:
        try:
            _try_lock(handle)
            return True
        except OSError:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.1)


if sys.platform == "win32":
    import msvcrt

    def _try_lock(handle):
        handle.seek(0)
        msvcrt.locking(handle.fileno(), msvcrt.LK_NBLCK, 1)

    def _release(handle):
        handle.seek(0)
        msvcrt.locking(handle.fileno(), msvcrt.LK_UNLCK, 1)
else:
    import fcntl

    def _try_lock(handle):
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)

    def _release(handle):
        fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _remove_least_recently_used(root: Path, keep: Path) -> None:
    """Delete package folders of ``root`` beyond the ``KEEP_PACKAGES`` most recently
    used (``keep`` always stays; the portable kernels' root, ``PORTABLE_FOLDER``, is no
    package folder: it bounds its own)."""
    def last_used(folder):
        try:
            return (folder / USED_MARKER).stat().st_mtime
        except OSError:
            return 0.0
    folders = sorted((f for f in root.iterdir()
                      if f.is_dir() and f != keep and f.name != PORTABLE_FOLDER),
                     key=last_used, reverse=True)
    for old in folders[KEEP_PACKAGES - 1:]:
        shutil.rmtree(old, ignore_errors=True)
