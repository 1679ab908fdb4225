"""The vehicle demo's commands (one module each)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def run_cosimulation(command: str, fn, *args):
    """fn(*args) for a command that co-simulates: returns (its value, None), or (None, the
    exit code) after printing the failure — 2 for bad input or a file problem, 1 for a
    failed co-simulation or FMU build."""
    from leafspring_fmu.fmu.build import FmuBuildError
    from ..cosim import CosimError
    try:
        return fn(*args), None
    except (OSError, ValueError) as exc:
        print(f"{command}: {exc}", file=sys.stderr)
        return None, 2
    except (CosimError, FmuBuildError) as exc:
        print(f"{command}: {exc}", file=sys.stderr)
        return None, 1


def add_engine_arguments(parser: argparse.ArgumentParser, workers_help: str) -> None:
    """``--workers`` and ``--scheduler`` (shared with ``compare``)."""
    parser.add_argument("--workers", type=int, default=None, help=workers_help)
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the cases as tasks on this Dask scheduler (tcp://host:8786), "
                             "or 'local': a Dask LocalCluster of --workers processes "
                             "(needs the 'cluster' extra)")


def run_campaign_command(command: str, cases, args, runner, report, progress: bool = True):
    """Build the FMUs once (into ``--fmu-dir`` or OUT/fmu), run ``cases`` with ``runner``
    on the engine of ``--workers`` / ``--scheduler``, then ``report(outcome)`` for each
    case done and the failures. Returns (exit code, {name: CaseOutcome} or None): 0 all
    done, 1 a case failed, 2 no dask or no scheduler at the address, 130 interrupted."""
    from dataclasses import replace
    from ..campaign import run_cases
    from ..workers import SpringFmus
    out = Path(args.out)
    fmu_dir = Path(args.fmu_dir or out / "fmu")
    try:
        fmus = SpringFmus.build([d for c in cases for d in c.designs], fmu_dir)
    except Exception as exc:
        print(f"{command}: building the spring FMUs into {fmu_dir} failed: "
              f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 1, None
    cases = [replace(c, fmu_dir=str(fmu_dir)) for c in cases]
    try:
        outcomes = run_cases(cases, out, runner, workers=args.workers, scheduler=args.scheduler,
                             fmus=fmus, progress=progress)
    except KeyboardInterrupt:
        print(f"{command}: interrupted: the unfinished cases were cancelled; the summary of "
              f"the finished ones is in {out / 'campaign_summary.json'}", file=sys.stderr)
        return 130, None
    except (ImportError, OSError) as exc:          # no dask, or no scheduler at ADDRESS
        print(f"{command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2, None
    failed = [o for o in outcomes.values() if o.status != "ok"]
    for o in outcomes.values():
        if o.status == "ok":
            report(o)
    for o in failed:
        print(f"case {o.case.name} FAILED after {len(o.errors)} attempt(s) "
              f"(last on {o.worker}): {o.errors[-1] if o.errors else o.status}", file=sys.stderr)
    print(f"{len(cases) - len(failed)}/{len(cases)} cases done; summary in "
          f"{out / 'campaign_summary.csv'}")
    return (1 if failed else 0), outcomes
