"""How long the FMU takes to start in a fresh Python: cold (empty kernel cache, an FMU
without usable kernels of its own, as one built with another numba version), with an
empty cache and the portable kernels the FMU carries (with this machine's cache keys and
with another CPU's: an FMU built on another machine), warm in a new unpack folder, warm
in a folder used before — through ``fmpy.simulate_fmu`` (which unpacks into a new
temporary folder at every call) and through ``FMU2Slave`` — the compile time of each
kernel on the cold start, and the step time with the portable kernels against this
machine's own (1000 steps of 5 Hz ±3 mm, six alternating pairs of processes); prints
JSON.

    python benchmarks/bench_startup.py [--design taper-4leaf] [--repeat 3]

Every start is a new process (``python -c``), timed from its start to the end of its
first 10 steps; the cold runs use an empty cache folder (``LEAFSPRING_FMU_CACHE_DIR``), the warm
ones the folder the build filled. Issue 12's targets: warm start in a new unpack folder
<= 5 s, cold start <= 30 s (2-core machine).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from leafspring_fmu import build_fmu
from leafspring_fmu.kernel_cache import CACHE_DIR_VARIABLE, CARRIED_FOLDER

START_STEPS = 10               # steps of a start
TIMED_STEPS = 1000             # steps of the step-time comparison (1 ms each)
STEP_ROUNDS = 6                # alternating pairs of runs of it (portable, this machine's)
OTHER_CPU = "x86-64"           # NUMBA_CPU_NAME of another CPU's cache keys (code runs here)

SIMULATE = '''
import sys
from fmpy import simulate_fmu
simulate_fmu(sys.argv[1], stop_time=0.01, output_interval=1e-3, start_values={"z": 0.05003})
'''

SLAVE = '''
import json, math, sys, time, zipfile
from collections import defaultdict
from numba.core import event
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
compile_s = defaultdict(float)            # inclusive of callees compiled within


class CompileTimes(event.Listener):
    def on_start(self, ev):
        self.start = getattr(self, "start", {})
        self.start[id(ev.data["dispatcher"])] = time.perf_counter()

    def on_end(self, ev):
        d = ev.data["dispatcher"]
        module = (getattr(d.py_func, "__module__", None) or "numba").split(".", 1)[-1]
        compile_s[f"{module}.{d.py_func.__qualname__}"] += time.perf_counter() - self.start.pop(id(d))


event.register("numba:compile", CompileTimes())
fmu, folder, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
t_start = time.perf_counter()
zipfile.ZipFile(fmu).extractall(folder)   # a new folder: unpacked as a tool unpacks it
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
t0 = time.perf_counter()
slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="spring")
slave.instantiate(loggingOn=True)        # fmpy prints the log: problems are seen
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.setReal([vr["z"]], [0.05003])
slave.exitInitializationMode()
t_init = time.perf_counter()
for k in range(steps):
    slave.setReal([vr["z"]], [0.05003 + 0.003 * math.sin(2 * math.pi * 5.0 * (k + 1) * 1e-3)])
    slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    slave.getReal([vr["Fz"], vr["stiffness"]])
t_steps = time.perf_counter()
slave.terminate()
slave.freeInstance()
print(json.dumps(dict(instantiate_to_initialized_s=t_init - t0, steps_s=t_steps - t_init,
                      compile_s=dict(sorted(compile_s.items(), key=lambda kv: -kv[1])))))
'''


def run(script, args, env) -> tuple[float, dict]:
    """Wall time (s) of a fresh Python running ``script`` and what it printed (JSON)."""
    start = time.perf_counter()
    child = subprocess.run([sys.executable, "-c", script, *map(str, args)], env=env,
                           capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - start
    if child.returncode != 0:
        raise RuntimeError(f"exit status {child.returncode}:\n{child.stderr[-3000:]}")
    lines = child.stdout.strip().splitlines()
    return wall, (json.loads(lines[-1]) if lines and lines[-1].startswith("{") else {})


def without_carried_kernels(fmu: Path, dest: Path) -> Path:
    """A copy of ``fmu`` without the kernels its build compiled (resources/kernels): what
    an FMU built with another numba or Python version is here."""
    with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as copy:
        for item in source.infolist():
            if not item.filename.startswith(f"resources/{CARRIED_FOLDER}/"):
                copy.writestr(item, source.read(item))
    return dest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="taper-4leaf")
    parser.add_argument("--repeat", type=int, default=3, help="warm runs of each kind (fastest kept)")
    args = parser.parse_args()
    result = {"design": args.design}
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        tmp = Path(tmp)
        warm_env = dict(os.environ)
        cold_env = {**os.environ, CACHE_DIR_VARIABLE: str(tmp / "empty_cache")}
        start = time.perf_counter()
        fmu = build_fmu(args.design, tmp / "bench.fmu")          # fills the warm cache
        result["build_with_warmup_s"] = time.perf_counter() - start

        carried_env = {**os.environ, CACHE_DIR_VARIABLE: str(tmp / "empty_cache_carried")}
        result["carried_kernels_empty_cache_fmu2slave_s"] = run(
            SLAVE, [fmu, tmp / "carried_folder", START_STEPS], carried_env)[0]
        result["carried_kernels_empty_cache_other_cpu_fmu2slave_s"] = run(
            SLAVE, [fmu, tmp / "carried_folder_2", START_STEPS],
            {**os.environ, CACHE_DIR_VARIABLE: str(tmp / "empty_cache_carried_2"),
             "NUMBA_CPU_NAME": OTHER_CPU})[0]
        result["carried_kernels_empty_cache_simulate_fmu_s"] = run(SIMULATE, [fmu], {
            **os.environ, CACHE_DIR_VARIABLE: str(tmp / "empty_cache_carried_3")})[0]
        elsewhere = without_carried_kernels(fmu, tmp / "built_elsewhere.fmu")
        wall, cold = run(SLAVE, [elsewhere, tmp / "cold_folder", START_STEPS], cold_env)
        result["cold_fmu2slave_s"] = wall
        result["cold_instantiate_to_initialized_s"] = cold["instantiate_to_initialized_s"]
        result["cold_compile_s_per_kernel"] = cold["compile_s"]
        result["cold_simulate_fmu_s"] = run(SIMULATE, [elsewhere], {
            **os.environ, CACHE_DIR_VARIABLE: str(tmp / "empty_cache_2")})[0]

        step_us = {"portable": [], "machine": []}     # alternating: the machine's phases shared
        for k in range(STEP_ROUNDS):
            for kind, env in (("portable", {**carried_env, CACHE_DIR_VARIABLE: str(tmp / f"empty_{k}")}),
                              ("machine", warm_env)):
                out = run(SLAVE, [fmu, tmp / f"{kind}_steps_{k}", TIMED_STEPS], env)[1]
                step_us[kind].append(1e6 * out["steps_s"] / TIMED_STEPS)
        ratios = sorted(p / m for p, m in zip(step_us["portable"], step_us["machine"]))
        result.update(step_us_portable_kernels=min(step_us["portable"]),
                      step_us_machine_kernels=min(step_us["machine"]),
                      step_portable_over_machine_median=ratios[len(ratios) // 2],
                      step_us_runs=step_us)

        new_folder = [run(SLAVE, [fmu, tmp / f"new_{k}", START_STEPS], warm_env)[0]
                      for k in range(args.repeat)]
        same_folder = [run(SLAVE, [fmu, tmp / "new_0", START_STEPS], warm_env)[0]
                       for _ in range(args.repeat)]
        simulate = [run(SIMULATE, [fmu], warm_env)[0] for _ in range(args.repeat)]
        result.update(warm_new_folder_fmu2slave_s=min(new_folder),
                      warm_same_folder_fmu2slave_s=min(same_folder),
                      warm_new_folder_simulate_fmu_s=min(simulate),
                      warm_runs_s=dict(new_folder=new_folder, same_folder=same_folder, simulate=simulate))
    result["target_warm_new_folder_below_5_s"] = max(result["warm_new_folder_fmu2slave_s"],
                                                     result["warm_new_folder_simulate_fmu_s"]) <= 5.0
    result["target_cold_below_30_s"] = max(result["cold_fmu2slave_s"], result["cold_simulate_fmu_s"]) <= 30.0
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
