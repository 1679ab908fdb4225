"""``python -m vehicle_demo [COMMAND]``: one module per subcommand, imported lazily.

Without a command it runs the main job (``ride`` with its defaults: half truck, 60 km/h,
ISO 8608 class C road). Each module provides ``configure_parser(parser)`` and
``execute(args) -> int``.
"""
from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS = {
    "ride": ("vehicle_demo.commands.ride", "ride comfort run of the quarter or half truck"),
    "comfort": ("vehicle_demo.commands.comfort", "ISO 2631-1 metrics of a measured acceleration"),
    "road": ("vehicle_demo.commands.road", "write an ISO 8608 road profile as CSV"),
    "compare": ("vehicle_demo.commands.compare", "taper vs frictionless vs multi-leaf spring in the truck"),
    "durability": ("vehicle_demo.commands.durability", "load histories, rainflow, damage, RPC III export"),
    "fatigue": ("vehicle_demo.commands.fatigue", "rainflow counts and damage of a stress history"),
    "brake": ("vehicle_demo.commands.brake", "braking: axle wind-up and tramp in the leaf springs"),
    "drive": ("vehicle_demo.commands.drive", "traction: axle wind-up and tramp in the leaf springs"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("--") and argv[0] not in ("--help", "-h"):
        argv = ["ride"] + argv          # the main job: the default ride run
    top = argparse.ArgumentParser(prog="python -m vehicle_demo", description=__doc__.splitlines()[0])
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if argv[0] not in COMMANDS:
        top.parse_args(argv)
        return 2
    module_name, help_text = COMMANDS[argv[0]]
    parser = argparse.ArgumentParser(prog=f"python -m vehicle_demo {argv[0]}", description=help_text)
    module = importlib.import_module(module_name)
    module.configure_parser(parser)
    args = parser.parse_args(argv[1:])
    return int(module.execute(args) or 0)
