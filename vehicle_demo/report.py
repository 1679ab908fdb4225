"""Figures of the vehicle demo (``leafspring_fmu.figures``): PNG files, SI data shown in
engineering units (mm, kN, m/s²)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from leafspring_fmu.figures import new_figure, save_figure

from . import comfort


def ride_figures(result, directory, stem: str = "ride", discard_s: float = 0.0) -> list[Path]:
    """Time histories, acceleration spectra and the spring loops of a :class:`CosimResult`."""
    directory = Path(directory)
    v = result.vehicle
    t = v["time_s"]
    paths = []

    fig = new_figure(10, 10, layout="tight")
    axs = fig.subplots(4, 1, sharex=True)
    axs[0].plot(t, v["a_seat_m_s2"], lw=0.6, label="seat")
    axs[0].plot(t, v["a_floor_m_s2"], lw=0.6, alpha=0.7, label="cab floor")
    axs[0].set_ylabel("vertical accel. (m/s²)")
    axs[1].plot(t, v["a_floor_x_m_s2"], lw=0.6, color="C2")
    axs[1].set_ylabel("floor fore-aft (m/s²)\n(from pitch)")
    for a in result.model.axles:
        axs[2].plot(t, v[f"spring_{a.name}_N"] / 1e3, lw=0.7, label=f"{a.name} springs")
        axs[2].plot(t, v[f"tyre_{a.name}_N"] / 1e3, lw=0.5, alpha=0.6, label=f"{a.name} tyres")
        axs[3].plot(t, v[f"deflection_{a.name}_m"] * 1e3, lw=0.7, label=a.name)
    axs[2].set_ylabel("force (kN)")
    axs[3].set_ylabel("spring deflection (mm)")
    axs[3].set_xlabel("time (s)")
    for ax in axs:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{result.model.name}, {result.speed_m_s * 3.6:.0f} km/h")
    paths.append(save_figure(fig, directory / f"{stem}_time.png"))

    fig = new_figure(8, 5, layout="tight")
    ax = fig.subplots()
    i0 = int(round(discard_s * result.fs))
    channels = [("seat", "a_seat_m_s2", "Wk"), ("cab floor", "a_floor_m_s2", "Wk")]
    if result.model.has_pitch:
        channels.append(("floor fore-aft", "a_floor_x_m_s2", "Wd"))
    peak = 0.0
    for name, col, w in channels:
        a = v[col][i0:]
        f, p = comfort.spectrum(a, result.fs)
        ax.semilogy(f, p, lw=1.0, label=f"{name}")
        f, pw = comfort.spectrum(comfort.weight(a, result.fs, w), result.fs)
        ax.semilogy(f, pw, lw=0.8, ls="--", label=f"{name}, {w}-weighted")
        peak = max(peak, p.max())
    ax.set_xlim(0, 30)
    ax.set_ylim(peak * 1e-7, peak * 3)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("PSD ((m/s²)²/Hz)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    paths.append(save_figure(fig, directory / f"{stem}_spectra.png"))

    fig = new_figure(5 * len(result.springs), 4.5, layout="tight")
    axs = fig.subplots(1, len(result.springs))
    for ax, (name, s) in zip(np.atleast_1d(axs), result.springs.items()):
        ax.plot(s["z"][i0:] * 1e3, s["Fz"][i0:] / 1e3, lw=0.5)
        ax.set_xlabel("deflection z (mm)")
        ax.set_ylabel("Fz per spring (kN)")
        ax.set_title(f"{name} spring in the vehicle")
        ax.grid(alpha=0.3)
    paths.append(save_figure(fig, directory / f"{stem}_spring_loops.png"))
    return paths


def road_figure(road, road_class: str, path) -> Path:
    """Profile and its Welch PSD against the ISO 8608 class line."""
    from .roads import N_MAX, estimate_psd, iso8608_psd
    fig = new_figure(9, 7, layout="tight")
    a1, a2 = fig.subplots(2, 1)
    a1.plot(road.x, road.z * 1e3, lw=0.5)
    a1.set_xlabel("x (m)")
    a1.set_ylabel("z (mm)")
    a1.grid(alpha=0.3)
    n, g = estimate_psd(road, segment_m=min(100.0, road.length / 4))
    keep = (n > 0) & (n <= N_MAX)          # the generated band ends at ISO 8608's 2.83 cycle/m
    a2.loglog(n[keep], g[keep], lw=0.8, label="profile (Welch)")
    a2.loglog(n[keep], iso8608_psd(n[keep], road_class), "k--", label=f"ISO 8608 class {road_class}")
    a2.set_xlabel("spatial frequency n (cycle/m)")
    a2.set_ylabel("Gd (m³)")
    a2.grid(alpha=0.3, which="both")
    a2.legend()
    return save_figure(fig, path)


def compare_figure(rows: list[dict], path) -> Path:
    """a_w at the seat vs road class and vs speed; each spring's dynamic rate vs road class."""
    springs = list(dict.fromkeys(r["spring"] for r in rows))
    fig = new_figure(15, 4.5, layout="tight")
    axs = fig.subplots(1, 3)
    for s in springs:
        mine = [r for r in rows if r["spring"] == s]
        by_class = sorted({(r["road_class"], r["a_w_seat_m_s2"]) for r in mine
                           if r["speed_kmh"] == mine[0]["ref_speed_kmh"]})
        if by_class:
            axs[0].plot([c for c, _ in by_class], [a for _, a in by_class], "o-", label=s)
        by_speed = sorted({(r["speed_kmh"], r["a_w_seat_m_s2"]) for r in mine
                           if r["road_class"] == mine[0]["ref_class"]})
        if by_speed:
            axs[1].plot([v for v, _ in by_speed], [a for _, a in by_speed], "o-", label=s)
    axs[0].set_xlabel("ISO 8608 road class")
    axs[0].set_ylabel("seat a_w (m/s², Wk)")
    axs[0].set_title(f"at {rows[0]['ref_speed_kmh']:g} km/h")
    axs[1].set_xlabel("speed (km/h)")
    axs[1].set_ylabel("seat a_w (m/s², Wk)")
    axs[1].set_title(f"on class {rows[0]['ref_class']}")
    for i, spring in enumerate(springs):
        mine = sorted({(r["road_class"], r["k_dyn_front_N_per_mm"], r["k_static_front_N_per_mm"])
                       for r in rows if r["spring"] == spring and r["speed_kmh"] == r["ref_speed_kmh"]})
        if mine:
            axs[2].plot([c for c, _, _ in mine], [k for _, k, _ in mine], "o-", color=f"C{i}",
                        label=f"{spring}, in the vehicle")
            axs[2].axhline(mine[0][2], color=f"C{i}", ls="--", lw=0.8)
    axs[2].set_xlabel("ISO 8608 road class (rougher: larger amplitude)")
    axs[2].set_ylabel("front spring dynamic rate (N/mm)")
    axs[2].set_title("dynamic rate (dashed: static tangent at ride height)")
    for ax, loc in zip(axs, ("lower right", "lower right", "upper right")):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc=loc)
    return save_figure(fig, path)
