"""The co-rotated Craig–Bampton half-leaf bodies of the modal fidelity, compiled: internal
force and tangent (complex step) of every half-body at once (``corotated_halves``). The
large-stroke frame and the second-order path terms are derived in ``modal_spring.py``'s
docstring; ``assembly.assemble_system`` calls these for ``records.ModalLeaves``.
"""
from __future__ import annotations

import numpy as np

from ..jit import kernel

COMPLEX_STEP = 1e-30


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


