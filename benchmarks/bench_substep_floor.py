"""The least a sub-stepped FMU step can cost (issue 16 against issue 14); prints JSON.

    python benchmarks/bench_substep_floor.py [--design taper-4leaf] [--reps 2000]

The FMU's 1 ms step at 5 Hz ±3 mm about 50.03 mm is run with the FMU's default
sub-stepping for 0.3 s (through the stick–slip phases), then, on the state it reached,
the parts of a sub-step are timed in compiled loops (``reps`` calls each, no Python
between calls): one residual evaluation (``assemble_system`` without the tangent), one
with the tangent, the profile LU of the tangent and one solve with it. The cheapest
conceivable implicit sub-step is one residual and one solve with a kept factorisation
(a single Newton correction, no renewal, no outputs); ``floor_us`` is that times the
sub-steps per 1 ms step the accuracy needs (the mean of the run), plus one tangent, LU
and solve for the coupling stiffness. Compare ``floor_us`` with the 100 µs target.
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numba
import numpy as np

from bench_model import reference_ms
from leafspring_fmu import LeafSpring
from leafspring_fmu.assembly import RESIDUAL_ONLY, TANGENT, assemble_system
from leafspring_fmu.solver import factor, solve
from leafspring_fmu.structure import history_arrays
from leafspring_fmu.substeps import StepControl

PRELOAD, FREQUENCY, AMPLITUDE, STEP = 50.03e-3, 5.0, 3e-3, 1e-3


@numba.njit(cache=False)
def _evaluations(u, v, h, system, history, with_tangent, reps):
    total = 0.0
    for _ in range(reps):
        total += assemble_system(u, v, h, 0.0, system, history, with_tangent).R[0]
    return total


@numba.njit(cache=False)
def _factors(bands, kl, ku, reach, diag):
    ok = True
    for r in range(bands.shape[0]):
        ok &= factor(bands[r], 1.0, diag, kl, ku, reach)[2]
    return ok


@numba.njit(cache=False)
def _solves(lu, kl, ku, reach, piv, rhs, reps):
    total = 0.0
    for _ in range(reps):
        total += solve(lu, kl, ku, reach, piv, rhs)[0]
    return total


def _per_call_us(fn, reps, *args) -> float:
    fn(*args)                                   # compile and warm
    best = float("inf")
    for _ in range(5):
        start = time.process_time()
        fn(*args)
        best = min(best, time.process_time() - start)
    return best / reps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="taper-4leaf")
    parser.add_argument("--reps", type=int, default=2000)
    args = parser.parse_args()
    spring = LeafSpring(args.design, step_control=StepControl.fmu())
    spring.quasi_static([0.0, PRELOAD])
    t = np.arange(0.0, 0.3 + 1e-12, STEP)
    run = spring.dynamic(t, PRELOAD + AMPLITUDE * np.sin(2 * np.pi * FREQUENCY * t))
    substeps = float(np.mean(run.substeps[1:]))
    structure, state = spring.structure, spring.state
    system, history = structure._system(state), history_arrays(state)
    u, v, h = state.u, state.v, STEP / max(substeps, 1.0)
    reps = args.reps
    residual = _per_call_us(_evaluations, reps, u, v, h, system, history, RESIDUAL_ONLY, reps)
    tangent = _per_call_us(_evaluations, reps // 4, u, v, h, system, history, TANGENT, reps // 4)
    band = assemble_system(u, v, h, 0.0, system, history, TANGENT).band
    n, kl, ku, reach = system.n, system.kl, system.ku, system.reach
    bands = np.repeat(band[None], reps // 4, axis=0)
    _factors(bands[:1].copy(), kl, ku, reach, np.zeros(n))
    start = time.process_time()
    assert _factors(bands, kl, ku, reach, np.zeros(n))
    lu_us = (time.process_time() - start) / (reps // 4) * 1e6
    lu, piv, ok = factor(band.copy(), 1.0, np.zeros(n), kl, ku, reach)
    assert ok
    solve_us = _per_call_us(_solves, reps, lu, kl, ku, reach, piv, np.ones(n), reps)
    floor = substeps * (residual + solve_us) + tangent + lu_us + solve_us
    print(json.dumps({
        "benchmark": "least cost of a sub-stepped 1 ms FMU step, taper-4leaf 5 Hz ±3 mm",
        "machine": {"load_avg_1min": os.getloadavg()[0],
                    "reference_loop_ms": reference_ms()},
        "unknowns": int(n), "band": [int(kl), int(ku)],
        "substeps_per_step_mean": round(substeps, 2),
        "residual_us": round(residual, 2), "residual_and_tangent_us": round(tangent, 2),
        "profile_lu_us": round(lu_us, 2), "solve_us": round(solve_us, 2),
        "cheapest_substep_us": round(residual + solve_us, 2),
        "floor_us": round(floor, 1), "target_us": 100.0}, indent=1))


if __name__ == "__main__":
    main()
