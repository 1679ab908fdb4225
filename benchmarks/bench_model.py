"""Benchmark of the core model (issue 2): per-step cost of ``dynamic()`` at dt = 1 ms for
taper-4leaf under ±9 mm at 3 Hz about the 50.03 mm preload, and the wall time of the
quasi-static 0 → 132 mm → 0 path at 0.5 mm increments. Prints JSON.

Wall time and process CPU time are both reported: on a shared machine the CPU time is
the fairer number. Run: ``python benchmarks/bench_model.py [--seconds S]``.
"""
import argparse
import json
import os
import platform
import time

import numpy as np
from numba import njit

from leafspring_fmu import LeafSpring

PRELOAD = 0.05003


@njit(cache=True)
def _reference_loop(n):
    """A fixed scalar workload (8.2 M multiply-adds) to tell a slow phase of the machine
    from a slow model: identical runs on this VM differ by up to 40 %."""
    a = np.ones(4096)
    acc = 0.0
    for i in range(n):
        for j in range(4096):
            acc += a[j] * 1.0000001
        a[i % 4096] += 1e-9
    return acc


def reference_ms() -> float:
    """Fastest of 5 runs of ``_reference_loop`` (ms); 5.5 ms in this machine's fast phase."""
    _reference_loop(1)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        _reference_loop(2000)
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best


def timed(fn, repeat):
    """Fastest of ``repeat`` runs of fn (wall and process CPU time, s) and its result."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, (time.perf_counter() - w0, time.process_time() - c0))
    return out, best[0], best[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated time of the dynamic run (s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each case; the fastest counts")
    args = parser.parse_args()
    spring = LeafSpring("taper-4leaf")
    dt = 1e-3
    n = int(round(args.seconds / dt))
    t = np.arange(n + 1) * dt
    # from rest at the bottom of the stroke, as a rig starts (a sine from its zero crossing
    # would start with an impact at 0.17 m/s that rings the contact modes for ~0.3 s)
    z = PRELOAD - 0.009 * np.cos(2 * np.pi * 3.0 * t)
    spring.quasi_static([z[0]], increment=1e-3)
    warm = LeafSpring("taper-4leaf")                       # JIT warm-up outside the timing
    warm.quasi_static([z[0]], increment=5e-3)
    warm.dynamic(t[:20], z[:20])
    warm.step(dt, z[20])
    warm.stiffness()
    state = spring.get_state()

    def from_start(fn):
        def run():
            spring.set_state(state)
            return fn()
        return run

    def steps(with_stiffness):
        def run():
            for k in range(1, n + 1):
                spring.step(dt, z[k], stiffness=with_stiffness)
        return run
    _, wall_dyn, cpu_dyn = timed(from_start(lambda: spring.dynamic(t, z)), args.repeat)
    _, wall_step, cpu_step = timed(from_start(steps(False)), args.repeat)
    _, wall_stk, cpu_stk = timed(from_start(steps(True)), args.repeat)
    qs = LeafSpring("taper-4leaf")
    qs_state = qs.get_state()
    res, wall_qs, cpu_qs = timed(lambda: (qs.set_state(qs_state),
                                          qs.quasi_static([0.132, 0.0], increment=0.5e-3))[1],
                                 args.repeat)
    print(json.dumps({
        "benchmark": "core model, taper-4leaf",
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_avg_1min": os.getloadavg()[0], "reference_loop_ms": reference_ms()},
        "dynamic": {"dt_s": dt, "steps": n, "case": "±9 mm at 3 Hz about 50.03 mm, from rest",
                    "repeat": args.repeat,
                    "us_per_step_dynamic_call": 1e6 * wall_dyn / n,
                    "us_per_step_dynamic_call_cpu": 1e6 * cpu_dyn / n,
                    "us_per_step_step_only": 1e6 * wall_step / n,
                    "us_per_step_step_only_cpu": 1e6 * cpu_step / n,
                    "us_per_step_step_with_stiffness": 1e6 * wall_stk / n,
                    "real_time_factor_dynamic_call": dt * n / wall_dyn,
                    "note": "dynamic() records every output incl. the static stiffness of each "
                            "sample; step() computes the stiffness only when it is read, or "
                            "within the step with stiffness=True",
                    "target_us_per_step": 200.0, "goal_us_per_step": 50.0},
        "quasi_static_stroke": {"path_mm": [0, 132, 0], "increment_mm": 0.5, "steps": len(res.z) - 1,
                                "wall_s": wall_qs, "cpu_s": cpu_qs},
    }, indent=2))


if __name__ == "__main__":
    main()
