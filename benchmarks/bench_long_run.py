"""One FMU instance over a long run: resident memory and step time per simulated minute;
prints JSON.

    python benchmarks/bench_long_run.py [--design taper-4leaf] [--minutes 60]

The FMU2Slave loop at 1 ms, called as a C master calls it (buffers made once), every Real
output read at every step; the seat moves ±5 mm about 50.03 mm as a sum of 1.3, 3.1 and
7.7 Hz (a ride-like signal that never repeats exactly within the run). Issue 12's target
for 60 minutes (3.6 million steps): resident memory at the end within 5 % of that after
the first minute, and the step time not growing.
"""
from __future__ import annotations

import argparse
import json
import math
import resource
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2True, fmi2ValueReference
from tqdm import tqdm

from leafspring_fmu import build_fmu

H = 1e-3
Z0 = 0.05003
STEPS_PER_MINUTE = 60_000


def seat(t: float) -> float:
    """Seat deflection (m) at time t (s)."""
    return Z0 + 5e-3 / 3 * (math.sin(2 * math.pi * 1.3 * t) + math.sin(2 * math.pi * 3.1 * t + 1.0)
                            + math.sin(2 * math.pi * 7.7 * t + 2.0))


def resident_mb() -> float:
    """Resident set size of this process now (MB), from /proc (Linux)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default="taper-4leaf")
    parser.add_argument("--minutes", type=int, default=60, help="simulated minutes")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_long_") as tmp:
        path = build_fmu(args.design, Path(tmp) / "long.fmu")
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        outputs = [v.valueReference for v in md.modelVariables
                   if v.causality == "output" and v.type == "Real"]
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=str(Path(tmp) / "x")),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="long")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr["z"]], [seat(0.0)])
        fmu.exitInitializationMode()
        vr_in = (fmi2ValueReference * 2)(vr["z"], vr["vz"])
        value_in = (fmi2Real * 2)(0.0, 0.0)
        vr_out = (fmi2ValueReference * len(outputs))(*outputs)
        value_out = (fmi2Real * len(outputs))()
        minutes = []
        k = 0
        for minute in tqdm(range(args.minutes), unit="simulated min"):
            start = time.perf_counter()
            for _ in range(STEPS_PER_MINUTE):
                t = k * H
                value_in[0] = seat(t)
                value_in[1] = (seat(t + H) - value_in[0]) / H
                fmu.fmi2SetReal(fmu.component, vr_in, 2, value_in)
                status = fmu.fmi2DoStep(fmu.component, t, H, fmi2True)
                if status != 0:
                    raise RuntimeError(f"doStep at t = {t:.3f} s answered status {status}")
                fmu.fmi2GetReal(fmu.component, vr_out, len(outputs), value_out)
                k += 1
            minutes.append(dict(minute=minute + 1,
                                step_us=(time.perf_counter() - start) / STEPS_PER_MINUTE * 1e6,
                                resident_mb=resident_mb()))
        fmu.terminate()
        fmu.freeInstance()
    first, last = minutes[0], minutes[-1]
    fastest_early = min(m["step_us"] for m in minutes[:max(1, len(minutes) // 6)])
    fastest_late = min(m["step_us"] for m in minutes[-max(1, len(minutes) // 6):])
    result = {
        "design": args.design, "steps": k, "simulated_s": k * H,
        "resident_mb_after_first_minute": first["resident_mb"], "resident_mb_at_end": last["resident_mb"],
        "resident_growth_percent": 100 * (last["resident_mb"] / first["resident_mb"] - 1),
        "fastest_minute_step_us_first_sixth": fastest_early, "fastest_minute_step_us_last_sixth": fastest_late,
        "per_minute": minutes,
    }
    result["target_resident_within_5_percent"] = abs(result["resident_growth_percent"]) <= 5.0
    result["target_step_time_not_growing"] = fastest_late <= 1.1 * fastest_early
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
