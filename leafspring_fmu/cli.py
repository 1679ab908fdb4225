"""The ``leafspring`` command: one entry point, one module per subcommand.

Each subcommand module provides ``configure_parser(parser)`` and ``execute(args) -> int``
and is imported only when its subcommand runs.
"""
from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = {
    "build": ("leafspring_fmu.fmu.command", "build an FMI 2.0 co-simulation FMU of a design"),
    "host-env": ("leafspring_fmu.fmu.host_env", "check what a non-Python host needs to run an FMU"),
    "rig": ("leafspring_fmu.commands.rig", "quasi-static rig test: paths and hysteresis loops"),
    "calibrate": ("leafspring_fmu.commands.calibrate", "fit the friction parameters to a measured rig test"),
    "stress": ("leafspring_fmu.commands.stress", "dynamic stress runs (frequency x amplitude)"),
    "paper": ("leafspring_fmu.commands.paper", "every experiment of the source paper, with figures"),
    "modal": ("leafspring_fmu.commands.modal", "natural frequencies: beam vs 3D solid fidelity"),
    "designs": ("leafspring_fmu.commands.designs", "list the built-in designs, or show one"),
    "warmup": ("leafspring_fmu.commands.warmup", "fill the kernel cache for a design or an FMU (fast starts)"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    top = argparse.ArgumentParser(prog="leafspring", description="Taper leaf spring model: FMU build, rig tests, the paper's experiments.")
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] not in COMMANDS:
        top.parse_args(argv or ["--help"])
        return 2
    module_name, help_text = COMMANDS[argv[0]]
    parser = argparse.ArgumentParser(prog=f"leafspring {argv[0]}", description=help_text)
    module = importlib.import_module(module_name)
    module.configure_parser(parser)
    args = parser.parse_args(argv[1:])
    from .errors import ConvergenceError, DesignError
    try:
        return int(module.execute(args) or 0)
    except (DesignError, ConvergenceError) as exc:
        print(f"leafspring {argv[0]}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
