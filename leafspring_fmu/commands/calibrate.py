"""``leafspring calibrate DESIGN TEST.csv --out DIR``: fit the friction parameters of
DESIGN to a measured rig test (docs/calibration.md), and the Fancher envelope model.

Writes into DIR the calibrated design file ``{name}-calibrated.toml``, the fit plot
``calibration_fit.png`` beside ``calibration_fit.csv`` (measured and model force per
row) and, with ``--json``, ``calibration.json`` (also printed). Exit codes: 0 done,
2 unusable input (every problem listed), 1 model failure.
"""
from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import numpy as np

MM = 1e-3


def parameter_list(text: str) -> list[str]:
    """argparse type: comma-separated names of calibration.physical.PARAMETERS."""
    from ..calibration.physical import PARAMETERS
    names = [v.strip() for v in text.split(",") if v.strip()]
    bad = [n for n in names if n not in PARAMETERS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"{', '.join(bad) or repr(text)}: allowed names "
                                         f"{', '.join(PARAMETERS)}")
    return names


def configure_parser(parser) -> None:
    from ..calibration.physical import DEFAULT_PARAMETERS
    from .rig import positive
    parser.add_argument("design", help="built-in design name or path to a .toml file (the start values)")
    parser.add_argument("test", type=Path, help="rig test CSV: deflection_mm, force_N [, time_s]")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--json", action="store_true", help="write calibration.json and print it")
    parser.add_argument("--parameters", type=parameter_list, default=list(DEFAULT_PARAMETERS),
                        help="parameters to fit (default " + ",".join(DEFAULT_PARAMETERS)
                        + "; also stick_stiffness_N_per_mm, deflection_offset_mm)")
    parser.add_argument("--increment-mm", type=positive, default=0.5,
                        help="largest quasi-static increment of the model runs, mm (default 0.5)")
    parser.add_argument("--reversal-tolerance-mm", type=float, default=0.05,
                        help="a back-off smaller than this is deflection jitter, not a reversal (default 0.05)")
    parser.add_argument("--max-evaluations", type=int, default=30,
                        help="largest number of residual evaluations of the optimizer (default 30)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _fmt(v, spec=".4g") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def parameter_table(report: dict) -> str:
    from .rig import _rows_table
    rows = []
    for name, p in report["parameters"].items():
        if not p["fitted"]:
            rows.append([name, _fmt(p["start"]), _fmt(p["value"]), "", "", "kept"])
            continue
        note = "no influence" if p["sigma"] is None else ("at bound" if p["at_bound"] else "")
        rows.append([name, _fmt(p["start"]), _fmt(p["value"]), _fmt(p["sigma"], ".2g"),
                     f"[{_fmt(p['lower'])}, {_fmt(p['upper'])}]", note])
    return _rows_table(["parameter", "start", "fitted", "sigma_1", "bounds", "note"], rows)


def loops_table(loops: list[dict]) -> str:
    from .rig import _rows_table
    rows = [[f"{e['amplitude_mm']:.2f}", f"{e['mean_deflection_mm']:.2f}",
             f"{e['measured']['loop_area_J']:.2f}", f"{e['model']['loop_area_J']:.2f}",
             _fmt(e['model']['loop_area_error_percent'], "+.1f"), f"{e['fancher']['loop_area_J']:.2f}",
             f"{e['measured']['dynamic_rate_N_per_mm']:.1f}", f"{e['model']['dynamic_rate_N_per_mm']:.1f}",
             _fmt(e['model']['dynamic_rate_error_percent'], "+.2f"), f"{e['fancher']['dynamic_rate_N_per_mm']:.1f}"]
            for e in loops]
    return _rows_table(["amplitude_mm", "mean_mm", "area_meas_J", "area_model_J", "err_%", "area_fancher_J",
                        "rate_meas_N_per_mm", "rate_model_N_per_mm", "err_%", "rate_fancher_N_per_mm"], rows)


def design_text(design, cal, test_name: str) -> str:
    """The calibrated design file: fitted values, with where they came from."""
    from ..calibration.design_file import design_to_toml
    from ..calibration.physical import FRICTION, HISTORY
    fit = cal.physical
    rep = fit.report()["parameters"]
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    header = [f"Calibrated by `leafspring calibrate` on {when} from the rig test {test_name}",
              f"({cal.record.n} rows), start design {design.name!r} ({design.source or 'in memory'}).",
              f"Fitted: {', '.join(fit.fitted)}; least squares on the force, RMS error {fit.rms:.1f} N;",
              f"model runs in increments of at most {fit.increment / MM:g} mm (the fitted coefficients",
              "belong to the model at that increment, see docs/calibration.md).",
              f"Assumed loading history: {HISTORY}.",
              f"Deflection zero offset of the rig record: {fit.values['deflection_offset_mm']:+.3f} mm "
              f"({'fitted' if 'deflection_offset_mm' in fit.fitted else 'not fitted'}; a property of the",
              "record, not of the spring: not in this file). Uncertainties are 1 sigma, linearised.", ""]
    comments = {}
    keys = {k: k for k in FRICTION} | {"stick_stiffness_N_per_mm": "stick_stiffness_N_per_mm"}
    for name, key in keys.items():
        p = rep[name]
        if not p["fitted"]:
            note = f"not fitted (from {design.name})"
        elif p["sigma"] is None:
            note = ("fitted, but the test does not determine it: kept at its start value" if p["kept_at_start"]
                    else f"fitted, but the test does not determine it near {p['value']:.4g} (start {p['start']:.4g})")
        else:
            note = f"fitted: {p['value']:.4g} +- {p['sigma']:.2g} (start {p['start']:.4g})"
            if p["at_bound"]:
                note += ", at its bound"
        comments[f"friction.{key}"] = note
    calibrated = fit.design
    from dataclasses import replace
    calibrated = replace(calibrated, name=f"{design.name}-calibrated",
                         description=(design.description + "\n" if design.description else "")
                         + f"Friction calibrated to the rig test {test_name} ({when}).")
    return design_to_toml(calibrated, header, comments)


def execute(args) -> int:
    from .. import plots, rig
    from ..calibration import RecordError, calibrate, read_record
    from ..design import load_design

    design = load_design(args.design)
    problems = []
    if args.reversal_tolerance_mm < 0:
        problems.append(f"--reversal-tolerance-mm {args.reversal_tolerance_mm:g}: must be >= 0")
    if args.max_evaluations < 2:
        problems.append(f"--max-evaluations {args.max_evaluations}: must be >= 2")
    try:
        record = read_record(args.test, design, min_rows=max(10, len(args.parameters) + 2))
    except RecordError as exc:
        problems += exc.problems
    if problems:
        print(f"leafspring calibrate: rig test {args.test}:\n  - " + "\n  - ".join(problems), file=sys.stderr)
        return 2
    cal = calibrate(design, record, args.parameters, increment=args.increment_mm * MM,
                    tolerance=args.reversal_tolerance_mm * MM, max_evaluations=args.max_evaluations,
                    progress=not (args.no_progress or args.json))
    args.out.mkdir(parents=True, exist_ok=True)
    fit = cal.physical
    toml_path = args.out / f"{design.name}-calibrated.toml"
    toml_path.write_text(design_text(design, cal, args.test.name), encoding="utf-8")
    csv_path = args.out / "calibration_fit.csv"
    rig.write_csv(csv_path, {"row": np.arange(1, record.n + 1), "deflection_mm": record.z / MM,
                             "force_N": record.F, "model_force_N": fit.force,
                             "fancher_force_N": cal.fancher.force,
                             "model_residual_N": fit.force - record.F})
    png_path = plots.calibration_fit(args.out / "calibration_fit.png", record.z, record.F, fit.force,
                                     cal.fancher.force, f"{design.name}: calibrated to {args.test.name}")
    report = {"design": design.name, **cal.report(),
              "files": {"design": str(toml_path), "plot": str(png_path), "record": str(csv_path)}}
    if args.json:
        json_path = args.out / "calibration.json"
        report["files"]["json"] = str(json_path)
        text = json.dumps(report, indent=2)
        json_path.write_text(text, encoding="utf-8")
        print(text)
        return 0
    phys = report["physical"]
    print(f"{design.name} calibrated to {args.test} ({record.n} rows); loading history: "
          f"{phys['loading_history']}")
    print(parameter_table(phys))
    for line in fit.uncertainty.statements():
        name = line.split(":")[0]
        print("identifiability: " + line + (f"; kept at its start value {fit.values[name]:.4g}"
                                            if name in fit.kept else ""))
    print(f"RMS force error: model {fit.rms:.1f} N, Fancher {cal.fancher.rms:.1f} N "
          f"({fit.runs} model runs, {fit.seconds:.1f} s)")
    fp = cal.fancher.parameters.report()
    sig = dict(zip(cal.fancher.uncertainty.names, cal.fancher.uncertainty.sigma))
    print("Fancher envelope: " + ", ".join(
        f"{k} = {v:.4g}" + ((f" +- {sig[k]:.2g}" if np.isfinite(sig[k]) else " (not determined)")
                            if k in sig else "") for k, v in fp.items()))
    if cal.loops:
        print(loops_table(cal.loops))
    else:
        print("no closed cycle in the record: no loop metrics")
    print(f"wrote {toml_path}, {png_path} and {csv_path}")
    return 0
