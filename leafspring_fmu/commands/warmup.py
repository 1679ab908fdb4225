"""``leafspring warmup [DESIGN | FMU] [--fidelity beam|modal] [--json]``: make the FMU
(or the model API) start without compiling here — for a container image or the nodes of
a cluster: every kernel it runs is loaded (from this machine's kernel cache, or an FMU's
portable kernels) or compiled into this machine's cache."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("target", nargs="?", default="taper-4leaf", metavar="DESIGN | FMU",
                        help="a built FMU (.fmu: its own code is warmed), or a built-in design name "
                             "or .toml path (the installed package is warmed) (default: %(default)s)")
    parser.add_argument("--fidelity", choices=("beam", "modal"), default="beam",
                        help="leaf model to warm for a DESIGN (an FMU knows its own; default: %(default)s)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")


def execute(args: argparse.Namespace) -> int:
    """Warm the cache; print what was loaded and compiled. 1 if the FMU's path fails."""
    from ..kernel_cache import cache_root
    if str(args.target).endswith(".fmu"):
        from ..fmu.warm import WarmupError, warm_fmu
        try:
            report = warm_fmu(Path(args.target))
        except (WarmupError, OSError) as exc:
            print(f"leafspring warmup: {exc}", file=sys.stderr)
            return 1
    else:
        from ..warmup import warm_kernels
        r = warm_kernels(args.target, args.fidelity)
        report = dict(loaded=r.loaded, compiled=r.compiled, carried=r.carried, seconds=r.seconds,
                      cache_dir=r.cache_dir, problems=list(r.problems))
    report["cache_root"] = str(cache_root())
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        carried = f" ({report['carried']} of them the FMU's portable kernels)" if report["carried"] else ""
        print(f"{args.target}: {report['loaded']} kernel signatures loaded from the cache{carried}, "
              f"{report['compiled']} compiled, {report['seconds']:.1f} s; cache {report['cache_dir']}")
        for problem in report["problems"]:
            print(f"  warning: {problem}")
    return 0
