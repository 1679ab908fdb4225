"""``python -m vehicle_demo ride``: the truck on an ISO 8608 road, leaf-spring FMUs per
axle; comfort summary printed, CSV, JSON and PNG figures written to ``--out``.

Without arguments ``python -m vehicle_demo`` runs this with its defaults (the main job).
"""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from ..roads import ISO8608_GD_N0, fade_in, read_csv
from . import run_cosimulation

DEFAULT_OUT = "vehicle_demo_out"
RUN_IN_S = 2.0       # s left out of the comfort metrics: the start transient over the fade-in


def configure_parser(parser):
    parser.add_argument("--model", choices=("half", "quarter"), default="half",
                        help="half truck (bounce, pitch, 2 axles) or quarter truck (front axle)")
    parser.add_argument("--road-class", default="C", type=str.upper, choices=list(ISO8608_GD_N0),
                        help="ISO 8608 road class (default C)")
    parser.add_argument("--speed-kmh", type=float, default=60.0, help="speed (km/h, default 60)")
    parser.add_argument("--duration-s", type=float, default=30.0, help="simulated time (s, default 30)")
    parser.add_argument("--seed", type=int, default=1, help="road generator seed (default 1)")
    parser.add_argument("--road-csv", default=None,
                        help="measured profile (CSV with x_m,z_m) instead of an ISO 8608 road; "
                             "faded in over the wheelbase + 10 m like the generated roads")
    parser.add_argument("--dt-ms", type=float, default=1.0, help="communication step (ms, default 1)")
    parser.add_argument("--front-design", default="taper-4leaf", help="front spring design (name or TOML)")
    parser.add_argument("--rear-design", default="taper-rear", help="rear spring design (name or TOML)")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default ./{DEFAULT_OUT})")
    parser.add_argument("--fmu-dir", default=None,
                        help="reuse/keep built FMUs here (default: build into a temporary directory)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _check(args) -> list[str]:
    problems = []
    if not 0 < args.speed_kmh <= 150:
        problems.append(f"--speed-kmh {args.speed_kmh:g}: allowed (0, 150] km/h")
    if not RUN_IN_S + 1.0 <= args.duration_s <= 3600:
        problems.append(f"--duration-s {args.duration_s:g}: allowed [{RUN_IN_S + 1:g}, 3600] s "
                        f"(the first {RUN_IN_S:g} s are run-in, MTVV needs 1 s)")
    if not 0.05 <= args.dt_ms <= 10:
        problems.append(f"--dt-ms {args.dt_ms:g}: allowed [0.05, 10] ms")
    return problems


def run(args):
    """The co-simulation of ``args``: (result, comfort summary dict)."""
    from .. import cosim, vehicles
    speed = args.speed_kmh / 3.6
    model = (vehicles.half_truck(args.front_design, args.rear_design) if args.model == "half"
             else vehicles.quarter_truck(args.front_design))
    if args.road_csv:
        road = fade_in(read_csv(args.road_csv), float(model.axle_offsets[-1]) + 10.0)
    else:
        road = cosim.standard_road(args.road_class, speed, args.duration_s, args.seed,
                                   wheelbase_m=float(model.axle_offsets[-1]))
    with tempfile.TemporaryDirectory(prefix="vehicle_demo_fmu_") as tmp:
        designs = {a.name: a.spring_design for a in model.axles}
        paths = cosim.build_fmus(designs.values(), args.fmu_dir or tmp)
        result = cosim.simulate(model, road, speed, args.duration_s,
                                {n: paths[d] for n, d in designs.items()},
                                dt=args.dt_ms * 1e-3, progress=not args.no_progress)
    summary = comfort_summary(result, RUN_IN_S)
    summary["run"] = dict(model=model.name, road=road.name, road_class=args.road_class, seed=args.seed,
                          speed_kmh=args.speed_kmh, duration_s=args.duration_s, dt_s=result.dt,
                          static_deflection_mm={k: v * 1e3 for k, v in result.static_deflection_m.items()},
                          fmu_discard_retries=result.retries, wall_time_s=result.wall_time_s)
    return result, summary


def comfort_summary(result, discard_s: float) -> dict:
    """ISO 2631-1 metrics at the seat (Wk) and cab floor (Wk vertical, Wd fore-aft)."""
    from .. import comfort
    v = result.vehicle
    out = {}
    for key, col, w in (("seat_vertical", "a_seat_m_s2", "Wk"), ("floor_vertical", "a_floor_m_s2", "Wk"),
                        ("floor_fore_aft", "a_floor_x_m_s2", "Wd")):
        if result.model.has_pitch or key != "floor_fore_aft":
            out[key] = comfort.metrics(v[col], result.fs, w, discard_s=discard_s).as_dict()
    return out


def print_summary(summary: dict, out=None):
    out = out or sys.stdout
    r = summary["run"]
    print(f"\n{r['model']}, {r['road']}, {r['speed_kmh']:g} km/h, "
          f"{r['duration_s']:g} s (first {RUN_IN_S:g} s run-in left out), dt = {r['dt_s'] * 1e3:g} ms", file=out)
    print("static deflection: " + ", ".join(f"{k} {v:.1f} mm" for k, v in r["static_deflection_mm"].items())
          + f"; FMU discard retries: {r['fmu_discard_retries']}; wall time {r['wall_time_s']:.0f} s", file=out)
    print(f"{'ISO 2631-1':<16}{'weight':>7}{'a_w m/s²':>10}{'VDV m/s^1.75':>14}{'MTVV m/s²':>11}"
          f"{'crest':>7}  comfort (Annex C)", file=out)
    for key, m in summary.items():
        if key == "run":
            continue
        print(f"{key:<16}{m['weighting']:>7}{m['a_w']:>10.3f}{m['vdv']:>14.3f}{m['mtvv']:>11.3f}"
              f"{m['crest_factor']:>7.2f}  {m['comfort']}", file=out)


def execute(args) -> int:
    problems = _check(args)
    if problems:
        print("ride: " + "; ".join(problems), file=sys.stderr)
        return 2
    from ..report import ride_figures
    value, failed = run_cosimulation("ride", run, args)
    if failed is not None:
        return failed
    result, summary = value
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = result.to_csv(out, "ride")
    (out / "ride_comfort.json").write_text(json.dumps(summary, indent=2))
    files += [out / "ride_comfort.json"] + ride_figures(result, out, "ride", RUN_IN_S)
    print_summary(summary)
    print("written: " + ", ".join(str(f) for f in files))
    return 0
