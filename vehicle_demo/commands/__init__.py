"""The vehicle demo's commands (one module each)."""
from __future__ import annotations

import sys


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
