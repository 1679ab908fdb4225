"""Per-step cost of the FMI layer alone: the bare slave of ``bare_slave.py`` (a trivial
``do_step``) through pythonfmu's binary and through the project's layer, in one fmpy
process, alternating; prints JSON (µs per fmi2SetReal + fmi2DoStep + fmi2GetReal, the
fastest of ``repeat`` runs of each).

    python benchmarks/exit_reproducer/bench_layer.py [--steps 5000] [--repeat 8]
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference

sys.path.insert(0, str(Path(__file__).resolve().parent))
from run import build_bare_fmu, use_project_binary  # noqa: E402


def open_slave(unpacked: Path, name: str) -> FMU2Slave:
    md = read_model_description(str(unpacked))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unpacked), instanceName=name,
                      modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave


def time_steps(slave: FMU2Slave, steps: int) -> float:
    vr_in, value_in = (fmi2ValueReference * 1)(0), (fmi2Real * 1)(0.5)
    vr_out, value_out = (fmi2ValueReference * 1)(1), (fmi2Real * 1)()
    start = time.perf_counter()
    for k in range(steps):
        slave.fmi2SetReal(slave.component, vr_in, 1, value_in)
        slave.fmi2DoStep(slave.component, k * 1e-3, 1e-3, fmi2True)
        slave.fmi2GetReal(slave.component, vr_out, 1, value_out)
    return (time.perf_counter() - start) / steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeat", type=int, default=8)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_layer_") as tmp:
        folder = Path(tmp)
        pythonfmu_dir = build_bare_fmu(folder, "bare_pythonfmu", with_numpy=False)
        layer_dir = folder / "bare_layer"
        shutil.copytree(pythonfmu_dir, layer_dir)
        use_project_binary(layer_dir, "Bare")
        slaves = {"pythonfmu": open_slave(pythonfmu_dir, "p"), "leafspring": open_slave(layer_dir, "l")}
        best = {name: float("inf") for name in slaves}
        for _ in range(args.repeat):
            for name, slave in slaves.items():
                best[name] = min(best[name], time_steps(slave, args.steps))
        for slave in slaves.values():
            slave.terminate()
            slave.freeInstance()
    print(json.dumps({f"{name}_step_us": round(t * 1e6, 2) for name, t in best.items()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
