"""This model against a compiled peer (issue 16): the same flat steel leaf in
``LeafSpring`` and in Exudyn (compiled C++ flexible multibody), one run, kernels loaded on
both sides before the clock starts. Prints JSON.

    pip install -e ".[peer]"       # Exudyn: optional, for this benchmark only
    python benchmarks/bench_peer.py [--seconds 1.0] [--repeat 3] [--elements 24,48,96,192]

The leaf: 1200 × 60 × 8 mm, E = 200 GPa, ρ = 7850 kg/m³, front pin, rear roller
(frictionless slider), the centre (clamp length 0, rotation held, free fore-aft) moved
up by z(t) = 9 (1 − cos 6πt) mm from rest. Both sides: generalized-α with ρ∞ = 0.8, 1 ms
steps, Newton relative tolerance 1e-6 (Exudyn 1e-5, see ``EXUDYN_RTOL``), a sparse or
banded direct solver, stiffness-proportional damping of the design's default (2 % at
100 Hz).

- This model: ``LeafSpring.dynamic`` (one compiled run; every output recorded, the
  coupling stiffness dFz/dz included — more than the peer computes).
- Exudyn: ANCF Cable2D elements (Euler–Bernoulli, cubic, geometrically exact axial
  strain; the same kinematics class as the co-rotational Hermite beam), the centre moved
  by a coordinate constraint whose offset is a symbolic user function (evaluated in C++),
  the centre force read by a sensor stored in memory, EigenSparse solver, modified Newton.

Reported: µs per step of each (best of ``--repeat``), the ratio (this model / Exudyn,
the target is ≤ 0.5), the largest difference of the centre force relative to its peak,
and the cost per step at 24, 48, 96, 192 elements (it should grow linearly).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from leafspring_fmu import LeafSpring
from leafspring_fmu.design import design_from_dict

HALF_LENGTH = 0.600       # m
WIDTH = 0.060             # m
THICKNESS = 0.008         # m
E = 200e9                 # Pa
DENSITY = 7850.0          # kg/m³
AMPLITUDE = 0.009         # m
FREQUENCY = 3.0           # Hz
DT = 1e-3                 # s
RHO_INF = 0.8
NEWTON_RTOL = 1e-6        # this model
EXUDYN_RTOL = 1e-5        # Exudyn: its error norm does not reach 1e-6 at >= 96 elements;
                          # at 24 elements 1e-5 gives the force of 1e-6 to 2e-5 of its peak
                          # and is 13 % faster (the choice that favours the peer)


def centre_motion(t):
    """z(t) (m): 9 (1 − cos 6πt) mm, from rest."""
    return AMPLITUDE * (1.0 - np.cos(2.0 * np.pi * FREQUENCY * t))


def our_leaf(n_elements: int) -> LeafSpring:
    """The flat leaf as a one-leaf design, ``n_elements`` over the whole length."""
    doc = {"name": "peer-flat-leaf",
           "geometry": {"width_mm": WIDTH * 1e3, "clamp_length_mm": 0.0, "camber_mm": 0.0},
           "leaf": [{"front_length_mm": HALF_LENGTH * 1e3, "thickness_centre_mm": THICKNESS * 1e3}],
           "friction": {"interleaf_static": 0.0, "interleaf_dynamic": 0.0,
                        "shackle_static": 0.0, "shackle_dynamic": 0.0},
           "mesh": {"elements_per_half_leaf": n_elements // 2}}
    return LeafSpring(design_from_dict(doc))


def run_ours(n_elements: int, t: np.ndarray, repeat: int) -> tuple[float, np.ndarray]:
    """Best wall time per step (s) of ``dynamic`` over t, and the centre force Fz (N)."""
    spring = our_leaf(n_elements)
    z = centre_motion(t)
    warm = spring.get_state()
    spring.dynamic(t[:20], z[:20])                 # kernels loaded before the clock
    best, forces = np.inf, None
    for _ in range(repeat):
        spring.set_state(warm)
        start = time.perf_counter()
        result = spring.dynamic(t, z)
        best = min(best, time.perf_counter() - start)
        forces = np.asarray(result.Fz)
    return best / (len(t) - 1), forces


def exudyn_leaf(n_elements: int, steps: int):
    """The flat leaf in Exudyn: (SystemContainer, MainSystem, settings, force sensor)."""
    import exudyn as exu
    from exudyn.advancedUtilities import CreateSymbolicUserFunction
    from exudyn.itemInterface import (CoordinateConstraint, MarkerNodeCoordinate,
                                      NodePoint2DSlope1, NodePointGround, ObjectANCFCable2D,
                                      SensorObject)
    esym = exu.symbolic
    system = exu.SystemContainer()
    mbs = system.AddSystem()
    area, inertia = WIDTH * THICKNESS, WIDTH * THICKNESS**3 / 12.0
    beta = 2.0 * 0.02 / (2.0 * np.pi * 100.0)      # s: the design default's β_d
    length = 2.0 * HALF_LENGTH
    h = length / n_elements
    nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[-HALF_LENGTH + i * h, 0.0, 1.0, 0.0]))
             for i in range(n_elements + 1)]
    for a, b in zip(nodes[:-1], nodes[1:]):
        mbs.AddObject(ObjectANCFCable2D(
            length=h, massPerLength=DENSITY * area, bendingStiffness=E * inertia,
            axialStiffness=E * area, bendingDamping=beta * E * inertia,
            axialDamping=beta * E * area, nodeNumbers=[a, b]))
    ground_marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=mbs.AddNode(NodePointGround()),
                                                       coordinate=0))

    def fix(node, coordinate, offset=0):
        """Hold one coordinate of a node at its reference value, or moved by ``offset``
        (a user function of time); the constraint's index."""
        marker = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))
        return mbs.AddObject(CoordinateConstraint(markerNumbers=[ground_marker, marker],
                                                  offsetUserFunction=offset))

    fix(nodes[-1], 0)                               # front eye (x = +L): pin
    fix(nodes[-1], 1)
    fix(nodes[0], 1)                                # rear eye (x = −L): roller
    centre = nodes[n_elements // 2]
    fix(centre, 3)                                  # slope y' = 0: the seat's rotation held

    def lift_offset(mbs, t, item_number, l_offset):   # converted to a C++ expression tree
        return AMPLITUDE * (1.0 - esym.cos(2.0 * np.pi * FREQUENCY * t))
    symbolic = CreateSymbolicUserFunction(mbs, lift_offset, "offsetUserFunction",
                                          itemTypeName="ObjectConnectorCoordinate")
    lift = fix(centre, 1, symbolic)
    sensor = mbs.AddSensor(SensorObject(objectNumber=lift, storeInternal=True, writeToFile=False,
                                        outputVariableType=exu.OutputVariableType.Force))
    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.timeIntegration.numberOfSteps = steps
    settings.timeIntegration.endTime = steps * DT
    settings.timeIntegration.generalizedAlpha.spectralRadius = RHO_INF
    settings.timeIntegration.newton.relativeTolerance = EXUDYN_RTOL
    settings.timeIntegration.newton.useModifiedNewton = True
    settings.timeIntegration.verboseMode = 0
    settings.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    settings.solution.file.write = False
    settings.solution.sensors.writePeriod = DT
    return system, mbs, settings, sensor, symbolic


def run_exudyn(n_elements: int, steps: int, repeat: int) -> tuple[float, np.ndarray]:
    """Best wall time per step (s) of Exudyn's solver (its set-up and assembly outside
    the clock), and the centre force Fz (N) at the times k·DT, sign as this model's Fz."""
    import exudyn as exu
    best, forces = np.inf, None
    for i in range(repeat + 1):                     # the first run loads Exudyn's code
        system, mbs, settings, sensor, keep = exudyn_leaf(n_elements, steps)
        start = time.perf_counter()
        mbs.SolveDynamic(settings, solverType=exu.DynamicSolverType.GeneralizedAlpha)
        elapsed = time.perf_counter() - start
        if i:
            best = min(best, elapsed)
        data = mbs.GetSensorStoredData(sensor)          # rows: t (s), constraint force (N)
        times, forces = data[:, 0], -data[:, 1]         # the force on the leaf is −(reaction)
    return best / steps, np.interp(np.arange(steps + 1) * DT, times, forces)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="simulated time (s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each; the fastest counts")
    parser.add_argument("--elements", default="24,48,96,192",
                        help="element counts of the scaling study (even)")
    args = parser.parse_args()
    counts = [int(n) for n in args.elements.split(",")]
    steps = int(round(args.seconds / DT))
    t = np.arange(steps + 1) * DT
    rows = []
    for n in counts:
        ours, F_ours = run_ours(n, t, args.repeat)
        peer, F_peer = run_exudyn(n, steps, args.repeat)
        diff = np.abs(F_ours - F_peer)
        rows.append({"elements": n, "us_per_step_this_model": 1e6 * ours,
                     "us_per_step_exudyn": 1e6 * peer, "ratio": ours / peer,
                     "peak_force_N": float(np.max(np.abs(F_ours))),
                     "peak_force_exudyn_N": float(np.max(np.abs(F_peer))),
                     "max_force_difference_of_peak": float(np.max(diff) / np.max(np.abs(F_ours)))})
    import exudyn
    print(json.dumps({
        "benchmark": "flat leaf 1200 x 60 x 8 mm, this model vs Exudyn",
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "load_avg_1min": os.getloadavg()[0], "exudyn": exudyn.__version__},
        "case": {"centre_motion": "9 (1 - cos 6 pi t) mm", "dt_s": DT, "steps": steps,
                 "rho_inf": RHO_INF, "newton_rtol": NEWTON_RTOL, "exudyn_newton_rtol": EXUDYN_RTOL,
                 "repeat": args.repeat},
        "target_ratio": 0.5,
        "rows": rows,
    }, indent=2))


if __name__ == "__main__":
    main()
