"""Benchmark of ``leafspring calibrate`` (issue 17): calibrating a two-amplitude rig
test of taper-4leaf (±5 and ±20 mm about 50.03 mm, each a settling half cycle and one
full cycle, made with the model at known friction plus 30 N noise) at the default
0.5 mm increment; the wall and CPU time of the fit, model runs, fitted vs true values,
and the prediction of the held-out ±9 mm loop. Prints JSON.

    python benchmarks/bench_calibrate.py [--increment-mm 0.5] [--parameters LIST]

The target: ≤ 60 s on this machine for the default (four friction coefficients).
"""
from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

MM = 1e-3
PRELOAD = 50.03e-3
TRUE = dict(interleaf_static=0.32, interleaf_dynamic=0.20, shackle_static=0.30, shackle_dynamic=0.22)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--increment-mm", type=float, default=0.5)
    parser.add_argument("--parameters", default=None, help="comma-separated (default: the four friction coefficients)")
    args = parser.parse_args(argv)

    from leafspring_fmu import LeafSpring, load_design, rig
    from leafspring_fmu.calibration import calibrate, read_record
    from leafspring_fmu.calibration.record import write_record

    inc = args.increment_mm * MM
    design = load_design("taper-4leaf")
    spring = LeafSpring(design)
    spring.set_parameters(**TRUE)
    spring.quasi_static([PRELOAD], increment=inc)
    path = []
    for a in (5e-3, 20e-3):
        path += [PRELOAD + a, PRELOAD - a, PRELOAD + a, PRELOAD - a]
    data = spring.quasi_static(path, increment=inc)
    F = data.Fz + np.random.default_rng(1).normal(0.0, 30.0, data.Fz.size)
    parameters = args.parameters.split(",") if args.parameters else None
    with tempfile.TemporaryDirectory() as tmp:
        record = read_record(write_record(Path(tmp) / "test.csv", data.z, F, data.t), design)
        w0, c0 = time.perf_counter(), time.process_time()
        cal = calibrate(design, record, parameters, increment=inc)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    fit = cal.physical
    truth = rig.loaded_loop(LeafSpring(design.with_friction(**TRUE)), PRELOAD, 9e-3, inc)[1]
    pred = rig.loaded_loop(LeafSpring(fit.design), PRELOAD, 9e-3, inc)[1]
    sigma = dict(zip(fit.uncertainty.names, fit.uncertainty.sigma))
    report = {
        "benchmark": "calibrate",
        "design": "taper-4leaf",
        "rows": record.n,
        "increment_mm": args.increment_mm,
        "fitted": list(fit.fitted),
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "model_runs": fit.runs,
        "ms_per_model_run": round(1e3 * fit.seconds / max(fit.runs, 1), 1),
        "target_s": 60.0,
        "within_target": wall <= 60.0,
        "parameters": {k: {"true": TRUE.get(k), "fitted": round(fit.values[k], 5),
                           "sigma": None if not np.isfinite(sigma.get(k, np.inf)) else round(float(sigma[k]), 5)}
                       for k in fit.fitted},
        "no_influence": list(fit.uncertainty.no_influence),
        "rms_force_error_N": round(fit.rms, 2),
        "held_out_9mm": {"loop_area_error_percent": round(100 * (pred.loop_area / truth.loop_area - 1), 3),
                         "dynamic_rate_error_percent": round(100 * (pred.dynamic_rate / truth.dynamic_rate - 1), 3)},
        "fancher": {k: round(v, 4) for k, v in cal.fancher.parameters.report().items()},
        "fancher_rms_force_error_N": round(cal.fancher.rms, 2),
        "python": platform.python_version(),
    }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
