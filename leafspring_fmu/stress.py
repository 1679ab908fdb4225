"""Stress recovery from the beam's local forces (docs/specification.md §4.6).

Stations are the two ends of every element. At a station with thickness t, A = b·t,
I = b·t³/12: σ = N/A ± M·(t/2)/I at the bottom/top fibre (M sagging positive, so the
bottom fibre is in tension for M > 0), τ = 1.5·V/A at the neutral axis with
V = (M_a + M_b)/l, and von Mises = max(|σ_top|, |σ_bottom|, √((N/A)² + 3τ²)).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .design import Design
from .geometry import Mesh
from .jit import callee, kernel


@dataclass(frozen=True)
class StressField:
    """Stress at every station (Pa); arrays (n_station,)."""
    leaf: np.ndarray          # 0-based leaf index
    x0: np.ndarray            # free-shape x of the station (m)
    x: np.ndarray             # current x (m)
    z: np.ndarray             # current z of the neutral line (m)
    thickness: np.ndarray     # (m)
    sigma_top: np.ndarray
    sigma_bottom: np.ndarray
    von_mises: np.ndarray

    def leaf_view(self, k: int) -> dict:
        """Stations of leaf k sorted along x, as a dict of arrays."""
        sel = np.flatnonzero(self.leaf == k)
        sel = sel[np.argsort(self.x0[sel], kind="stable")]
        return {name: getattr(self, name)[sel] for name in
                ("x0", "x", "z", "thickness", "sigma_top", "sigma_bottom", "von_mises")}


class StressRecovery:
    """Precomputed station data for a mesh; ``field``/``summary`` from local forces."""

    def __init__(self, design: Design, mesh: Mesh):
        b = design.geometry.width
        conn = mesh.conn
        self.node = conn.T.ravel()                                  # (2 n_elem,) a's then b's
        self.elem = np.concatenate([np.arange(mesh.n_elem)] * 2)
        self.end = np.repeat([0, 1], mesh.n_elem)
        t = mesh.thickness[self.node]
        self.t = t
        self.A = b * t
        self.W = b * t**2 / 6.0                                     # section modulus I/(t/2)
        self.side = mesh.elem_side[self.elem].astype(float)
        self.leaf = mesh.elem_leaf[self.elem]
        self.x0 = mesh.X0[self.node, 0]
        self.n_leaf = mesh.n_leaf
        self.X0 = mesh.X0
        # gauges: element and position along it (free shape), fibre sign
        g_elem, g_xi, g_sign, g_t = [], [], [], []
        for gauge in design.gauges:
            k, side = gauge.leaf - 1, 1 if gauge.x >= 0 else -1
            elems = mesh.half_elems[2 * k + (0 if side > 0 else 1)]
            xa, xb = mesh.X0[conn[elems, 0], 0], mesh.X0[conn[elems, 1], 0]
            xi = (gauge.x - xa) / (xb - xa)
            j = int(np.argmin(np.abs(np.clip(xi, 0, 1) - xi)))
            g_elem.append(elems[j])
            g_xi.append(float(np.clip(xi[j], 0.0, 1.0)))
            g_sign.append(1.0 if gauge.fibre == "bottom" else -1.0)
            g_t.append(float(design.leaves[k].thickness(abs(gauge.x))))
        self.g_elem = np.array(g_elem, dtype=int)
        self.g_xi = np.array(g_xi)
        self.g_sign = np.array(g_sign)
        g_t = np.array(g_t)
        self.g_A, self.g_W = b * g_t, b * g_t**2 / 6.0
        self.g_side = mesh.elem_side[self.g_elem].astype(float) if len(g_elem) else np.zeros(0)

    @property
    def stations(self) -> tuple:
        """The station data of ``summarise``: (elem, end, A, W, side, leaf, x0, n_leaf)."""
        return (self.elem, self.end, self.A, self.W, self.side, self.leaf, self.x0, self.n_leaf)

    @property
    def gauge_data(self) -> tuple:
        """The gauge data of ``summarise``: (elem, xi, A, W, fibre sign, side) per gauge."""
        return (self.g_elem, self.g_xi, self.g_A, self.g_W, self.g_sign, self.g_side)

    def field(self, local, length, U) -> StressField:
        """The full field; U (n_node, 3) nodal displacements."""
        top, bottom, vm = fibre_stresses(local, length, self.elem, self.end, self.A, self.W, self.side)
        pos = self.X0[self.node] + U[self.node, :2]
        return StressField(leaf=self.leaf, x0=self.x0, x=pos[:, 0], z=pos[:, 1], thickness=self.t,
                           sigma_top=top, sigma_bottom=bottom, von_mises=vm)


@kernel
def fibre_stresses(local, length, elem, end, A, W, side):
    """Top and bottom fibre and von Mises stress (Pa) at every station, (n_station,) each."""
    n = elem.shape[0]
    top = np.empty(n)
    bottom = np.empty(n)
    vm = np.empty(n)
    for k in range(n):
        e = elem[k]
        N, Ma, Mb = local[e, 0], local[e, 1], local[e, 2]
        M = -Ma if end[k] == 0 else Mb                  # sagging moment at the station
        sig_n = N / A[k]
        sig_b = side[k] * M / W[k]
        tau = 1.5 * (Ma + Mb) / length[e] / A[k]
        top[k] = sig_n - sig_b
        bottom[k] = sig_n + sig_b
        vm[k] = max(abs(top[k]), abs(bottom[k]), np.sqrt(sig_n * sig_n + 3.0 * tau * tau))
    return top, bottom, vm


@callee
def summarise(local, length, stations, gauges, out):
    """Largest von Mises stress (Pa), its leaf (1-based) and free-shape x (m) into
    out[0:3], the per-leaf maxima into out[3:3 + n_leaf] and the gauges' bending-fibre
    stresses after them. stations, gauges: ``StressRecovery.stations``/``gauge_data``."""
    elem, end, A, W, side, leaf, x0, n_leaf = stations
    _, _, vm = fibre_stresses(local, length, elem, end, A, W, side)
    per_leaf = out[3:3 + n_leaf]
    per_leaf[:] = 0.0
    i_max = 0
    for k in range(vm.shape[0]):
        if vm[k] > vm[i_max]:
            i_max = k
        if vm[k] > per_leaf[leaf[k]]:
            per_leaf[leaf[k]] = vm[k]
    out[0] = vm[i_max]
    out[1] = leaf[i_max] + 1
    out[2] = x0[i_max]
    g_elem, g_xi, g_A, g_W, g_sign, g_side = gauges
    for g in range(g_elem.shape[0]):
        e = g_elem[g]
        M = -local[e, 1] * (1.0 - g_xi[g]) + local[e, 2] * g_xi[g]
        out[3 + n_leaf + g] = local[e, 0] / g_A[g] + g_sign[g] * g_side[g] * M / g_W[g]
