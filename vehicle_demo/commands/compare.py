"""``python -m vehicle_demo compare``: the source paper's motivation made visible.

The same half truck with three front springs — the taper spring with the paper's
friction, the same spring frictionless, and a conventional multi-leaf spring (more
leaves, more friction) — over road classes (at a reference speed) and speeds (on a
reference class). Table (CSV + printed) and figure: seat a_w and the dynamic rate each
front spring shows in the vehicle (least-squares slope of Fz over z, and the paper's
diagonal rate through the record's extreme points, ``leafspring_fmu.rig.dynamic_rate``)
against its static tangent rate at the ride height. The rear spring is the same in every run.
"""
from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..roads import ISO8608_GD_N0
from . import run_cosimulation
from .ride import RUN_IN_S

FRICTIONLESS = {f"friction.{a}.{b}": 0.0 for a in ("interleaf", "shackle") for b in ("static", "dynamic")}


def configure_parser(parser):
    parser.add_argument("--road-classes", nargs="+", type=str.upper, default=["B", "C", "D"],
                        choices=list(ISO8608_GD_N0), help="classes at the reference speed (default B C D)")
    parser.add_argument("--speeds-kmh", nargs="+", type=float, default=[40.0, 60.0, 80.0],
                        help="speeds on the reference class (km/h, default 40 60 80)")
    parser.add_argument("--ref-class", default="C", type=str.upper, choices=list(ISO8608_GD_N0))
    parser.add_argument("--ref-speed-kmh", type=float, default=60.0)
    parser.add_argument("--duration-s", type=float, default=6.0,
                        help="simulated time per run (s, default 6; the first 2 s are run-in)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--taper-design", default="taper-4leaf")
    parser.add_argument("--multileaf-design", default="multileaf-8")
    parser.add_argument("--rear-design", default="taper-rear")
    parser.add_argument("--out", default="vehicle_demo_out")
    parser.add_argument("--fmu-dir", default=None)
    parser.add_argument("--no-progress", action="store_true")


def dynamic_rate(z, fz, fs: float, window_s: float = 1.0) -> float:
    """Least-squares slope dFz/dz (N/m) of a force–deflection history sampled at ``fs``
    (Hz), after removing the ``window_s`` moving average from both: the rate of the
    vibration, not of the slow settling of a frictional spring into its hysteresis band."""
    n = max(1, int(round(window_s * fs)))
    kernel = np.ones(n) / n

    def fluctuation(x):
        x = np.asarray(x, float)
        return (x - np.convolve(x, kernel, mode="same"))[n:-n]

    dz, df = fluctuation(z), fluctuation(fz)
    if dz.size < 2:
        raise ValueError(f"history of {len(z) / fs:g} s is too short for a {window_s:g} s moving average")
    return float(np.dot(dz, df) / np.dot(dz, dz))


def execute(args) -> int:
    status, failed = run_cosimulation("compare", _compare, args)
    return status if failed is None else failed


def _compare(args) -> int:
    from leafspring_fmu import rig
    from .. import comfort, cosim, vehicles
    from ..report import compare_figure
    if not RUN_IN_S + 1.0 <= args.duration_s <= 600:
        print(f"compare: --duration-s {args.duration_s:g}: allowed [{RUN_IN_S + 1:g}, 600] s", file=sys.stderr)
        return 2
    bad = [v for v in args.speeds_kmh + [args.ref_speed_kmh] if not 0 < v <= 150]
    if bad:
        print(f"compare: speed(s) {bad} km/h: allowed (0, 150]", file=sys.stderr)
        return 2
    springs = [(f"{args.taper_design}", args.taper_design, None),
               (f"{args.taper_design} frictionless", args.taper_design, FRICTIONLESS),
               (f"{args.multileaf_design}", args.multileaf_design, None)]
    cases = list(dict.fromkeys([(c, args.ref_speed_kmh) for c in args.road_classes]
                               + [(args.ref_class, v) for v in args.speeds_kmh]))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="vehicle_demo_fmu_") as tmp:
        paths = cosim.build_fmus([args.taper_design, args.multileaf_design, args.rear_design],
                                 args.fmu_dir or tmp)
        for label, design, params in springs:
            model = vehicles.half_truck(design, args.rear_design)
            static_z = None
            for road_class, speed_kmh in cases:
                speed = speed_kmh / 3.6
                road = cosim.standard_road(road_class, speed, args.duration_s, args.seed)
                res = cosim.simulate(model, road, speed, args.duration_s,
                                     {"front": paths[design], "rear": paths[args.rear_design]},
                                     parameters={"front": params} if params else None,
                                     static_z=static_z, progress=not args.no_progress,
                                     label=f"{label}, class {road_class}, {speed_kmh:g} km/h")
                static_z = res.static_deflection_m
                i0 = int(round(RUN_IN_S * res.fs))
                s = res.springs["front"]
                m_seat = comfort.metrics(res.vehicle["a_seat_m_s2"], res.fs, "Wk", RUN_IN_S)
                m_floor = comfort.metrics(res.vehicle["a_floor_m_s2"], res.fs, "Wk", RUN_IN_S)
                rows.append(dict(
                    spring=label, road_class=road_class, speed_kmh=speed_kmh,
                    ref_class=args.ref_class, ref_speed_kmh=args.ref_speed_kmh,
                    a_w_seat_m_s2=m_seat.a_w, vdv_seat_m_s1_75=m_seat.vdv, a_w_floor_m_s2=m_floor.a_w,
                    k_dyn_front_N_per_mm=dynamic_rate(s["z"][i0:], s["Fz"][i0:], res.fs) * 1e-3,
                    k_diagonal_front_N_per_mm=rig.dynamic_rate(s["z"][i0:], s["Fz"][i0:]) * 1e-3,
                    k_static_front_N_per_mm=s["stiffness"][0] * 1e-3,
                    z_rms_front_mm=float(np.std(s["z"][i0:]) * 1e3),
                    energy_dissipated_front_J=float(s["energy.dissipated"][-1] - s["energy.dissipated"][i0]),
                    stress_max_front_MPa=float(np.max(s["stress.max"][i0:]) * 1e-6),
                    static_deflection_front_mm=res.static_deflection_m["front"] * 1e3))
    table = out / "compare.csv"
    with table.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    fig = compare_figure(rows, out / "compare.png")
    print(f"\n{'front spring':<28}{'class':>6}{'km/h':>6}{'seat a_w':>10}{'floor a_w':>10}"
          f"{'k_dyn N/mm':>12}{'k_stat N/mm':>12}{'z rms mm':>10}")
    for r in rows:
        print(f"{r['spring']:<28}{r['road_class']:>6}{r['speed_kmh']:>6.0f}{r['a_w_seat_m_s2']:>10.3f}"
              f"{r['a_w_floor_m_s2']:>10.3f}{r['k_dyn_front_N_per_mm']:>12.0f}"
              f"{r['k_static_front_N_per_mm']:>12.0f}{r['z_rms_front_mm']:>10.2f}")
    print(f"written: {table}, {fig}")
    return 0
