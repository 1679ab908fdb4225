"""``leafspring host-env FMU``: what a non-Python host needs to run the FMU, checked.

The FMU's layer uses the host's Python if the host has one; otherwise it starts the
Python recorded at build time (``resources/python.cfg``), or the one that
``LEAFSPRING_FMU_PYTHON`` names. This command checks that Python (files present,
version, the FMU's requirements installed) and prints exactly what to set when the
automatic discovery cannot work.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import zipfile
from pathlib import Path

from .native_binary import (PYTHON_CONFIG, PYTHON_VARIABLE, NativeLayerError, describe_python,
                            parse_python_config)


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("fmu", type=Path, help="the .fmu file, or the folder it was unpacked into")


def _fmu_text(fmu: Path, name: str) -> str:
    if fmu.is_dir():
        path = fmu / name
        return path.read_text() if path.is_file() else ""
    with zipfile.ZipFile(fmu) as z:
        return z.read(name).decode() if name in z.namelist() else ""


def _missing_requirements(executable: str, requirements: list[str]) -> list[str]:
    """The requirement names that ``executable`` does not have installed."""
    names = [re.split(r"[<>=!~ ;]", r, maxsplit=1)[0] for r in requirements]
    check = ("import sys\nfrom importlib import metadata\nfor n in sys.argv[1:]:\n"
             "    try:\n        metadata.version(n)\n    except metadata.PackageNotFoundError:\n"
             "        print(n)\n")
    run = subprocess.run([executable, "-c", check, *names], capture_output=True, text=True)
    return run.stdout.split() if run.returncode == 0 else names


def problems_of(config: dict, requirements: list[str], wanted_version: str) -> list[str]:
    """Why the Python of ``config`` cannot run the FMU (empty: it can)."""
    problems = []
    for key in ("libpython", "home", "executable"):
        value = config.get(key, "")
        paths = value.split(os.pathsep) if key == "home" else [value]
        if not value or not all(Path(p).exists() for p in paths):
            problems.append(f"{key} = {value!r}: not found")
    if config.get("libpython") and ".so" not in Path(config["libpython"]).name:
        problems.append(f"libpython = {config['libpython']!r}: not a shared library "
                        "(a Python built without --enable-shared)")
    if config.get("version") != wanted_version:
        problems.append(f"version = {config.get('version')!r}: the FMU's layer was built for "
                        f"Python {wanted_version}")
    if not problems:
        missing = _missing_requirements(config["executable"], requirements)
        if missing:
            problems.append(f"{config['executable']} lacks the requirements {', '.join(missing)} "
                            "(`python -m pythonfmu deploy -f FMU` installs them)")
    return problems


def execute(args: argparse.Namespace) -> int:
    """Print the check; 0 if a non-Python host needs nothing set, else 1."""
    if not args.fmu.exists():
        print(f"leafspring host-env: {args.fmu}: no such file or folder")
        return 1
    recorded = parse_python_config(_fmu_text(args.fmu, f"resources/{PYTHON_CONFIG}"))
    requirements = _fmu_text(args.fmu, "resources/requirements.txt").split()
    if "version" not in recorded:
        print(f"{args.fmu}: has no resources/{PYTHON_CONFIG}: not built with the project's FMI layer")
        return 1
    print(f"FMU {args.fmu}: Python {recorded['version']}, requirements {' '.join(requirements) or '-'}")
    print("Python hosts (fmpy, libcosimpy, ...): nothing to set; the host's Python runs the FMU "
          "and needs the requirements.")
    chosen = os.environ.get(PYTHON_VARIABLE)
    if chosen:
        try:
            config, source = describe_python(chosen), f"{PYTHON_VARIABLE}={chosen}"
        except (NativeLayerError, OSError) as exc:
            config, source = {}, f"{PYTHON_VARIABLE}={chosen} ({exc})"
    else:
        config, source = recorded, f"resources/{PYTHON_CONFIG} (recorded at build time)"
    print(f"Non-Python hosts (C/C++ masters, cosim, ...) use {source}:")
    for key in ("libpython", "home", "executable"):
        print(f"  {key:10} {config.get(key, '')}")
    for site in config.get("site", []):
        print(f"  {'site':10} {site}")
    problems = problems_of(config, requirements, recorded["version"])
    if not problems:
        print("  found: nothing to set.")
        return 0
    for problem in problems:
        print(f"  problem: {problem}")
    print(f"Set, in the environment of the host process:\n"
          f"  export {PYTHON_VARIABLE}=/path/to/python{recorded['version']}   "
          f"# a shared-library build of Python {recorded['version']} with the requirements")
    return 1
