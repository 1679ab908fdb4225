"""The FMU as a drop-in component (issue 12): a fresh process that unpacks it into a new
folder loads its kernels from the cache (asserted from the FMU's own report of numba's
cache hits and compiles, not from a timing); it runs the code it carries whatever the
host imported; FMUs of different code run side by side in one process."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

import leafspring_fmu
from leafspring_fmu import LeafSpring
from leafspring_fmu.fmu.bundle import bundle_name

H = 1e-3
Z0 = 0.02
STEPS = 3
WARMUP_REPORT = re.compile(r"numba kernels: (\d+) loaded from the cache, (\d+) compiled")

HOST = '''
import json, sys, zipfile
from fmpy import read_model_description
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE,
                       fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, calloc, free)
fmus, decoy, (z0, steps, h) = json.loads(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
if decoy:                                  # the host imported another leafspring_fmu first
    sys.path.insert(0, decoy)
    import leafspring_fmu, leafspring_fmu.model
instances, messages, keep = [], [], []
for k, (fmu, folder) in enumerate(fmus):
    zipfile.ZipFile(fmu).extractall(folder)
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda env, inst, status, cat, msg, k=k: messages.append((k, status, msg.decode())))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    keep.append(callbacks)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName=f"spring{k}",
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate(callbacks=callbacks, loggingOn=True)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["z"]], [z0])
    slave.exitInitializationMode()
    instances.append((slave, vr))
forces = [[] for _ in instances]
for step in range(steps):                # interleaved
    for (slave, vr), f in zip(instances, forces):
        slave.setReal([vr["z"], vr["vz"]], [z0, 0.0])
        slave.doStep(currentCommunicationPoint=step * h, communicationStepSize=h)
        f.append(slave.getReal([vr["Fz"]])[0])
for slave, _ in instances:
    slave.terminate()
    slave.freeInstance()
bundles = {n: m.__file__ for n, m in sys.modules.items()
           if n.startswith("leafspring_fmu_") and "." not in n}
host = sys.modules["leafspring_fmu"].__file__ if "leafspring_fmu" in sys.modules else None
print(json.dumps(dict(forces=forces, messages=messages, bundles=bundles, host=host)))
'''


def run_host(fmus, tmp_path, decoy="") -> dict:
    """Run the FMUs ``[(fmu, unpack folder)]`` in a fresh Python (``HOST``)."""
    child = subprocess.run([sys.executable, "-c", HOST, json.dumps([[str(f), str(d)] for f, d in fmus]),
                            str(decoy), json.dumps([Z0, STEPS, H])],
                           cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert child.returncode == 0, child.stderr
    return json.loads(child.stdout.strip().splitlines()[-1])


def warmup_counts(messages, k=0) -> tuple[int, int]:
    found = [WARMUP_REPORT.search(m) for i, _, m in messages if i == k]
    found = [f for f in found if f]
    assert len(found) == 1, messages
    return int(found[0][1]), int(found[0][2])


@pytest.fixture(scope="module")
def reference_forces():
    spring = LeafSpring("taper-4leaf")
    spring.quasi_static([0.0, Z0])
    return [spring.step(H, Z0)["Fz"] for _ in range(STEPS)]


@pytest.fixture(scope="module")
def fmu(fmu):
    """The session's taper-4leaf FMU (its build filled the kernel cache): its path."""
    return fmu[0]


def test_a_new_unpack_folder_in_a_fresh_process_loads_every_kernel_from_the_cache(
        fmu, tmp_path, reference_forces):
    result = run_host([(fmu, tmp_path / "new_folder")], tmp_path)
    loaded, compiled = warmup_counts(result["messages"])
    assert loaded >= 5 and compiled == 0
    assert result["forces"][0] == pytest.approx(reference_forces, rel=1e-9)


def test_the_fmu_runs_its_own_code_whatever_the_host_imported(fmu, tmp_path, reference_forces):
    decoy = tmp_path / "decoy"
    (decoy / "leafspring_fmu" / "fmu").mkdir(parents=True)
    (decoy / "leafspring_fmu" / "__init__.py").write_text('__version__ = "0.0-decoy"\n')
    (decoy / "leafspring_fmu" / "model.py").write_text(
        "class LeafSpring:\n    def __init__(self, *a, **k):\n        raise RuntimeError('decoy model')\n")
    (decoy / "leafspring_fmu" / "fmu" / "__init__.py").write_text("")
    (decoy / "leafspring_fmu" / "fmu" / "slave.py").write_text("raise RuntimeError('decoy slave')\n")
    result = run_host([(fmu, tmp_path / "x")], tmp_path, decoy)
    assert result["host"] == str(decoy / "leafspring_fmu" / "__init__.py")   # the host's stays
    name = bundle_name(Path(leafspring_fmu.__file__).parent)
    assert result["bundles"] == {name: str(tmp_path / "x" / "resources" / name / "__init__.py")}
    assert result["forces"][0] == pytest.approx(reference_forces, rel=1e-9)


@pytest.mark.slow
def test_two_fmus_of_different_code_run_side_by_side(fmu, tmp_path, reference_forces):
    """The other FMU is built from an edited copy of the package (its kernels compile in
    the host: no build warmed them)."""
    source = tmp_path / "other_code"
    shutil.copytree(Path(leafspring_fmu.__file__).parent, source / "leafspring_fmu",
                    ignore=shutil.ignore_patterns("__pycache__"))
    with open(source / "leafspring_fmu" / "model.py", "a") as f:
        f.write(f"\n# another version of the code: {uuid.uuid4()}\n")   # new in every run
    other = tmp_path / "other.fmu"
    build = subprocess.run(
        [sys.executable, "-c", "import sys; from leafspring_fmu.fmu.build import build_fmu; "
         "build_fmu('taper-4leaf', sys.argv[1], warm_cache=False)", str(other)],
        cwd=source, env={**os.environ, "PYTHONPATH": str(source)}, capture_output=True, text=True,
        timeout=600)
    assert build.returncode == 0, build.stderr
    result = run_host([(fmu, tmp_path / "a"), (other, tmp_path / "b")], tmp_path)
    assert len(result["bundles"]) == 2                      # two copies of the package, each
    for name, init in result["bundles"].items():            # imported from its own FMU
        folder = "a" if name == bundle_name(Path(leafspring_fmu.__file__).parent) else "b"
        assert init == str(tmp_path / folder / "resources" / name / "__init__.py")
    assert warmup_counts(result["messages"], 0)[1] == 0     # built here: from the cache
    assert warmup_counts(result["messages"], 1)[1] > 0      # never built here: compiled
    for forces in result["forces"]:
        assert forces == pytest.approx(reference_forces, rel=1e-9)
