"""The project's FMI 2.0 layer in an FMU, in place of pythonfmu's binary.

``native/fmi2_python.c`` is compiled when the package is installed (``setup.py``). An FMU
gets it as ``binaries/linux64/<modelIdentifier>.so`` and, beside it in ``resources/``,
``python.cfg``: the building Python (libpython, home, executable, site folders), which
the layer loads and starts when its host has no Python of its own. The layer runs any
pythonfmu slave (it keeps pythonfmu's Python-side API), so pythonfmu's builder still
packages the FMU and only its ``binaries/`` are replaced.
"""
from __future__ import annotations

import importlib.machinery
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

NATIVE_DIR = Path(__file__).parent / "native"
PLATFORM_FOLDER = "linux64"              # the only platform the layer is built for
PYTHON_CONFIG = "python.cfg"            # in resources/, read by the layer
PYTHON_VARIABLE = "LEAFSPRING_FMU_PYTHON"   # names another python (executable or libpython)

# Describes the running Python as the layer reads it (key=value lines); the layer runs
# the same script with the python named by LEAFSPRING_FMU_PYTHON.
DESCRIBE_PYTHON = r"""import os, sys, sysconfig
v = sysconfig.get_config_var
print('version=%d.%d' % sys.version_info[:2])
print('libpython=' + os.path.join(v('LIBDIR') or '', v('INSTSONAME') or v('LDLIBRARY') or ''))
print('home=' + (sys.base_prefix if sys.base_prefix == sys.base_exec_prefix
                 else sys.base_prefix + os.pathsep + sys.base_exec_prefix))
print('executable=' + sys.executable)
paths = sysconfig.get_paths()
for p in dict.fromkeys([paths['purelib'], paths['platlib']]):
    print('site=' + p)
"""


class NativeLayerError(LookupError):
    """The FMI layer is missing or cannot serve this platform."""


def native_library() -> Path:
    """The compiled layer of this installation."""
    if not sys.platform.startswith("linux"):
        raise NativeLayerError(f"platform {sys.platform!r}: the FMI layer is built for linux only")
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        candidate = NATIVE_DIR / f"fmi2_python{suffix}"
        if candidate.is_file():
            return candidate
    raise NativeLayerError(f"{NATIVE_DIR}: no compiled fmi2_python library; reinstall the package "
                           "(`pip install .` or `pip install -e .` compiles it with gcc; in a source "
                           "checkout, `pip install .` compiles it into site-packages only: install "
                           "with -e, or run from outside the checkout)")


def python_config() -> str:
    """``python.cfg`` for the running Python (of a Python without a shared libpython too:
    Python hosts do not read it, and a C host then reports the missing library)."""
    run = subprocess.run([sys.executable, "-I", "-c", DESCRIBE_PYTHON], capture_output=True, text=True)
    if run.returncode != 0:
        raise NativeLayerError(f"{sys.executable}: could not describe itself ({run.stderr.strip()[-200:]})")
    return run.stdout


def parse_python_config(text: str) -> dict:
    """``python.cfg`` as a dict (``site`` a list)."""
    config = {"site": []}
    for line in text.splitlines():
        key, _, value = line.partition("=")
        if key == "site":
            config["site"].append(value)
        elif key:
            config[key] = value
    return config


def describe_python(executable: str) -> dict:
    """What the layer would read of the python ``executable``."""
    run = subprocess.run([executable, "-I", "-c", DESCRIBE_PYTHON], capture_output=True, text=True)
    if run.returncode != 0:
        raise NativeLayerError(f"{executable}: could not be run ({run.stderr.strip()[-200:]})")
    return parse_python_config(run.stdout)


def binary_files(model_identifier: str) -> dict[str, bytes]:
    """Archive names and contents that give an FMU the layer."""
    return {f"binaries/{PLATFORM_FOLDER}/{model_identifier}.so": native_library().read_bytes(),
            f"resources/{PYTHON_CONFIG}": python_config().encode()}


def install_native_binary(unpacked: Path, model_identifier: str) -> None:
    """Give an unpacked FMU the layer, removing pythonfmu's binaries."""
    shutil.rmtree(Path(unpacked) / "binaries", ignore_errors=True)
    for name, data in binary_files(model_identifier).items():
        target = Path(unpacked) / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)


def with_native_binary(fmu: Path) -> Path:
    """Rewrite the FMU file ``fmu`` (e.g. one pythonfmu built) with the layer; returns it."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as src:
        root = ET.fromstring(src.read("modelDescription.xml"))
        co_simulation = root.find("CoSimulation")
        if co_simulation is None:
            raise NativeLayerError(f"{fmu}: not a co-simulation FMU")
        replaced = binary_files(co_simulation.attrib["modelIdentifier"])
        kept = [(item, src.read(item)) for item in src.infolist()
                if not item.filename.startswith("binaries/") and item.filename not in replaced]
    partial = fmu.with_suffix(".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as dst:
        for item, data in kept:
            dst.writestr(item.filename, data, zipfile.ZIP_DEFLATED)
        for name, data in replaced.items():
            dst.writestr(name, data, zipfile.ZIP_DEFLATED)
    os.replace(partial, fmu)
    return fmu
