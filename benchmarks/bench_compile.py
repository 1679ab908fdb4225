"""Cold start of the FMU's model path (issue 12): a fresh Python with no compiled kernels
(an empty numba cache) until the FMU's first step, and the compile time per kernel and
type signature. Prints JSON.

    python benchmarks/bench_compile.py [--cache-dir DIR] [--design taper-4leaf]

The model path is the FMU's (``fmu/slave.py``): ``LeafSpring`` of the design, loaded
quasi-statically from the free shape to z = 50.03 mm (``preload``), the initial outputs
read (as a master does), then one 1 ms ``advance`` with the static stiffness. It runs in
a child process with the kernel cache (``LEAFSPRING_FMU_CACHE_DIR``) in a new empty folder
(or ``--cache-dir``: a second run with the same folder measures a warm start).

Per kernel, from numba's ``numba:compile`` events: ``inclusive_s`` is the time of its
compilations including the kernels it calls that were compiled during them,
``exclusive_s`` without those (what compiling, optimising and linking the kernel's own
module cost: numba links the callees' code into each caller and optimises it again),
``llvm_s`` the part of ``inclusive_s`` spent in LLVM, ``module_kb`` the size of its
optimised LLVM module (its own code and the callees linked into it: what LLVM optimised
and compiled to machine code), and per signature the slowest compiler passes. Kernels of
numba itself (overloads of numpy functions) are reported under their own names. On a
shared machine the process's CPU time to the first step (``to_first_step_cpu_s``) is the
fairer number, with ``python_reference_s`` (a fixed Python workload's CPU time, after the
run) for how fast the machine was; the module sizes do not depend on the machine.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from leafspring_fmu.kernel_cache import CACHE_DIR_VARIABLE

PRELOAD = 0.05003   # m: the FMU's input z
STEP = 1e-3         # s


def python_reference_s() -> float:
    """Fastest of 3 runs of a fixed pure-Python workload (s): how fast the machine was."""
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        total = 0
        for i in range(300_000):
            total += i % 7
        best = min(best, time.process_time() - start)
    return best


def _child(design: str, spawned: float) -> dict:
    """The model path in this (fresh) process, with the compile events recorded."""
    from numba.core import event

    events, stack = [], []

    class CompileListener(event.Listener):
        def on_start(self, ev):
            stack.append([ev.data["dispatcher"], ev.data["args"], time.perf_counter(), 0.0])

        def on_end(self, ev):
            dispatcher, args, start, children = stack.pop()
            inclusive = time.perf_counter() - start
            if stack:
                stack[-1][3] += inclusive
            events.append((dispatcher, args, inclusive, inclusive - children, len(stack)))

    event.register("numba:compile", CompileListener())
    phases = {}
    start = time.perf_counter()
    from leafspring_fmu.design import load_design
    from leafspring_fmu.model import LeafSpring
    phases["import_s"] = time.perf_counter() - start
    mark = time.perf_counter()
    spring = LeafSpring(load_design(design))
    phases["make_spring_s"] = time.perf_counter() - mark
    mark = time.perf_counter()
    spring.preload(PRELOAD)
    spring.outputs()                    # a master reads the initial outputs
    phases["preload_s"] = time.perf_counter() - mark
    mark = time.perf_counter()
    spring.advance(STEP, PRELOAD, None, stiffness=True)
    phases["first_step_s"] = time.perf_counter() - mark
    first_step = time.time() - spawned
    first_step_cpu = time.process_time()

    kernels = {}
    for dispatcher, args, inclusive, exclusive, depth in events:
        func = dispatcher.py_func
        name = f"{func.__module__}.{func.__qualname__}"
        entry = kernels.setdefault(name, {"kernel": name, "compiles": 0, "inclusive_s": 0.0,
                                          "exclusive_s": 0.0, "llvm_s": 0.0, "module_kb": 0.0,
                                          "signatures": []})
        overload = dispatcher.overloads.get(tuple(args))
        llvm = overload.metadata["timers"]["llvm_lock"] if overload is not None else 0.0
        passes, module_kb = {}, 0.0
        if overload is not None:
            module_kb = len(overload.library.get_llvm_str()) / 1e3
            for pipeline in overload.metadata["pipeline_times"].values():
                for numbered_pass, timing in pipeline.items():     # "12_native_lowering"
                    pass_name = numbered_pass.split("_", 1)[1]
                    passes[pass_name] = passes.get(pass_name, 0.0) + timing.run
        entry["compiles"] += 1
        entry["inclusive_s"] += inclusive
        entry["exclusive_s"] += exclusive
        entry["llvm_s"] += llvm
        entry["module_kb"] += module_kb
        entry["signatures"].append({"args": "(" + ", ".join(map(str, args)) + ")",
                                    "inclusive_s": round(inclusive, 3),
                                    "exclusive_s": round(exclusive, 3),
                                    "llvm_s": round(llvm, 3), "nested_in_compile": depth > 0,
                                    "slowest_passes_s": {
                                        pass_name: round(t, 3) for pass_name, t in sorted(
                                            passes.items(), key=lambda item: -item[1])[:4]}})
    table = sorted(kernels.values(), key=lambda k: -k["inclusive_s"])
    for entry in table:
        for key in ("inclusive_s", "exclusive_s", "llvm_s", "module_kb"):
            entry[key] = round(entry[key], 3)
    return {"to_first_step_s": first_step, "to_first_step_cpu_s": first_step_cpu,
            "python_reference_s": python_reference_s(), "phases": phases,
            "optimised_ir_kb": round(sum(k["module_kb"] for k in table)),
            "compile_s": sum(e[3] for e in events), "kernels": table}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="taper-4leaf")
    parser.add_argument("--cache-dir", help="numba cache folder (default: a new empty one)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--spawned", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(_child(args.design, args.spawned)))
        return
    with tempfile.TemporaryDirectory() as empty:
        cache = args.cache_dir or empty
        warm = bool(args.cache_dir) and any(os.scandir(cache))
        env = {**os.environ, CACHE_DIR_VARIABLE: cache}
        spawned = time.time()
        out = subprocess.run([sys.executable, __file__, "--child", "--design", args.design,
                              "--spawned", repr(spawned)], env=env, check=True,
                             stdout=subprocess.PIPE, text=True).stdout
    result = json.loads(out.splitlines()[-1])
    sys.path.insert(0, os.path.dirname(__file__))
    from bench_model import reference_ms
    print(json.dumps({
        "benchmark": f"cold start to the FMU's first step, {args.design}",
        "cache": "warm" if warm else "empty",
        "machine": {"cpus": os.cpu_count(), "load_avg_1min": os.getloadavg()[0],
                    "reference_loop_ms": reference_ms()},
        "path": f"LeafSpring, preload({PRELOAD}), outputs(), advance({STEP}, {PRELOAD}, "
                "stiffness=True)",
        **result}, indent=1))


if __name__ == "__main__":
    main()
