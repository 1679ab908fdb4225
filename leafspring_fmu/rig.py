"""Rig tests of a leaf spring: the source paper's experiments as functions, and the
hysteresis metrics of a load–deflection loop (paper Fig. 2).

Metrics are pure functions of one closed cycle of deflection ``z`` (m, + = compression)
and force ``F`` (N), arrays of shape ``(n,)``:

- B, E: the loop's extreme points (largest and smallest deflection);
- dynamic (diagonal) rate: slope of the line B–E (N/m);
- loop area: ∮F dz, the energy dissipated per cycle (J), > 0 when the loading branch
  lies above the unloading branch;
- equivalent damping ratio: ζ = W / (4π·½·k_dyn·a²) with a = (z_B − z_E)/2 (–);
- static rate: slope of the loop's midline (mean of loading and unloading branch) fitted
  over the central ``fraction`` of the stroke (N/m): the rate without friction.

The same metrics of a wind-up loop (``windup_loop``) take the seat rotation θ (rad) for z
and the wind-up moment (N·m) for F: rates in N·m/rad, the loop area in J.

Everything here is SI; the commands convert to mm, N, MPa for files and reports.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import durability, export
from .outputs import STRESS_MAX

MM = 1e-3
MPA = 1e6

# The paper's experiments and anchor numbers (Moon et al., §3 and §4).
PAPER_STROKE = 132e-3                         # m, test from the unloaded state (Fig. 7)
PAPER_STROKE_SPEED = 1.5e-3                   # m/s, "1~2 mm/sec"
PAPER_PRELOAD = 50.03e-3                      # m, loaded state of Fig. 8
PAPER_PRELOAD_FORCE = 29_233.6                # N, load at PAPER_PRELOAD
PAPER_AMPLITUDES = (3e-3, 5e-3, 9e-3, 20e-3, 30e-3)      # m, Fig. 8
PAPER_FREQUENCIES = (1.0, 3.0, 5.0)                      # Hz, Figs. 9-10
PAPER_STRESS_AMPLITUDES = (3e-3, 5e-3, 9e-3)             # m, Figs. 9-10


# --------------------------------------------------------------------------- metrics

def _as_loop(z, F) -> tuple[np.ndarray, np.ndarray]:
    z = np.asarray(z, dtype=float)
    F = np.asarray(F, dtype=float)
    if z.ndim != 1 or F.shape != z.shape:
        raise ValueError(f"loop arrays must be 1-D of equal length, got z {z.shape} and F {F.shape}")
    if z.size < 4:
        raise ValueError(f"a loop needs at least 4 samples, got {z.size}")
    for name, a in (("z", z), ("F", F)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"loop {name}[{bad[0]}] = {float(a[bad[0]])!r}: must be finite")
    if np.ptp(z) <= 0.0:
        raise ValueError(f"loop deflection range = {float(np.ptp(z))!r} m: must be > 0")
    return z, F


def extreme_points(z, F) -> tuple[int, int]:
    """Indices of B (largest deflection; highest force there) and E (smallest
    deflection; lowest force there) of one cycle."""
    z, F = _as_loop(z, F)
    tol = 1e-9 * np.ptp(z)
    top = np.flatnonzero(z >= z.max() - tol)
    bottom = np.flatnonzero(z <= z.min() + tol)
    return int(top[np.argmax(F[top])]), int(bottom[np.argmin(F[bottom])])


def dynamic_rate(z, F) -> float:
    """Diagonal spring rate through B and E (N/m), paper Fig. 2."""
    z, F = _as_loop(z, F)
    b, e = extreme_points(z, F)
    return float((F[b] - F[e]) / (z[b] - z[e]))


def loop_area(z, F) -> float:
    """Energy per cycle ∮F dz (J) of the closed polygon through the samples."""
    z, F = _as_loop(z, F)
    z_next, F_next = np.roll(z, -1), np.roll(F, -1)
    return float(np.sum(0.5 * (F + F_next) * (z_next - z)))


def equivalent_damping_ratio(z, F) -> float:
    """ζ = W / (2π·k_dyn·a²): the viscous damping ratio dissipating the same energy W
    per cycle at the amplitude a = (z_B − z_E)/2 and the dynamic rate k_dyn (–)."""
    z, F = _as_loop(z, F)
    b, e = extreme_points(z, F)
    a = 0.5 * (z[b] - z[e])
    k = dynamic_rate(z, F)
    if k <= 0.0:
        raise ValueError(f"dynamic rate = {k!r} N/m: must be > 0 for a damping ratio")
    return float(loop_area(z, F) / (2.0 * np.pi * k * a * a))


def _branches(z, F):
    """Loading (E→B) and unloading (B→E) branches of one cycle, each sorted by z."""
    b, e = extreme_points(z, F)
    z_r, F_r = np.roll(z, -e), np.roll(F, -e)          # start at E
    b_r = (b - e) % z.size
    load = (z_r[:b_r + 1], F_r[:b_r + 1])
    unload = (np.append(z_r[b_r:], z_r[0]), np.append(F_r[b_r:], F_r[0]))
    out = []
    for name, (zz, ff) in (("loading", load), ("unloading", unload)):
        if zz.size < 2:
            raise ValueError(f"{name} branch has {zz.size} sample(s): need at least 2")
        order = np.argsort(zz, kind="stable")
        out.append((zz[order], ff[order]))
    return out


def static_rate(z, F, fraction: float = 0.5) -> float:
    """Slope (N/m) of the loop's midline, the mean of loading and unloading force at
    equal deflection, least-squares fitted over the central ``fraction`` of the stroke."""
    z, F = _as_loop(z, F)
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction = {fraction!r}: allowed range (0, 1]")
    (zl, fl), (zu, fu) = _branches(z, F)
    centre, half = 0.5 * (z.max() + z.min()), 0.5 * fraction * np.ptp(z)
    grid = np.linspace(centre - half, centre + half, 101)
    mid = 0.5 * (np.interp(grid, zl, fl) + np.interp(grid, zu, fu))
    return float(np.polyfit(grid, mid, 1)[0])


@dataclass(frozen=True)
class LoopMetrics:
    """Hysteresis metrics of one cycle (SI)."""
    amplitude: float        # m, (z_B - z_E) / 2
    mean_deflection: float  # m, (z_B + z_E) / 2
    dynamic_rate: float     # N/m
    static_rate: float      # N/m
    loop_area: float        # J per cycle
    damping_ratio: float    # -
    z_B: float              # m
    F_B: float              # N
    z_E: float              # m
    F_E: float              # N


def loop_metrics(z, F, fraction: float = 0.5) -> LoopMetrics:
    """All metrics of one closed cycle ``z`` (m), ``F`` (N), shape (n,)."""
    z, F = _as_loop(z, F)
    b, e = extreme_points(z, F)
    return LoopMetrics(
        amplitude=float(0.5 * (z[b] - z[e])), mean_deflection=float(0.5 * (z[b] + z[e])),
        dynamic_rate=dynamic_rate(z, F), static_rate=static_rate(z, F, fraction),
        loop_area=loop_area(z, F), damping_ratio=equivalent_damping_ratio(z, F),
        z_B=float(z[b]), F_B=float(F[b]), z_E=float(z[e]), F_E=float(F[e]))


def last_cycle(z) -> slice:
    """Slice of the last full cycle of a record ``z`` (n,): its last three reversals
    (e.g. trough → crest → trough)."""
    r = durability.reversals(z)
    if r.size < 3:
        raise ValueError(f"record has {r.size - 1} half cycle(s): a full cycle needs 2")
    return slice(int(r[-3]), int(r[-1]) + 1)


# --------------------------------------------------------------------------- experiments

def _check_positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not value > 0.0 or not np.isfinite(value):
        raise ValueError(f"{name} = {value!r} {unit}: must be > 0")
    return value


def unloaded_stroke(spring, stroke: float = PAPER_STROKE, increment: float = 0.5e-3):
    """Fig. 7: from the free shape to ``stroke`` (m) and back, quasi-static; ``Result``."""
    _check_positive("stroke", stroke, "m")
    spring.reset()
    return spring.quasi_static([0.0, stroke, 0.0], increment=_check_positive("increment", increment, "m"))


def loop_path(preload: float, amplitude: float, cycles: int = 1) -> list[float]:
    """Deflection path (m) of a loaded loop: preload → +a → −a, then ``cycles`` full
    cycles −a → +a → −a (the first half cycle settles the friction history)."""
    _check_positive("amplitude", amplitude, "m")
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles = {cycles!r}: must be an integer >= 1")
    if amplitude > preload:
        raise ValueError(f"amplitude = {amplitude!r} m: allowed range (0, preload = {preload!r} m]")
    return [preload, preload + amplitude, preload - amplitude] + \
        [preload + amplitude, preload - amplitude] * int(cycles)


def loaded_loop(spring, preload: float, amplitude: float, increment: float, cycles: int = 1):
    """Fig. 8: from the free shape to ``preload`` (m), then loops of ±``amplitude`` (m),
    quasi-static. Returns (``Result`` of the loops, ``LoopMetrics`` of the last cycle)."""
    path = loop_path(preload, amplitude, cycles)
    increment = _check_positive("increment", increment, "m")
    spring.reset()
    spring.quasi_static([0.0, preload], increment=increment)
    result = spring.quasi_static(path, increment=increment)
    cycle = last_cycle(result.z)
    return result, loop_metrics(result.z[cycle], result.Fz[cycle])


def _check_sine(amplitude: float, frequency: float, cycles: int) -> None:
    _check_positive("amplitude", amplitude, "m")
    _check_positive("frequency", frequency, "Hz")
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles = {cycles!r}: must be an integer >= 1")


def sine_excitation(preload: float, amplitude: float, frequency: float, cycles: int,
                    steps_per_cycle: int) -> tuple[np.ndarray, np.ndarray]:
    """Times t (s) and deflection z (m), shape (n,): preload + a·w(t)·sin(2πft), with a
    raised-cosine envelope w over the first cycle (no velocity jump at t = 0), ending at
    the crest of the last cycle (cycles + ¼ periods in all)."""
    _check_sine(amplitude, frequency, cycles)
    if int(steps_per_cycle) != steps_per_cycle or steps_per_cycle < 8:
        raise ValueError(f"steps_per_cycle = {steps_per_cycle!r}: must be an integer >= 8")
    n = int(steps_per_cycle) * int(cycles) + int(steps_per_cycle) // 4
    t = np.arange(n + 1) / (frequency * steps_per_cycle)
    phase = frequency * t                                  # cycles elapsed
    envelope = np.where(phase < 1.0, 0.5 * (1.0 - np.cos(np.pi * phase)), 1.0)
    return t, preload + amplitude * envelope * np.sin(2.0 * np.pi * phase)


def sine_excitation_velocity(preload: float, amplitude: float, frequency: float,
                             t) -> tuple[np.ndarray, np.ndarray]:
    """``sine_excitation``'s deflection (m) and velocity (m/s) at the times t (s), arrays of
    t's shape (closed form, the envelope's rate included)."""
    phase = frequency * np.asarray(t, float)
    ramp = phase < 1.0
    w = np.where(ramp, 0.5 * (1.0 - np.cos(np.pi * phase)), 1.0)            # envelope
    dw = np.where(ramp, 0.5 * np.pi * np.sin(np.pi * phase), 0.0)           # per unit phase
    s, c = np.sin(2.0 * np.pi * phase), np.cos(2.0 * np.pi * phase)
    return (preload + amplitude * w * s,
            amplitude * frequency * (dw * s + 2.0 * np.pi * w * c))


def cosimulated_stress(spring, preload: float, frequency: float, amplitude: float,
                       cycles: int = 3, step: float = 1e-3) -> float:
    """The peak von Mises stress (Pa, after the first cycle) of ``dynamic_stress``'s run as
    the FMU computes it for a master at the communication step ``step`` (s) that gives, at
    every communication point, the excitation's deflection and velocity (the FMU's ``z``
    and ``vz``): initialised at the preload (``LeafSpring.preload``, the FMU's
    initialization), each step goes to z + ż·h (the FMU's ``do_step``: ``advance``)."""
    _check_sine(amplitude, frequency, cycles)
    spring.reset()
    spring.preload(preload)
    n = int(round((cycles + 0.25) / (frequency * _check_positive("step", step, "s"))))
    t = np.arange(n + 1) * step                          # to the crest of the last cycle
    z, v = sine_excitation_velocity(preload, amplitude, frequency, t)
    peak, settled = 0.0, t >= 1.0 / frequency
    for k in range(n):
        spring.advance(step, z[k] + v[k] * step)
        if settled[k + 1]:
            peak = max(peak, float(spring.state.outputs[STRESS_MAX]))
    return peak


@dataclass(frozen=True)
class StressCase:
    """Peak of one dynamic stress run (SI); ``result.field`` is the stress field at the
    last sample, the crest (largest compression) of the last cycle."""
    frequency: float            # Hz
    amplitude: float            # m
    max_von_mises: float        # Pa, over the record after the first (ramp-in) cycle
    leaf: int                   # 1 = main leaf
    position: float             # m, x of the maximum
    time: float                 # s, when it occurred
    result: Optional[object]    # the model's Result of the run


def dynamic_stress(spring, preload: float, frequency: float, amplitude: float,
                   cycles: int = 2, steps_per_cycle: int = 100,
                   increment: float = 2e-3) -> StressCase:
    """Figs. 9-10: preload quasi-statically, then sine excitation ±``amplitude`` (m) at
    ``frequency`` (Hz) with inertia; the peak von Mises stress after the first cycle."""
    spring.reset()
    spring.quasi_static([0.0, preload], increment=_check_positive("increment", increment, "m"))
    t, z = sine_excitation(preload, amplitude, frequency, cycles, steps_per_cycle)
    result = spring.dynamic(t, z)
    settled = np.flatnonzero(result.t >= 1.0 / frequency)
    k = int(settled[np.argmax(result.stress_max[settled])])
    return StressCase(frequency=float(frequency), amplitude=float(amplitude),
                      max_von_mises=float(result.stress_max[k]),
                      leaf=int(result.stress_max_leaf[k]),
                      position=float(result.stress_max_position[k]),
                      time=float(result.t[k]), result=result)


def frictionless(spring) -> None:
    """Switch off interleaf and shackle friction of ``spring`` (in place)."""
    spring.set_parameters(interleaf_static=0.0, interleaf_dynamic=0.0,
                          shackle_static=0.0, shackle_dynamic=0.0)


def windup_path(amplitude: float, cycles: int = 1) -> list[float]:
    """Seat rotation path (rad) of a wind-up loop: 0 → +a → −a, then ``cycles`` full
    cycles −a → +a → −a (the first half cycle settles the friction history)."""
    _check_positive("wind-up amplitude", amplitude, "rad")
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles = {cycles!r}: must be an integer >= 1")
    return [amplitude, -amplitude] + [amplitude, -amplitude] * int(cycles)


def windup_moment(result) -> np.ndarray:
    """The wind-up moment (N·m, (n,)) of a ``Result`` in the ISO 8855 pitch sign of θ: the
    moment the seat applies to the spring about the lateral axis, −My (My is
    counter-clockwise in x–z), so that it rises with θ."""
    return -np.asarray(result.My)


def windup_loop(spring, preload: float, amplitude: float, increment: float = 0.5e-3,
                theta_increment: Optional[float] = None, cycles: int = 1):
    """Wind-up (brake or drive torque) at the rig: from the free shape to ``preload`` (m),
    then the seat turned quasi-statically by ±``amplitude`` (rad, ISO pitch) at that
    deflection. Returns (``Result`` of the rotation path, ``LoopMetrics`` of its last cycle
    with θ for z and the wind-up moment ``windup_moment`` for F: the diagonal rate in
    N·m/rad, the loop area in J)."""
    path = windup_path(amplitude, cycles)
    theta_increment = amplitude / 24 if theta_increment is None else theta_increment
    spring.reset()
    spring.quasi_static([0.0, preload], increment=_check_positive("increment", increment, "m"))
    result = spring.quasi_static([preload] * len(path), theta=path,
                                 theta_increment=_check_positive("theta_increment",
                                                                 theta_increment, "rad"))
    cycle = last_cycle(result.theta)
    return result, loop_metrics(result.theta[cycle], windup_moment(result)[cycle])


# --------------------------------------------------------------------------- records

def record_columns(result) -> dict[str, np.ndarray]:
    """A ``Result`` as report columns in mm, N, MPa, J, s (unit in every name), (n,)."""
    return {
        "deflection_mm": np.asarray(result.z) / MM,
        "force_N": np.asarray(result.Fz),
        "stress_max_MPa": np.asarray(result.stress_max) / MPA,
        "stress_max_leaf": np.asarray(result.stress_max_leaf, dtype=int),
        "stress_max_position_mm": np.asarray(result.stress_max_position) / MM,
        "force_x_N": np.asarray(result.Fx),
        "shackle_travel_mm": np.asarray(result.shackle_travel) / MM,
        "energy_dissipated_J": np.asarray(result.energy_dissipated),
        "time_s": np.asarray(result.t),
    }


def windup_columns(result) -> dict[str, np.ndarray]:
    """A wind-up ``Result`` as report columns (deg, N·m, mm, N, MPa, J, s), (n,)."""
    return {
        "theta_deg": np.degrees(result.theta),
        "windup_moment_N_m": windup_moment(result),
        "deflection_mm": np.asarray(result.z) / MM,
        "force_N": np.asarray(result.Fz),
        "front_eye_Fz_N": np.asarray(result.front_eye_Fz),
        "rear_eye_Fz_N": np.asarray(result.rear_eye_Fz),
        "front_eye_Fx_N": np.asarray(result.front_eye_Fx),
        "shackle_travel_mm": np.asarray(result.shackle_travel) / MM,
        "stress_max_MPa": np.asarray(result.stress_max) / MPA,
        "stress_max_position_mm": np.asarray(result.stress_max_position) / MM,
        "energy_dissipated_J": np.asarray(result.energy_dissipated),
        "time_s": np.asarray(result.t),
    }


def write_csv(path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns to ``path`` with their names as the header."""
    names = list(columns)
    n = {len(np.atleast_1d(columns[k])) for k in names}
    if len(n) != 1:
        raise ValueError(f"columns of unequal length {sorted(n)}: {names}")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(names) + "\n")
        for row in zip(*(np.atleast_1d(columns[k]) for k in names)):
            fh.write(",".join(_fmt(v) for v in row) + "\n")


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v) + 0.0:.7g}"          # + 0.0: no "-0"


# --------------------------------------------------------------------------- the paper

@dataclass(frozen=True)
class PaperSettings:
    """Resolution of the paper run (SI). ``full()`` is the benchmark, ``coarse()`` the
    test suite's quick check of the same experiments."""
    stroke_increment: float = 0.5e-3      # m, Fig. 7
    loop_increment: float = 0.5e-3        # m, Fig. 8, upper bound
    steps_per_leg: int = 24               # at least this many increments per 2a leg
    loop_cycles: int = 1                  # full cycles after the settling half cycle
    dynamic_cycles: int = 3               # Figs. 9-10, cycles incl. the ramp-in cycle
    steps_per_cycle: int = 400
    elements_per_half_leaf: Optional[int] = None     # None: the design's mesh
    amplitudes: tuple = PAPER_AMPLITUDES
    frequencies: tuple = PAPER_FREQUENCIES
    stress_amplitudes: tuple = PAPER_STRESS_AMPLITUDES
    friction_amplitudes: tuple = PAPER_AMPLITUDES    # friction off / velocity-regularised
    rig_speed: float = PAPER_STROKE_SPEED            # m/s, rate of every quasi-static path
    vr_speeds: tuple = (0.1 * PAPER_STROKE_SPEED, PAPER_STROKE_SPEED, 10 * PAPER_STROKE_SPEED)

    @classmethod
    def full(cls) -> "PaperSettings":
        return cls()

    @classmethod
    def coarse(cls) -> "PaperSettings":
        return cls(stroke_increment=4e-3, loop_increment=3e-3, steps_per_leg=6,
                   dynamic_cycles=2, steps_per_cycle=100, elements_per_half_leaf=6,
                   friction_amplitudes=(9e-3, 30e-3))

    def loop_increment_for(self, amplitude: float) -> float:
        """Increment (m) of a ±``amplitude`` loop."""
        return min(self.loop_increment, 2.0 * amplitude / self.steps_per_leg)


def beside_clamp(design, leaf: int, x: float, fraction: float = 0.25) -> bool:
    """True if x (m) on ``leaf`` (1 = main) lies within the clamp or the inner
    ``fraction`` of the free length next to it (the paper: "just beside the middle")."""
    lf = design.leaves[leaf - 1]
    half_clamp = 0.5 * design.geometry.clamp_length
    free = lf.length(1 if x >= 0 else -1) - half_clamp
    return bool(abs(x) <= half_clamp + fraction * free)


def stress_trends(cases) -> dict:
    """Effects of amplitude and frequency on the peak stress of a grid of
    ``StressCase`` (Pa): mean rise from the smallest to the largest amplitude (at equal
    frequency) and from the lowest to the highest frequency (at equal amplitude), and
    whether the peak rises monotonically along every row and column."""
    amplitudes = sorted({c.amplitude for c in cases})
    frequencies = sorted({c.frequency for c in cases})
    s = np.array([[next(c.max_von_mises for c in cases if c.frequency == f and c.amplitude == a)
                   for a in amplitudes] for f in frequencies])      # (n_f, n_a)
    return {"amplitude_effect_Pa": float(np.mean(s[:, -1] - s[:, 0])),
            "frequency_effect_Pa": float(np.mean(s[-1, :] - s[0, :])),
            "rises_with_amplitude": bool(np.all(np.diff(s, axis=1) > 0)),
            "rises_with_frequency": bool(np.all(np.diff(s, axis=0) > 0))}


def write_channels(result, stem) -> list:
    """The durability channels of a rig or stress run (hot spot, per-leaf and gauge
    stresses, seat and eye forces, deflection; as ``vehicle_demo durability`` writes them)
    as ``{stem}_channels.csv`` (report units in the header) and ``{stem}.rsp`` (RPC III).
    The run must be uniformly sampled in time (rig paths with equal increments are)."""
    channels = durability.channels_from_result(result)
    stem = str(stem)
    return [export.write_channels_csv(stem + "_channels.csv", channels),
            export.write_rpc3(stem + ".rsp", channels)]
