"""``python -m vehicle_demo fatigue FILE.csv --column NAME``: rainflow counts and Miner
damage of one stress history.

The CSV has a header row, a ``time_s`` column and the stress column in Pa (a column
named ``..._MPa`` is read as MPa). The S-N curve is the design's material unless
``--sn-coefficient-MPa`` / ``--sn-exponent`` / ``--tensile-strength-MPa`` override it.
Exit codes: 0 done, 2 bad input.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

MPA = 1e6


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, metavar="FILE.csv", help="stress history with time_s")
    parser.add_argument("--column", required=True, help="stress column (Pa, or MPa if it ends in _MPa)")
    parser.add_argument("--mean-correction", choices=("none", "goodman", "gerber"), default="none",
                        help="mean-stress correction; goodman/gerber use the tensile strength (default: %(default)s)")
    parser.add_argument("--design", default="taper-4leaf",
                        help="spring design whose material gives the S-N curve (default: %(default)s)")
    parser.add_argument("--sn-coefficient-MPa", type=float, help="Basquin coefficient sigma'_f (MPa)")
    parser.add_argument("--sn-exponent", type=float, help="Basquin exponent b (< 0)")
    parser.add_argument("--tensile-strength-MPa", type=float, help="tensile strength for the correction (MPa)")
    parser.add_argument("--reference-cycles", type=float, default=1e6,
                        help="cycle count of the damage-equivalent amplitude (default: %(default)g)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def read_column(path: Path, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, stress in Pa) from a CSV file; ``ValueError`` naming what is missing."""
    with open(path, newline="", encoding="utf-8") as f:
        header = next(csv.reader(f), None)
    if not header:
        raise ValueError(f"{path}: empty file, expected a header row with time_s and {column!r}")
    header = [h.strip() for h in header]
    missing = [c for c in ("time_s", column) if c not in header]
    if missing:
        raise ValueError(f"{path}: no column {', '.join(map(repr, missing))}; "
                         f"columns are {', '.join(header)}")
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[header.index("time_s"),
                                                                 header.index(column)], ndmin=2)
    factor = MPA if column.endswith("_MPa") else 1.0
    return data[:, 0], data[:, 1] * factor


def fatigue_summary(stress, sn, method: str, reference_cycles: float) -> dict:
    """Counts and damage of a stress history (Pa) as a JSON-ready dict in MPa."""
    from leafspring_fmu import durability as D
    cycles = D.count_cycles(stress)
    damage = D.cycle_damage(cycles, sn, method)
    total = float(damage.sum())
    return {
        "cycles": float(cycles["count"].sum()),
        "damage": total,
        "equivalent_amplitude_MPa": D.equivalent_amplitude(total, sn, reference_cycles) / MPA,
        "reference_cycles": reference_cycles,
        "mean_correction": method,
        "sn": {"coefficient_MPa": sn.coefficient / MPA, "exponent": sn.exponent,
               "tensile_strength_MPa": sn.tensile_strength / MPA},
        "full_cycles": int(np.sum(cycles["count"] == 1.0)),
        "half_cycles": int(np.sum(cycles["count"] == 0.5)),
        "max_range_MPa": float(cycles["range"].max() / MPA) if cycles.size else 0.0,
        "counts": [{"range_MPa": r / MPA, "mean_MPa": m / MPA, "count": c, "damage": d}
                   for r, m, c, d in zip(cycles["range"].tolist(), cycles["mean"].tolist(),
                                         cycles["count"].tolist(), damage.tolist())],
    }


def execute(args: argparse.Namespace) -> int:
    from leafspring_fmu import DesignError, load_design
    from leafspring_fmu.durability import SNCurve, sample_interval
    try:
        t, stress = read_column(args.file, args.column)
        sample_interval(t)
        material = load_design(args.design).material
        sn = SNCurve(
            args.sn_coefficient_MPa * MPA if args.sn_coefficient_MPa is not None
            else material.fatigue_strength_coefficient,
            args.sn_exponent if args.sn_exponent is not None else material.fatigue_strength_exponent,
            args.tensile_strength_MPa * MPA if args.tensile_strength_MPa is not None
            else material.tensile_strength)
        summary = fatigue_summary(stress, sn, args.mean_correction, args.reference_cycles)
    except (OSError, ValueError, DesignError) as exc:
        print(f"fatigue: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{args.file}  column {args.column}: {summary['cycles']:g} cycles "
          f"({summary['full_cycles']} full, {summary['half_cycles']} half), "
          f"largest range {summary['max_range_MPa']:.1f} MPa")
    print(f"S-N: sigma'_f = {sn.coefficient / MPA:.0f} MPa, b = {sn.exponent:g}, "
          f"Su = {sn.tensile_strength / MPA:.0f} MPa, mean correction {args.mean_correction}")
    print(f"Miner damage {summary['damage']:.4g}; damage-equivalent amplitude "
          f"{summary['equivalent_amplitude_MPa']:.1f} MPa at {args.reference_cycles:g} cycles")
    return 0
