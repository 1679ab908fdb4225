"""``python -m vehicle_demo drive --accel-ms2 2``: the half truck accelerating (rear-wheel
drive) on a flat road; the same outputs as ``brake`` (``commands/brake.py``)."""
from __future__ import annotations

from . import brake


def configure_parser(parser):
    brake.configure_parser(parser, mode="drive")


def execute(args) -> int:
    return brake.execute(args)
