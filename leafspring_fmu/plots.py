"""Figures of the spring as PNG files: load–deflection diagrams (paper Figs. 7, 8), the
maximum dynamic stress bar chart (Fig. 10), the stress along every leaf drawn on the
spring's side view (Fig. 9), and the durability figures of a load history (rainflow
histogram, range-mean matrix, damage by range and by road segment).

Inputs are SI (m, N, Pa) unless a ``unit`` is passed; axes are labelled in mm, N, MPa.
matplotlib (the ``plot`` extra) is imported when a figure is made (``figures.py``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import new_figure, save_figure

MM = 1e-3
MPA = 1e6


def load_deflection(path, curves, title: str, metrics=None, anchors=(),
                    label_rates: bool = True, measured=None) -> Path:
    """Load–deflection diagram.

    curves: list of (label, z (n,) m, F (n,) N); metrics: optional list of
    ``rig.LoopMetrics`` whose diagonal B–E is drawn (with its rate if ``label_rates``);
    anchors: (label, z m, F N) points; measured: an optional measured test
    (label, z (m,) m, F (m,) N) drawn over the curves as black points.
    """
    fig = new_figure()
    ax = fig.add_subplot()
    for label, z, F in curves:
        ax.plot(np.asarray(z) / MM, np.asarray(F), lw=1.4, label=label)
    for m in metrics or ():
        ax.plot([m.z_E / MM, m.z_B / MM], [m.F_E, m.F_B], "k--", lw=0.9)
        ax.plot([m.z_E / MM, m.z_B / MM], [m.F_E, m.F_B], "ko", ms=3.5)
        if not label_rates:
            continue
        ax.annotate(f"B  {m.dynamic_rate * MM:.0f} N/mm", (m.z_B / MM, m.F_B),
                    textcoords="offset points", xytext=(4, 4), fontsize=8)
        ax.annotate("E", (m.z_E / MM, m.F_E), textcoords="offset points", xytext=(-10, -10),
                    fontsize=8)
    for label, z, F in anchors:
        ax.plot([z / MM], [F], marker="*", ms=11, color="crimson", ls="none", label=label)
    if measured is not None:
        label, z, F = measured
        ax.plot(np.asarray(z) / MM, np.asarray(F), ".-", ms=2.5, lw=0.6, color="k", label=label)
    ax.set_xlabel("deflection (mm, + = compression)")
    ax.set_ylabel("force (N)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return save_figure(fig, path)


def windup_diagram(path, theta, moment, title: str, metrics=None) -> Path:
    """Wind-up moment (N·m) against the seat rotation θ (rad), both (n,), drawn in kN·m and
    degrees, with the diagonal of ``metrics`` (a ``rig.LoopMetrics`` of θ and the moment)."""
    fig = new_figure()
    ax = fig.add_subplot()
    deg = 180.0 / np.pi
    ax.plot(np.asarray(theta) * deg, np.asarray(moment) / 1e3, lw=1.4, label="model")
    if metrics is not None:
        m = metrics
        ax.plot([m.z_E * deg, m.z_B * deg], [m.F_E / 1e3, m.F_B / 1e3], "k--o", lw=0.9, ms=3.5,
                label=f"diagonal {m.dynamic_rate / 1e3 / deg:.2f} kN·m/deg, loop {m.loop_area:.1f} J")
    ax.set_xlabel("seat rotation θ (deg, ISO 8855 pitch: + = front of the seat down)")
    ax.set_ylabel("wind-up moment (kN·m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return save_figure(fig, path)


def loops_overview(path, loops, title: str) -> Path:
    """All loaded loops in one diagram (Fig. 8a); loops: list of (amplitude m, z, F, metrics)."""
    curves = [(f"±{a / MM:g} mm", z, F) for a, z, F, _ in loops]
    return load_deflection(path, curves, title, metrics=[m for *_, m in loops], label_rates=False)


def stress_bars(path, cases, title: str) -> Path:
    """Maximum von Mises stress per case as grouped bars (Fig. 10): one group per
    amplitude, one bar per frequency. cases: list of ``rig.StressCase``."""
    amplitudes = sorted({c.amplitude for c in cases})
    frequencies = sorted({c.frequency for c in cases})
    peak = {(c.amplitude, c.frequency): c.max_von_mises for c in cases}
    fig = new_figure()
    ax = fig.add_subplot()
    width = 0.8 / len(frequencies)
    x = np.arange(len(amplitudes))
    for j, f in enumerate(frequencies):
        values = [peak.get((a, f), np.nan) / MPA for a in amplitudes]
        bars = ax.bar(x + (j - (len(frequencies) - 1) / 2) * width, values, width, label=f"{f:g} Hz")
        ax.bar_label(bars, fmt="%.0f", fontsize=7, padding=2)
    ax.set_xticks(x, [f"±{a / MM:g} mm" for a in amplitudes])
    ax.set_xlabel("excitation amplitude")
    ax.set_ylabel("maximum von Mises stress (MPa)")
    ax.set_title(title)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(title="frequency", fontsize=8)
    top = np.nanmax([c.max_von_mises for c in cases]) / MPA
    ax.set_ylim(0.0, 1.15 * top)
    return save_figure(fig, path)


def stress_side_view(path, leaves, title: str, exaggeration: float = 2.0,
                     hot_spot=None) -> Path:
    """Stress along every leaf on the spring's side view (Fig. 9).

    leaves: list of dicts per leaf with ``x0`` (free-shape x, m), ``x``, ``z`` (current
    neutral line, m), ``thickness`` (m), ``top``, ``bottom`` (fibre von Mises stress,
    Pa), arrays of shape (n,) sorted along the leaf. Each leaf is drawn as a band of its
    thickness: the upper half coloured by the top-fibre stress, the lower half by the
    bottom-fibre stress; z is stretched by ``exaggeration``. hot_spot: optional
    (leaf 1-based, free-shape x0 m, stress Pa), marked.
    """
    from matplotlib.collections import PolyCollection

    fig = new_figure(11.0, 4.2)
    ax = fig.add_subplot()
    vmax = max(max(np.max(lf["top"]), np.max(lf["bottom"])) for lf in leaves) / MPA
    quads, values = [], []
    for lf in leaves:
        x = np.asarray(lf["x"]) / MM
        zc = np.asarray(lf["z"]) / MM * exaggeration
        half = 0.5 * np.asarray(lf["thickness"]) / MM * exaggeration
        for side, key in ((1.0, "top"), (-1.0, "bottom")):
            zf = zc + side * half
            q = np.stack([np.column_stack([x[:-1], zc[:-1]]), np.column_stack([x[1:], zc[1:]]),
                          np.column_stack([x[1:], zf[1:]]), np.column_stack([x[:-1], zf[:-1]])],
                         axis=1)                                     # (n-1, 4, 2)
            quads.append(q)
            s = np.asarray(lf[key]) / MPA
            values.append(0.5 * (s[:-1] + s[1:]))
        outline = np.concatenate([np.column_stack([x, zc + half]), np.column_stack([x, zc - half])[::-1]])
        ax.fill(outline[:, 0], outline[:, 1], fill=False, ec="k", lw=0.4)
    bands = PolyCollection(np.concatenate(quads), cmap="jet", edgecolors="face", linewidths=0.2)
    bands.set_array(np.concatenate(values))
    bands.set_clim(0.0, vmax)
    ax.add_collection(bands)
    ax.autoscale()
    if hot_spot is not None:
        leaf, x0_hot, s_hot = hot_spot
        lf = leaves[leaf - 1]
        x_hot = np.interp(x0_hot, lf["x0"], lf["x"]) / MM
        z_hot = np.interp(x0_hot, lf["x0"], lf["z"]) / MM * exaggeration
        ax.plot([x_hot], [z_hot], marker="*", ms=13, mfc="white", mec="k", ls="none",
                label=f"hot spot {s_hot / MPA:.0f} MPa: leaf {leaf}, x = {x0_hot / MM:.0f} mm")
        ax.legend(loc="lower center", fontsize=8)
    fig.colorbar(bands, ax=ax, label="von Mises stress (MPa)")
    ax.set_xlabel("x (mm, + = towards the front eye)")
    ax.set_ylabel(f"z (mm, ×{exaggeration:g})")
    ax.set_title(title)
    ax.grid(True, alpha=0.2)
    return save_figure(fig, path)


def calibration_fit(path, z, measured, model, envelope, title: str) -> Path:
    """A calibration's fit: measured force (N) and the fitted physical and envelope
    (Fancher) models over the deflection z (m), all (n,) along the record's rows, and
    below their residuals (model − measured) over the row number."""
    fig = new_figure(7.5, 7.0)
    top, bottom = fig.subplots(2, 1, height_ratios=[2.2, 1.0])
    zmm = np.asarray(z) / MM
    measured, model, envelope = (np.asarray(a) for a in (measured, model, envelope))
    top.plot(zmm, measured, ".", ms=3, color="0.35", label="measured")
    top.plot(zmm, model, lw=1.3, label="model, fitted friction")
    top.plot(zmm, envelope, "--", lw=1.0, label="Fancher envelope model")
    top.set_xlabel("deflection (mm, + = compression)")
    top.set_ylabel("force (N)")
    top.set_title(title)
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8, loc="upper left")
    rows = np.arange(1, zmm.size + 1)
    for label, F, style in (("model", model, "-"), ("Fancher", envelope, "--")):
        rms = float(np.sqrt(np.mean((F - measured) ** 2)))
        bottom.plot(rows, F - measured, style, lw=0.9, label=f"{label} − measured (RMS {rms:.0f} N)")
    bottom.axhline(0.0, color="k", lw=0.6)
    bottom.set_xlabel("row of the test")
    bottom.set_ylabel("residual (N)")
    bottom.grid(True, alpha=0.3)
    bottom.legend(fontsize=8)
    return save_figure(fig, path)


# --------------------------------------------------------------------------- durability

def plot_rainflow_histogram(path: str | Path, ranges, counts, unit: str, title: str) -> Path:
    """Bar chart of cycle counts (log scale) over range bins; ``ranges`` are bin edges."""
    edges = np.asarray(ranges)
    fig = new_figure(6.4, 4.0, layout="tight")
    ax = fig.subplots()
    ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge", edgecolor="k", lw=0.3)
    ax.set_yscale("log")
    ax.set_xlabel(f"range [{unit}]")
    ax.set_ylabel("cycles")
    ax.set_title(title)
    return save_figure(fig, path, dpi=110)


def plot_range_mean(path: str | Path, matrix, range_edges, mean_edges, unit: str, title: str) -> Path:
    """Range-mean matrix (counts, log colour scale; empty bins blank)."""
    from matplotlib.colors import LogNorm
    m = np.ma.masked_less_equal(np.asarray(matrix, dtype=float), 0.0)
    fig = new_figure(6.4, 4.8, layout="tight")
    ax = fig.subplots()
    if m.count():
        mesh = ax.pcolormesh(mean_edges, range_edges, m, norm=LogNorm(vmin=m.min(), vmax=m.max()))
        fig.colorbar(mesh, ax=ax, label="cycles")
    ax.set_xlabel(f"mean [{unit}]")
    ax.set_ylabel(f"range [{unit}]")
    ax.set_title(title)
    return save_figure(fig, path, dpi=110)


def plot_damage(path: str | Path, range_edges, damage_per_bin, segment_starts_m,
                segment_damage, unit: str, title: str) -> Path:
    """Damage contributions: per range bin (left) and per road segment (right)."""
    edges = np.asarray(range_edges)
    fig = new_figure(10.0, 4.0, layout="tight")
    a1, a2 = fig.subplots(1, 2)
    a1.bar(edges[:-1], damage_per_bin, width=np.diff(edges), align="edge", edgecolor="k", lw=0.3)
    a1.set_xlabel(f"range [{unit}]")
    a1.set_ylabel("Miner damage")
    a1.set_title("by cycle range")
    starts = np.asarray(segment_starts_m, dtype=float)
    widths = np.diff(np.r_[starts, 2 * starts[-1] - starts[-2]]) if starts.size > 1 else [1.0]
    a2.bar(starts, segment_damage, width=widths, align="edge", edgecolor="k", lw=0.3)
    a2.set_xlabel("road position at segment start [m]")
    a2.set_ylabel("Miner damage")
    a2.set_title("by road segment")
    fig.suptitle(title)
    return save_figure(fig, path, dpi=110)
