"""``leafspring rig DESIGN``: quasi-static rig test, a deflection path from the free
shape (``--path-mm 0,132,0``) or hysteresis loops about a preload (``--preload-mm 50.03
--amplitudes-mm 3,5,9,20,30``) or a wind-up loop at the preload (``--windup-deg 2``).
Writes CSV (mm, N, MPa) and PNG beside it, prints a table.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

MM = 1e-3


def number_list(text: str) -> list[float]:
    """argparse type: ``"3,5,9"`` → [3.0, 5.0, 9.0]."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers, e.g. 3,5,9") from None
    if not values or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated finite numbers")
    return values


def positive(text: str) -> float:
    """argparse type: a number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number") from None
    if not value > 0.0 or not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be > 0")
    return value


def configure_parser(parser) -> None:
    parser.add_argument("design", help="built-in design name or path to a .toml file")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--path-mm", type=number_list, default=None,
                      help="deflection path from the free shape, mm (default 0,132,0: paper Fig. 7)")
    mode.add_argument("--amplitudes-mm", type=number_list, default=None,
                      help="loop amplitudes about the preload, mm (paper Fig. 8: 3,5,9,20,30)")
    mode.add_argument("--windup-deg", type=positive, default=None,
                      help="wind-up loop: the seat turned by ±this many degrees (ISO pitch) at "
                           "the preload (windup.csv, windup.png)")
    parser.add_argument("--preload-mm", type=positive, default=50.03,
                        help="loaded state for --amplitudes-mm, mm (default 50.03, paper)")
    parser.add_argument("--cycles", type=int, default=1,
                        help="full loop cycles after the settling half cycle (default 1)")
    parser.add_argument("--increment-mm", type=positive, default=0.5,
                        help="quasi-static increment, mm (default 0.5; loops use at most 2a/24)")
    parser.add_argument("--out", type=Path, default=Path("."), help="output directory (default .)")
    parser.add_argument("--measured", type=Path, default=None, metavar="TEST.csv",
                        help="a measured rig test (deflection_mm, force_N [, time_s]) to draw over "
                             "the model's curves (path_measured.png or loop_measured.png)")
    parser.add_argument("--channels", action="store_true",
                        help="also write the durability channels of the path (CSV and RPC III .rsp)")


def _rows_table(header: list[str], rows: list[list[str]]) -> str:
    rows = [header] + rows
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows)


def force_at(z, F, z_query: float, branch: str = "loading") -> float:
    """Force (N) at deflection ``z_query`` (m) on the first loading (or unloading) run
    of a record z, F (n,), linearly interpolated; nan if that run does not reach it."""
    z, F = np.asarray(z), np.asarray(F)
    from ..durability import reversals
    r = reversals(z)
    for a, b in zip(r[:-1], r[1:]):
        up = z[b] > z[a]
        if up == (branch == "loading") and min(z[a], z[b]) <= z_query <= max(z[a], z[b]):
            zz, ff = z[a:b + 1], F[a:b + 1]
            order = np.argsort(zz, kind="stable")
            return float(np.interp(z_query, zz[order], ff[order]))
    return float("nan")


def write_path(out: Path, name: str, result, title: str, anchors=()) -> tuple[Path, Path]:
    """CSV and PNG of a quasi-static path ``result``; returns their paths."""
    from .. import plots, rig
    csv = out / f"{name}.csv"
    rig.write_csv(csv, rig.record_columns(result))
    png = plots.load_deflection(out / f"{name}.png", [("model", result.z, result.Fz)], title,
                                anchors=anchors)
    return csv, png


def path_table(result, points_mm) -> str:
    """Loading and unloading force at the given deflections (mm)."""
    rows = [[f"{p:g}", f"{force_at(result.z, result.Fz, p * MM, 'loading') + 0.0:.1f}",
             f"{force_at(result.z, result.Fz, p * MM, 'unloading') + 0.0:.1f}"] for p in points_mm]
    return _rows_table(["deflection_mm", "loading_force_N", "unloading_force_N"], rows)


LOOP_COLUMNS = ["amplitude_mm", "mean_deflection_mm", "dynamic_rate_N_per_mm",
                "static_rate_N_per_mm", "loop_area_J", "damping_ratio", "force_B_N", "force_E_N"]


def loop_row(m, amplitude: float) -> dict:
    """One loop's metrics in report units, keyed by LOOP_COLUMNS; ``amplitude`` (m)
    is the nominal one."""
    return {"amplitude_mm": round(amplitude / MM, 6), "mean_deflection_mm": m.mean_deflection / MM,
            "dynamic_rate_N_per_mm": m.dynamic_rate * MM, "static_rate_N_per_mm": m.static_rate * MM,
            "loop_area_J": m.loop_area, "damping_ratio": m.damping_ratio,
            "force_B_N": m.F_B, "force_E_N": m.F_E}


def write_loops(out: Path, prefix: str, loops, title: str) -> list[dict]:
    """Per loop a CSV and PNG, all loops in ``{prefix}_all.png``, metrics in
    ``{prefix}_metrics.csv``. loops: list of (amplitude m, Result, LoopMetrics)."""
    from .. import plots, rig
    rows = []
    for a, result, m in loops:
        tag = f"{prefix}_{a / MM:g}mm"
        rig.write_csv(out / f"{tag}.csv", rig.record_columns(result))
        plots.load_deflection(out / f"{tag}.png", [(f"±{a / MM:g} mm", result.z, result.Fz)],
                              f"{title}, ±{a / MM:g} mm", metrics=[m])
        rows.append(loop_row(m, a))
    plots.loops_overview(out / f"{prefix}_all.png",
                         [(a, result.z, result.Fz, m) for a, result, m in loops], title)
    rig.write_csv(out / f"{prefix}_metrics.csv", {k: np.array([r[k] for r in rows]) for k in LOOP_COLUMNS})
    return rows


def loops_table(rows: list[dict]) -> str:
    fmt = {"amplitude_mm": "{:g}", "mean_deflection_mm": "{:.2f}", "dynamic_rate_N_per_mm": "{:.1f}",
           "static_rate_N_per_mm": "{:.1f}", "loop_area_J": "{:.3f}", "damping_ratio": "{:.4f}",
           "force_B_N": "{:.0f}", "force_E_N": "{:.0f}"}
    return _rows_table(LOOP_COLUMNS, [[fmt[k].format(r[k]) for k in LOOP_COLUMNS] for r in rows])


def run_loops(spring, preload: float, amplitudes, increment_for, cycles: int = 1,
              label: str = "loops", progress: bool = True) -> list:
    """Loaded loops, one per amplitude (m), with a progress bar; increment_for(a) gives
    the increment (m). Returns list of (amplitude, Result, LoopMetrics)."""
    from tqdm import tqdm

    from .. import rig
    loops = []
    for a in tqdm(amplitudes, desc=label, unit="loop", leave=False, disable=not progress):
        result, m = rig.loaded_loop(spring, preload, a, increment_for(a), cycles)
        loops.append((a, result, m))
    return loops


def _problems(args, design) -> list[str]:
    from ..limits import seat_travel
    lo, hi = (z / MM for z in seat_travel(design))
    problems = [f"--path-mm {p:g}: allowed range [{lo:g}, {hi:g}] (design travel limits)"
                for p in (args.path_mm or []) if not lo <= p <= hi]
    if args.path_mm is not None and len(args.path_mm) < 2:
        problems.append(f"--path-mm {args.path_mm}: needs at least 2 points")
    problems += [f"--amplitudes-mm {a:g}: allowed range (0, {args.preload_mm:g}] (the preload)"
                 for a in (args.amplitudes_mm or []) if not 0.0 < a <= args.preload_mm]
    if args.amplitudes_mm and args.preload_mm + max(args.amplitudes_mm) > hi:
        problems.append(f"--preload-mm {args.preload_mm:g} + amplitude {max(args.amplitudes_mm):g}: "
                        f"exceeds the jounce limit {hi:g} mm")
    if args.cycles < 1:
        problems.append(f"--cycles {args.cycles}: must be >= 1")
    if args.windup_deg is not None:
        from ..limits import seat_rotation_range
        limit = np.degrees(seat_rotation_range(design)[1])
        if args.windup_deg > limit:
            problems.append(f"--windup-deg {args.windup_deg:g}: allowed range (0, {limit:g}] "
                            "(design travel: windup_limit_deg)")
        if not 0.0 <= args.preload_mm <= hi:
            problems.append(f"--preload-mm {args.preload_mm:g}: allowed range [{lo:g}, {hi:g}] "
                            "(design travel limits)")
    return problems


def execute(args) -> int:
    from .. import durability, rig
    from ..design import load_design

    design = load_design(args.design)
    problems = _problems(args, design)
    measured = None
    if args.measured is not None:
        from ..calibration import RecordError, read_record
        try:
            measured = read_record(args.measured, design)
        except RecordError as exc:
            problems += [f"--measured {args.measured}: {p}" for p in exc.problems]
    if problems:
        print("leafspring rig: " + "; ".join(problems), file=sys.stderr)
        return 2
    from ..model import LeafSpring
    spring = LeafSpring(design)
    args.out.mkdir(parents=True, exist_ok=True)
    increment = args.increment_mm * MM
    if args.windup_deg is not None:
        return run_windup(spring, args, increment)
    if args.amplitudes_mm is None:
        path = [p * MM for p in (args.path_mm or [0.0, 132.0, 0.0])]
        spring.reset()
        result = spring.quasi_static(path, increment=increment)
        csv, png = write_path(args.out, "path", result, f"{design.name}: path "
                              + ",".join(f"{p / MM:g}" for p in path) + " mm")
        top = max(path) / MM
        print(path_table(result, [round(top * k / 6, 2) for k in range(7)]))
        if len(path) >= 3 and durability.reversals(result.z).size >= 3:
            cycle = rig.last_cycle(result.z)
            m = rig.loop_metrics(result.z[cycle], result.Fz[cycle])
            print(f"last cycle: loop area {m.loop_area:.2f} J, diagonal rate "
                  f"{m.dynamic_rate * MM:.1f} N/mm, static rate {m.static_rate * MM:.1f} N/mm")
        print(f"wrote {csv} and {png}")
        if measured is not None:
            print(f"wrote {_measured_figure(args.out / 'path_measured.png', [('model', result.z, result.Fz)], measured, design)}")
        if args.channels:
            print("wrote " + ", ".join(map(str, rig.write_channels(result, args.out / "path"))))
        return 0
    settings = rig.PaperSettings(loop_increment=increment)
    loops = run_loops(spring, args.preload_mm * MM, [a * MM for a in args.amplitudes_mm],
                      settings.loop_increment_for, args.cycles)
    rows = write_loops(args.out, "loop", loops, f"{design.name}: loops about {args.preload_mm:g} mm")
    print(loops_table(rows))
    print(f"wrote {args.out / 'loop_metrics.csv'}, loop_*mm.csv/png and loop_all.png")
    if measured is not None:
        curves = [(f"model ±{a / MM:g} mm", result.z, result.Fz) for a, result, _ in loops]
        print(f"wrote {_measured_figure(args.out / 'loop_measured.png', curves, measured, design)}")
    return 0


def run_windup(spring, args, increment: float) -> int:
    """``--windup-deg``: the wind-up loop at the preload, CSV and PNG, its metrics printed."""
    from .. import plots, rig
    result, m = rig.windup_loop(spring, args.preload_mm * MM, np.radians(args.windup_deg),
                                increment, cycles=args.cycles)
    csv, png = args.out / "windup.csv", args.out / "windup.png"
    rig.write_csv(csv, rig.windup_columns(result))
    plots.windup_diagram(png, result.theta, rig.windup_moment(result),
                         f"{spring.design.name}: wind-up ±{args.windup_deg:g} deg at "
                         f"{args.preload_mm:g} mm", metrics=m)
    print(f"wind-up ±{args.windup_deg:g} deg at {args.preload_mm:g} mm: diagonal rate "
          f"{m.dynamic_rate * np.pi / 180 / 1e3:.3f} kN·m/deg, static rate "
          f"{m.static_rate * np.pi / 180 / 1e3:.3f} kN·m/deg, loop area {m.loop_area:.2f} J, "
          f"moment at +{args.windup_deg:g} deg {m.F_B / 1e3:.2f} kN·m")
    print(f"wrote {csv} and {png}")
    return 0


def _measured_figure(path: Path, curves, measured, design) -> Path:
    """The measured test ``measured`` (calibration.RigRecord) over the model's curves."""
    from .. import plots
    return plots.load_deflection(path, curves, f"{design.name}: model and measured test",
                                 measured=(f"measured: {Path(measured.source).name}",
                                           measured.z, measured.F))
