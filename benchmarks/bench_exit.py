"""Exit statuses of processes that use the FMU, in every way a process can end; prints
JSON (runs and non-zero exits per case).

    python benchmarks/bench_exit.py [--runs 200] [--vehicle-runs 50] [--folder DIR] [--cases ...]

Cases, each a fresh process with no PYTHONPATH and no Python variables set:

- ``fmu2slave_no_free``: two fmpy ``FMU2Slave`` instances step, the script ends without
  freeing anything; ``fmu2slave_free_instance``: after terminate and freeInstance;
  ``fmu2slave_free_library``: after freeLibrary as well.
- ``simulate_fmu``: ``fmpy.simulate_fmu`` of the unpacked FMU.
- ``c_host``: the C host of docs/fmu.md (gcc), without LD_PRELOAD, PYTHONHOME, PYTHONPATH.
- ``libcosim``: libcosimpy (libcosim's C++ engine) drives two instances.
- ``vehicle_demo``: ``python -m vehicle_demo`` with its defaults (``--vehicle-runs`` times).

The FMU is built (which fills the kernel cache: no run compiles its kernels) and
unpacked once into ``--folder``.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASES = ("fmu2slave_no_free", "fmu2slave_free_instance", "fmu2slave_free_library",
         "simulate_fmu", "c_host", "libcosim", "vehicle_demo")
KERNEL_CACHE_VARIABLES = ("XDG_CACHE_HOME", "LEAFSPRING_FMU_CACHE_DIR")   # the C host's too

FMU2SLAVE = '''
import sys
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
folder, ending = sys.argv[1], sys.argv[2]
md = read_model_description(folder)
vr = {v.name: v.valueReference for v in md.modelVariables}
slaves = [FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName=f"spring{i}",
                    modelIdentifier=md.coSimulation.modelIdentifier) for i in range(2)]
for i, s in enumerate(slaves):
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["z"]], [0.02 + 0.005 * i])
    s.exitInitializationMode()
    for k in range(3):
        s.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
print([s.getReal([vr["Fz"]])[0] for s in slaves], flush=True)
if ending in ("free_instance", "free_library"):
    for s in slaves:
        s.terminate()
        s.freeInstance()
if ending == "free_library":
    for s in slaves:
        s.freeLibrary()
'''

SIMULATE = '''
import sys
from fmpy import simulate_fmu
r = simulate_fmu(sys.argv[1], stop_time=0.003, output_interval=0.001,
                 start_values={"z": 0.02}, output=["Fz"])
print(float(r["Fz"][-1]), flush=True)
'''

LIBCOSIM = '''
import sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimSlave import CosimLocalSlave
log_output_level(CosimLogLevel.WARNING)
ex = CosimExecution.from_step_size(1_000_000)          # 1 ms in ns
for i in range(2):
    ex.add_local_slave(CosimLocalSlave(fmu_path=sys.argv[1], instance_name=f"spring{i}"))
assert ex.simulate_until(3_000_000)
print("done", flush=True)
'''


def prepare(folder: Path, fmu: Path | None = None, unpacked: Path | None = None) -> dict:
    """Build the FMU into ``folder`` and unpack it (unless ``fmu`` and ``unpacked`` are
    given and exist), compile the C host there."""
    folder.mkdir(parents=True, exist_ok=True)
    fmu = fmu or folder / "taper-4leaf.fmu"
    unpacked = unpacked or folder / "unpacked"
    if not fmu.is_file():
        from leafspring_fmu import build_fmu
        build_fmu("taper-4leaf", fmu)
    if not unpacked.is_dir():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(unpacked)
    host = folder / "host"
    if not host.is_file():
        source = (ROOT / "docs" / "fmu.md").read_text()
        start = source.index("```c\n") + 5
        (folder / "host.c").write_text(source[start:source.index("```", start)])
        subprocess.run(["gcc", "-o", str(host), str(folder / "host.c"), "-ldl"], check=True)
    root = ET.parse(unpacked / "modelDescription.xml").getroot()
    identifier = root.find("CoSimulation").attrib["modelIdentifier"]
    vr = {v.attrib["name"]: v.attrib["valueReference"] for v in root.iter("ScalarVariable")}
    return {"fmu": fmu, "unpacked": unpacked, "host": host, "guid": root.attrib["guid"],
            "binary": unpacked / "binaries" / "linux64" / f"{identifier}.so", "vr": vr,
            "folder": folder}


def command(case: str, fmu: dict) -> tuple[list[str], dict]:
    """The command line of one run of ``case`` and its environment."""
    python_env = {k: v for k, v in os.environ.items()
                  if k not in ("PYTHONPATH", "PYTHONHOME", "LD_PRELOAD")}
    if case.startswith("fmu2slave_"):
        return [sys.executable, "-c", FMU2SLAVE, str(fmu["unpacked"]), case[len("fmu2slave_"):]], python_env
    if case == "simulate_fmu":
        return [sys.executable, "-c", SIMULATE, str(fmu["unpacked"])], python_env
    if case == "libcosim":
        return [sys.executable, "-c", LIBCOSIM, str(fmu["fmu"])], python_env
    if case == "c_host":
        return ([str(fmu["host"]), str(fmu["binary"]), (fmu["unpacked"] / "resources").as_uri(),
                 fmu["guid"], fmu["vr"]["z"], fmu["vr"]["Fz"], "0.02", "3"],
                {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/"),   # no Python variables
                 **{k: os.environ[k] for k in KERNEL_CACHE_VARIABLES if k in os.environ}})
    if case == "vehicle_demo":
        return ([sys.executable, "-m", "vehicle_demo", "--out", str(fmu["folder"] / "vehicle_demo_out")],
                python_env)
    raise ValueError(f"case = {case!r}: allowed {', '.join(CASES)}")


def run_case(case: str, fmu: dict, runs: int, timeout: float = 900) -> dict:
    """``runs`` runs of ``case``: counts of non-zero exits, the last failure's output."""
    argv, env = command(case, fmu)
    statuses, last_failure = {}, ""
    for _ in range(runs):
        run = subprocess.run(argv, env=env, cwd=fmu["folder"], text=True, timeout=timeout,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        statuses[run.returncode] = statuses.get(run.returncode, 0) + 1
        if run.returncode != 0:
            last_failure = run.stdout[-2000:]
    return {"runs": runs, "non_zero": runs - statuses.get(0, 0),
            "statuses": {str(k): v for k, v in statuses.items()}, "last_failure": last_failure}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--vehicle-runs", type=int, default=50)
    parser.add_argument("--libcosim-runs", type=int, default=None,
                        help="default --runs (libcosim unpacks the FMU into a new folder at "
                             "every run; its kernels come from the cache)")
    parser.add_argument("--folder", type=Path, default=None,
                        help="where the FMU is built and unpacked (default: a new temporary folder)")
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_exit_") as tmp:
        fmu = prepare(args.folder or Path(tmp))
        run_case("c_host", fmu, 1)           # compiles numba's kernels into the unpacked FMU
        report = {}
        for case in args.cases:
            runs = {"vehicle_demo": args.vehicle_runs, "libcosim": args.libcosim_runs}.get(case)
            report[case] = run_case(case, fmu, args.runs if runs is None else runs)
            print(json.dumps({case: report[case]}), file=sys.stderr, flush=True)
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
