"""``python -m vehicle_demo brake --speed-kmh 60 --decel-ms2 5``: the half truck braking on a
flat road, the leaf springs locating the axles (``braking.py``): wind-up angle, ``My``,
spring stresses and the axle's wind-up oscillation (tramp) per axle, CSV and PNG in
``--out``, a summary printed. ``drive`` (``commands/drive.py``) is the same for traction.
"""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from . import run_cosimulation

DEFAULT_OUT = "vehicle_demo_out"


def configure_parser(parser, mode: str = "brake"):
    rate = "decel" if mode == "brake" else "accel"
    parser.add_argument("--speed-kmh", type=float, default=60.0,
                        help="speed at the start (km/h, default 60; the flat road makes the "
                             "springs' response independent of it)")
    parser.add_argument(f"--{rate}-ms2", dest="rate", type=float, default=5.0 if mode == "brake" else 2.0,
                        help=f"steady {'deceleration' if mode == 'brake' else 'acceleration'} "
                             f"(m/s², default {5 if mode == 'brake' else 2}), ramped in over 0.5 s")
    parser.add_argument("--duration-s", type=float, default=3.0, help="simulated time (s, default 3)")
    parser.add_argument("--dt-ms", type=float, default=0.25,
                        help="communication step (ms, default 0.25: the axles' fore-aft modes "
                             "near 100 Hz need it)")
    parser.add_argument("--front-design", default="taper-4leaf", help="front spring design")
    parser.add_argument("--rear-design", default="taper-rear", help="rear spring design")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output directory (default ./{DEFAULT_OUT})")
    parser.add_argument("--fmu-dir", default=None, help="reuse/keep built FMUs here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(mode=mode)


def _check(args) -> list[str]:
    from ..braking import RAMP_S, RAMP_START_S
    problems = []
    if not 0 < args.speed_kmh <= 150:
        problems.append(f"--speed-kmh {args.speed_kmh:g}: allowed (0, 150] km/h")
    name = "--decel-ms2" if args.mode == "brake" else "--accel-ms2"
    if not 0 < args.rate <= 10:
        problems.append(f"{name} {args.rate:g}: allowed (0, 10] m/s²")
    if args.mode == "brake" and args.speed_kmh / 3.6 < args.rate * args.duration_s:
        problems.append(f"--duration-s {args.duration_s:g}: the truck stops before (at "
                        f"{args.speed_kmh:g} km/h and {args.rate:g} m/s²)")
    if not RAMP_START_S + RAMP_S + 1.0 <= args.duration_s <= 60:
        problems.append(f"--duration-s {args.duration_s:g}: allowed [{RAMP_START_S + RAMP_S + 1:g}, 60] s "
                        "(the ramp and a second held)")
    if not 0.05 <= args.dt_ms <= 0.25:
        problems.append(f"--dt-ms {args.dt_ms:g}: allowed [0.05, 0.25] ms (the explicit "
                        "coupling of the axles' stiff fore-aft location needs it: 0.5 ms diverges)")
    return problems


def run(args):
    from .. import braking, cosim, vehicles
    model = vehicles.half_truck(args.front_design, args.rear_design)
    with tempfile.TemporaryDirectory(prefix="vehicle_demo_fmu_") as tmp:
        designs = {a.name: a.spring_design for a in model.axles}
        paths = cosim.build_fmus(designs.values(), args.fmu_dir or tmp)
        return braking.simulate_longitudinal({n: paths[d] for n, d in designs.items()}, args.rate,
                                             args.mode, args.duration_s, args.dt_ms * 1e-3, model,
                                             progress=not args.no_progress)


def summary(result) -> dict:
    """Per axle, averaged over the last second: wind-up angle (deg, ISO pitch), My (N·m),
    Fx (N), the largest stress (MPa), the moment balance, the wind-up oscillation."""
    from .. import braking
    v = result.vehicle
    last = v["time_s"] >= v["time_s"][-1] - 1.0
    balance = braking.axle_balance(result)
    out = {"mode": result.mode, "rate_m_s2": result.a_target, "axles": {}}
    for name, s in result.springs.items():
        out["axles"][name] = dict(
            windup_deg=float(v[f"windup_{name}_deg"][last].mean()),
            My_Nm=float(s["My"][last].mean()), Fx_N=float(s["Fx"][last].mean()),
            stress_max_MPa=float(s["stress.max"].max() / 1e6),
            stress_max_start_MPa=float(s["stress.max"][0] / 1e6),
            ground_force_N=float(v[f"ground_fx_{name}_N"][last].mean()),
            **balance[name], tramp=braking.tramp(result, name))
    return out


def figure(result, path: Path) -> Path:
    from leafspring_fmu.figures import new_figure, save_figure
    v = result.vehicle
    t = v["time_s"]
    fig = new_figure(9, 10, layout="tight")
    axs = fig.subplots(4, 1, sharex=True)
    axs[0].plot(t, v["deceleration_m_s2"], color="k", lw=1.0)
    axs[0].set_ylabel("deceleration (m/s²)")
    for name, s in result.springs.items():
        axs[1].plot(t, v[f"windup_{name}_deg"], lw=0.9, label=name)
        axs[2].plot(t, s["My"] / 1e3, lw=0.9, label=f"{name} My")
        axs[2].plot(t, v[f"brake_moment_{name}_Nm"] / 1e3 / 2, lw=0.7, ls="--",
                    label=f"{name} R·F / springs")
        axs[3].plot(t, s["stress.max"] / 1e6, lw=0.9, label=name)
    axs[1].set_ylabel("wind-up θ (deg,\n+ = front of seat down)")
    axs[2].set_ylabel("moment per spring (kN·m)")
    axs[3].set_ylabel("max stress (MPa)")
    axs[3].set_xlabel("time (s)")
    for ax in axs:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    what = "braking" if result.mode == "brake" else "traction"
    fig.suptitle(f"half truck {what} at {result.a_target:g} m/s²: axle wind-up in the leaf springs")
    return save_figure(fig, path)


def execute(args) -> int:
    problems = _check(args)
    if problems:
        print(f"{args.mode}: " + "; ".join(problems), file=sys.stderr)
        return 2
    result, failed = run_cosimulation(args.mode, run, args)
    if failed is not None:
        return failed
    out = Path(args.out)
    files = result.to_csv(out, args.mode)
    info = summary(result)
    (out / f"{args.mode}_summary.json").write_text(json.dumps(info, indent=2))
    files += [out / f"{args.mode}_summary.json", figure(result, out / f"{args.mode}_windup.png")]
    what = "deceleration" if args.mode == "brake" else "acceleration"
    print(f"half truck, {what} {args.rate:g} m/s² (ramped in over 0.5 s), flat road, "
          f"means over the last second:")
    print(f"{'axle':<7}{'wind-up deg':>12}{'My kN·m':>9}{'Fx kN':>8}{'stress MPa':>11}"
          f"{'R·F kN·m':>10}{'balance':>9}{'tramp Hz':>9}{'p-p deg':>8}")
    for name, a in info["axles"].items():
        print(f"{name:<7}{a['windup_deg']:>12.3f}{a['My_Nm'] / 1e3:>9.2f}{a['Fx_N'] / 1e3:>8.2f}"
              f"{a['stress_max_MPa']:>11.0f}{a['brake_moment_Nm'] / 1e3:>10.2f}"
              + (f"{100 * a['closure']:>8.2f}%" if a["closure"] is not None else f"{'–':>9}")
              + f"{a['tramp']['frequency_Hz']:>9.1f}"
              f"{a['tramp']['peak_to_peak_deg']:>8.3f}")
    print("written: " + ", ".join(map(str, files)))
    return 0
