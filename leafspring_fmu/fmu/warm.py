"""Fill this machine's kernel cache for an FMU: its own copy of the package runs the
FMU's path once (``LeafSpringSlave.warm_up``) in a fresh Python, so that a later start
of the FMU, in any unpack folder, loads its compiled kernels instead of compiling.
"""
from __future__ import annotations

import json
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
print(json.dumps(dict(loaded=report.loaded, compiled=report.compiled, seconds=report.seconds,
                      cache_dir=report.cache_dir, problems=list(report.problems))))
"""


class WarmupError(RuntimeError):
    """The FMU's kernels could not be compiled or loaded (the FMU would not run here)."""


def warm_resources(resources: Path, identifier: str) -> dict:
    """Warm the kernel cache for the FMU whose ``resources/`` folder (unpacked, or the
    build's staging folder) is ``resources`` and whose model identifier is
    ``identifier``; return the warm-up report (loaded, compiled, seconds, cache_dir,
    problems). Raises WarmupError if the FMU's path fails in the fresh Python."""
    child = subprocess.run(
        [sys.executable, "-c", _CHILD.format(entry_class=ENTRY_CLASS), str(resources), identifier],
        capture_output=True, text=True)
    if child.returncode != 0:
        raise WarmupError(f"warming the kernel cache failed (exit status {child.returncode}):\n"
                          + child.stderr.strip()[-4000:])
    return json.loads(child.stdout.strip().splitlines()[-1])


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
