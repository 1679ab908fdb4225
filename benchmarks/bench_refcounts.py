"""numba's reference counting per step, counted exactly, for one or more versions. Prints JSON.

    python benchmarks/bench_refcounts.py REF [REF ...] [--steps 100]

REF as in ``bench_versions.py`` (a git revision or ``worktree``). Each version's package is
exported under a name of its own and run in a child Python with ``NUMBA_DEBUG_NRT=1``, with
which every compiled ``NRT_incref`` and ``NRT_decref`` prints a line; the child compiles
into an empty kernel cache (the flag changes the machine code, so its kernels must never
reach a real cache). The work is ``bench_versions``' bursts (taper-4leaf, ``--steps``
steps of 1 ms through ``step``, ``dynamic`` and the quasi-static stroke); reported per
version and path: increfs and decrefs of the burst and (but for the stroke) their sum
per step. Unlike a
timing, the counts do not depend on the machine's speed: they are how the architecture's
extra reference counting was found (issue 13; README, "Is one version slower than
another?"). Each version compiles for about a minute.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_versions import PATHS, export_package, package_name

MARK = "@@@ "
CHILD = """
import ctypes, os, sys
sys.path[:0] = [{benchmarks!r}, {folder!r}]
from bench_versions import PATHS, Version
libc = ctypes.CDLL(None)
version = Version({package!r}, {steps})

def mark(text):
    libc.fflush(None)           # numba prints through C's stdio: flush it before our line
    sys.stdout.flush()
    os.write(1, ("\\n{mark}" + text + "\\n").encode())

for path in PATHS:
    mark("begin " + path)
    version.burst(path)
    mark("end " + path)
"""


def count(package: str, folder: Path, steps: int) -> dict:
    """{path: {increfs, decrefs, per_step}} of one exported package, from its child's lines."""
    env = dict(os.environ, NUMBA_DEBUG_NRT="1",
               LEAFSPRING_FMU_CACHE_DIR=str(folder / f"cache_{package}"))
    code = CHILD.format(benchmarks=str(Path(__file__).resolve().parent), folder=str(folder),
                        package=package, steps=steps, mark=MARK)
    child = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL)
    result, path, incref, decref = {}, None, 0, 0
    for raw in child.stdout:
        if raw.startswith(MARK.encode()):
            what, name = raw[len(MARK):].decode().split()
            if what == "begin":
                path, incref, decref = name, 0, 0
            else:
                result[name] = {"increfs": incref, "decrefs": decref}
                if name != "stroke":           # the stroke is its own 528 steps of 0.5 mm
                    result[name]["per_step"] = round((incref + decref) / steps, 1)
                path = None
        elif path is not None:
            incref += b"NRT_Incref" in raw
            decref += b"NRT_Decref" in raw
    if child.wait() != 0 or set(result) != set(PATHS):
        raise SystemExit(f"the child of {package} failed (exit {child.returncode})")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("refs", nargs="+")
    parser.add_argument("--steps", type=int, default=100, help="1 ms steps per burst")
    args = parser.parse_args()
    names = [package_name(ref) for ref in args.refs]
    if len(set(names)) < len(names):
        parser.error(f"revisions {args.refs}: each may be given once (they are {names})")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        counts = {}
        for ref in args.refs:
            package = export_package(ref, folder)
            counts[ref] = {"package": package, **count(package, folder, args.steps)}
    print(json.dumps({"benchmark": "numba reference counting (NUMBA_DEBUG_NRT), taper-4leaf",
                      "steps_per_burst": args.steps, "counts": counts}, indent=1))


if __name__ == "__main__":
    main()
