"""The content-keyed kernel cache (leafspring_fmu.kernel_cache): hits in a new folder and
a new process, misses when the code or anything it imports changes, rebuilds a corrupt
entry, compiles in memory when the cache folder is unwritable, serialises concurrent
compiles, stays bounded. Asserted from numba's own counts of cache hits and misses."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from leafspring_fmu import kernel_cache

KERNEL = '''
from leafspring_fmu.kernel_cache import cached_njit
from .helper import FACTOR


@cached_njit()
def scaled(x):
    return FACTOR * x
'''

RUN = '''
import json, sys
sys.path.insert(0, sys.argv[1])
from leafspring_fmu import kernel_cache
from tinypkg.kern import scaled
value = scaled(1.5)
print(json.dumps(dict(value=value, hits=sum(scaled.stats.cache_hits.values()),
                      misses=sum(scaled.stats.cache_misses.values()),
                      problems=kernel_cache.problems, carried=kernel_cache.carried_loads)))
'''


def make_package(parent: Path, factor: float = 2.0) -> Path:
    """A one-kernel package ``tinypkg`` in ``parent``; the kernel multiplies by
    ``FACTOR`` of another module of the package."""
    pkg = parent / "tinypkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "helper.py").write_text(f"FACTOR = {factor!r}\n")
    (pkg / "kern.py").write_text(KERNEL)
    return pkg


def run_kernel(folder: Path, cache: Path, extra_env: dict | None = None) -> dict:
    env = {**os.environ, kernel_cache.CACHE_DIR_VARIABLE: str(cache), **(extra_env or {})}
    child = subprocess.run([sys.executable, "-c", RUN, str(folder)], env=env,
                           capture_output=True, text=True, timeout=300)
    assert child.returncode == 0, child.stderr
    return json.loads(child.stdout.strip().splitlines()[-1])


def test_same_code_in_a_new_folder_and_process_loads_from_the_cache(tmp_path):
    cache = tmp_path / "cache"
    make_package(tmp_path / "first")
    first = run_kernel(tmp_path / "first", cache)
    assert (first["value"], first["hits"], first["misses"]) == (3.0, 0, 1)
    make_package(tmp_path / "second")                       # the same code, unpacked anew
    second = run_kernel(tmp_path / "second", cache)
    assert (second["value"], second["hits"], second["misses"]) == (3.0, 1, 0)
    assert second["problems"] == []
    assert list((cache / "tinypkg").glob("kern.scaled-*.nbi"))   # keyed by name, not folder


def test_editing_a_module_the_kernel_imports_invalidates_its_entry(tmp_path):
    """numba's own cache keeps the old machine code when only a callee's module changes;
    this one does not."""
    cache = tmp_path / "cache"
    pkg = make_package(tmp_path / "code")
    assert run_kernel(tmp_path / "code", cache)["misses"] == 1
    (pkg / "helper.py").write_text("FACTOR = 4.0\n")
    edited = run_kernel(tmp_path / "code", cache)
    assert (edited["value"], edited["hits"], edited["misses"]) == (6.0, 0, 1)


def test_two_versions_of_a_package_used_in_turn_keep_their_entries(tmp_path):
    """Two installed versions of one package (two virtual environments) share its cache
    folder: each loads its own entries after the other ran."""
    cache = tmp_path / "cache"
    make_package(tmp_path / "old", factor=2.0)
    make_package(tmp_path / "new", factor=4.0)
    assert run_kernel(tmp_path / "old", cache)["misses"] == 1
    assert run_kernel(tmp_path / "new", cache)["misses"] == 1
    for folder, value in (("old", 3.0), ("new", 6.0), ("old", 3.0)):
        again = run_kernel(tmp_path / folder, cache)
        assert (again["value"], again["hits"], again["misses"]) == (value, 1, 0)


def test_a_kernel_keeps_its_most_recently_used_code_versions(tmp_path):
    """Every edit is a code version with files of its own; beyond KEEP_VERSIONS per kernel
    the least recently used go (a load counts as a use). The index files' times are set
    apart by hand: a coarse file system would give two compiles the same second."""
    cache, keep = tmp_path / "cache", kernel_cache.KEEP_VERSIONS
    indexes = lambda: sorted((cache / "tinypkg").glob("kern.scaled-*.nbi"))   # noqa: E731
    for k in range(keep):
        make_package(tmp_path / f"v{k}", factor=1.0 + k)
        assert run_kernel(tmp_path / f"v{k}", cache)["misses"] == 1
        for age, index in enumerate(sorted(indexes(), key=lambda f: f.stat().st_mtime)):
            os.utime(index, (1000.0 + age, 1000.0 + age))      # oldest first, in the past
    assert run_kernel(tmp_path / "v0", cache)["hits"] == 1     # the oldest, used again
    make_package(tmp_path / "new", factor=10.0)
    assert run_kernel(tmp_path / "new", cache)["misses"] == 1  # one version too many
    assert len(indexes()) == keep
    assert len(list((cache / "tinypkg").glob("kern.scaled-*.nbc"))) == keep
    kept = run_kernel(tmp_path / "v0", cache)
    assert (kept["value"], kept["hits"], kept["misses"]) == (1.5, 1, 0)
    gone = run_kernel(tmp_path / "v1", cache)                  # the least recently used
    assert (gone["value"], gone["hits"], gone["misses"]) == (3.0, 0, 1)


def test_removing_old_versions_spares_other_kernels_and_files_being_written(tmp_path):
    stems = [f"kern.scaled-7-{digest * 16}.py311" for digest in "abcd"]
    files = {stem: [tmp_path / f"{stem}.nbi", tmp_path / f"{stem}.1.nbc"] for stem in stems}
    others = [tmp_path / "kern.scaled_more-9-eeeeeeeeeeeeeeee.py311.nbi",   # a longer name
              tmp_path / "kern.scaled-7-aaaaaaaaaaaaaaaa.py312.nbi",        # another Python
              tmp_path / f"{stems[0]}.nbi.tmp.12345",                     # being written
              tmp_path / f"{stems[0]}.2.nbc.tmp.12345"]
    for age, stem in enumerate(stems):
        for path in files[stem]:
            path.write_bytes(b"x")
            os.utime(path, (1000.0 + age, 1000.0 + age))
    for path in others:
        path.write_bytes(b"x")
        os.utime(path, (900.0, 900.0))
    kernel_cache.remove_old_versions(tmp_path, stems[-1])
    removed = stems[:len(stems) - kernel_cache.KEEP_VERSIONS]
    for stem in stems:
        assert all(path.exists() != (stem in removed) for path in files[stem]), stem
    assert all(path.exists() for path in others)


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_a_corrupt_entry_is_logged_and_compiled_again(tmp_path, damage):
    cache = tmp_path / "cache"
    make_package(tmp_path / "code")
    run_kernel(tmp_path / "code", cache)
    for entry in (cache / "tinypkg").glob("kern.scaled-*"):
        data = entry.read_bytes()
        entry.write_bytes(data[:len(data) // 3] if damage == "truncate" else os.urandom(len(data)))
    rebuilt = run_kernel(tmp_path / "code", cache)
    assert (rebuilt["value"], rebuilt["hits"], rebuilt["misses"]) == (3.0, 0, 1)
    assert len(rebuilt["problems"]) == 1 and "unreadable" in rebuilt["problems"][0]
    again = run_kernel(tmp_path / "code", cache)            # the rebuilt entry is good
    assert (again["hits"], again["misses"], again["problems"]) == (1, 0, [])


def test_an_unwritable_cache_path_compiles_in_memory_with_one_warning(tmp_path):
    """The cache root is a path under a regular file (unwritable for root too)."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    make_package(tmp_path / "code")
    result = run_kernel(tmp_path / "code", blocker / "cache")
    assert (result["value"], result["hits"], result["misses"]) == (3.0, 0, 1)
    assert len(result["problems"]) == 1 and "not writable" in result["problems"][0]


UNCACHABLE = '''
import ctypes, ctypes.util, json, sys, warnings
from leafspring_fmu.kernel_cache import cached_njit
cos = ctypes.CDLL(ctypes.util.find_library("m")).cos
cos.argtypes, cos.restype = [ctypes.c_double], ctypes.c_double


@cached_njit()
def ctypes_cos(x):               # a ctypes pointer: numba cannot cache it
    return cos(x)


with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    value = ctypes_cos(0.0)
print(json.dumps(dict(value=value, warnings=[str(w.message) for w in caught])))
'''


def test_a_kernel_numba_cannot_cache_compiles_with_numbas_warning(tmp_path):
    """numba warns (with the locator's file name, a str) and compiles in memory; with a
    Path there its warning raised TypeError and the kernel did not compile."""
    pkg = tmp_path / "ctypespkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "kern.py").write_text(UNCACHABLE)
    env = {**os.environ, kernel_cache.CACHE_DIR_VARIABLE: str(tmp_path / "cache")}
    child = subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                            "import ctypespkg.kern", str(tmp_path)], env=env,
                           capture_output=True, text=True, timeout=300)
    assert child.returncode == 0, child.stderr
    result = json.loads(child.stdout.strip().splitlines()[-1])
    assert result["value"] == 1.0
    assert any("Cannot cache compiled function \"ctypes_cos\"" in w for w in result["warnings"])


LOCKED = '''
import sys, time
from pathlib import Path
from leafspring_fmu.kernel_cache import compile_lock
with compile_lock(Path(sys.argv[1])):
    start = time.time()
    time.sleep(1.0)
    print(start, time.time())
'''


def test_the_compile_lock_serialises_processes(tmp_path):
    env = {**os.environ, kernel_cache.CACHE_DIR_VARIABLE: str(tmp_path / "cache")}
    children = [subprocess.Popen([sys.executable, "-c", LOCKED, str(tmp_path / "pkg")], env=env,
                                 stdout=subprocess.PIPE, text=True) for _ in range(3)]
    spans = sorted(tuple(map(float, c.communicate(timeout=120)[0].split())) for c in children)
    assert all(c.returncode == 0 for c in children)
    for (_, end), (start, _) in zip(spans, spans[1:]):
        assert start >= end                                  # no two inside at once


def test_the_cache_keeps_the_most_recently_used_packages(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv(kernel_cache.CACHE_DIR_VARIABLE, str(root))
    kernel_cache.cache_root.cache_clear()
    try:
        now = time.time()
        for i in range(kernel_cache.KEEP_PACKAGES + 4):
            folder = root / f"old_{i:02d}"
            folder.mkdir(parents=True)
            (folder / kernel_cache.USED_MARKER).touch()
            os.utime(folder / kernel_cache.USED_MARKER, (now - 1000 + i, now - 1000 + i))
        with kernel_cache.compile_lock(tmp_path / "current"):
            pass
        kept = sorted(f.name for f in root.iterdir())
    finally:
        kernel_cache.cache_root.cache_clear()
    newest = [f"old_{i:02d}" for i in range(4 + 1, kernel_cache.KEEP_PACKAGES + 4)]
    assert kept == sorted(newest + ["current"])
    assert len(kept) == kernel_cache.KEEP_PACKAGES


def carry_portable_kernels(code: Path, cache: Path) -> Path:
    """Compile tinypkg's kernel for any CPU (numba's ``generic``) into ``cache`` and put
    its entries beside the package as an FMU carries them (``CARRIED_FOLDER``)."""
    first = run_kernel(code, cache, {"NUMBA_CPU_NAME": kernel_cache.PORTABLE_CPU})
    assert (first["hits"], first["misses"]) == (0, 1)
    shutil.copytree(cache / "tinypkg", code / kernel_cache.CARRIED_FOLDER)
    return code / kernel_cache.CARRIED_FOLDER


# a CPU name other than numba's "generic" whose code runs here (numba keeps this machine's
# CPU features with it): the cache keys of a machine with another CPU
OTHER_CPU = "x86-64"


@pytest.mark.parametrize("cpu", [None, OTHER_CPU])
def test_a_kernel_loads_from_the_portable_entries_beside_its_package(tmp_path, cpu):
    """A process whose cache has no entry of the kernel (with this CPU's cache keys, or
    another's) loads it from the portable entries carried beside its package in an
    FMU's resources/ and compiles nothing; without them, or in another folder, it
    compiles."""
    code = tmp_path / "fmu" / kernel_cache.FMU_RESOURCES
    make_package(code)
    carry_portable_kernels(code, tmp_path / "build_cache")
    env = {} if cpu is None else {"NUMBA_CPU_NAME": cpu}
    result = run_kernel(code, tmp_path / "empty", env)
    assert (result["value"], result["hits"], result["misses"]) == (3.0, 1, 0)
    assert result["carried"] == ["scaled"] and result["problems"] == []
    make_package(tmp_path / "plain")
    plain = run_kernel(tmp_path / "plain", tmp_path / "empty", env)
    assert (plain["value"], plain["hits"], plain["misses"], plain["carried"]) == (3.0, 0, 1, [])
    shutil.copytree(code, tmp_path / "not_an_fmu")           # kernels/ beside, not in resources/
    other = run_kernel(tmp_path / "not_an_fmu", tmp_path / "empty_2", env)
    assert (other["hits"], other["misses"], other["carried"]) == (0, 1, [])


def test_a_kernel_the_fmu_carries_no_portable_entry_of_compiles_with_one_warning(tmp_path):
    """Carried entries of other code (as of an FMU built with another numba): compiled,
    and said why."""
    code = tmp_path / "fmu" / kernel_cache.FMU_RESOURCES
    make_package(code, factor=5.0)
    other = tmp_path / "other" / kernel_cache.FMU_RESOURCES
    make_package(other)
    shutil.copytree(carry_portable_kernels(other, tmp_path / "build_cache"),
                    code / kernel_cache.CARRIED_FOLDER)
    result = run_kernel(code, tmp_path / "empty")
    assert (result["value"], result["hits"], result["misses"], result["carried"]) == (7.5, 0, 1, [])
    assert len(result["problems"]) == 1 and "no portable entry" in result["problems"][0]


def test_an_unreadable_portable_entry_is_logged_and_compiled(tmp_path):
    code = tmp_path / "fmu" / kernel_cache.FMU_RESOURCES
    make_package(code)
    carried = carry_portable_kernels(code, tmp_path / "build_cache")
    for entry in carried.glob("kern.scaled-*.nbc"):
        entry.write_bytes(entry.read_bytes()[:40])
    result = run_kernel(code, tmp_path / "empty")
    assert (result["value"], result["hits"], result["misses"], result["carried"]) == (3.0, 0, 1, [])
    assert len(result["problems"]) == 1 and "portable kernel" in result["problems"][0]
    again = run_kernel(code, tmp_path / "empty")                # the machine's entry now
    assert (again["hits"], again["misses"], again["carried"], again["problems"]) == (1, 0, [], [])


def test_a_corrupt_machine_entry_falls_back_to_the_portable_one(tmp_path):
    code = tmp_path / "fmu" / kernel_cache.FMU_RESOURCES
    make_package(code)
    cache = tmp_path / "cache"
    assert run_kernel(code, cache)["misses"] == 1          # the machine's entry first
    carry_portable_kernels(code, tmp_path / "build_cache")
    for entry in (cache / "tinypkg").glob("kern.scaled-*.nbc"):
        entry.write_bytes(b"garbage")
    result = run_kernel(code, cache)
    assert (result["value"], result["hits"], result["misses"], result["carried"]) == (3.0, 1, 0, ["scaled"])
    assert len(result["problems"]) == 1 and "unreadable" in result["problems"][0]


def test_the_portable_root_is_no_package_folder_of_the_cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    monkeypatch.setenv(kernel_cache.CACHE_DIR_VARIABLE, str(root))
    kernel_cache.cache_root.cache_clear()
    try:
        for i in range(kernel_cache.KEEP_PACKAGES + 2):
            (root / f"old_{i:02d}").mkdir(parents=True)
        (kernel_cache.portable_cache_root() / "pkg").mkdir(parents=True)
        with kernel_cache.compile_lock(tmp_path / "current"):
            pass
        assert (root / kernel_cache.PORTABLE_FOLDER / "pkg").is_dir()
        assert len([f for f in root.iterdir() if f.name != kernel_cache.PORTABLE_FOLDER]) == \
            kernel_cache.KEEP_PACKAGES
    finally:
        kernel_cache.cache_root.cache_clear()
