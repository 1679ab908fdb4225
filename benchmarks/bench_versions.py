"""Two versions of the model side by side in one process: is B slower than A? Prints JSON.

    python benchmarks/bench_versions.py REF_A REF_B [--rounds 40] [--steps 400]

REF is a git revision of this repository (a commit, a branch, a tag) or ``worktree`` (the
files as they are). Each version's ``leafspring_fmu`` is exported into a temporary folder
under a name of its own (as an FMU carries its copy of the package), both are imported
into this process, and short bursts of the same work alternate between them, A then B,
then B then A, for ``--rounds`` rounds. On a shared virtual machine whose speed drifts by
10-40 % over tens of seconds, runs of a benchmark in separate processes minutes apart
cannot tell a 3 % change; bursts a fraction of a second long, interleaved, see the same
phases of the machine, so the medians and minima of their CPU times can.

The same revision twice (REF_A = REF_B) is an A/A test: one code under two names, each
compiled on its own (numba caches each name's kernels apart). It measures the floor of
the comparison: two A/A runs of 7e83636 with both versions' kernels loaded from the
cache agreed within 2.6 % (README, "Is one version slower than another?"). Run it twice
when a version's kernels are not cached yet: in one A/A run, the version compiled in the
measuring process ran up to 9 % slower.

The work is ``bench_model``'s: taper-4leaf from rest at the bottom of ±9 mm at 3 Hz about
50.03 mm, 1 ms steps, ``--steps`` steps per burst, through ``dynamic`` (the compiled rig
loop), ``step`` (one Python call per step) and ``step(stiffness=True)``, and the
quasi-static stroke 0 -> 132 -> 0 mm at 0.5 mm. Kernels are compiled (or loaded from the
kernel cache) before the clock starts. Reported per path and version: the minimum and
median CPU time per step (µs; the stroke in ms) and B/A of both. ``--perf PERF_DATA``
records the same rounds with Linux ``perf`` and writes the map that names numba's
functions of each version in ``perf report`` (how the lumped-mass regression of issue 13
was found: one function's share of the samples, 1.45 % before and 6.2 % after).
"""
from __future__ import annotations

import argparse
import importlib
import io
import json
import os
import pkgutil
import re
import signal
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

from leafspring_fmu.kernel_cache import CACHE_DIR_VARIABLE

REPO = Path(__file__).resolve().parents[1]
PRELOAD = 0.05003           # m
DT = 1e-3                   # s
PATHS = ("dynamic", "step", "step_stiffness", "stroke")


def package_name(ref: str) -> str:
    """The name the package of ``ref`` is imported under ("ls_<short sha>", "ls_worktree")."""
    if ref == "worktree":
        return "ls_worktree"
    sha = subprocess.run(["git", "rev-parse", "--short", ref], cwd=REPO, check=True,
                         capture_output=True, text=True).stdout.strip()
    return f"ls_{sha}"


def export_package(ref: str, folder: Path, suffix: str = "") -> str:
    """Put ``leafspring_fmu`` of git revision ``ref`` (or the work tree) into ``folder``
    under a name of its own (``package_name`` + ``suffix``); returns that name."""
    name = package_name(ref) + suffix
    if ref == "worktree":
        archive = subprocess.run(["tar", "-c", "--exclude=__pycache__", "leafspring_fmu"],
                                 cwd=REPO, check=True, capture_output=True).stdout
    else:
        archive = subprocess.run(["git", "archive", "--format=tar", ref, "leafspring_fmu"],
                                 cwd=REPO, check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder / "unpack", filter="data")
    (folder / "unpack" / "leafspring_fmu").rename(folder / name)
    return name


class Version:
    """One version's springs, warmed up, and its bursts of work."""

    def __init__(self, package: str, steps: int):
        self.model = importlib.import_module(package)
        t = np.arange(steps + 1) * DT
        self.t, self.z = t, PRELOAD - 0.009 * np.cos(2 * np.pi * 3.0 * t)
        self.spring = self.model.LeafSpring("taper-4leaf")
        self.spring.quasi_static([self.z[0]], increment=1e-3)
        self.start = self.spring.get_state()
        self.spring.dynamic(self.t[:20], self.z[:20])        # compile or load every kernel
        self.spring.step(DT, self.z[20])
        self.spring.step(DT, self.z[21], stiffness=True)
        self.free = self.model.LeafSpring("taper-4leaf")
        self.free_state = self.free.get_state()
        self.free.quasi_static([0.132, 0.0], increment=0.5e-3)

    def burst(self, path: str) -> float:
        """CPU time (s) of one burst of ``path``, from the same start every time."""
        if path == "stroke":
            self.free.set_state(self.free_state)
            start = time.process_time()
            self.free.quasi_static([0.132, 0.0], increment=0.5e-3)
            return time.process_time() - start
        self.spring.set_state(self.start)
        start = time.process_time()
        if path == "dynamic":
            self.spring.dynamic(self.t, self.z)
        else:
            stiffness = path == "step_stiffness"
            for k in range(1, len(self.t)):
                self.spring.step(DT, self.z[k], stiffness=stiffness)
        return time.process_time() - start


def perf_map(packages) -> Path:
    """Write /tmp/perf-<pid>.map, which ``perf report`` reads to name JIT code: the
    address of every function of every compiled library of ``packages`` (names as
    "<package>.<module>.<function>", so the two versions stay apart). Libraries loaded
    from the kernel cache have no LLVM IR to name them by: ``--perf`` compiles into an
    empty cache."""
    functions = {}
    for package in packages:
        for library in compiled_libraries(package):
            ir = library.get_llvm_str()
            for symbol in re.findall(r'^define [^@]*@"?([^"( ]+)"?\(', ir, re.M):
                address = library.get_pointer_to_function(symbol)
                if address:
                    functions[address] = readable(symbol)
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    addresses = sorted(functions)
    with path.open("w") as out:
        for start, end in zip(addresses, addresses[1:] + [addresses[-1] + 65536]):
            out.write(f"{start:x} {min(end - start, 1 << 20):x} {functions[start]}\n")
    return path


def compiled_libraries(package: str):
    """numba's compiled libraries of every kernel of ``package`` (imported by name), one
    per compiled signature."""
    from numba.core.registry import CPUDispatcher
    root = importlib.import_module(package)
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        if info.name.endswith("__main__"):
            continue
        for value in vars(importlib.import_module(info.name)).values():
            if isinstance(value, CPUDispatcher) and value.__module__ == info.name:
                for overload in value.overloads.values():
                    yield overload.library


def readable(symbol: str) -> str:
    """The dotted name in numba's mangled symbol ("_ZN4ls_x8assembly15assemble_systemB..."
    -> "ls_x.assembly.assemble_system"; "cpython." for its Python wrapper)."""
    text, parts = symbol[3:] if symbol.startswith("_ZN") else symbol, []
    while text[:1].isdigit():
        digits = re.match(r"\d+", text).group()
        size = int(digits)
        parts.append(text[len(digits):len(digits) + size])
        text = text[len(digits) + size:]
    return ".".join(parts) or symbol


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ref_a")
    parser.add_argument("ref_b")
    parser.add_argument("--rounds", type=int, default=40)
    parser.add_argument("--steps", type=int, default=400, help="1 ms steps per burst")
    parser.add_argument("--perf", metavar="PERF_DATA",
                        help="also record the rounds with `perf record` into PERF_DATA and "
                             "name numba's functions (kernels compiled into an empty cache); "
                             "then: perf report -i PERF_DATA --sort sym")
    args = parser.parse_args()
    same = package_name(args.ref_a) == package_name(args.ref_b)
    suffixes = ("_a", "_b") if same else ("", "")
    with tempfile.TemporaryDirectory() as tmp:
        if args.perf:
            os.environ[CACHE_DIR_VARIABLE] = str(Path(tmp) / "empty_kernel_cache")
        names = [export_package(ref, Path(tmp), suffix)
                 for ref, suffix in zip((args.ref_a, args.ref_b), suffixes)]
        sys.path.insert(0, tmp)
        versions = [Version(name, args.steps) for name in names]
        recorder = None
        if args.perf:
            recorder = subprocess.Popen(["perf", "record", "-q", "-F", "4000", "-p",
                                         str(os.getpid()), "-o", args.perf])
            time.sleep(1.0)                                  # perf attached
        times = {(path, i): [] for path in PATHS for i in range(2)}
        for r in range(args.rounds):
            for path in PATHS:
                for i in ((0, 1) if r % 2 == 0 else (1, 0)):
                    times[(path, i)].append(versions[i].burst(path))
        if recorder is not None:
            recorder.send_signal(signal.SIGINT)
            recorder.wait()
            print(f"perf map: {perf_map(names)}", file=sys.stderr)
    result = {}
    for path in PATHS:
        scale, unit = (1e3, "ms") if path == "stroke" else (1e6 / args.steps, "us_per_step")
        mins = [scale * min(times[(path, i)]) for i in range(2)]
        medians = [scale * statistics.median(times[(path, i)]) for i in range(2)]
        result[path] = {f"a_min_{unit}": round(mins[0], 2), f"b_min_{unit}": round(mins[1], 2),
                        f"a_median_{unit}": round(medians[0], 2),
                        f"b_median_{unit}": round(medians[1], 2),
                        "b_over_a_min": round(mins[1] / mins[0], 4),
                        "b_over_a_median": round(medians[1] / medians[0], 4)}
    print(json.dumps({"benchmark": "two versions interleaved in one process, taper-4leaf",
                      "a": args.ref_a, "b": args.ref_b, "same_code": same, "packages": names,
                      "rounds": args.rounds, "steps_per_burst": args.steps,
                      "machine": {"cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0]},
                      "cpu_time": result}, indent=1))


if __name__ == "__main__":
    main()
