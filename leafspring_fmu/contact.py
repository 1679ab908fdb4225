"""Interleaf contact: normal law and node-to-segment kinematics over all contacts
(numba-compiled).

A contact is a slave point P of a lower leaf — a node of its top fibre inside the
overlap, or the pad top at its tip — (rigidly offset from its node, rotating with it)
against the bottom fibre of the leaf above, given as up to two consecutive master
segments A–B and B–C (the points offset from the master nodes by half the thickness).
The kernel picks the segment P lies over at every evaluation: A–B unless P projects
beyond B and a second segment exists (``len0[c, 1] > 0``); beyond the window's ends the
segment is extended. With τ = (B − A)/L and the upward normal ν of the chosen segment
A–B, the gap is g = (A − P)·ν (negative = penetration g_N = −g), the position on the
segment ξ = (P − A)·τ / L and the slip coordinate is the master material arc coordinate
S = S_A + ξ·L0.

Normal force (docs/specification.md §4.2): F_n = k·g_N^e + k_lin·g_N − c·step(g_N; 0, d)·ġ, ≥ 0.
Generalised internal force f = −F_n·∂g/∂y + f_t·∂S/∂y (y = P, A, B) mapped to the
twelve nodal DOFs [slave (ux, uz, θ), master a, master b, master c]. The consistent
tangent, including the return-mapped friction, is obtained by complex-step
differentiation (exact to round-off): every branch is decided on real parts. An open
contact (g ≥ 0) costs its real kinematics only (``_contact_gap``): the kernel returns the
tangents of the penetrating contacts only (``active``), so their assembly skips the
open ones.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .friction import MODEL_CODES, friction_force
from .jit import inlined, kernel

COMPLEX_STEP = 1e-30
N_POINT, N_DOF = 4, 12          # slave, master a, b, c; their (ux, uz, θ)


@dataclass(frozen=True)
class NormalLaw:
    """F = k·g^e + k_lin·g (+ damping c ramped in over ``ramp`` of penetration), SI."""
    stiffness: float
    exponent: float
    linear_stiffness: float
    damping: float
    ramp: float


@dataclass
class ContactResult:
    f: np.ndarray        # (n, p) generalised internal force (p = 9 or 12 DOFs, as given)
    K: np.ndarray        # (n, p, p) tangent ∂f/∂q (zero for open contacts)
    C: np.ndarray        # (n, p, p) damping matrix ∂f/∂q̇
    gap: np.ndarray      # (n,)
    F_n: np.ndarray      # (n,)
    S: np.ndarray        # (n,) slip coordinate
    f_t: np.ndarray      # (n,) friction force conjugate to S
    stick: np.ndarray    # (n,) bool
    xi: np.ndarray       # (n,)


@inlined
def _contact_gap(c, q, X0, offset0, side, arc0, len0, px, pz):
    """The real kinematics of contact c at the nodal displacements q (n, 12): (g, ξ, S,
    master segment) as ``_contact_force`` decides them, in real arithmetic (what an
    open contact costs). px, pz: (4,) work arrays."""
    for i in range(N_POINT):
        cs, sn = np.cos(q[c, 3 * i + 2]), np.sin(q[c, 3 * i + 2])
        px[i] = X0[c, i, 0] + q[c, 3 * i] + offset0[c, i, 0] * cs - offset0[c, i, 1] * sn
        pz[i] = X0[c, i, 1] + q[c, 3 * i + 1] + offset0[c, i, 0] * sn + offset0[c, i, 1] * cs
    seg = 0
    if len0[c, 1] > 0.0:
        bx, bz = px[2] - px[1], pz[2] - pz[1]
        if (px[0] - px[1]) * bx + (pz[0] - pz[1]) * bz > bx * bx + bz * bz:
            seg = 1                                       # P lies beyond B: segment B–C
    ia, ib = 1 + seg, 2 + seg
    dx, dz = px[ib] - px[ia], pz[ib] - pz[ia]
    L = np.sqrt(dx * dx + dz * dz)
    tx, tz = dx / L, dz / L
    apx, apz = px[ia] - px[0], pz[ia] - pz[0]             # A - P
    g = side[c] * (apz * tx - apx * tz)
    xi = -(apx * tx + apz * tz) / L
    return g, xi, arc0[c, seg] + xi * len0[c, seg], seg


@kernel
def _contact_kernel(X0, q, qdot, offset0, side, arc0, len0, k_n, expo, k_lin, c_damp, ramp_len,
                    f_old, S_old, stick_old, mu_s, mu_d, model, k_t, v_s, v_t, dt, c_factor,
                    with_tangent):
    """All contacts: X0, offset0 (n, 4, 2), q, qdot (n, 12), arc0, len0 (n, 2) (see
    ``node_to_segment``). Returns f (n, 12); the tangents K + c_factor·C and C
    (n_a, 12, 12) of the n_a contacts ``active`` (n_a,) that penetrate (none without
    ``with_tangent``; zero where the damping cancels the force); gap, F_n, S, f_t,
    stick, ξ (n,). An open contact costs its real kinematics only (``_contact_gap``)."""
    n = q.shape[0]
    h = COMPLEX_STEP
    f = np.zeros((n, N_DOF))
    gap = np.zeros(n)
    Fn_out = np.zeros(n)
    S_out = np.zeros(n)
    ft_out = np.zeros(n)
    stick_out = np.ones(n, dtype=np.bool_)
    xi_out = np.zeros(n)
    seg_of = np.zeros(n, dtype=np.int64)
    active = np.empty(n, dtype=np.int64)
    rx = np.zeros(N_POINT)
    rz = np.zeros(N_POINT)
    n_a = 0
    for c in range(n):                       # the real kinematics of all: gaps, the active set
        g, xi, S, seg = _contact_gap(c, q, X0, offset0, side, arc0, len0, rx, rz)
        gap[c] = g
        S_out[c] = S
        xi_out[c] = xi
        seg_of[c] = seg
        if g < 0.0:
            active[n_a] = c
            n_a += 1
    m = n_a if with_tangent else 0
    K = np.zeros((m, N_DOF, N_DOF))
    C = np.zeros((m, N_DOF, N_DOF))
    qc = np.zeros(N_DOF, dtype=np.complex128)
    fc = np.zeros(N_DOF, dtype=np.complex128)
    px = np.zeros(N_POINT, dtype=np.complex128)
    pz = np.zeros(N_POINT, dtype=np.complex128)
    ox = np.zeros(N_POINT, dtype=np.complex128)
    oz = np.zeros(N_POINT, dtype=np.complex128)
    vx = np.zeros(N_POINT, dtype=np.complex128)
    vz = np.zeros(N_POINT, dtype=np.complex128)
    cos_th = np.zeros(N_POINT)
    sin_th = np.zeros(N_POINT)
    dg = np.zeros(N_DOF)
    dS = np.zeros(N_DOF)
    for a in range(n_a):                     # forces and tangents of the penetrating ones
        c = active[a]
        seg = seg_of[c]
        ia, ib = 1 + seg, 2 + seg
        skip = 9 if seg == 0 else 3          # the DOFs of the master node the segment leaves out
        c_eff, phi = 0.0, 0.0
        for i in range(N_POINT):
            cos_th[i] = np.cos(q[c, 3 * i + 2])
            sin_th[i] = np.sin(q[c, 3 * i + 2])
        for j in range(N_DOF):
            dg[j] = 0.0
            dS[j] = 0.0
        for p in range(N_DOF):
            if skip <= p < skip + 3:
                continue
            for j in range(N_DOF):
                qc[j] = q[c, j]
            qc[p] += 1j * h
            for i in range(N_POINT):
                # cos/sin of θ + i·h to first order (exact for a complex step)
                dth = qc[3 * i + 2].imag
                cs = cos_th[i] - 1j * dth * sin_th[i]
                sn = sin_th[i] + 1j * dth * cos_th[i]
                ox[i] = offset0[c, i, 0] * cs - offset0[c, i, 1] * sn
                oz[i] = offset0[c, i, 0] * sn + offset0[c, i, 1] * cs
                px[i] = X0[c, i, 0] + qc[3 * i] + ox[i]
                pz[i] = X0[c, i, 1] + qc[3 * i + 1] + oz[i]
            dx, dz = px[ib] - px[ia], pz[ib] - pz[ia]
            L2 = dx * dx + dz * dz
            Lr = np.sqrt(L2.real)
            L = Lr + 1j * (L2.imag / (2.0 * Lr))            # sqrt to first order in the step
            tx, tz = dx / L, dz / L
            nx, nz = -side[c] * tz, side[c] * tx
            apx, apz = px[ia] - px[0], pz[ia] - pz[0]          # A - P
            g = apx * nx + apz * nz
            xi = -(apx * tx + apz * tz) / L
            # point velocities (rigid offsets rotate with their nodes)
            for i in range(N_POINT):
                w = qdot[c, 3 * i + 2]
                vx[i] = qdot[c, 3 * i] - w * oz[i]
                vz[i] = qdot[c, 3 * i + 1] + w * ox[i]
            g_dot = ((vx[ia] - vx[0]) * nx + (vz[ia] - vz[0]) * nz
                     - (apx * tx + apz * tz) * (nx * (vx[ib] - vx[ia]) + nz * (vz[ib] - vz[ia])) / L)
            Fn = 0.0 * g
            ramp = 0.0 * g
            if g.real < 0.0:
                gN = -g
                pw = gN.real ** expo
                Fn = k_n * (pw + 1j * (expo * pw / gN.real) * gN.imag) + k_lin * gN
                x = gN / ramp_len
                if x.real >= 1.0:
                    ramp = 1.0 + 0.0 * g
                else:
                    ramp = x * x * (3.0 - 2.0 * x)
                Fn = Fn - c_damp * ramp * g_dot
                if Fn.real <= 0.0:
                    Fn = 0.0 * g
            S = arc0[c, seg] + xi * len0[c, seg]
            ft = 0.0 * g
            stick = True
            if Fn.real > 0.0:
                ft, stick = friction_force(model, f_old[c] + 0.0j, S - S_old[c], Fn, stick_old[c],
                                           mu_s[c], mu_d[c], k_t, dt, v_s, v_t)
            for j in range(N_DOF):
                fc[j] = 0.0
            if Fn.real > 0.0:
                gL = g / L
                ftL = ft * len0[c, seg]
                # ∂g/∂y and ∂ξ/∂y for y = P, A, B (the chosen segment's ends)
                for i in range(3):
                    if i == 0:
                        node = 0
                        dgx, dgz = -nx, -nz
                        dxx, dxz = tx / L, tz / L
                    elif i == 1:
                        node = ia
                        dgx, dgz = (1.0 - xi) * nx, (1.0 - xi) * nz
                        dxx = (-(1.0 - xi) * tx + gL * nx) / L
                        dxz = (-(1.0 - xi) * tz + gL * nz) / L
                    else:
                        node = ib
                        dgx, dgz = xi * nx, xi * nz
                        dxx = (-gL * nx - xi * tx) / L
                        dxz = (-gL * nz - xi * tz) / L
                    fx = -Fn * dgx + ftL * dxx
                    fz = -Fn * dgz + ftL * dxz
                    fc[3 * node] = fx
                    fc[3 * node + 1] = fz
                    fc[3 * node + 2] = -fx * oz[node] + fz * ox[node]
            if p == 0:                           # the real parts (the same in every direction)
                for j in range(N_DOF):
                    f[c, j] = fc[j].real
                gap[c] = g.real                  # as the friction force was mapped with
                S_out[c] = S.real
                xi_out[c] = xi.real
                Fn_out[c] = Fn.real
                ft_out[c] = ft.real
                stick_out[c] = stick
            if not with_tangent or Fn.real <= 0.0:
                break                            # residual only, or no force: no tangent
            if p == 0:
                c_eff = c_damp * ramp.real
                # ∂f_t/∂F_n: zero in stick, f_t/F_n in slip (and for the ADAMS law)
                if model != 0 or not stick:
                    phi = ft.real / Fn.real
            for j in range(N_DOF):
                K[a, j, p] = fc[j].imag / h
            dg[p] = g.imag / h
            dS[p] = S.imag / h
        if m > 0:
            # C = ∂f/∂F_n ⊗ ∂F_n/∂q̇ with ∂F_n/∂q̇ = −c·ramp·∂g/∂q
            for i in range(N_DOF):
                for j in range(N_DOF):
                    C[a, i, j] = c_eff * (dg[i] - phi * dS[i]) * dg[j]
                    K[a, i, j] += c_factor * C[a, i, j]
    return f, K, C, active[:n_a], gap, Fn_out, S_out, ft_out, stick_out, xi_out


def node_to_segment(X0, q, qdot, offset0, side, arc0, len0, law: NormalLaw,
                    f_old, S_old, stick_old, mu_s, mu_d, friction, dt) -> ContactResult:
    """Contact forces and tangents.

    X0: (n, 3, 2) free positions of [slave, master a, master b] (one master segment) or
    (n, 4, 2) with master c (two segments A–B, B–C); q, qdot: (n, 9) or (n, 12) nodal
    displacements and velocities; offset0: the free-shape offsets of [slave point,
    fibre at a, b (, c)] as X0; side: (n,) ±1; arc0, len0: (n,) master segment arc start
    and length, or (n, 2) per segment (len0[:, 1] = 0: one segment); f_old, S_old,
    stick_old: committed friction state (n,); friction: the ``Friction`` design record;
    dt: time step (s) for slip rates. The tangents of open contacts are zero.
    """
    X0, q, qdot, offset0 = (np.asarray(a, dtype=float) for a in (X0, q, qdot, offset0))
    n, p = q.shape
    arc0, len0 = (np.asarray(a, dtype=float).reshape(n, -1) for a in (arc0, len0))
    if p == 9:                        # one segment: a degenerate second one on node b
        X0 = np.concatenate([X0, X0[:, 2:3]], axis=1)
        offset0 = np.concatenate([offset0, offset0[:, 2:3]], axis=1)
        q = np.concatenate([q, q[:, 6:9]], axis=1)
        qdot = np.concatenate([qdot, qdot[:, 6:9]], axis=1)
    if arc0.shape[1] == 1:
        arc0 = np.concatenate([arc0, arc0 + len0], axis=1)
        len0 = np.concatenate([len0, np.zeros((n, 1))], axis=1)
    f, K_a, C_a, active, *rest = _contact_kernel(
        X0, q, qdot, offset0, side, arc0, len0, law.stiffness, law.exponent,
        law.linear_stiffness, law.damping, law.ramp, f_old, S_old, stick_old, mu_s, mu_d,
        MODEL_CODES[friction.model], friction.stick_stiffness, friction.stiction_velocity,
        friction.transition_velocity, dt, 0.0, True)
    K, C = np.zeros((n, N_DOF, N_DOF)), np.zeros((n, N_DOF, N_DOF))
    K[active], C[active] = K_a, C_a
    return ContactResult(f[:, :p], K[:, :p, :p], C[:, :p, :p], *rest)
