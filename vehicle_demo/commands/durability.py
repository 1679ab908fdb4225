"""``python -m vehicle_demo durability``: half-truck runs -> load histories, rainflow,
damage, RPC III export, for one case or a campaign of cases (the library:
``vehicle_demo.campaign``).

One case (one road class, speed, payload, seed) writes its files straight into
``--out``; a list of cases (several values of ``--road-class`` / ``--speed-kmh`` /
``--payload-kg`` / ``--seed``, or ``--cases FILE.json``) writes one folder per case
plus ``campaign_summary.csv/.json``, running the cases in a process pool on the local
cores, or with ``--scheduler ADDRESS`` as tasks on that Dask cluster.

Exit codes: 0 done, 1 a case failed, 2 bad input, 130 interrupted (Ctrl-C; the summary of
the cases that finished is written).
"""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np

from ..campaign import Case, cases_from_items
from ..vehicles import NOMINAL_PAYLOAD_KG
from . import add_engine_arguments, run_campaign_command


# --------------------------------------------------------------------------- CLI

def configure_parser(parser: argparse.ArgumentParser) -> None:
    d = Case()
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--duration-s", type=float, default=d.duration_s, help="run length (s) (default: %(default)g)")
    parser.add_argument("--road-class", nargs="+", default=[d.road_class],
                        help="ISO 8608 class(es) A-H; several values make a campaign (default: C)")
    parser.add_argument("--speed-kmh", type=float, nargs="+", default=[d.speed_kmh],
                        help="speed(s) in km/h (default: 60)")
    parser.add_argument("--payload-kg", type=float, nargs="+", default=[d.payload_kg],
                        help=f"payload(s) on the truck's body in kg; the axle loads follow "
                             f"(default: the laden truck's {NOMINAL_PAYLOAD_KG:g})")
    parser.add_argument("--seed", type=int, nargs="+", default=[d.seed], help="road seed(s) (default: 1)")
    parser.add_argument("--cases", type=Path,
                        help="JSON list of cases (objects with Case fields) instead of the grid")
    parser.add_argument("--segment-length-m", type=float, default=d.segment_length_m,
                        help="road segment length for damage per segment (m) (default: %(default)g)")
    parser.add_argument("--mean-correction", choices=("none", "goodman", "gerber"),
                        default=d.mean_correction, help="mean-stress correction (default: %(default)s)")
    parser.add_argument("--reference-cycles", type=float, default=d.reference_cycles,
                        help="cycle count of the damage-equivalent amplitudes (default: %(default)g)")
    parser.add_argument("--rpc-data-type", choices=("SHORT_INTEGER", "FLOATING_POINT"),
                        default=d.rpc_data_type, help="RPC III data type (default: %(default)s)")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="folder of built spring FMUs to reuse (built there if missing; "
                             "default: a temporary folder, or DIR/fmu for a campaign)")
    add_engine_arguments(parser, "parallel processes for a campaign (default: all local cores; "
                                 "0: one after another in this process)")


def cases_from_args(args: argparse.Namespace) -> list[Case]:
    """The cases of a command line: the grid of its values or the ``--cases`` file."""
    common = dict(duration_s=args.duration_s, segment_length_m=args.segment_length_m,
                  fmu_dir=str(args.fmu_dir or ""),
                  mean_correction=args.mean_correction, reference_cycles=args.reference_cycles,
                  rpc_data_type=args.rpc_data_type)
    if args.cases is None:
        return [Case(road_class=r, speed_kmh=v, payload_kg=p, seed=s, **common)
                for r, v, p, s in itertools.product(args.road_class, args.speed_kmh,
                                                    args.payload_kg, args.seed)]
    return cases_from_items(json.loads(Path(args.cases).read_text()), common, str(args.cases))


def execute(args: argparse.Namespace) -> int:
    from ..campaign import run_case
    try:
        cases = cases_from_args(args)
    except (OSError, ValueError, TypeError) as exc:
        print(f"durability: {exc}", file=sys.stderr)
        return 2
    if len(cases) == 1 and args.scheduler is None:
        try:
            folder = run_case(cases[0], args.out, single=True)
        except Exception as exc:
            print(f"durability: case {cases[0].name} failed: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            return 1
        print_summary(json.loads((folder / "summary.json").read_text()), folder)
        return 0
    status, _ = run_campaign_command("durability", cases, args, run_case, print_outcome)
    return status


def print_outcome(outcome) -> None:
    print_summary(outcome.summary, outcome.folder, outcome.worker)


def print_summary(summary: dict, folder: Path, worker: str = "") -> None:
    """A few lines per case: hot-spot damage, equivalent amplitude, largest range."""
    case = summary["case"]
    print(f"{case['name']}: {summary['distance_m']:.0f} m at {case['speed_kmh']:g} km/h, "
          f"ISO 8608 class {case['road_class']}, payload {case.get('payload_kg', NOMINAL_PAYLOAD_KG):g} kg "
          f"-> {folder}" + (f" (ran on {worker})" if worker else ""))
    for name, s in summary["channels"].items():
        if "damage" in s and name.endswith("hot_spot_stress"):
            worst = int(np.argmax(s["segment_damage"]))
            print(f"  {name}: damage {s['damage']:.3g} ({case['mean_correction']}), "
                  f"equivalent amplitude {s['equivalent_amplitude_MPa']:.1f} MPa at "
                  f"{case['reference_cycles']:g} cycles, largest range {s['max_range_MPa']:.1f} MPa, "
                  f"worst segment {worst} ({summary['segments']['x_start_m'][worst]:.0f} m)")
