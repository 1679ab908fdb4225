"""``leafspring build [DESIGN] -o FILE.fmu [--fidelity beam|modal] [--resolution R]
[--station-spacing-mm S]``: build the FMU."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .build import FIDELITIES, RESOLUTIONS, FmuBuildError, build_fmu


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("design", nargs="?", default="taper-4leaf",
                        help="built-in design name or path to a .toml design (default: %(default)s)")
    parser.add_argument("-o", "--output", type=Path, default=None, metavar="FILE.fmu",
                        help="FMU file to write (default: <design name>.fmu)")
    parser.add_argument("--fidelity", choices=FIDELITIES, default="beam",
                        help="leaf model: beam elements or Craig-Bampton reduced solids (default: %(default)s)")
    parser.add_argument("--resolution", choices=RESOLUTIONS, default=None,
                        help="solid mesh of the modal fidelity's reduction, done at build time "
                             "and shipped in the FMU (default: coarse; modal only)")
    parser.add_argument("--station-spacing-mm", type=float, default=None, metavar="S",
                        help="contact stations along every overlap, S mm apart (default: the "
                             "tip pads only; modal only)")


def execute(args: argparse.Namespace) -> int:
    """Build, validate and write the FMU; 1 (message on stderr) if the build fails."""
    try:
        spacing = None if args.station_spacing_mm is None else args.station_spacing_mm * 1e-3
        path = build_fmu(args.design, args.output, fidelity=args.fidelity, resolution=args.resolution,
                         station_spacing=spacing)
    except FmuBuildError as exc:
        print(f"leafspring build: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {path} (FMI 2.0 co-simulation, fmpy.validation: no problems)")
    return 0
