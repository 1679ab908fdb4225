"""Timing of the durability analysis of a 60 s, 1 kHz half-truck-sized channel set.

    /work/venv/bin/python benchmarks/bench_durability.py

Synthetic band-limited histories (no co-simulation): 2 axles x 12 channels x 60001
samples. Prints seconds for counting with and without the numpy reversal pre-filter,
for the damage analysis of every channel and for the whole case export.
"""
from __future__ import annotations

import tempfile
import time

import numpy as np
import rainflow


def _history(rng, n, smooth):
    k = np.ones(smooth) / smooth
    return 500e6 + 80e6 * np.convolve(rng.standard_normal(n), k, "same") * np.sqrt(smooth)


def main() -> None:
    from leafspring_fmu import durability as D
    from vehicle_demo.campaign import AxleRun, Case, analyse_case
    rng = np.random.default_rng(1)
    n = 60001
    for smooth in (5, 50):
        x = _history(rng, n, smooth)
        t0 = time.perf_counter()
        c = D.count_cycles(x)
        t1 = time.perf_counter()
        rainflow.count_cycles(x)
        t2 = time.perf_counter()
        print(f"{n} samples, {c.size} cycles (moving average over {smooth}): "
              f"pre-filtered {t1 - t0:.3f} s, rainflow alone {t2 - t1:.3f} s")
    case = Case(duration_s=60.0, speed_kmh=60.0)
    t = np.arange(n) * 1e-3
    names = (["stress.max"] + [f"stress.leaf[{i}]" for i in range(1, 5)]
             + [f"gauge[{i}]" for i in range(1, 4)] + ["Fz", "Fx", "My", "z"])
    axles = []
    for name, design, offset in (("front", "taper-4leaf", 0.0), ("rear", "taper-rear", 4.8)):
        rec = np.zeros(n, dtype=[(f, "f8") for f in names])
        for f in names:
            rec[f] = _history(rng, n, 50)
        axles.append(AxleRun(name, rec, design, offset))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        analyse_case(case, t, axles, tmp)
        print(f"analyse_case, {2 * len(names)} channels x {n} samples, all files: "
              f"{time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
