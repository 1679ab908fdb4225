"""Durability analysis of load histories: channels, rainflow, matrices, S-N damage.

Everything is SI (Pa, N, N.m, s). Counting follows ASTM E1049-85 §5.4.4 (the
``rainflow`` package) on reversals pre-filtered with numpy; the residue is counted as
half cycles. Damage uses Basquin's law, stress amplitude ``sa = sf * (2N)**b``, with
Miner's rule and an optional mean-stress correction (Goodman uses the tensile strength).
See ``docs/durability.md`` for the definitions and where the default numbers come from.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np
import rainflow

MEAN_CORRECTIONS = ("none", "goodman", "gerber")

#: FMU / model output name -> (channel name, unit, kind); kind "stress" gets S-N damage.
_OUTPUTS = {
    "stress_max": ("hot_spot_stress", "Pa", "stress"),
    "z": ("seat_deflection", "m", "load"),
    "Fz": ("seat_Fz", "N", "load"),
    "Fx": ("seat_Fx", "N", "load"),
    "My": ("seat_My", "N.m", "load"),
    "front_eye_Fx": ("front_eye_Fx", "N", "load"),
    "front_eye_Fz": ("front_eye_Fz", "N", "load"),
    "rear_eye_Fx": ("rear_eye_Fx", "N", "load"),
    "rear_eye_Fz": ("rear_eye_Fz", "N", "load"),
}
_INDEXED = {"stress_leaf": ("leaf{}_stress", "Pa", "stress"),
            "gauge": ("gauge{}_stress", "Pa", "stress")}

#: Counted cycles, one row per cycle; indices refer to the original series.
CYCLE_DTYPE = np.dtype([("range", "f8"), ("mean", "f8"), ("count", "f8"),
                        ("i_from", "i8"), ("i_to", "i8"),
                        ("value_from", "f8"), ("value_to", "f8")])


@dataclass(frozen=True)
class Channel:
    """One sampled time history: ``values`` (n,) in ``unit`` at interval ``dt`` (s)."""
    name: str
    unit: str
    dt: float
    values: np.ndarray
    kind: str = "load"            # "stress" (S-N damage) or "load" (equivalent load only)
    description: str = ""

    @property
    def time(self) -> np.ndarray:
        """Sample times (s), shape (n,): ``t = k * dt``."""
        return np.arange(self.values.size) * self.dt


@dataclass(frozen=True)
class SNCurve:
    """Basquin S-N curve ``sa = coefficient * (2N)**exponent`` (Pa), with the tensile
    strength (Pa) for the mean-stress correction."""
    coefficient: float
    exponent: float
    tensile_strength: float

    def __post_init__(self):
        problems = []
        if not self.coefficient > 0:
            problems.append(f"S-N coefficient = {self.coefficient!r} Pa: must be > 0")
        if not -1.0 < self.exponent < 0:
            problems.append(f"S-N exponent = {self.exponent!r}: allowed range (-1, 0)")
        if not self.tensile_strength > 0:
            problems.append(f"tensile strength = {self.tensile_strength!r} Pa: must be > 0")
        if problems:
            raise ValueError("; ".join(problems))

    @classmethod
    def from_material(cls, material) -> "SNCurve":
        """From a design's ``Material`` (SI fields)."""
        return cls(material.fatigue_strength_coefficient, material.fatigue_strength_exponent,
                   material.tensile_strength)

    @property
    def slope(self) -> float:
        """Inverse slope m = -1/b of the log-log curve N ∝ sa**-m."""
        return -1.0 / self.exponent

    def amplitude(self, cycles) -> np.ndarray:
        """Fully reversed stress amplitude (Pa) that fails in ``cycles`` cycles."""
        return self.coefficient * (2.0 * np.asarray(cycles, dtype=float)) ** self.exponent

    def cycles_to_failure(self, amplitude) -> np.ndarray:
        """Cycles to failure N at fully reversed stress amplitude (Pa); inf at 0."""
        a = np.asarray(amplitude, dtype=float)
        with np.errstate(divide="ignore"):
            return 0.5 * (a / self.coefficient) ** (1.0 / self.exponent)


# --------------------------------------------------------------------------- channels

def channels_from_outputs(time, outputs: Mapping[str, np.ndarray] | np.ndarray,
                          prefix: str = "") -> list[Channel]:
    """Durability channels from a run's outputs (SI).

    ``outputs`` is a mapping or a structured array of FMU/model outputs, names with dots
    or underscores (``stress.max`` or ``stress_max``); indexed outputs either as
    ``stress.leaf[2]`` / ``gauge[1]`` fields or as 2-D arrays ``(n, n_leaves)``.
    Unknown outputs are skipped. ``prefix`` (e.g. ``"front_"``) is put before each name.
    ``time`` (s), shape (n,), must be uniformly sampled.
    """
    t = np.asarray(time, dtype=float)
    dt = sample_interval(t)
    names = outputs.dtype.names if isinstance(outputs, np.ndarray) else list(outputs)
    channels = []
    for raw in names:
        key = raw.replace(".", "_")
        values = np.asarray(outputs[raw], dtype=float)
        if values.shape[0] != t.size:
            raise ValueError(f"output {raw!r} has {values.shape[0]} samples, time has {t.size}")
        m = re.fullmatch(r"(.+)\[(\d+)\]", key)
        if key in _OUTPUTS:
            name, unit, kind = _OUTPUTS[key]
            channels.append(Channel(prefix + name, unit, dt, values, kind, raw))
        elif m and m.group(1) in _INDEXED:
            pattern, unit, kind = _INDEXED[m.group(1)]
            channels.append(Channel(prefix + pattern.format(int(m.group(2))), unit, dt,
                                    values, kind, raw))
        elif key in _INDEXED and values.ndim == 2:
            pattern, unit, kind = _INDEXED[key]
            for j in range(values.shape[1]):
                channels.append(Channel(prefix + pattern.format(j + 1), unit, dt,
                                        values[:, j], kind, f"{raw}[{j + 1}]"))
    return channels


def channels_from_result(result, prefix: str = "") -> list[Channel]:
    """Channels of a ``leafspring_fmu`` model run (a ``Result`` of ``LeafSpring.dynamic``:
    ``t``, ``z`` and the ``data`` arrays), the same channels as a vehicle run."""
    return channels_from_outputs(result.t, {"z": result.z, **result.data}, prefix)


def sample_interval(t: np.ndarray, rtol: float = 1e-6) -> float:
    """The uniform sample interval (s) of times ``t`` (n,); error if not uniform."""
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"time must be 1-D with at least 2 samples, got shape {t.shape}")
    steps = np.diff(t)
    dt = (t[-1] - t[0]) / (t.size - 1)
    worst = float(np.max(np.abs(steps - dt)))
    if not dt > 0 or worst > rtol * dt + 1e-12:
        raise ValueError(f"time is not uniformly sampled: mean step {dt:g} s, largest "
                         f"deviation {worst:g} s (allowed {rtol:g} relative)")
    return float(dt)


# --------------------------------------------------------------------------- counting

def reversals(x) -> np.ndarray:
    """Indices (m,) of the turning points of ``x`` (n,), plus its first and last sample.

    A turning point is the sample where the series leaves an extreme in the new
    direction: at a dwell (repeated samples) on a crest or a trough, the dwell's last
    sample; dwells between rising (or falling) runs are no turning points. A constant
    series has one turning point, its first sample (no range to count). Loop metrics
    and rainflow counting both use this one definition.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"series must be 1-D and non-empty, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        bad = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f"series has a non-finite value {x[bad]!r} at sample {bad}")
    dx = np.diff(x)
    moving = np.flatnonzero(dx != 0.0)                 # steps that change the value
    if moving.size == 0:
        return np.array([0])
    s = np.sign(dx[moving])
    turns = moving[1:][s[1:] != s[:-1]]                # first step of each new direction
    return np.unique(np.concatenate(([0], turns, [x.size - 1])))


def count_cycles(x) -> np.ndarray:
    """Rainflow cycles of ``x`` (n,) per ASTM E1049-85 §5.4.4, residue as half cycles.

    Returns a ``CYCLE_DTYPE`` array: range, mean, count (1 or 0.5), the sample indices
    and values of the cycle's first and second turning point.
    """
    x = np.asarray(x, dtype=float)
    idx = reversals(x)
    rows = [(rng, mean, count, idx[i1], idx[i2], x[idx[i1]], x[idx[i2]])
            for rng, mean, count, i1, i2 in rainflow.extract_cycles(x[idx])]
    return np.array(rows, dtype=CYCLE_DTYPE)


def range_counts(cycles: np.ndarray, decimals: Optional[int] = None) -> list[tuple[float, float]]:
    """Counts summed per distinct range (optionally rounded), sorted by range."""
    r = cycles["range"] if decimals is None else np.round(cycles["range"], decimals)
    ranges, inverse = np.unique(r, return_inverse=True)
    counts = np.bincount(inverse, weights=cycles["count"], minlength=ranges.size)
    return [(float(a), float(c)) for a, c in zip(ranges, counts)]


def range_mean_matrix(cycles: np.ndarray, range_edges, mean_edges) -> np.ndarray:
    """Cycle counts binned by range (rows) and mean (columns), shape
    (len(range_edges) - 1, len(mean_edges) - 1); values outside the edges are dropped."""
    counts, _, _ = np.histogram2d(cycles["range"], cycles["mean"],
                                  bins=[np.asarray(range_edges), np.asarray(mean_edges)],
                                  weights=cycles["count"])
    return counts


def from_to_matrix(cycles: np.ndarray, edges) -> np.ndarray:
    """Cycle counts binned by the value a cycle starts from (rows) and goes to
    (columns), shape (len(edges) - 1, len(edges) - 1)."""
    edges = np.asarray(edges)
    counts, _, _ = np.histogram2d(cycles["value_from"], cycles["value_to"],
                                  bins=[edges, edges], weights=cycles["count"])
    return counts


def level_crossings(x, levels) -> np.ndarray:
    """Up-crossings of each level (m,) by ``x`` (n,): a rise from a < L to b >= L counts
    one crossing of L (ASTM E1049-85 §5.1 counts the positive-slope crossings)."""
    x = np.asarray(x, dtype=float)
    levels = np.asarray(levels, dtype=float)
    order = np.argsort(levels)
    tp = x[reversals(x)]
    lo, hi = tp[:-1], tp[1:]
    rising = hi > lo
    sl = levels[order]
    # A rise lo -> hi crosses sorted levels with index in [first > lo, first > hi).
    start = np.searchsorted(sl, lo[rising], side="right")
    stop = np.searchsorted(sl, hi[rising], side="right")
    marks = np.zeros(sl.size + 1)
    np.add.at(marks, start, 1.0)
    np.add.at(marks, stop, -1.0)
    out = np.empty(sl.size)
    out[order] = np.cumsum(marks)[:-1]
    return out


# --------------------------------------------------------------------------- damage

def corrected_amplitude(amplitude, mean, sn: SNCurve, method: str = "none") -> np.ndarray:
    """Fully reversed equivalent amplitude (Pa) of cycles with ``amplitude`` and
    ``mean`` (Pa, same shape).

    ``goodman``: sa / (1 - sm/Su); ``gerber``: sa / (1 - (sm/Su)**2), Su the tensile
    strength. Compressive means (sm < 0) get no correction (conservative). A mean at or
    above Su is static failure and raises ``ValueError``.
    """
    if method not in MEAN_CORRECTIONS:
        raise ValueError(f"mean-stress correction {method!r}: allowed {', '.join(MEAN_CORRECTIONS)}")
    sa = np.asarray(amplitude, dtype=float)
    if method == "none":
        return sa
    ratio = np.clip(np.asarray(mean, dtype=float), 0.0, None) / sn.tensile_strength
    if np.any(ratio >= 1.0):
        worst = float(np.max(mean))
        raise ValueError(f"mean stress {worst / 1e6:.1f} MPa >= tensile strength "
                         f"{sn.tensile_strength / 1e6:.1f} MPa: static failure, no fatigue life")
    factor = 1.0 - ratio if method == "goodman" else 1.0 - ratio ** 2
    return sa / factor


def cycle_damage(cycles: np.ndarray, sn: SNCurve, method: str = "none") -> np.ndarray:
    """Miner damage n_i / N_i of every counted cycle (shape of ``cycles``)."""
    sa = corrected_amplitude(0.5 * cycles["range"], cycles["mean"], sn, method)
    return cycles["count"] / sn.cycles_to_failure(sa)


def equivalent_amplitude(damage: float, sn: SNCurve, reference_cycles: float) -> float:
    """Fully reversed amplitude (Pa) that does ``damage`` in ``reference_cycles`` cycles:
    sf * (2 n_ref / D)**b (0 for D = 0)."""
    _check_reference(reference_cycles)
    if damage <= 0:
        return 0.0
    return float(sn.coefficient * (2.0 * reference_cycles / damage) ** sn.exponent)


def equivalent_load(cycles: np.ndarray, slope: float, reference_cycles: float) -> float:
    """Damage-equivalent load amplitude (unit of the channel) at ``reference_cycles``
    for an S-N slope m: (sum n_i a_i**m / n_ref)**(1/m), a_i = range_i / 2."""
    _check_reference(reference_cycles)
    if not slope > 0:
        raise ValueError(f"S-N slope m = {slope!r}: must be > 0")
    a = 0.5 * cycles["range"]
    return float((np.sum(cycles["count"] * a ** slope) / reference_cycles) ** (1.0 / slope))


def segment_index(cycles: np.ndarray, values, boundaries) -> np.ndarray:
    """Segment of each cycle: where its peak (the higher turning point) lies. Segments
    are sample-index intervals split at ``boundaries`` (sorted sample indices)."""
    values = np.asarray(values)
    peak = np.where(values[cycles["i_from"]] >= values[cycles["i_to"]],
                    cycles["i_from"], cycles["i_to"])
    return np.searchsorted(np.asarray(boundaries), peak, side="right")


def _check_reference(reference_cycles: float) -> None:
    if not reference_cycles > 0:
        raise ValueError(f"reference cycle count = {reference_cycles!r}: must be > 0")


# --------------------------------------------------------------------------- analysis

@dataclass(frozen=True)
class ChannelResult:
    """Counts and damage of one channel; amplitudes in the channel's unit."""
    channel: Channel
    cycles: np.ndarray                      # CYCLE_DTYPE (n_cycles,)
    equivalent_amplitude: float             # damage-equivalent amplitude at reference_cycles
    segment_equivalent: np.ndarray          # (n_segments,) the same, per segment
    segment_max_range: np.ndarray           # (n_segments,) largest cycle range (0: no cycle)
    damage: Optional[float] = None          # Miner sum, stress channels only
    cycle_damage: Optional[np.ndarray] = None     # (n_cycles,), stress channels only
    segment_damage: Optional[np.ndarray] = None   # (n_segments,), stress channels only


def analyse_channel(channel: Channel, sn: SNCurve, method: str = "none",
                    reference_cycles: float = 1e6,
                    segment_bounds: Sequence[int] = ()) -> ChannelResult:
    """Rainflow count, Miner damage (stress channels) and the damage-equivalent
    amplitude at ``reference_cycles``, in total and per segment, and each segment's
    largest range (segments split at the sample indices ``segment_bounds``; each cycle
    belongs to the segment of its peak).

    Load channels get the equivalent load for the S-N slope m = -1/b of ``sn``.
    """
    cycles = count_cycles(channel.values)
    seg = segment_index(cycles, channel.values, segment_bounds)
    n_seg = len(segment_bounds) + 1
    seg_max = np.zeros(n_seg)
    np.maximum.at(seg_max, seg, cycles["range"])
    if channel.kind == "stress":
        dmg = cycle_damage(cycles, sn, method)
        per_segment = np.bincount(seg, weights=dmg, minlength=n_seg)
        total = float(np.sum(dmg))
        seg_eq = np.array([equivalent_amplitude(d, sn, reference_cycles) for d in per_segment])
        return ChannelResult(channel, cycles, equivalent_amplitude(total, sn, reference_cycles),
                             seg_eq, seg_max, total, dmg, per_segment)
    seg_eq = np.array([equivalent_load(cycles[seg == k], sn.slope, reference_cycles)
                       for k in range(n_seg)])
    return ChannelResult(channel, cycles, equivalent_load(cycles, sn.slope, reference_cycles),
                         seg_eq, seg_max)
