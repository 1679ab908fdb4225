"""Instructions executed per step, per version and per compiled function (callgrind). Prints JSON.

    python benchmarks/bench_instructions.py REF [REF ...] [--steps 100] [--paths dynamic,step]

REF as in ``bench_versions.py`` (a git revision or ``worktree``); the same revision twice is
an A/A test (each copy under a name of its own). Each version runs ``bench_versions``'
bursts (taper-4leaf, ``--steps`` steps of 1 ms through ``dynamic``, ``step``,
``step(stiffness=True)`` and the quasi-static stroke) in a child Python under valgrind's
callgrind, which counts the instructions executed between two client requests around
each burst (a three-line C shim, compiled here with ``cc``: valgrind's ``callgrind.h``
must be installed, Debian's ``valgrind`` package). Reported per version and path: the
instructions per step (the stroke: per burst, its 528 steps), the calls of numba's
``NRT_incref``/``NRT_decref`` per step, and the compiled functions that executed the most
(numba's JIT code has no symbols for valgrind: the child writes the address of every
function of its compiled libraries, which names them). With two or more versions: each
one's B/A against the first, and the functions whose counts differ the most.

A count does not drift with the machine as a time does, but it is not exact either: in
A/A runs (7e83636 twice) the totals differed by -0.2 to +1.0 %, nearly all of it in the
triangular solves (``solver.profile_solve``, ``profile_bilinear``) and malloc. With the
same code, data and calls, one branch of the solve's inner loop ran 1,240 times in one
process and 49,290 in another: a vectorised loop whose runtime checks depend on where
its arrays lie in memory. A difference between versions outside those functions is the
code's; that is how the architecture's last costs were located (issue 13; README, "Is one
version slower than another?"). An instruction is not a unit of time (a memset of a large
array is cheap per instruction, a cache miss is not in the count): use the counts to find
where a difference lies, and ``bench_versions``' times for how much it costs. valgrind
reports a CPU of its own to the program (here "haswell" on a znver3 host), so numba's
target is pinned to what valgrind reports, for both the native compile and the measured
run: the counts are those of code compiled for that CPU. Each version compiles natively
into an empty kernel cache (under a minute) and then runs under valgrind (about four
minutes, 1-2 GB of memory), as many versions at a time as the machine has CPUs.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import re
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

from bench_versions import PATHS, export_package, package_name

SHIM = """#include <valgrind/callgrind.h>
void measure_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; }
void measure_stop(const char *name) { CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS_AT(name); }
"""
CHILD = """
import ctypes, sys
sys.path[:0] = [{benchmarks!r}, {folder!r}]
from bench_versions import Version, compiled_libraries, readable
shim = ctypes.CDLL({shim!r})
version = Version({package!r}, {steps})
for path in {paths!r}:
    version.burst(path)                 # every path once before it is counted
for path in {paths!r}:
    shim.measure_start()
    version.burst(path)
    shim.measure_stop(path.encode())
with open({map_file!r}, "w") as out:    # where each compiled function of the package is
    for library in compiled_libraries({package!r}):   # loaded from the cache, or compiled here
        module = library._shared_module or library._get_module_for_linking()
        for function in module.functions:
            address = (0 if function.is_declaration
                       else library.get_pointer_to_function(function.name))
            if address:
                out.write(f"{{address:x}} {{readable(function.name)}}\\n")
"""
CPU_PROBE = ("import llvmlite.binding as ll; print(ll.get_host_cpu_name()); "
             "print(ll.get_host_cpu_features().flatten())")
NEAR = 1 << 16              # bytes: an address this far past a named function is inside it


def build_shim(folder: Path) -> Path:
    """The shared library of the client requests (``SHIM``), compiled with ``cc``."""
    if not Path("/usr/include/valgrind/callgrind.h").exists():
        raise SystemExit("valgrind's callgrind.h is missing: install valgrind (Debian: "
                         "apt-get install valgrind)")
    source, library = folder / "shim.c", folder / "libshim.so"
    source.write_text(SHIM)
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(library), str(source)],
                   check=True)
    return library


def valgrind_cpu() -> tuple[str, str]:
    """(CPU name, feature string) that LLVM detects under valgrind."""
    lines = subprocess.run(["valgrind", "-q", sys.executable, "-c", CPU_PROBE], check=True,
                           capture_output=True, text=True).stdout.split()
    return lines[0], lines[1]


def read_dump(path: Path) -> tuple[Counter, Counter]:
    """Self instructions and calls received per function name of a callgrind dump (its
    default "line" positions: a cost line is "<line> <Ir>", the line after "calls=" the
    call's inclusive cost, not the caller's own)."""
    own, calls, names = Counter(), Counter(), {}
    current = callee = None
    after_call = False

    def name_of(field: str) -> str:
        match = re.match(r"\((\d+)\)(?: (.*))?", field)
        if match.group(2):
            names[match.group(1)] = match.group(2).split("'")[0]
        return names[match.group(1)]

    with path.open() as dump:
        for line in dump:
            if line.startswith("fn="):
                current = name_of(line[3:].strip())
            elif line.startswith("cfn="):
                callee = name_of(line[4:].strip())
            elif line.startswith("calls="):
                calls[callee] += int(line[6:].split()[0])
                after_call = True
            elif line[:1].isdigit() or line[:1] in "+-*":
                if after_call:
                    after_call = False
                elif current is not None:
                    own[current] += int(line.split()[1])
            elif line.startswith("totals:") and int(line.split()[1]) != sum(own.values()):
                raise SystemExit(f"{path}: read {sum(own.values())} instructions, the dump's "
                                 f"total is {line.split()[1]}")
    return own, calls


def namer(map_file: Path, package: str):
    """name(function) of a dump's function: a JIT address named by the child's map (the
    package's name taken off, so that versions compare), anything else as callgrind
    names it."""
    functions = {}
    for line in map_file.read_text().splitlines():
        address, name = line.split(None, 1)
        functions.setdefault(int(address, 16), name.replace(package + ".", ""))
    starts = sorted(functions)

    def name(function: str) -> str:
        if not function.startswith("0x"):
            return function
        address = int(function, 16)
        if address in functions:
            return functions[address]
        below = [s for s in starts if s <= address]
        return f"inside {functions[below[-1]]}" if below and address - below[-1] < NEAR else "JIT ?"
    return name


def measure(package: str, folder: Path, shim: Path, cpu: tuple[str, str], steps: int,
            paths: list[str]) -> dict:
    """{path: counts} of one exported package: compiled natively for valgrind's CPU, then
    counted under callgrind."""
    map_file = folder / f"map_{package}.txt"
    code = CHILD.format(benchmarks=str(Path(__file__).resolve().parent), folder=str(folder),
                        shim=str(shim), package=package, steps=steps, paths=paths,
                        map_file=str(map_file))
    env = dict(os.environ, NUMBA_CPU_NAME=cpu[0], NUMBA_CPU_FEATURES=cpu[1], PYTHONHASHSEED="0",
               LEAFSPRING_FMU_CACHE_DIR=str(folder / "kernel_cache"))
    subprocess.run([sys.executable, "-c", code], env=env, check=True)      # compiles
    out = folder / f"callgrind_{package}"
    subprocess.run(["valgrind", "-q", "--tool=callgrind", "--instr-atstart=no",
                    "--smc-check=all-non-file", f"--callgrind-out-file={out}", sys.executable,
                    "-c", code], env=env, check=True)
    name = namer(map_file, package)
    result = {}
    for dump in sorted(folder.glob(f"callgrind_{package}.*")):
        text = dump.read_text(errors="replace")
        trigger = re.search(r"^desc: Trigger: Client Request: (\S+)", text, re.M)
        if trigger is None:
            continue                    # the program's end, outside every burst
        own, calls = read_dump(dump)
        per = 1 if trigger.group(1) == "stroke" else steps
        functions = Counter()
        for function, count in own.items():
            functions[name(function)] += count
        received = Counter()
        for function, count in calls.items():
            received[name(function)] += count
        result[trigger.group(1)] = {
            "per": "burst" if per == 1 else "step",
            "instructions": round(sum(own.values()) / per),
            "incref_calls": round(received["NRT_incref"] / per, 1),
            "decref_calls": round(received["NRT_decref"] / per, 1),
            "functions": {f: round(c / per) for f, c in functions.most_common()}}
    if set(result) != set(paths):
        raise SystemExit(f"{package}: no counts of {sorted(set(paths) - set(result))}")
    return result


def compare(first: dict, other: dict, most: int = 12) -> dict:
    """Per path: B/A of the instructions and the functions that differ the most."""
    out = {}
    for path, a in first.items():
        b = other[path]
        names = set(a["functions"]) | set(b["functions"])
        differences = sorted(((f, a["functions"].get(f, 0), b["functions"].get(f, 0))
                              for f in names), key=lambda r: -abs(r[2] - r[1]))
        out[path] = {"b_over_a": round(b["instructions"] / a["instructions"], 4),
                     "largest_differences": [{"function": f, "a": x, "b": y, "b_minus_a": y - x}
                                             for f, x, y in differences[:most]]}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("refs", nargs="+")
    parser.add_argument("--steps", type=int, default=100, help="1 ms steps per burst (>= 22)")
    parser.add_argument("--paths", default=",".join(PATHS),
                        help=f"comma-separated, of {', '.join(PATHS)}")
    args = parser.parse_args()
    paths = args.paths.split(",")
    if not set(paths) <= set(PATHS) or len(set(paths)) < len(paths):
        parser.error(f"--paths {args.paths}: each at most once, of {', '.join(PATHS)}")
    if args.steps < 22:
        parser.error(f"--steps {args.steps}: at least 22 (the warm-up takes 21)")
    names = [package_name(ref) for ref in args.refs]
    seen, labels = Counter(), []
    for ref, name in zip(args.refs, names):      # one revision twice: an A/A test
        seen[name] += 1
        labels.append((ref, f"_{seen[name]}" if names.count(name) > 1 else ""))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shim, cpu = build_shim(folder), valgrind_cpu()
        packages = [export_package(ref, folder, suffix) for ref, suffix in labels]
        with concurrent.futures.ThreadPoolExecutor(os.cpu_count() or 1) as pool:
            counts = list(pool.map(lambda p: measure(p, folder, shim, cpu, args.steps, paths),
                                   packages))
    top = {path: dict(list(counts[0][path]["functions"].items())[:15]) for path in paths}
    versions = {package: {path: {k: v for k, v in c[path].items() if k != "functions"}
                          for path in paths} for package, c in zip(packages, counts)}
    print(json.dumps({"benchmark": "instructions counted by callgrind, taper-4leaf",
                      "refs": args.refs, "packages": packages, "steps_per_burst": args.steps,
                      "cpu_under_valgrind": cpu[0], "versions": versions,
                      f"largest_functions_of_{packages[0]}": top,
                      "against_first": {p: compare(counts[0], c)
                                        for p, c in zip(packages[1:], counts[1:])}}, indent=1))


if __name__ == "__main__":
    main()
