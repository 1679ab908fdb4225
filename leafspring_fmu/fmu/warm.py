"""Fill this machine's kernel cache for an FMU: its own copy of the package runs the
FMU's path once (``LeafSpringSlave.warm_up``) in a fresh Python, so that a later start
of the FMU, in any unpack folder, loads its compiled kernels instead of compiling.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from fmpy import read_model_description

ENTRY_CLASS = "LeafSpringFMU"       # the slave class of the generated entry script

_CHILD = """
import importlib, json, sys
resources, identifier = sys.argv[1], sys.argv[2]
sys.path.insert(0, resources)
slave = getattr(importlib.import_module(identifier), {entry_class!r})
report = slave.warm_up(resources)
print(json.dumps(dict(loaded=report.loaded, compiled=report.compiled, carried=report.carried,
                      seconds=report.seconds, cache_dir=report.cache_dir,
                      problems=list(report.problems))))
"""


class WarmupError(RuntimeError):
    """The FMU's kernels could not be compiled or loaded (the FMU would not run here)."""


def warm_resources(resources: Path, identifier: str) -> dict:
    """Warm the kernel cache for the FMU whose ``resources/`` folder (unpacked, or the
    build's staging folder) is ``resources`` and whose model identifier is
    ``identifier``; return the warm-up report (loaded, compiled, carried: of the loaded
    the FMU's portable kernels, seconds, cache_dir, problems). Raises WarmupError if the
    FMU's path fails in the fresh Python."""
    return finish_warmup(start_warmup(resources, identifier))


def start_warmup(resources: Path, identifier: str, *, portable: bool = False) -> subprocess.Popen:
    """``warm_resources`` started in its fresh Python (``finish_warmup`` waits for it);
    ``portable``: compiled for any CPU of this architecture, into the portable kernels'
    root (``kernel_cache.portable_cache_root``), for the FMU to carry. The build runs the
    machine's and the portable warm-up side by side."""
    from ..kernel_cache import CACHE_DIR_VARIABLE, PORTABLE_CPU, portable_cache_root
    env = dict(os.environ)
    if portable:      # no CPU features, no Intel SVML (a library the user's machine may lack)
        env.update({"NUMBA_CPU_NAME": PORTABLE_CPU, "NUMBA_CPU_FEATURES": "",
                    "NUMBA_DISABLE_INTEL_SVML": "1", CACHE_DIR_VARIABLE: str(portable_cache_root())})
    return subprocess.Popen(
        [sys.executable, "-c", _CHILD.format(entry_class=ENTRY_CLASS), str(resources), identifier],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def finish_warmup(child: subprocess.Popen) -> dict:
    """The report of a ``start_warmup`` child (WarmupError if it failed)."""
    out, err = child.communicate()
    if child.returncode != 0:
        raise WarmupError(f"warming the kernel cache failed (exit status {child.returncode}):\n"
                          + err.strip()[-4000:])
    return json.loads(out.strip().splitlines()[-1])


def warm_fmu(fmu: Path) -> dict:
    """``warm_resources`` for a built FMU file (unpacked into a temporary folder)."""
    fmu = Path(fmu)
    try:
        description = read_model_description(str(fmu))
    except Exception as exc:
        raise WarmupError(f"{fmu}: not a readable FMU ({exc})") from exc
    if description.coSimulation is None:
        raise WarmupError(f"{fmu}: not a co-simulation FMU")
    with tempfile.TemporaryDirectory(prefix="leafspring_warmup_") as unpacked:
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(unpacked)
        return warm_resources(Path(unpacked) / "resources", description.coSimulation.modelIdentifier)
