"""Time-step convergence of the dynamic stress runs (docs/time_step.md).

For each case (frequency, amplitude) of ``leafspring stress taper-4leaf``: the peak von
Mises stress after the ramp-in cycle and the loop energy of the last cycle (the work done
at the seat over it, J) with uniform steps of 400·2^k steps per cycle (no sub-steps,
``StepControl.off()``), with the default sub-stepping at 400 steps per cycle (the
command's default), and sampled every 1 ms as an FMU master steps it (without sub-steps, and with the FMU's
default sub-stepping: no part of a step longer than ``FMU_LONGEST_TRIAL`` tried whole;
the samples linear between them, as a master that knows the next sample would give
``vz``);
the wall time and mean sub-steps of each. Writes docs/time_step.csv and
docs/time_step.png and prints the rows as JSON. ``--fmu-only`` runs the FMU-sampled
rows only, for every ``--longest-trial-ms`` given, and prints them with the peak of the FMU
driven by a master that gives the excitation's z and vz at every communication point
(``rig.cosimulated_stress``; no files).
``--ensemble`` measures how well the 5 Hz ±3 mm peak is defined: ``rig.dynamic_stress``
for the amplitudes 3 mm·(1 + k·10⁻⁴), k = −2 … 2, converged (uniform 6400 and 12 800
steps per cycle), as the FMU steps it at 1 ms (with z and vz from the master; on the
1 ms samples with its default, and with 1 ms trials) and as the stress command does (400
steps per cycle); each set's peaks, mean and standard
deviation, and each mean against the converged one with the standard error of the
difference (no files).

    python benchmarks/bench_time_step.py [--levels 7] [--out docs] [--figure-only]
    python benchmarks/bench_time_step.py --fmu-only [--longest-trial-ms 0.5,1000]
    python benchmarks/bench_time_step.py --ensemble
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from leafspring_fmu import LeafSpring, rig
from leafspring_fmu.substeps import FMU_LONGEST_TRIAL, StepControl

CASES = [(1.0, 3e-3), (1.0, 9e-3), (3.0, 5e-3), (5.0, 3e-3), (5.0, 9e-3)]
PRELOAD, CYCLES, SPC = 50.03e-3, 3, 400
FMU_STEP = 1e-3


def fmu_samples(frequency, amplitude, dt=FMU_STEP):
    """``rig.sine_excitation``'s motion sampled every dt (s), as an FMU master steps it."""
    t = np.arange(0.0, (CYCLES + 0.25) / frequency + 1e-12, dt)
    return t, rig.sine_excitation_velocity(PRELOAD, amplitude, frequency, t)[0]


def measure(spring, frequency, amplitude, t, z) -> dict:
    """Peak stress (MPa, after the first cycle), loop energy of the last cycle (J), mean
    sub-steps per step and wall time (s) of the run of z(t) after the preload."""
    spring.reset()
    spring.quasi_static([0.0, PRELOAD], increment=2e-3)
    start = time.perf_counter()
    r = spring.dynamic(t, z)
    wall = time.perf_counter() - start
    settled = r.t >= 1.0 / frequency
    last = int(np.argmin(np.abs(r.t - (r.t[-1] - 1.0 / frequency))))
    return {"peak_MPa": float(r.stress_max[settled].max()) / 1e6,
            "loop_energy_J": float(r.energy_input[-1] - r.energy_input[last]),
            "substeps_mean": float(np.mean(r.substeps[1:])), "wall_s": wall,
            "steps": len(t) - 1}


def peak_MPa(spring, frequency, amplitude, steps_per_cycle) -> float:
    """``rig.dynamic_stress``'s peak at ``steps_per_cycle``, or (None) the FMU's at 1 ms
    for a master that gives z and vz at every communication point
    (``rig.cosimulated_stress``)."""
    if steps_per_cycle is None:
        return rig.cosimulated_stress(spring, PRELOAD, frequency, amplitude, CYCLES, FMU_STEP) / 1e6
    return rig.dynamic_stress(spring, PRELOAD, frequency, amplitude, CYCLES,
                              steps_per_cycle).max_von_mises / 1e6


def ensemble(frequency=5.0, amplitude=3e-3) -> dict:
    """The ``--ensemble`` measurement (see the module docstring)."""
    uniform, default, fmu = (LeafSpring("taper-4leaf", step_control=StepControl.off()),
                             LeafSpring("taper-4leaf"),
                             LeafSpring("taper-4leaf", step_control=StepControl.fmu()))
    springs = {
        "converged 6400": (uniform, 6400),
        "converged 12800": (uniform, 12800),
        "fmu 1 ms, z and vz from the master": (fmu, None),
        "fmu 1 ms": (fmu, round(1.0 / (frequency * FMU_STEP))),
        "fmu 1 ms, 1 ms trials": (default, round(1.0 / (frequency * FMU_STEP))),
        "stress command": (default, SPC),
    }
    sets = {}
    for name, (spring, spc) in springs.items():
        peaks = np.array([peak_MPa(spring, frequency, amplitude * (1.0 + k * 1e-4), spc)
                          for k in (-2, -1, 0, 1, 2)])
        sets[name] = peaks
        print(json.dumps({"set": name, "steps_per_cycle": spc,
                          "peaks_MPa": [round(float(x), 2) for x in peaks]}), flush=True)
    ref = sets["converged 12800"]
    summary = {}
    for name, peaks in sets.items():
        se = np.sqrt((peaks.var(ddof=1) + ref.var(ddof=1)) / len(peaks)) / ref.mean()
        summary[name] = {"mean_MPa": round(float(peaks.mean()), 2),
                         "std_percent": round(float(100 * peaks.std(ddof=1) / peaks.mean()), 2),
                         "range_percent": round(float(100 * np.ptp(peaks) / peaks.mean()), 2),
                         "mean_vs_converged_percent": round(float(100 * (peaks.mean() / ref.mean() - 1)), 2),
                         "standard_error_percent": round(float(100 * se), 2)}
    return {"frequency_Hz": frequency, "amplitude_mm": amplitude * 1e3,
            "amplitude_steps": "k * 1e-4, k = -2..2", "sets": summary}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=7, help="uniform refinements 400·2^k, k < levels")
    parser.add_argument("--out", type=Path, default=Path("docs"))
    parser.add_argument("--figure-only", action="store_true",
                        help="redraw the figure from the CSV in --out, run nothing")
    parser.add_argument("--fmu-only", action="store_true",
                        help="only the FMU-sampled sub-stepped runs, printed (no files)")
    parser.add_argument("--longest-trial-ms", default=f"{FMU_LONGEST_TRIAL * 1e3:g}",
                        help="with --fmu-only: comma-separated longest trials (ms)")
    parser.add_argument("--ensemble", action="store_true",
                        help="how well the 5 Hz +-3 mm peak is defined (printed, no files)")
    args = parser.parse_args(argv)
    if args.ensemble:
        print(json.dumps(ensemble(), indent=1))
        return 0
    if args.fmu_only:
        for trial_ms in map(float, args.longest_trial_ms.split(",")):
            spring = LeafSpring("taper-4leaf",
                                step_control=StepControl(longest_trial=trial_ms * 1e-3))
            for f, a in CASES:
                t, z = fmu_samples(f, a)
                print(json.dumps({"frequency_Hz": f, "amplitude_mm": a * 1e3,
                                  "run": "fmu 1 ms sub-stepped", "longest_trial_ms": trial_ms,
                                  **measure(spring, f, a, t, z)}), flush=True)
                start = time.perf_counter()
                peak = peak_MPa(spring, f, a, None)
                print(json.dumps({"frequency_Hz": f, "amplitude_mm": a * 1e3,
                                  "run": "fmu 1 ms, z and vz from the master",
                                  "longest_trial_ms": trial_ms, "peak_MPa": peak,
                                  "wall_s": time.perf_counter() - start}), flush=True)
        return 0
    if args.figure_only:
        figure(read_rows(args.out / "time_step.csv"), args.out / "time_step.png")
        return 0
    uniform = LeafSpring("taper-4leaf", step_control=StepControl.off())
    adaptive = LeafSpring("taper-4leaf")
    fmu = LeafSpring("taper-4leaf", step_control=StepControl.fmu())
    rows = []
    for f, a in CASES:
        for k in range(args.levels):
            spc = SPC * 2 ** k
            t, z = rig.sine_excitation(PRELOAD, a, f, CYCLES, spc)
            try:
                m = measure(uniform, f, a, t, z)
            except Exception as exc:                       # noqa: BLE001 (reported)
                m = {"peak_MPa": float("nan"), "loop_energy_J": float("nan"),
                     "substeps_mean": 1.0, "wall_s": float("nan"), "steps": len(t) - 1,
                     "failure": str(exc)[:120]}
            rows.append({"frequency_Hz": f, "amplitude_mm": a * 1e3, "run": "uniform",
                         "step_s": 1.0 / (f * spc), **m})
        t, z = rig.sine_excitation(PRELOAD, a, f, CYCLES, SPC)
        rows.append({"frequency_Hz": f, "amplitude_mm": a * 1e3, "run": "sub-stepped",
                     "step_s": 1.0 / (f * SPC), **measure(adaptive, f, a, t, z)})
        t, z = fmu_samples(f, a)
        rows.append({"frequency_Hz": f, "amplitude_mm": a * 1e3, "run": "fmu 1 ms",
                     "step_s": FMU_STEP, **measure(uniform, f, a, t, z)})
        rows.append({"frequency_Hz": f, "amplitude_mm": a * 1e3, "run": "fmu 1 ms sub-stepped",
                     "step_s": FMU_STEP, **measure(fmu, f, a, t, z)})
        print(json.dumps(rows[-args.levels - 3:]), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    keys = ["frequency_Hz", "amplitude_mm", "run", "step_s", "peak_MPa", "loop_energy_J",
            "substeps_mean", "steps", "wall_s"]
    with open(args.out / "time_step.csv", "w", encoding="utf-8") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join(str(r[k]) if isinstance(r[k], str) else f"{r[k]:.7g}" for k in keys) + "\n")
    figure(rows, args.out / "time_step.png")
    return 0


def read_rows(path) -> list:
    """The rows of a time_step.csv (numbers as floats)."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    keys = lines[0].split(",")
    return [{k: (v if k == "run" else float(v)) for k, v in zip(keys, line.split(","))}
            for line in lines[1:]]


def figure(rows, path) -> None:
    """Peak stress and loop energy against the step size, one line per case; the
    sub-stepped and FMU runs as markers at their nominal step."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6))
    markers = {"sub-stepped": "*", "fmu 1 ms": "x", "fmu 1 ms sub-stepped": "P"}
    for i, (f, a) in enumerate(CASES):
        color = f"C{i}"
        label = f"{f:g} Hz ±{a * 1e3:g} mm"
        case = [r for r in rows if r["frequency_Hz"] == f and r["amplitude_mm"] == a * 1e3]
        uni = [r for r in case if r["run"] == "uniform"]
        for ax, key in zip(axes, ("peak_MPa", "loop_energy_J")):
            ax.semilogx([r["step_s"] for r in uni], [r[key] for r in uni], "o-", color=color,
                        label=label + " uniform")
            for r in case:
                if r["run"] in markers:
                    ax.semilogx(r["step_s"], r[key], markers[r["run"]], color=color, ms=10,
                                mfc="none" if r["run"] == "fmu 1 ms" else color)
    axes[0].set_ylabel("peak von Mises stress after the first cycle (MPa)")
    axes[1].set_ylabel("loop energy of the last cycle (J)")
    for ax in axes:
        ax.set_xlabel("step size (s)")
        ax.invert_xaxis()
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=8,
               title="lines: uniform steps; * sub-stepped at 400 steps/cycle; x FMU at 1 ms; "
                     "+ FMU at 1 ms sub-stepped", title_fontsize=8)
    fig.suptitle("taper-4leaf about 50.03 mm: convergence with the time step")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
