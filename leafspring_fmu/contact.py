"""Interleaf contact: normal law and node-to-segment kinematics over all contacts
(numba-compiled).

A contact is the pad top point P of a lower leaf's tip (rigidly offset from its node,
rotating with it) against the bottom-fibre segment A–B of the leaf above (A, B offset
from the master element's nodes by half the thickness). With τ = (B − A)/L and the
upward normal ν, the gap is g = (A − P)·ν (negative = penetration g_N = −g), the
position on the segment ξ = (P − A)·τ / L and the slip coordinate is the master
material arc coordinate S = S_A + ξ·L0.

Normal force (docs/specification.md §4.2): F_n = k·g_N^e + k_lin·g_N − c·step(g_N; 0, d)·ġ, ≥ 0.
Generalised internal force f = −F_n·∂g/∂y + f_t·∂S/∂y (y = P, A, B) mapped to the
nine nodal DOFs [slave (ux, uz, θ), master a, master b]. The consistent tangent,
including the return-mapped friction, is obtained by complex-step differentiation
(exact to round-off): every branch is decided on real parts.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .friction import MODEL_CODES, friction_force
from .jit import kernel

COMPLEX_STEP = 1e-30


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
    f: np.ndarray        # (n, 9) generalised internal force
    K: np.ndarray        # (n, 9, 9) tangent ∂f/∂q
    C: np.ndarray        # (n, 9, 9) damping matrix ∂f/∂q̇
    gap: np.ndarray      # (n,)
    F_n: np.ndarray      # (n,)
    S: np.ndarray        # (n,) slip coordinate
    f_t: np.ndarray      # (n,) friction force conjugate to S
    stick: np.ndarray    # (n,) bool
    xi: np.ndarray       # (n,)


@kernel
def _contact_kernel(X0, q, qdot, offset0, side, arc0, len0, k_n, expo, k_lin, c_damp, ramp_len,
                    f_old, S_old, stick_old, mu_s, mu_d, model, k_t, v_s, v_t, dt, with_tangent=True):
    n = q.shape[0]
    h = COMPLEX_STEP
    f = np.zeros((n, 9))
    m = n if with_tangent else 0
    K = np.zeros((m, 9, 9))
    C = np.zeros((m, 9, 9))
    gap = np.zeros(n)
    Fn_out = np.zeros(n)
    S_out = np.zeros(n)
    ft_out = np.zeros(n)
    stick_out = np.ones(n, dtype=np.bool_)
    xi_out = np.zeros(n)
    qc = np.zeros(9, dtype=np.complex128)
    px = np.zeros(3, dtype=np.complex128)
    pz = np.zeros(3, dtype=np.complex128)
    ox = np.zeros(3, dtype=np.complex128)
    oz = np.zeros(3, dtype=np.complex128)
    fc = np.zeros(9, dtype=np.complex128)
    dg = np.zeros(9)
    dS = np.zeros(9)
    cos_th = np.zeros(3)
    sin_th = np.zeros(3)
    vx = np.zeros(3, dtype=np.complex128)
    vz = np.zeros(3, dtype=np.complex128)
    for c in range(n):
        c_eff, phi = 0.0, 0.0
        for i in range(3):
            cos_th[i] = np.cos(q[c, 3 * i + 2])
            sin_th[i] = np.sin(q[c, 3 * i + 2])
        for p in range(9):
            for j in range(9):
                qc[j] = q[c, j]
            qc[p] += 1j * h
            for i in range(3):
                # cos/sin of θ + i·h to first order (exact for a complex step)
                dth = qc[3 * i + 2].imag
                cs = cos_th[i] - 1j * dth * sin_th[i]
                sn = sin_th[i] + 1j * dth * cos_th[i]
                ox[i] = offset0[c, i, 0] * cs - offset0[c, i, 1] * sn
                oz[i] = offset0[c, i, 0] * sn + offset0[c, i, 1] * cs
                px[i] = X0[c, i, 0] + qc[3 * i] + ox[i]
                pz[i] = X0[c, i, 1] + qc[3 * i + 1] + oz[i]
            dx, dz = px[2] - px[1], pz[2] - pz[1]
            L2 = dx * dx + dz * dz
            Lr = np.sqrt(L2.real)
            L = Lr + 1j * (L2.imag / (2.0 * Lr))            # sqrt to first order in the step
            tx, tz = dx / L, dz / L
            nx, nz = -side[c] * tz, side[c] * tx
            apx, apz = px[1] - px[0], pz[1] - pz[0]            # A - P
            g = apx * nx + apz * nz
            xi = -(apx * tx + apz * tz) / L
            # point velocities (rigid offsets rotate with their nodes)
            for i in range(3):
                w = qdot[c, 3 * i + 2]
                vx[i] = qdot[c, 3 * i] - w * oz[i]
                vz[i] = qdot[c, 3 * i + 1] + w * ox[i]
            g_dot = ((vx[1] - vx[0]) * nx + (vz[1] - vz[0]) * nz
                     - (apx * tx + apz * tz) * (nx * (vx[2] - vx[1]) + nz * (vz[2] - vz[1])) / L)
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
            S = arc0[c] + xi * len0[c]
            ft = 0.0 * g
            stick = True
            if Fn.real > 0.0:
                ft, stick = friction_force(model, f_old[c] + 0.0j, S - S_old[c], Fn, stick_old[c],
                                           mu_s[c], mu_d[c], k_t, dt, v_s, v_t)
            gL = g / L
            # ∂g/∂y and ∂ξ/∂y for y = P, A, B
            dgx = (-nx, (1.0 - xi) * nx, xi * nx)
            dgz = (-nz, (1.0 - xi) * nz, xi * nz)
            dxx = (tx / L, (-(1.0 - xi) * tx + gL * nx) / L, (-gL * nx - xi * tx) / L)
            dxz = (tz / L, (-(1.0 - xi) * tz + gL * nz) / L, (-gL * nz - xi * tz) / L)
            ftL = ft * len0[c]
            for i in range(3):
                fx = -Fn * dgx[i] + ftL * dxx[i]
                fz = -Fn * dgz[i] + ftL * dxz[i]
                fc[3 * i] = fx
                fc[3 * i + 1] = fz
                fc[3 * i + 2] = -fx * oz[i] + fz * ox[i]
            if with_tangent:
                for j in range(9):
                    K[c, j, p] = fc[j].imag / h
            dg[p] = g.imag / h
            dS[p] = S.imag / h
            if p == 0:
                for j in range(9):
                    f[c, j] = fc[j].real
                gap[c] = g.real
                Fn_out[c] = Fn.real
                S_out[c] = S.real
                ft_out[c] = ft.real
                stick_out[c] = stick
                xi_out[c] = xi.real
                c_eff = c_damp * ramp.real if Fn.real > 0.0 else 0.0
                # ∂f_t/∂F_n: zero in stick, f_t/F_n in slip (and for the ADAMS law)
                if Fn.real > 0.0 and (model != 0 or not stick):
                    phi = ft.real / Fn.real
                if g.real >= 0.0 or not with_tangent:
                    break                       # open: no force, no tangent
        # C = ∂f/∂F_n ⊗ ∂F_n/∂q̇ with ∂F_n/∂q̇ = −c·ramp·∂g/∂q
        if with_tangent:
            for i in range(9):
                for j in range(9):
                    C[c, i, j] = c_eff * (dg[i] - phi * dS[i]) * dg[j]
    return f, K, C, gap, Fn_out, S_out, ft_out, stick_out, xi_out


def node_to_segment(X0, q, qdot, offset0, side, arc0, len0, law: NormalLaw,
                    f_old, S_old, stick_old, mu_s, mu_d, friction, dt) -> ContactResult:
    """Contact forces and tangents.

    X0: (n, 3, 2) free positions of [slave, master a, master b]; q, qdot: (n, 9) nodal
    displacements and velocities; offset0: (n, 3, 2) free-shape offsets of [pad top,
    fibre at a, fibre at b]; side: (n,) ±1; arc0, len0: (n,) master segment arc start
    and length; f_old, S_old, stick_old: committed friction state (n,);
    friction: the ``Friction`` design record; dt: time step (s) for slip rates.
    """
    out = _contact_kernel(X0, q, qdot, offset0, side, arc0, len0, law.stiffness, law.exponent,
                          law.linear_stiffness, law.damping, law.ramp, f_old, S_old,
                          stick_old, mu_s, mu_d, MODEL_CODES[friction.model],
                          friction.stick_stiffness, friction.stiction_velocity,
                          friction.transition_velocity, dt)
    return ContactResult(*out)
