"""Per-step cost of the FMU in an fmpy FMU2Slave loop at 1 ms vs the direct Python API,
in the same run, for each seat motion of ``--cases`` (sine about the 50.03 mm preload
from rest at the bottom of the stroke, the default sub-stepping); prints JSON.

    python benchmarks/bench_fmu.py [--design taper-4leaf] [--steps 400] [--repeat 8]
                                   [--cases 3:9,5:3]

Each cost is the fastest of ``repeat`` runs in alternating order (the machine is shared),
wall time and (``*_cpu_us``) the process's CPU time, the fairer number on a loaded
machine; ``substeps_mean`` is the mean sub-steps per step of the API run.

- ``api_step_us``: ``LeafSpring.step`` and reading its outputs, same z(t), with the
  FMU's default step control (``substeps.longest_trial``).
- ``fmu_step_us``: fmi2SetReal(z, vz) + fmi2DoStep + fmi2GetReal(all outputs) through
  the FMU, called as a C master calls them (value-reference and value buffers made once;
  fmpy's list-converting ``getReal``/``setReal`` would add the cost of making them at
  every call, a cost of a Python master, not of the FMU);
  ``fmu_model_step_us`` the part of it spent inside ``LeafSpring.advance`` (outputs the
  model computes when first read, such as ``stiffness``, fall outside it).
- ``fmu_layer_us``: the same FMU loop with the model's step replaced by a stub that
  returns its last outputs: what the FMI layer (C++, pythonfmu, facade) costs per step.
Targets: ``fmu_layer_us`` < 10 % of ``api_step_us`` (issue 3), ``fmu_step_us`` <= 100 µs
(issue 16).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference

from bench_model import reference_ms
import leafspring_fmu
from leafspring_fmu import LeafSpring, build_fmu
from leafspring_fmu.fmu.bundle import bundle_name
from leafspring_fmu.substeps import StepControl


H = 1e-3
OUTPUT_KEYS = ("Fz", "Fx", "My", "front_eye_Fx", "front_eye_Fz", "rear_eye_Fx", "rear_eye_Fz",
               "shackle_travel", "stress_max", "stress_max_leaf", "stress_max_position",
               "stress_leaf", "gauge", "energy_dissipated", "stiffness")
BUNDLE = bundle_name(Path(leafspring_fmu.__file__).parent)   # the FMU's copy of the package
Z0 = 50.03e-3                  # m: the static preload the seat moves about


def seat_motion(n, frequency=5.0, amplitude=3e-3):
    """z (m) at the n + 1 communication points of a sine of ``frequency`` (Hz) and
    ``amplitude`` (m) about Z0: from rest at the bottom of the stroke, as a rig starts (a
    sine from its zero crossing starts with an impact that rings the contact modes for a
    few hundred steps)."""
    t = np.arange(n + 1) * H
    return Z0 - amplitude * np.cos(2 * np.pi * frequency * t)


def time_api(design, z):
    """Direct API: step, then read every output (as the FMU loop reads all of them; the
    stiffness computed within the step, as the FMU does once the master reads it)."""
    spring = LeafSpring(design, step_control=StepControl.fmu())   # stepped as the FMU steps
    spring.quasi_static([0.0, z[0]])
    start, cpu = time.perf_counter(), time.process_time()
    substeps = 0
    for zk in z[1:]:
        out = spring.step(H, zk, stiffness=True)
        [out[key] for key in OUTPUT_KEYS]
        substeps += out["substeps"]
    n = len(z) - 1
    return (time.perf_counter() - start) / n, substeps / n, (time.process_time() - cpu) / n


def time_fmu(path, z, replace_advance=None):
    """Seconds per step of the FMU loop; ``replace_advance(real) -> function`` replaces
    ``LeafSpring.advance`` in the FMU's own copy of the package for the loop."""
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    with tempfile.TemporaryDirectory() as tmp:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=tmp),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr["z"]], [z[0]])
        fmu.exitInitializationMode()
        spring_class = sys.modules[f"{BUNDLE}.model"].LeafSpring     # imported by the FMU
        real_advance = spring_class.advance
        if replace_advance is not None:
            spring_class.advance = replace_advance(real_advance)
        vr_in = (fmi2ValueReference * 2)(vr["z"], vr["vz"])
        value_in = (fmi2Real * 2)(0.0, 0.0)
        vr_out = (fmi2ValueReference * len(outputs))(*outputs)
        value_out = (fmi2Real * len(outputs))()
        start, cpu = time.perf_counter(), time.process_time()
        for k in range(1, len(z)):
            value_in[0] = z[k]
            fmu.fmi2SetReal(fmu.component, vr_in, 2, value_in)
            fmu.fmi2DoStep(fmu.component, (k - 1) * H, H, fmi2True)
            fmu.fmi2GetReal(fmu.component, vr_out, len(outputs), value_out)
        elapsed = (time.perf_counter() - start) / (len(z) - 1)
        cpu = (time.process_time() - cpu) / (len(z) - 1)
        spring_class.advance = real_advance
        fmu.terminate()
        fmu.freeInstance()
    return elapsed, cpu


def time_fmu_model(path, z):
    """The FMU loop, returning also the time spent inside LeafSpring.advance."""
    inside = []

    def timing(real_step):
        def timed(self, *args, **kwargs):
            start = time.perf_counter()
            try:
                return real_step(self, *args, **kwargs)
            finally:
                inside.append(time.perf_counter() - start)
        return timed

    total, cpu = time_fmu(path, z, timing)
    return total, sum(inside[-(len(z) - 1):]) / (len(z) - 1), cpu


def time_layer(path, z):
    """The FMU loop with LeafSpring.advance stubbed (the FMU runs in this interpreter):
    the outputs stay those of the installed state."""
    return time_fmu(path, z, lambda real_step: (
        lambda self, h, z_end, x_end=None, quasi_static=None, stiffness=False, theta_end=None: None))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="taper-4leaf")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeat", type=int, default=8)
    parser.add_argument("--cases", default="3:9,5:3",
                        help="seat motions as frequency_Hz:amplitude_mm, comma-separated")
    args = parser.parse_args(argv)
    cases = [tuple(float(v) for v in case.split(":")) for case in args.cases.split(",")]
    result = {"design": args.design, "steps": args.steps, "repeat": args.repeat, "step_s": H,
              "preload_mm": Z0 * 1e3, "cases": []}
    with tempfile.TemporaryDirectory() as tmp:
        path = build_fmu(args.design, Path(tmp) / "bench.fmu")
        time_api(args.design, seat_motion(3))           # compile the model's kernels first
        layer = min(time_layer(path, seat_motion(max(args.steps, 2000)))[0]
                    for _ in range(args.repeat))
        for frequency, amplitude_mm in cases:
            z = seat_motion(args.steps, frequency, amplitude_mm * 1e-3)
            api_runs, fmu_runs = [], []
            for rep in range(args.repeat):              # alternate the order, keep the fastest
                if rep % 2:
                    fmu_runs.append(time_fmu_model(path, z))
                api_runs.append(time_api(args.design, z))
                if not rep % 2:
                    fmu_runs.append(time_fmu_model(path, z))
            (api, substeps, _), (fmu, fmu_model, _) = min(api_runs), min(fmu_runs)
            api_cpu = min(run[2] for run in api_runs)
            fmu_cpu = min(run[2] for run in fmu_runs)
            result["cases"].append({
                "frequency_Hz": frequency, "amplitude_mm": amplitude_mm,
                "substeps_mean": round(substeps, 2),
                "api_step_us": round(api * 1e6, 1),
                "fmu_step_us": round(fmu * 1e6, 1),
                "fmu_model_step_us": round(fmu_model * 1e6, 1),
                "api_step_cpu_us": round(api_cpu * 1e6, 1),
                "fmu_step_cpu_us": round(fmu_cpu * 1e6, 1),
                "layer_fraction_of_api": round(layer / api, 4),
                "target_layer_below_10_percent": layer < 0.1 * api,
                "target_fmu_step_below_100_us": fmu <= 100e-6})
    result["fmu_layer_us"] = round(layer * 1e6, 1)
    result["reference_loop_ms"] = round(reference_ms(), 2)     # bench_model's: 5.5 in a fast phase
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
