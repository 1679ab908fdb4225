"""``LeafSpring(design, fidelity="modal")``: the Craig–Bampton leaves in the spring model.

The paper's structure (DESIGN.md §4.7, docs/solid.md): every leaf a reduced 3D body read
from the reduced-body file (``body.py``), with the beam fidelity's contacts, friction,
joints, solver settings and outputs. ``ModalStructure`` is the structure back end the
driver :class:`~leafspring_fmu.model.LeafSpring` holds (the interface of
``structure.py``): nodes and DOFs, internal force and tangent of the leaves, mass, the
step (on ``evaluate``), stress outputs and field, My, the mass matrix of the modes.

Large stroke: a co-rotated frame per half-leaf
---------------------------------------------
The reduced bodies are linear about the free shape, but over the 132 mm stroke the leaf
halves turn by up to ~0.3 rad. Each leaf is split at its rigid clamp into two half-bodies
(the clamp is rigid and tied to the seat, so the constraint modes of the front and the rear
interfaces do not couple; the fixed-interface modes are first rotated into front and rear
ones, since a symmetric leaf gives degenerate pairs that mix both halves). Each half-body
has a frame following the chord from its clamp node C to its tip node T (the eye of the main
leaf, the tip pad of the others), EICR style: with α the chord's rotation from the free shape,

    ū_i = R(α)ᵀ (x_i − x_C) − (X_i − X_C),   θ̄_i = θ_i − α,   η̄ = η (modal amplitudes),

(the body turned back by α, in the free axes), strain energy ½ dᵀ K_h d with K_h the half's
Craig–Bampton stiffness, internal force f = (∂d/∂q)ᵀ K_h d (analytic) and the tangent ∂f/∂q
by complex-step differentiation (exact to round-off), one numba kernel over all halves.

Second-order path terms: the frame removes the chord's rotation, not the flattening of the
camber inside it (local rotations of 0.15–0.3 rad). A body linear in the frame lengthens
its chord linearly with that flattening, where the arc − chord of a shallow arc is
quadratic in its sagitta: the shackle travel comes out 42 % long at 132 mm and the force
4 % high. The linear body therefore sees the linear-equivalent coordinates
dl = d + ½ (dᵀH_i d) + ½ θ̄_i² o_i at every interface node i (H_i = ∫₀^{s_i} φφᵀ t₀ ds from the
sections' rotations φ_j(s) per unit coordinate, o_i the node's offset from the centroid
line): the −½φ² t₀ ds shortening of the path from C to i. Energy ½ dlᵀ K_h dl, consistent
tangent (it carries the half's own geometric stiffness). ``second_order=False`` leaves
them out (for the error study, docs/solid.md "Modal fidelity in the spring model").

Contacts are the paper's dummy-part contacts: the pad node of leaf k (slave, no offset)
against a rigid flat patch of leaf k − 1's contact dummy part (a master "segment" whose two
ends are the same node with two offsets along the leaf's free tangent), through the beam
fidelity's ``node_to_segment`` kernel. Mass: each leaf's Craig–Bampton mass in the free
frame, constant and full (gyroscopic and frame-rotation terms left out); structural
damping stiffness-proportional as the beam's.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..jit import kernel
from .. import joints
from ..assembly import BandedAssembler, DofMap
from ..contact import NormalLaw, node_to_segment
from ..errors import DesignError
from ..friction import MODEL_CODES
from ..outputs import MY, N_SCALAR, STRESS, OutputLayout
from ..solver import BandedLU, newmark_predict
from ..step_kernel import support_outputs
from ..stress import StressField
from ..structure import (CONTRACTION, FORCE_FLOOR, MAX_NEWTON, RTOL_DYNAMIC, RTOL_STATIC,
                         SECANT_MIN_DZ, SECANT_MIN_DZ_DYNAMIC, NotConverged, commit, keep_tangent,
                         range_problems)
from .assembly import von_mises
from .body import cached_reduced_spring, design_hash, load as load_body
from .reduction import DEFAULT_CUTOFF_HZ, ReducedSpring
from .spring import tip_contacts

COMPLEX_STEP = 1e-30
PATCH_HALF_LENGTH = 0.1   # m: half length of the rigid flat master patch (slip is mm)
SIDES = ((1, "front"), (-1, "rear"))


# --------------------------------------------------------------------------- reduced bodies
def separate_halves(frequencies, shapes, front):
    """Rotate fixed-interface modes so that each lies on one leaf half.

    frequencies (n_m,) Hz; shapes (n_m, n_nodes, 3) displacement per unit amplitude;
    front (n_nodes,) bool. With the clamp fixed the halves are uncoupled, but a symmetric
    leaf has degenerate front/rear pairs that the eigensolver mixes. Returns Q (n_m, n_m)
    orthogonal (new amplitudes η' = Qᵀη keep the modal mass the identity), the half of each
    new mode (+1 front, −1 rear) and the largest front–rear stiffness coupling left out,
    relative to the smaller diagonal term."""
    n_m = len(frequencies)
    if n_m == 0:
        return np.zeros((0, 0)), np.zeros(0, int), 0.0
    w2 = (2 * np.pi * np.asarray(frequencies)) ** 2
    D = shapes.reshape(n_m, len(front), 3)
    g_f = np.einsum("ink,jnk->ij", D[:, front], D[:, front])
    g_r = np.einsum("ink,jnk->ij", D[:, ~front], D[:, ~front])
    from scipy.linalg import eigh
    lam, V = eigh(g_f, g_f + g_r)                       # λ = 1 front, 0 rear
    blocks, halves = [], []
    for sel, half in ((lam > 0.5, 1), (lam <= 0.5, -1)):
        if not sel.any():
            continue
        B, _ = np.linalg.qr(V[:, sel])                 # orthonormal in the modal mass (= I)
        mu, W = np.linalg.eigh(B.T @ (w2[:, None] * B))
        blocks.append(B @ W)
        halves.append(np.full(sel.sum(), half))
    Q = np.hstack(blocks)
    Kq = Q.T @ (w2[:, None] * Q)
    half = np.concatenate(halves)
    cross = np.abs(Kq[np.ix_(half > 0, half < 0)])
    diag = np.sqrt(np.outer(np.diag(Kq)[half > 0], np.diag(Kq)[half < 0]))
    leak = float((cross / diag).max()) if cross.size else 0.0
    return Q, half, leak


@dataclass(frozen=True, eq=False)
class HalfBodies:
    """The half-leaf bodies, padded to ``p`` coordinates (beam sign: θ from x towards z).

    Coordinate layout of body h: (x, z, θ) of node 0 = clamp C, node 1 = chord tip T,
    further interface nodes, then its modal amplitudes."""
    leaf: np.ndarray          # (n_h,)
    side: np.ndarray          # (n_h,) +1 front, −1 rear
    names: tuple              # per body: interface names of its nodes
    X0: np.ndarray            # (n_h, n_node_max, 2) free positions of its interface nodes
    n_node: np.ndarray        # (n_h,)
    n_q: np.ndarray           # (n_h,)
    K: np.ndarray             # (n_h, p, p) Craig–Bampton stiffness of the half
    M: np.ndarray             # (n_h, p, p) its share of the leaf mass (clamp rows: whole leaf)
    nodes: tuple              # per body: indices into the leaf's mesh nodes (its half)
    stress: tuple             # per body: (n_q, n_nodes_h, 6) stress shapes (Pa per unit d)
    displacement: tuple       # per body: (n_q, n_nodes_h, 3)
    leak: float               # largest front–rear modal stiffness coupling dropped
    H: np.ndarray             # (n_h, n_node_max, 2, p, p) second-order path terms (_half_force)
    offset: np.ndarray        # (n_h, n_node_max, 2) node offset from the neutral line, chord frame


def _second_order_terms(coords, grid, U_h, X_nodes, sections):
    """Foreshortening terms of one half-body in its free chord frame (see ``_half_force``).

    coords (n, 3) mesh nodes; grid (n_sec, a, b) leaf-local node indices; U_h (n_q, n_leaf, 3)
    displacement shapes of the half's coordinates (beam sign); X_nodes (n_node, 2) its
    interface nodes (C first, T second); sections: the half's section indices from the
    centre outwards. Returns H (n_node, 2, n_q, n_q) = ∫₀^{s_i} φφᵀ t₀ ds (x and z of the
    free tangent t₀), with φ_j(s) the rotation of the section centroid line per unit
    coordinate j, and the node offsets from the centroid line (n_node, 2), in the free axes
    (the axes of the local coordinates d)."""
    cells = grid[sections].reshape(len(sections), -1)                        # (n_s, a b)
    P = coords[:, [0, 2]][cells].mean(axis=1)                                # (n_s, 2)
    Uc = U_h[:, :, [0, 2]][:, cells].mean(axis=2)                            # (n_q, n_s, 2)
    dP = np.diff(P, axis=0)                                                  # (n_s-1, 2)
    ds = np.linalg.norm(dP, axis=1)
    t0 = dP / ds[:, None]
    ns = np.stack([-t0[:, 1], t0[:, 0]], axis=1)
    phi = np.einsum("qsk,sk->qs", np.diff(Uc, axis=1), ns) / ds[None, :]    # (n_q, n_s-1)
    cos, sin = t0[:, 0], t0[:, 1]
    seg = np.einsum("qs,rs->sqr", phi, phi) * ds[:, None, None]              # (n_s-1, n_q, n_q)
    zero = np.zeros((1,) + seg.shape[1:])
    cum_c = np.concatenate([zero, np.cumsum(seg * cos[:, None, None], axis=0)])
    cum_s = np.concatenate([zero, np.cumsum(seg * sin[:, None, None], axis=0)])
    n_node = len(X_nodes)
    H = np.zeros((n_node, 2) + seg.shape[1:])
    off = np.zeros((n_node, 2))
    for i in range(1, n_node):
        k = int(np.argmin(np.linalg.norm(P - X_nodes[i], axis=1)))
        H[i, 0], H[i, 1] = cum_c[k], cum_s[k]
        o = X_nodes[i] - P[k]
        off[i] = o
    return H, off


def half_bodies(spring: ReducedSpring) -> HalfBodies:
    """Split every reduced leaf at its clamp into two half-bodies (see the module doc)."""
    out = {k: [] for k in ("leaf", "side", "names", "X0", "n_node", "n_q", "K", "M", "nodes",
                           "stress", "displacement", "H", "offset")}
    res = spring.resolution
    leak = 0.0
    for lf in spring.leaves:
        names = list(lf.interface_names)
        ni = len(names)
        nb = 3 * ni
        X = spring.coordinates[lf.nodes]
        front_nodes = X[:, 0] >= 0.0
        Q, mode_half, lk = separate_halves(lf.frequencies, lf.displacement[nb:], front_nodes)
        leak = max(leak, lk)
        n_q = len(lf.stiffness)
        T = np.eye(n_q)
        T[nb:, nb:] = Q                                   # q_old = T q_new
        sign = np.ones(n_q)
        sign[2:nb:3] = -1.0                               # θ_beam = −θ_y
        T = T * sign[None, :]
        K = T.T @ lf.stiffness @ T
        M = T.T @ lf.mass @ T
        S = np.tensordot(T.T, lf.stress, axes=1)          # (n_q, n_nodes, 6)
        U = np.tensordot(T.T, lf.displacement, axes=1)
        c = names.index("clamp")
        P = lf.interface_positions
        grid = np.arange(len(lf.nodes)).reshape(-1, res.n_thickness + 1, res.n_width + 1)
        x_sec = X[grid[:, 0, 0], 0]
        centre = int(np.argmin(np.abs(x_sec)))
        for side, tag in SIDES:
            own = [i for i, n in enumerate(names) if n.endswith("_" + tag)]
            tip = [i for i in own if names[i] in (f"eye_{tag}", f"pad_{tag}")]
            if not tip:
                raise DesignError(f"modal fidelity: leaf {lf.leaf + 1} has no eye or pad at its "
                                  f"{tag} end to carry the half-leaf's co-rotated frame")
            order = [c, tip[0]] + [i for i in own if i != tip[0]]
            modes = nb + np.flatnonzero(mode_half == side)
            idx = np.concatenate([np.arange(3 * i, 3 * i + 3) for i in order] + [modes])
            Kh = K[np.ix_(idx, idx)].copy()
            # clamp block of this half from rigid-body invariance: K_CC = −K_C,rest Φ
            dx = P[order[1:], 0] - P[c, 0]
            dz = P[order[1:], 1] - P[c, 1]
            phi = np.zeros((len(idx) - 3, 3))
            for j in range(len(order) - 1):
                phi[3 * j:3 * j + 3] = [[1.0, 0.0, -dz[j]], [0.0, 1.0, dx[j]], [0.0, 0.0, 1.0]]
            Kh[:3, :3] = -Kh[:3, 3:] @ phi
            Kh[:3, :3] = 0.5 * (Kh[:3, :3] + Kh[:3, :3].T)
            Mh = M[np.ix_(idx, idx)].copy()
            if side == -1:
                Mh[:3, :3] = 0.0                         # the clamp's mass counted once (front)
            sel = np.flatnonzero(front_nodes if side == 1 else ~front_nodes)
            out["leaf"].append(lf.leaf)
            out["side"].append(side)
            out["names"].append(tuple(names[i] for i in order))
            out["X0"].append(P[order])
            out["n_node"].append(len(order))
            out["n_q"].append(len(idx))
            out["K"].append(Kh)
            out["M"].append(Mh)
            out["nodes"].append(sel)
            out["stress"].append(S[idx][:, sel])
            out["displacement"].append(U[idx][:, sel])
            sections = np.arange(centre, len(x_sec)) if side == 1 else np.arange(centre, -1, -1)
            H, off = _second_order_terms(spring.coordinates, grid, U[idx], P[order], sections)
            out["H"].append(H)
            out["offset"].append(off)
    p = max(out["n_q"])
    n_nd = max(out["n_node"])
    n_h = len(out["leaf"])
    X0 = np.zeros((n_h, n_nd, 2))
    K = np.zeros((n_h, p, p))
    M = np.zeros((n_h, p, p))
    H = np.zeros((n_h, n_nd, 2, p, p))
    off = np.zeros((n_h, n_nd, 2))
    for h in range(n_h):
        nn = out["n_node"][h]
        X0[h, :nn] = out["X0"][h]
        q = out["n_q"][h]
        K[h, :q, :q] = out["K"][h]
        M[h, :q, :q] = out["M"][h]
        H[h, :nn, :, :q, :q] = out["H"][h]
        off[h, :nn] = out["offset"][h]
    return HalfBodies(np.array(out["leaf"]), np.array(out["side"]), tuple(out["names"]), X0,
                      np.array(out["n_node"]), np.array(out["n_q"]), K, M, tuple(out["nodes"]),
                      tuple(out["stress"]), tuple(out["displacement"]), leak, H, off)


# --------------------------------------------------------------------------- kernel
@kernel
def _half_force(X0, nn, nq, q, K, H, off, order2, kr, f, d, dl, sv, s0, hd):
    """Internal force f (complex, (p,)) and linear-equivalent local coordinates dl of one
    co-rotated half-body at coordinates q (complex, (p,)); returns the chord rotation α.

    d: the measured local coordinates (the body turned back by α, free axes). With
    ``order2`` the linear body sees dl = d + c(d), c_i = ½ (dᵀH_i,x d, dᵀH_i,z d) + ½ θ̄_i² o_i
    at node i: the second-order shortening of the path from C to node i when its sections
    turn by φ(s) = Σ φ_j(s) d_j (−½φ² t₀ per unit length, H = ∫ φφᵀ t₀ ds) and of the node's
    offset o_i from the centroid line, which a body linear in the chord frame misses when
    the camber flattens. Energy ½ dlᵀ K dl, f = (∂d/∂q)ᵀ (∂dl/∂d)ᵀ (K dl + kr), kr = β_d K ḋl the structural
    damping (a constant in the complex-step tangent). ``sv``, ``s0``, ``hd`` are scratch."""
    xc = X0[0, 0] + q[0]
    zc = X0[0, 1] + q[1]
    dx0 = X0[1, 0] - X0[0, 0]
    dz0 = X0[1, 1] - X0[0, 1]
    dx = X0[1, 0] + q[3] - xc
    dz = X0[1, 1] + q[4] - zc
    alpha = np.arctan((dx0 * dz - dz0 * dx) / (dx0 * dx + dz0 * dz))
    c, s = np.cos(alpha), np.sin(alpha)
    L2 = dx * dx + dz * dz
    for j in range(f.shape[0]):
        f[j] = 0.0
        d[j] = 0.0
    d[2] = q[2] - alpha
    for i in range(1, nn):
        rx = X0[i, 0] + q[3 * i] - xc
        rz = X0[i, 1] + q[3 * i + 1] - zc
        d[3 * i] = c * rx + s * rz - (X0[i, 0] - X0[0, 0])
        d[3 * i + 1] = -s * rx + c * rz - (X0[i, 1] - X0[0, 1])
        d[3 * i + 2] = q[3 * i + 2] - alpha
    for j in range(3 * nn, nq):
        d[j] = q[j]
    for j in range(nq):
        dl[j] = d[j]
    if order2:
        for i in range(1, nn):
            th2 = 0.5 * d[3 * i + 2] * d[3 * i + 2]
            for k in range(2):
                acc = 0.0 * alpha
                for a in range(nq):
                    t = 0.0 * alpha
                    for b in range(nq):
                        t += H[i, k, a, b] * d[b]
                    hd[i, k, a] = t
                    acc += d[a] * t
                dl[3 * i + k] += 0.5 * acc + th2 * off[i, k]
    for a in range(nq):
        t = 0.0 * alpha
        for b in range(nq):
            t += K[a, b] * dl[b]
        sv[a] = t + kr[a]
        s0[a] = t + kr[a]
    if order2:                                            # sv <- (∂dl/∂d)ᵀ K dl
        for i in range(1, nn):
            for k in range(2):
                w = s0[3 * i + k]
                for a in range(nq):
                    sv[a] += w * hd[i, k, a]
                sv[3 * i + 2] += w * d[3 * i + 2] * off[i, k]
    g = -0.0 * alpha                                      # coefficient of ∂α/∂q
    for a in range(nq):
        sa = sv[a]
        if a < 3:
            if a == 2:
                f[2] += sa
                g -= sa
        elif a < 3 * nn:
            i = a // 3
            r = a % 3
            if r == 2:
                f[a] += sa
                g -= sa
            else:
                lx = d[3 * i] + (X0[i, 0] - X0[0, 0])
                lz = d[3 * i + 1] + (X0[i, 1] - X0[0, 1])
                if r == 0:                               # s_u,x: R e_x = (c, s); ∂ū/∂α = (lz, −lx)
                    fx, fz = c * sa, s * sa
                    g += lz * sa
                else:                                    # R e_z = (−s, c)
                    fx, fz = -s * sa, c * sa
                    g -= lx * sa
                f[3 * i] += fx
                f[3 * i + 1] += fz
                f[0] -= fx
                f[1] -= fz
        else:
            f[a] += sa
    f[0] += g * dz / L2
    f[1] -= g * dx / L2
    f[3] -= g * dz / L2
    f[4] += g * dx / L2
    return alpha


@kernel
def corotated_halves(X0, n_node, n_q, U, K, H, off, order2, V, beta_d, c_factor):
    """All half-bodies at once: internal force (n_h, p), tangent (n_h, p, p) by complex step,
    linear-equivalent local coordinates (n_h, p) and chord rotations α (n_h,).
    U, V (n_h, p) their coordinates and velocities; ``order2``: with the second-order terms
    H, off. Stiffness-proportional damping as the beam kernel: β_d·K·ḋl added to the elastic
    local forces (ḋl by a complex step along V), c_factor·β_d·K to the tangent."""
    n_h, p = U.shape
    h = COMPLEX_STEP
    f = np.zeros((n_h, p))
    Kt = np.zeros((n_h, p, p))
    d_out = np.zeros((n_h, p))
    alpha_out = np.zeros(n_h)
    qc = np.zeros(p, dtype=np.complex128)
    fc = np.zeros(p, dtype=np.complex128)
    dc = np.zeros(p, dtype=np.complex128)
    dl = np.zeros(p, dtype=np.complex128)
    sv = np.zeros(p, dtype=np.complex128)
    s0 = np.zeros(p, dtype=np.complex128)
    kr = np.zeros(p, dtype=np.complex128)
    hd = np.zeros((X0.shape[1], 2, p), dtype=np.complex128)
    for e in range(n_h):
        nq = n_q[e]
        for j in range(p):
            kr[j] = 0.0
        if beta_d > 0.0:
            vmax = 0.0
            for j in range(nq):
                vmax = max(vmax, abs(V[e, j]))
            if vmax > 0.0:
                for j in range(p):
                    qc[j] = U[e, j] + 1j * h * V[e, j]
                _half_force(X0[e], n_node[e], nq, qc, K[e], H[e], off[e], order2, kr, fc, dc, dl, sv, s0, hd)
                for a in range(nq):
                    t = 0.0
                    for b in range(nq):
                        t += K[e, a, b] * dl[b].imag / h
                    kr[a] = beta_d * t
        for k in range(nq):
            for j in range(p):
                qc[j] = U[e, j]
            qc[k] += 1j * h
            al = _half_force(X0[e], n_node[e], nq, qc, K[e], H[e], off[e], order2, kr, fc, dc, dl, sv, s0, hd)
            for j in range(nq):
                Kt[e, j, k] = (1.0 + c_factor * beta_d) * fc[j].imag / h
            if k == 0:
                for j in range(nq):
                    f[e, j] = fc[j].real
                    d_out[e, j] = dl[j].real
                alpha_out[e] = al.real
    return f, Kt, d_out, alpha_out


# --------------------------------------------------------------------------- stress field
@dataclass(frozen=True)
class ModalStressField(StressField):
    """The 3D stress of the reduced leaves (modal stress recovery) and a section view.

    Nodal arrays (n_nodes,): ``leaf``, ``coordinates0`` / ``coordinates`` (n, 3) free and
    current positions (m), ``stress`` (n, 6) Voigt (Pa, in each half-leaf's co-rotated
    frame), ``von_mises_nodal``. Section arrays (n_station,) as ``stress.StressField``:
    one station per mesh section of every leaf: ``x0, x, z, thickness, sigma_top,
    sigma_bottom`` (stress along the leaf, mean over the width of the top / bottom face)
    and ``von_mises`` (largest over the section)."""
    leaf_nodal: np.ndarray = None
    coordinates0: np.ndarray = None
    coordinates: np.ndarray = None
    stress: np.ndarray = None
    von_mises_nodal: np.ndarray = None


# --------------------------------------------------------------------------- the back end
class ModalStructure:
    """The Craig–Bampton leaves of ``design`` as a structure back end of ``model.LeafSpring``
    (``LeafSpring(design, fidelity="modal", ...)``; the interface of ``structure.py``).

    Options: ``resolution`` (coarse | medium | fine) and ``cutoff_hz`` of the reduction,
    ``reduced_body`` (a reduced-body ``.npz`` to use instead of the cache, e.g. one shipped
    in an FMU's resources) and ``cache_dir``; ``second_order=False`` drops the second-order
    path terms (the plain linear body in each chord frame, for the error study). Rear
    mounting: slider only."""

    fidelity = "modal"
    jacobian_key_prefix = ("modal",)    # the kept Jacobian is a BandedLU (``jacobian_arrays``)

    def __init__(self, design, integrator, seat_x_prescribed: bool, *,
                 resolution: str = "coarse", cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                 reduced_body: Optional[str | Path] = None, cache_dir: Optional[str | Path] = None,
                 second_order: bool = True):
        self.design = d = design
        self.second_order = bool(second_order)
        problems = []
        if d.mounting.rear != "slider":
            problems.append(f"mounting.rear = {d.mounting.rear!r}: the modal fidelity has the "
                            "rear slider only")
        if not d.leaves[0].eyes:
            problems.append("leaf[1].eyes = false: the modal fidelity needs the main leaf's eyes")
        if problems:
            raise DesignError(problems)
        self.seat_x_prescribed = bool(seat_x_prescribed)
        self.integrator = integrator
        self.n_leaves = len(d.leaves)
        self.output_layout = OutputLayout(len(d.leaves), len(d.gauges))
        if reduced_body is not None:
            self.reduced = load_body(reduced_body)
            self.reduced_body_path, self.reduced_body_reused = Path(reduced_body), True
            expected = design_hash(d, self.reduced.resolution, self.reduced.cutoff_hz)
            if self.reduced.design_hash != expected:
                raise DesignError(f"reduced_body = {str(reduced_body)!r}: reduced from another design "
                                  f"(hash {self.reduced.design_hash[:16]}, this design's "
                                  f"{expected[:16]}); reduce it again")
        else:
            self.reduced, self.reduced_body_path, self.reduced_body_reused = cached_reduced_spring(
                d, resolution, cutoff_hz, cache_dir)
        self.halves = half_bodies(self.reduced)
        self._number_dofs()
        self.asm = BandedAssembler(self.dofs)
        self._slider_dofs = np.array([self.dofs.rear_eye])
        self._build_contacts()
        self._build_mass()
        self._build_stress()
        lowest = self.n_leaves - 1
        self._seat_point0 = np.array([0.0, self._node_X0[self._clamp_ids[lowest], 1]
                                      - 0.5 * d.leaves[lowest].thickness_centre])
        self._contact_side = np.array([side for _, side, _ in tip_contacts(d)], dtype=float)
        # every contact stays on its one flat master patch (element 0 of its dummy part)
        self.n_contacts = len(self._c_X0)
        self.contact_elem0 = np.zeros(self.n_contacts, dtype=np.int64)
        self.cand_lo = self.cand_hi = self.contact_elem0
        d_ = self.dofs
        self._support_index = np.array([d_.seat_z, d_.seat_x, self.seat_x_prescribed, *d_.front_eye,
                                        *d_.rear_eye, -1, -1], dtype=np.int64)
        self.set_laws(d)

    def set_laws(self, design) -> None:
        """The contact and friction laws of ``design`` (its other fields as built)."""
        self.design = d = design
        c, fr = d.contact, d.friction
        self._law = NormalLaw(c.stiffness, c.exponent, c.linear_stiffness, c.damping, c.damping_ramp)
        self._mu_s = np.full(self.n_contacts, fr.interleaf_static)
        self._mu_d = np.full(self.n_contacts, fr.interleaf_dynamic)
        self.friction_code = MODEL_CODES[fr.model]
        self._beta_d = d.material.stiffness_damping

    # ------------------------------------------------------------------ DOFs
    def _number_dofs(self):
        """Unknowns sorted along x (interface nodes at their x, a half's modes at its chord
        middle, seat x at 0); clamp nodes take the seat's x, z and a zero rotation slot."""
        hb = self.halves
        key = {}                  # (leaf, name) -> node id
        X = []
        for h in range(len(hb.leaf)):
            for j, name in enumerate(hb.names[h]):
                if (hb.leaf[h], name) not in key:
                    key[(hb.leaf[h], name)] = len(X)
                    X.append(hb.X0[h, j])
        self.node_key = key
        X = np.array(X)
        n_node = len(X)
        clamp = np.array([key[(k, "clamp")] for k in range(self.n_leaves)])
        fe, re = key[(0, "eye_front")], key[(0, "eye_rear")]
        items = []
        for i in range(n_node):
            if i in clamp:
                continue
            for j in range(3):
                if i == fe and j < 2:
                    continue
                items.append((X[i, 0], 0, i, j))
        n_modes = hb.n_q - 3 * hb.n_node
        for h in range(len(hb.leaf)):
            xm = 0.5 * (hb.X0[h, 0, 0] + hb.X0[h, 1, 0])
            items += [(xm, 1, h, m) for m in range(n_modes[h])]
        if not self.seat_x_prescribed:
            items.append((0.0, 2, -1, 0))
        items.sort(key=lambda it: (it[0], it[1], it[2], it[3]))
        node_dofs = np.full((n_node, 3), -1, dtype=int)
        mode_dofs = [np.zeros(n, dtype=int) for n in n_modes]
        seat_x = -1
        for k, (_, kind, i, j) in enumerate(items):
            if kind == 0:
                node_dofs[i, j] = k
            elif kind == 1:
                mode_dofs[i][j] = k
            else:
                seat_x = k
        n_unknown = len(items)
        nxt = n_unknown
        seat_z = nxt
        nxt += 1
        if self.seat_x_prescribed:
            seat_x = nxt
            nxt += 1
        node_dofs[clamp, 0] = seat_x
        node_dofs[clamp, 1] = seat_z
        for i in range(n_node):
            for j in range(3):
                if node_dofs[i, j] < 0:
                    node_dofs[i, j] = nxt
                    nxt += 1
        p = hb.K.shape[1]
        body_dofs = np.zeros((len(hb.leaf), p), dtype=int)
        for h in range(len(hb.leaf)):
            nodes = [key[(hb.leaf[h], name)] for name in hb.names[h]]
            idx = np.concatenate([node_dofs[nodes].ravel(), mode_dofs[h]])
            body_dofs[h, :len(idx)] = idx
            body_dofs[h, len(idx):] = idx[0]               # padding: zero force and tangent
        self._body_dofs = body_dofs
        self._node_X0 = X
        self._clamp_ids = clamp
        # contact dofs (for the band)
        cont = []
        for k, side, _ in tip_contacts(self.design):
            tag = "front" if side > 0 else "rear"
            s, m = node_dofs[key[(k, "pad_" + tag)]], node_dofs[key[(k - 1, "contact_" + tag)]]
            cont.append(np.concatenate([s, m, m]))
        self._contact_dofs = np.array(cont, dtype=int).reshape(-1, 9)
        kl = 1
        for b in (body_dofs, self._contact_dofs):
            for row in b:
                row = row[row < n_unknown]
                if len(row):
                    kl = max(kl, int(row.max() - row.min()))
        self.dofs = DofMap(node_dofs=node_dofs, n_unknown=n_unknown, n_all=nxt, seat_x=seat_x,
                           seat_z=seat_z, front_eye=tuple(node_dofs[fe, :2]),
                           rear_eye=tuple(node_dofs[re, :2]), kl=kl)

    def _build_contacts(self):
        """Pad node (slave) against the rigid flat patch of the contact dummy part above."""
        X0, off = [], []
        for k, side, normal in tip_contacts(self.design):
            tag = "front" if side > 0 else "rear"
            ps = self._node_X0[self.node_key[(k, "pad_" + tag)]]
            pm = self._node_X0[self.node_key[(k - 1, "contact_" + tag)]]
            tau = side * np.array([normal[1], -normal[0]])          # outward tangent
            X0.append([ps, pm, pm])
            off.append([[0.0, 0.0], -PATCH_HALF_LENGTH * tau, PATCH_HALF_LENGTH * tau])
        n_c = len(X0)
        self._c_X0 = np.array(X0, dtype=float).reshape(n_c, 3, 2)
        self._c_off = np.array(off, dtype=float).reshape(n_c, 3, 2)
        self._c_arc0 = np.zeros(n_c)
        self._c_len0 = np.full(n_c, 2 * PATCH_HALF_LENGTH)

    def _build_mass(self):
        """Constant Craig–Bampton mass of the unknowns: dense (small), band, and lumped
        diagonal (``_mass``, what the base class reads)."""
        n = self.dofs.n_unknown
        Mfull = np.zeros((self.dofs.n_all, self.dofs.n_all))
        for h in range(len(self.halves.leaf)):
            q = self.halves.n_q[h]
            idx = self._body_dofs[h, :q]
            Mfull[np.ix_(idx, idx)] += self.halves.M[h, :q, :q]
        self._M = M = Mfull[:n, :n].copy()
        self._mass = np.diag(M).copy()
        kl = ku = self.asm.kl
        self._M_band = np.zeros((self.asm.ldab, n))
        i, j = np.nonzero(M)
        if len(i) and np.max(np.abs(i - j)) > kl:
            raise RuntimeError("modal fidelity: mass coupling outside the band")
        self._M_band[ku + i - j, j] = M[i, j]

    def _build_stress(self):
        """Stacked stress shapes of the half-bodies for the outputs, gauges and sections."""
        hb, rs = self.halves, self.reduced
        p = hb.K.shape[1]
        n_max = max(len(n) for n in hb.nodes)
        n_h = len(hb.leaf)
        self._S = np.zeros((n_h, p, n_max, 6))
        self._node_valid = np.zeros((n_h, n_max), bool)
        self._node_x0 = np.zeros((n_h, n_max))
        self._glob = np.zeros((n_h, n_max), dtype=int)
        for h in range(n_h):
            nn = len(hb.nodes[h])
            self._S[h, :hb.n_q[h], :nn] = hb.stress[h]
            self._node_valid[h, :nn] = True
            lf = rs.leaves[hb.leaf[h]]
            g = lf.nodes[hb.nodes[h]]
            self._glob[h, :nn] = g
            self._node_x0[h, :nn] = rs.coordinates[g, 0]
        self._S2 = self._S.reshape(n_h, p, -1)
        # sections of each leaf's structured mesh
        n_t, n_w = rs.resolution.n_thickness, rs.resolution.n_width
        self._sections = []
        for lf in rs.leaves:
            grid = lf.nodes.reshape(-1, n_t + 1, n_w + 1)
            self._sections.append(grid)
        # gauges: mean tangential stress over the width of the gauge's face at the section
        # nearest to its x
        gvec, ghalf = [], []
        for gauge in self.design.gauges:
            k, side = gauge.leaf - 1, 1 if gauge.x >= 0 else -1
            h = int(np.flatnonzero((hb.leaf == k) & (hb.side == side))[0])
            grid = self._sections[k]
            xs = rs.coordinates[grid[:, 0, 0], 0]
            i = int(np.argmin(np.abs(xs - gauge.x)))
            face = grid[i, 0 if gauge.fibre == "bottom" else -1]
            t = self._tangent(grid, i)
            w = np.array([t[0] ** 2, 0.0, t[1] ** 2, 0.0, 2 * t[0] * t[1], 0.0])
            pos = np.searchsorted(self._glob[h, :len(hb.nodes[h])], face)
            vec = np.einsum("pnc,c->p", self._S[h][:, pos], w) / len(face)
            gvec.append(vec)
            ghalf.append(h)
        self._g_vec = np.array(gvec).reshape(-1, p)
        self._g_half = np.array(ghalf, dtype=int)

    def _tangent(self, grid, i):
        c = self.reduced.coordinates
        a, b = max(i - 1, 0), min(i + 1, len(grid) - 1)
        t = c[grid[b, 0, 0], [0, 2]] - c[grid[a, 0, 0], [0, 2]]
        return t / np.linalg.norm(t)

    # ------------------------------------------------------------------ physics
    @property
    def mass(self) -> float:
        """Mass of the leaves outside the clamp (kg), from the reduced bodies' rigid
        translation, less the clamped length."""
        d = self.design
        total = 0.0
        for lf in self.reduced.leaves:
            r = np.zeros(len(lf.mass))
            r[0:3 * lf.n_interface:3] = 1.0
            total += r @ lf.mass @ r
        clamp = sum(d.material.density * d.geometry.width * lf.thickness_centre * d.geometry.clamp_length
                    for lf in d.leaves)
        return float(total - clamp)

    def nodal_displacements(self, u) -> np.ndarray:
        """(n_interface_node, 3) (ux, uz, θ) of the dummy-part nodes."""
        return u[self.dofs.node_dofs]

    def evaluate(self, u, v, state, dt, damping_factor=0.0) -> dict:
        """Internal forces and tangents at u, v with the friction history of ``state``
        (the dict of ``structure.py``)."""
        d = self.design
        U = u[self._body_dofs]
        hb = self.halves
        f_b, K_b, local, alpha = corotated_halves(hb.X0, hb.n_node, hb.n_q, U, hb.K, hb.H,
                                                  hb.offset, self.second_order,
                                                  v[self._body_dofs], self._beta_d, damping_factor)
        blocks = [(self._body_dofs, f_b, K_b)]
        dofs_c = self._contact_dofs
        cres = node_to_segment(self._c_X0, u[dofs_c], v[dofs_c], self._c_off, self._contact_side,
                               self._c_arc0, self._c_len0, self._law, state.contact_f,
                               state.contact_S, state.contact_stick, self._mu_s, self._mu_d,
                               d.friction, dt)
        blocks.append((dofs_c, cres.f, cres.K + damping_factor * cres.C))
        rx, rz = self.dofs.rear_eye
        fr = d.friction
        f_s, K_s, *slider = joints.slider(u[rx], u[rz], state.slider_f, state.slider_S,
                                          state.slider_stick, fr.shackle_static, fr.shackle_dynamic,
                                          self.friction_code, fr.stick_stiffness, dt,
                                          fr.stiction_velocity, fr.transition_velocity,
                                          v[rz], self._beta_d, damping_factor)
        blocks.append((self._slider_dofs, f_s[None], K_s[None]))
        R, band, K_uk, K_ku, K_kk = self.asm.assemble(blocks)
        return dict(R=R, band=band, K_uk=K_uk, K_ku=K_ku, K_kk=K_kk, local=local, length=alpha,
                    contact=cres, slider=slider, f_e=f_b)

    def _stress_nodal(self, local):
        """(n_h, n_max, 6) nodal stress of every half from its local coordinates."""
        s = np.einsum("hp,hpn->hn", local, self._S2)
        return s.reshape(self._S.shape[0], -1, 6)

    def outputs(self, state, ev) -> np.ndarray:
        """The outputs vector of the evaluation ``ev`` at ``state``."""
        # wind-up moment about the seat point: the half-bodies' forces at their clamp nodes
        fc = ev["f_e"][:, :3]                                             # (n_h, 3)
        r = self.halves.X0[:, 0, :] - self._seat_point0                  # clamp node − seat
        My = float(np.sum(fc[:, 2] + r[:, 0] * fc[:, 1] - r[:, 1] * fc[:, 0]))
        vm = von_mises(self._stress_nodal(ev["local"]))                   # (n_h, n_max)
        vm = np.where(self._node_valid, vm, 0.0)
        i = int(np.argmax(vm))
        h, j = np.unravel_index(i, vm.shape)
        per_half = vm.max(axis=1)
        per_leaf = np.zeros(self.n_leaves)
        np.maximum.at(per_leaf, self.halves.leaf, per_half)
        out = np.zeros(self.output_layout.size)
        s_ft, _, _, s_N = ev["slider"]
        support_outputs(ev["R"], state.u, self._support_index, s_ft, s_N, state.energy, out)
        out[MY] = My
        out[STRESS:STRESS + 3] = vm[h, j], self.halves.leaf[h] + 1, self._node_x0[h, j]
        out[N_SCALAR:N_SCALAR + self.n_leaves] = per_leaf
        out[N_SCALAR + self.n_leaves:] = np.einsum("gp,gp->g", ev["local"][self._g_half], self._g_vec)
        return out

    def stress_field(self, state) -> ModalStressField:
        """The 3D von Mises field of the current state (modal stress recovery) with the
        section view of ``stress.StressField``."""
        local, alpha = state.field_forces
        u = state.u
        rs, hb = self.reduced, self.halves
        n = len(rs.coordinates)
        stress = np.zeros((n, 6))
        pos = rs.coordinates.copy()
        leaf = np.zeros(n, dtype=int)
        sn = self._stress_nodal(local)
        for h in range(len(hb.leaf)):                       # per half-body (8), vectorised inside
            nn = len(hb.nodes[h])
            g = self._glob[h, :nn]
            stress[g] = sn[h, :nn]
            leaf[g] = hb.leaf[h]
            q = hb.n_q[h]
            disp = np.tensordot(local[h, :q], hb.displacement[h], axes=1)      # (nn, 3) local
            C0 = hb.X0[h, 0]
            uc = u[self._body_dofs[h, :2]]
            rel = np.column_stack([rs.coordinates[g, 0] - C0[0] + disp[:, 0],
                                   rs.coordinates[g, 2] - C0[1] + disp[:, 2]])
            c, s = np.cos(alpha[h]), np.sin(alpha[h])
            pos[g, 0] = C0[0] + uc[0] + c * rel[:, 0] - s * rel[:, 1]
            pos[g, 2] = C0[1] + uc[1] + s * rel[:, 0] + c * rel[:, 1]
            pos[g, 1] = rs.coordinates[g, 1] + disp[:, 1]
        vm = von_mises(stress)
        # section view
        L, X0s, Xs, Zs, T, top, bot, vms = [], [], [], [], [], [], [], []
        for k, grid in enumerate(self._sections):
            mid = grid[:, grid.shape[1] // 2, grid.shape[2] // 2]
            L.append(np.full(len(grid), k))
            X0s.append(rs.coordinates[mid, 0])
            Xs.append(pos[mid, 0])
            Zs.append(pos[mid, 2])
            T.append(rs.coordinates[grid[:, -1, 0], 2] - rs.coordinates[grid[:, 0, 0], 2])
            tang = np.array([self._tangent(grid, i) for i in range(len(grid))])       # (n_s, 2)
            w = np.stack([tang[:, 0] ** 2, 0 * tang[:, 0], tang[:, 1] ** 2, 0 * tang[:, 0],
                          2 * tang[:, 0] * tang[:, 1], 0 * tang[:, 0]], axis=1)      # (n_s, 6)
            top.append(np.einsum("swc,sc->s", stress[grid[:, -1]], w) / grid.shape[2])
            bot.append(np.einsum("swc,sc->s", stress[grid[:, 0]], w) / grid.shape[2])
            vms.append(vm[grid.reshape(len(grid), -1)].max(axis=1))
        cat = np.concatenate
        return ModalStressField(
            leaf=cat(L), x0=cat(X0s), x=cat(Xs), z=cat(Zs), thickness=np.abs(cat(T)),
            sigma_top=cat(top), sigma_bottom=cat(bot), von_mises=cat(vms), leaf_nodal=leaf,
            coordinates0=rs.coordinates.copy(), coordinates=pos, stress=stress, von_mises_nodal=vm)

    def static_stiffness(self, u, before, h) -> float:
        """dFz/dz at u after a step of size h from the friction history ``before``."""
        ev = self.evaluate(u, np.zeros_like(u), before, h, 0.0)
        iz = self.dofs.seat_z - self.dofs.n_unknown
        lu = BandedLU(ev["band"].copy(), self.asm.kl, self.asm.ku)
        return (float(ev["K_kk"][iz, iz] - ev["K_ku"][iz] @ lu.solve(ev["K_uk"][:, iz]))
                if lu.ok else float("nan"))

    # ------------------------------------------------------------------ stepping
    def run(self, state, k, h, z, x, quasi_static, record) -> tuple:
        """Step k of a path (one per call; in Python), recorded: (k + 1, False, the new
        State), or (k, True, ``state``) if it did not converge (the driver cuts it)."""
        try:
            new = self.step(state, h[k], z[k], x[k], quasi_static)
        except (NotConverged, ZeroDivisionError, FloatingPointError):
            return k, True, state
        record.sample(k, new)
        return k + 1, False, new

    # ---- the kept Jacobian (a BandedLU, key ("modal", quasi_static, h)) in state_arrays ----

    def jacobian_arrays(self, jacobian) -> tuple:
        """The kept BandedLU (None: zeros) as (lu (n, 2kl+ku+1): its LAPACK band,
        transposed, piv (n,) int32: its 0-based pivots)."""
        n, kl, ku = self.dofs.n_unknown, self.asm.kl, self.asm.ku
        if jacobian is None:
            return np.zeros((n, 2 * kl + ku + 1)), np.zeros(n, dtype=np.int32)
        return jacobian.lu.T, jacobian.piv.astype(np.int32)

    def jacobian_of(self, lu, piv):
        return BandedLU.of_factors(lu.T, piv, self.asm.kl, self.asm.ku)

    def pivot_problems(self, piv) -> list:
        """Problems of the 0-based pivots (n,) of a BandedLU: row j swapped with row
        piv[j] in [j, min(n - 1, j + kl)]."""
        first = np.arange(len(piv))
        return range_problems("jacobian.piv", piv, first, np.minimum(len(piv) - 1, first + self.asm.kl),
                               "scipy's 0-based band pivots")

    def step(self, state, h, z_end, x_end, quasi_static, with_stiffness=False):
        """One step in Python on this structure's Newton; the new State (its stiffness
        computed when first read). Raises NotConverged."""
        u, v, a, ev, lu, key = self._newton(state, h, z_end, x_end, quasi_static)
        new = copy.copy(state)
        n = self.dofs.n_unknown
        dz = z_end - float(state.u[self.dofs.seat_z])
        if abs(dz) > (SECANT_MIN_DZ if quasi_static else SECANT_MIN_DZ_DYNAMIC):
            new.dudz = (u[:n] - state.u[:n]) / dz        # secant predictor for the next step
        new.u, new.t = u, state.t + h
        if quasi_static:
            new.v = np.zeros_like(u)
            new.a = np.zeros_like(u)
        else:
            new.v, new.a = v, a
        new.f0 = ev["R"]
        new.jacobian, new.jacobian_key = lu, key
        commit(self, new, ev)
        keep_tangent(new, state, h)
        new.outputs = self.outputs(new, ev)
        new.field_forces = (ev["local"], ev["length"])
        return new

    def _predict(self, state, h, z_end, x_end, quasi_static):
        """Predictor of a step: u, v, a (n_all,) with the known DOFs at the step's end
        (as ``step_kernel.advance``: the secant du/dz quasi-statically, in dynamics
        constant velocity plus the static following of how far the seat leads it)."""
        n, d = self.dofs.n_unknown, self.dofs
        ga = self.integrator
        u0, v0, a0 = state.u, state.v, state.a
        u = u0.copy()
        u[n:] = 0.0
        u[d.seat_z] = z_end
        if self.seat_x_prescribed:
            u[d.seat_x] = x_end
        v = np.zeros_like(u0)
        a = np.zeros_like(u0)
        dz = z_end - u0[d.seat_z]
        if quasi_static:
            u[:n] = u0[:n] + state.dudz * dz
        else:
            v[n:] = (u[n:] - u0[n:]) / h
            newmark_predict(u, v, a, u0, v0, a0, state.dudz, dz - h * v0[d.seat_z], h, ga.beta,
                            ga.gamma, n)
        return u, v, a

    # ------------------------------------------------------------------ Newton
    def _newton(self, state, h, z_end, x_end, quasi_static):
        """One step from ``state`` (as the base class's: modified Newton keeping the
        factorised Jacobian while the residual contracts fast), on this structure's
        ``_evaluate`` and with the consistent (full) Craig–Bampton mass in dynamics.
        Returns u, v, a, the evaluation, the factorised Jacobian and its key."""
        n = self.dofs.n_unknown
        ga = self.integrator
        u0, v0, a0 = state.u, state.v, state.a
        u, v, a = self._predict(state, h, z_end, x_end, quasi_static)
        if quasi_static:
            damping = mass_coef = 0.0
        else:
            damping = ga.gamma / (ga.beta * h)
            mass_coef = (1 - ga.alpha_m) / (ga.beta * h * h)
        am, af = ga.alpha_m, ga.alpha_f
        rtol = RTOL_STATIC if quasi_static else RTOL_DYNAMIC
        key = ("modal", True, 0.0) if quasi_static else ("modal", False, h)
        lu = state.jacobian if state.jacobian_key == key else None
        fresh, norm_prev, mask_prev, last = False, np.inf, None, None
        norm = np.inf
        for it in range(MAX_NEWTON):
            ev = self.evaluate(u, v, state, h, damping)
            R = ev["R"]
            if quasi_static:
                res = R[:n].copy()
            else:
                res = (self._M @ ((1 - am) * a[:n] + am * a0[:n]) + (1 - af) * R[:n]
                       + af * state.f0[:n])
            norm = float(np.max(np.abs(res)))
            if not np.isfinite(norm):
                norm = np.inf
            scale = max(FORCE_FLOOR, float(np.max(np.abs(R[n:])))) if np.isfinite(norm) else 0.0
            c = ev["contact"]
            mask = np.concatenate([c.stick, c.F_n > 0, [ev["slider"][2]]])
            settled = mask_prev is None or np.array_equal(mask, mask_prev) or it >= MAX_NEWTON // 2
            if norm <= rtol * scale and settled:
                return u, v, a, ev, lu, key
            if lu is not None and not fresh and norm > CONTRACTION * norm_prev and last is not None:
                u, v, a, ev, res, norm, mask = last      # the kept Jacobian did not contract
                lu = None
            mask_prev = mask
            if lu is None:
                if not np.isfinite(norm):
                    raise NotConverged("non-finite residual")
                if quasi_static:
                    jac = ev["band"].copy()
                else:
                    jac = (1 - af) * ev["band"] + mass_coef * self._M_band
                lu = BandedLU(jac, self.asm.kl, self.asm.ku)
                if not lu.ok:
                    raise NotConverged("singular Jacobian")
                fresh = True
            else:
                fresh = False
            norm_prev = norm
            last = (u.copy(), v.copy(), a.copy(), ev, res, norm, mask)
            du = lu.solve(-res)
            u[:n] += du
            if not quasi_static:
                a[:n] = (u[:n] - u0[:n] - h * v0[:n] - h * h * (0.5 - ga.beta) * a0[:n]) / (ga.beta * h * h)
                v[:n] = v0[:n] + h * ((1 - ga.gamma) * a0[:n] + ga.gamma * a[:n])
        raise NotConverged(f"no convergence in {MAX_NEWTON} iterations (residual {norm:.3g} N, "
                            f"tolerance {rtol * scale:.3g} N)")

    def mass_matrix(self, keep):
        """The consistent Craig–Bampton mass of the kept unknowns (for ``modes``)."""
        return self._M[np.ix_(keep, keep)]


class _ModalFidelity(type):
    def __instancecheck__(cls, obj):
        return isinstance(getattr(obj, "structure", None), ModalStructure)


class ModalLeafSpring(metaclass=_ModalFidelity):
    """The type of a ``LeafSpring`` of fidelity "modal" (``isinstance(spring,
    ModalLeafSpring)``: it holds a ``ModalStructure``); make one with
    ``LeafSpring(design, fidelity="modal", ...)``. A marker only, so that this module
    need not import the driver (which imports it)."""

    def __new__(cls, *args, **kwargs):
        raise TypeError('ModalLeafSpring is a type to test against; make the spring with '
                        'LeafSpring(design, fidelity="modal", ...)')
