"""``python -m vehicle_demo compare``: the source paper's motivation made visible.

The same half truck with three front springs — the taper spring with the paper's
friction, the same spring frictionless, and a conventional multi-leaf spring (more
leaves, more friction) — over road classes (at a reference speed) and speeds (on a
reference class). Table (CSV + printed) and figure: seat a_w and the dynamic rate each
front spring shows in the vehicle (least-squares slope of Fz over z, and the paper's
diagonal rate through the record's extreme points, ``leafspring_fmu.rig.dynamic_rate``)
against its static tangent rate at the ride height. The rear spring is the same in every
run. Each run is a ``campaign.CompareRun``: one after another here by default, in a
local process pool with ``--workers N``, or as Dask tasks with ``--scheduler ADDRESS``.

Exit codes: 0 done, 1 a run failed (the table holds the others), 2 bad input, 130
interrupted.
"""
from __future__ import annotations

import csv
import sys
from pathlib import Path

from ..campaign import FRICTIONLESS, CompareRun, compare_row
from ..vehicles import NOMINAL_PAYLOAD_KG
from ..roads import ISO8608_GD_N0
from . import add_engine_arguments, run_campaign_command
from .ride import RUN_IN_S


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
    parser.add_argument("--payload-kg", type=float, default=NOMINAL_PAYLOAD_KG,
                        help=f"payload on the truck's body (kg, default {NOMINAL_PAYLOAD_KG:g}: laden)")
    parser.add_argument("--taper-design", default="taper-4leaf")
    parser.add_argument("--multileaf-design", default="multileaf-8")
    parser.add_argument("--rear-design", default="taper-rear")
    parser.add_argument("--out", default="vehicle_demo_out")
    parser.add_argument("--fmu-dir", default=None, help="reuse/keep built FMUs here (default OUT/fmu)")
    parser.add_argument("--no-progress", action="store_true")
    add_engine_arguments(parser, "parallel processes (default 0: one run after another in this "
                                 "process)")
    parser.set_defaults(workers=0)


def runs_from_args(args) -> list[CompareRun]:
    """Every (front spring, road class, speed) run of the comparison."""
    springs = [(f"{args.taper_design}", args.taper_design, ()),
               (f"{args.taper_design} frictionless", args.taper_design, tuple(FRICTIONLESS.items())),
               (f"{args.multileaf_design}", args.multileaf_design, ())]
    cases = list(dict.fromkeys([(c, args.ref_speed_kmh) for c in args.road_classes]
                               + [(args.ref_class, v) for v in args.speeds_kmh]))
    return [CompareRun(label, design, road_class, speed_kmh, args.duration_s, args.ref_class,
                       args.ref_speed_kmh, params, args.rear_design, args.seed, args.payload_kg)
            for label, design, params in springs for road_class, speed_kmh in cases]


def execute(args) -> int:
    from ..report import compare_figure
    if not RUN_IN_S + 1.0 <= args.duration_s <= 600:
        print(f"compare: --duration-s {args.duration_s:g}: allowed [{RUN_IN_S + 1:g}, 600] s", file=sys.stderr)
        return 2
    bad = [v for v in args.speeds_kmh + [args.ref_speed_kmh] if not 0 < v <= 150]
    if bad:
        print(f"compare: speed(s) {bad} km/h: allowed (0, 150]", file=sys.stderr)
        return 2
    if not args.payload_kg >= 0:
        print(f"compare: --payload-kg {args.payload_kg:g}: must be >= 0", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    status, outcomes = run_campaign_command("compare", runs_from_args(args), args, compare_row,
                                            lambda o: None, progress=not args.no_progress)
    rows = [dict(o.summary, worker=o.worker) for o in (outcomes or {}).values() if o.status == "ok"]
    if not rows:
        return status or 1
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
    return status
