"""Which dFz/dz the master's coupling gets (issue 16): the static tangent (the FMU's
``stiffness`` output) against the step's own derivative; prints JSON.

    python benchmarks/bench_coupling_stiffness.py [--steps-ms 1,0.5]

taper-4leaf from the 50.03 mm preload, seat z = 50.03 mm + 4.5 mm·(1 − cos 2π·3t) (3 Hz
±9 mm peak to peak from rest), stepped at each ``--steps-ms`` with the FMU's default step
control for 0.4 s. Every 40 ms the step is taken three times from the same state: to z
and to z ± 1 µm; the central difference of the end force Fz over the end deflection is
the step's own dFz/dz (inertia, damping and the sub-steps the step took included),
printed beside the ``stiffness`` output of the step to z and its sub-steps (N/mm).
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from leafspring_fmu import LeafSpring
from leafspring_fmu.substeps import StepControl

PRELOAD, FREQUENCY, HALF_TRAVEL, DURATION = 50.03e-3, 3.0, 4.5e-3, 0.4   # m, Hz, m, s
DELTA = 1e-6        # m: the end deflection's change of the central difference
EVERY = 0.04        # s


def measure(h: float) -> dict:
    """The samples of one step size h (s)."""
    spring = LeafSpring("taper-4leaf", step_control=StepControl.fmu())
    spring.quasi_static([0.0, PRELOAD])
    every = int(round(EVERY / h))
    rows = []
    for k in range(1, int(round(DURATION / h)) + 1):
        z = PRELOAD + HALF_TRAVEL * (1.0 - np.cos(2 * np.pi * FREQUENCY * k * h))
        if k % every:
            spring.step(h, z)
            continue
        saved = spring.state_arrays()
        ends = []
        for dz in (-DELTA, DELTA):
            spring.set_state_arrays(saved)
            ends.append(spring.step(h, z + dz)["Fz"])
        spring.set_state_arrays(saved)
        out = spring.step(h, z)
        rows.append({"t_s": round(k * h, 4),
                     "step_dFz_dz_N_per_mm": round((ends[1] - ends[0]) / (2 * DELTA) * 1e-3, 1),
                     "static_stiffness_N_per_mm": round(out["stiffness"] * 1e-3, 1),
                     "substeps": int(out["substeps"])})
    step = [r["step_dFz_dz_N_per_mm"] for r in rows]
    static = [r["static_stiffness_N_per_mm"] for r in rows]
    return {"step_ms": h * 1e3, "samples": rows,
            "step_dFz_dz_range_N_per_mm": [min(step), max(step)],
            "static_stiffness_range_N_per_mm": [min(static), max(static)]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps-ms", default="1,0.5")
    args = parser.parse_args()
    print(json.dumps({"benchmark": "coupling stiffness: static tangent vs the step's own dFz/dz",
                      "runs": [measure(float(h) * 1e-3) for h in args.steps_ms.split(",")]},
                     indent=1))


if __name__ == "__main__":
    main()
