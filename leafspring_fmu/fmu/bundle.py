"""What of the ``leafspring_fmu`` package an FMU carries, and what it requires.

The slave needs the model and what it imports, not the CLI, plots or the build. The
closure follows every import (also those inside functions) of ``fmu/slave.py`` and
``model.py``, and the module-level imports of the package ``__init__`` files (their lazy
``__getattr__`` attributes, e.g. ``build_fmu``, are not followed). Third-party imports
become ``requirements.txt`` lines, pinned from below to the versions installed here.
The copy is a package of its own name (``bundle_name``): the package's modules import
each other only relatively, so the copy runs as it is.
"""
from __future__ import annotations

import hashlib
import sys
from importlib import metadata
from pathlib import Path

from ..source_closure import import_closure, imports_by_name

PACKAGE = "leafspring_fmu"
ROOTS = ("fmu/slave.py", "model.py")
BUNDLED_BY_PYTHONFMU = {"pythonfmu"}


def runtime_closure(package_dir: Path) -> tuple[list[Path], set[str]]:
    """Package files the slave can import (relative paths) and the top-level names of
    the other modules they import."""
    return import_closure(package_dir, ROOTS, PACKAGE)


def requirements(external: set[str]) -> list[str]:
    """``dist>=installed version`` for every third-party distribution among ``external``."""
    distributions = metadata.packages_distributions()
    lines = set()
    for name in external - set(sys.stdlib_module_names) - BUNDLED_BY_PYTHONFMU:
        if name not in distributions:
            raise LookupError(f"module {name!r}, imported by the model, is not installed")
        for dist in distributions[name]:
            lines.add(f"{dist}>={metadata.version(dist)}")
    return sorted(lines)


def bundle_name(package_dir: Path) -> str:
    """The name the FMU's copy of the package is imported under: ``leafspring_fmu_``
    and 16 hex digits of the SHA-256 of the copied files (paths and contents). Copies of
    other code have other names, so an FMU imports its own code whatever the host has
    imported (the installed package, another FMU's copy); FMUs of the same code share
    one import."""
    files, _ = runtime_closure(package_dir)
    digest = hashlib.sha256()
    for rel in files:
        digest.update(rel.as_posix().encode() + b"\0" + (package_dir / rel).read_bytes() + b"\0")
    return f"{PACKAGE}_{digest.hexdigest()[:16]}"


def copy_runtime(package_dir: Path, dest: Path) -> tuple[str, list[str]]:
    """Copy the slave's closure of the package into ``dest/<bundle_name>``; return that
    name and the requirements."""
    name = bundle_name(package_dir)
    files, external = runtime_closure(package_dir)
    by_name = [str(rel) for rel in files if imports_by_name(package_dir / rel, PACKAGE)]
    if by_name:
        raise LookupError(f"{', '.join(by_name)} import {PACKAGE} by name: the FMU's copy of the "
                          "package runs under its own name, so its modules must import relatively")
    for rel in files:
        (dest / name / rel).parent.mkdir(parents=True, exist_ok=True)
        (dest / name / rel).write_bytes((package_dir / rel).read_bytes())
    return name, requirements(external)
