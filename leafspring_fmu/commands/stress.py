"""``leafspring stress DESIGN``: dynamic stress runs, sine excitation about a preload
for every frequency × amplitude (paper Figs. 9, 10). Writes the peak von Mises stress,
its leaf and position per case (CSV, bar chart PNG) and, per case, the stress along
every leaf at the last crest (CSV, side-view PNG).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..limits import seat_travel
from .rig import _rows_table, number_list, positive

MM = 1e-3
MPA = 1e6
CASE_COLUMNS = ["frequency_Hz", "amplitude_mm", "max_von_mises_MPa", "leaf", "position_mm", "time_s"]


def configure_parser(parser) -> None:
    from ..rig import PaperSettings
    full = PaperSettings.full()
    parser.add_argument("design", help="built-in design name or path to a .toml file")
    parser.add_argument("--preload-mm", type=positive, default=50.03,
                        help="static deflection before the excitation, mm (default 50.03, paper)")
    parser.add_argument("--frequencies-hz", type=number_list, default=[1.0, 3.0, 5.0],
                        help="excitation frequencies, Hz (default 1,3,5)")
    parser.add_argument("--amplitudes-mm", type=number_list, default=[3.0, 5.0, 9.0],
                        help="excitation amplitudes, mm (default 3,5,9)")
    parser.add_argument("--cycles", type=int, default=full.dynamic_cycles,
                        help=f"cycles per run, the first ramps the amplitude in (default {full.dynamic_cycles})")
    parser.add_argument("--steps-per-cycle", type=int, default=full.steps_per_cycle,
                        help=f"time steps (output samples) per cycle (default {full.steps_per_cycle})")
    parser.add_argument("--out", type=Path, default=Path("."), help="output directory (default .)")
    parser.add_argument("--channels", action="store_true",
                        help="also write each case's durability channels (CSV and RPC III .rsp)")


def field_leaves(field) -> list[dict]:
    """A ``stress.StressField`` as one dict per leaf (SI arrays (n,), sorted along the
    leaf): x0 (free shape), x, z (neutral line), thickness, top, bottom (fibre von
    Mises = |fibre stress|), sigma_top, sigma_bottom (signed), von_mises (section)."""
    leaves = []
    for k in range(int(np.max(field.leaf)) + 1):
        v = field.leaf_view(k)
        leaves.append(dict(v, top=np.abs(v["sigma_top"]), bottom=np.abs(v["sigma_bottom"])))
    return leaves


def run_cases(spring, preload: float, frequencies, amplitudes, cycles: int,
              steps_per_cycle: int, label: str = "stress", progress: bool = True) -> list:
    """Dynamic runs for every frequency (Hz) × amplitude (m), with a progress bar;
    returns a list of ``rig.StressCase``."""
    from tqdm import tqdm

    from .. import rig
    cases = [(f, a) for f in frequencies for a in amplitudes]
    return [rig.dynamic_stress(spring, preload, f, a, cycles, steps_per_cycle)
            for f, a in tqdm(cases, desc=label, unit="run", leave=False, disable=not progress)]


def case_row(c) -> dict:
    """One case in report units, keyed by CASE_COLUMNS."""
    return {"frequency_Hz": c.frequency, "amplitude_mm": round(c.amplitude / MM, 6),
            "max_von_mises_MPa": c.max_von_mises / MPA, "leaf": c.leaf,
            "position_mm": c.position / MM, "time_s": c.time}


def write_cases(out: Path, prefix: str, cases, title: str) -> list[dict]:
    """``{prefix}_cases.csv``, ``{prefix}_bars.png``; per case the time record
    ``{prefix}_{f}Hz_{a}mm.csv`` and the field at the last crest
    ``{prefix}_field_{f}Hz_{a}mm.csv/.png``."""
    from .. import plots, rig
    rows = [case_row(c) for c in cases]
    rig.write_csv(out / f"{prefix}_cases.csv", {k: np.array([r[k] for r in rows]) for k in CASE_COLUMNS})
    plots.stress_bars(out / f"{prefix}_bars.png", cases, title)
    for c in cases:
        tag = f"{c.frequency:g}Hz_{c.amplitude / MM:g}mm"
        rig.write_csv(out / f"{prefix}_{tag}.csv", rig.record_columns(c.result))
        leaves = field_leaves(c.result.field)

        def cat(key, scale):
            return np.concatenate([lf[key] for lf in leaves]) / scale
        rig.write_csv(out / f"{prefix}_field_{tag}.csv", {
            "leaf": np.concatenate([np.full(lf["x"].size, i) for i, lf in enumerate(leaves, 1)]),
            "x0_mm": cat("x0", MM), "x_mm": cat("x", MM), "z_mm": cat("z", MM),
            "thickness_mm": cat("thickness", MM), "sigma_top_MPa": cat("sigma_top", MPA),
            "sigma_bottom_MPa": cat("sigma_bottom", MPA), "von_mises_MPa": cat("von_mises", MPA)})
        crest = c.result.stress_max[-1]
        leaf, x = int(c.result.stress_max_leaf[-1]), float(c.result.stress_max_position[-1])
        plots.stress_side_view(out / f"{prefix}_field_{tag}.png", leaves,
                               f"{title}: {c.frequency:g} Hz, ±{c.amplitude / MM:g} mm, last crest",
                               hot_spot=(leaf, x, crest))
    return rows


def cases_table(rows: list[dict]) -> str:
    fmt = {"frequency_Hz": "{:g}", "amplitude_mm": "{:g}", "max_von_mises_MPa": "{:.1f}",
           "leaf": "{:d}", "position_mm": "{:.1f}", "time_s": "{:.3f}"}
    return _rows_table(CASE_COLUMNS, [[fmt[k].format(r[k]) for k in CASE_COLUMNS] for r in rows])


def execute(args) -> int:
    from ..design import load_design

    design = load_design(args.design)
    problems = [f"--frequencies-hz {f:g}: must be > 0" for f in args.frequencies_hz if f <= 0]
    problems += [f"--amplitudes-mm {a:g}: allowed range (0, {args.preload_mm:g}] (the preload)"
                 for a in args.amplitudes_mm if not 0 < a <= args.preload_mm]
    if args.cycles < 2:
        problems.append(f"--cycles {args.cycles}: must be >= 2 (the first cycle ramps in)")
    if args.steps_per_cycle < 8:
        problems.append(f"--steps-per-cycle {args.steps_per_cycle}: must be >= 8")
    jounce_mm = seat_travel(design)[1] / MM
    if args.preload_mm + max(args.amplitudes_mm) > jounce_mm:
        problems.append(f"--preload-mm {args.preload_mm:g} + amplitude {max(args.amplitudes_mm):g}: "
                        f"exceeds the jounce limit {jounce_mm:g} mm")
    if problems:
        print("leafspring stress: " + "; ".join(problems), file=sys.stderr)
        return 2
    from ..model import LeafSpring
    spring = LeafSpring(design)
    args.out.mkdir(parents=True, exist_ok=True)
    cases = run_cases(spring, args.preload_mm * MM, args.frequencies_hz,
                      [a * MM for a in args.amplitudes_mm], args.cycles, args.steps_per_cycle)
    rows = write_cases(args.out, "stress", cases, f"{design.name} about {args.preload_mm:g} mm")
    print(cases_table(rows))
    print(f"wrote {args.out / 'stress_cases.csv'}, stress_bars.png and stress_field_*.png")
    if args.channels:
        from .. import rig
        for c in cases:
            tag = f"{c.frequency:g}Hz_{c.amplitude / MM:g}mm"
            rig.write_channels(c.result, args.out / f"stress_{tag}")
        print("wrote stress_*Hz_*mm_channels.csv and .rsp (durability channels)")
    return 0
