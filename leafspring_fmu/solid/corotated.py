"""The co-rotated Craig–Bampton half-leaf bodies of the modal fidelity, compiled: internal
force and tangent of every half-body at once (``corotated_halves``; the local tangent
analytic, the frame's by complex steps). The
large-stroke frame and the second-order path terms are derived in ``modal_spring.py``'s
docstring; ``assembly.assemble_system`` calls these for ``records.ModalLeaves``.
"""
from __future__ import annotations

import numpy as np

from ..jit import callee, kernel

COMPLEX_STEP = 1e-30


@callee
def _frame(X0, nn, nq, q, d):
    """The measured local coordinates d (p,) of one half-body at its coordinates q (p,),
    real or complex: the body turned back by its chord rotation α (free axes). Returns
    (α, cos α, sin α, the chord's dx, dz and its length squared)."""
    xc = X0[0, 0] + q[0]
    zc = X0[0, 1] + q[1]
    dx0 = X0[1, 0] - X0[0, 0]
    dz0 = X0[1, 1] - X0[0, 1]
    dx = X0[1, 0] + q[3] - xc
    dz = X0[1, 1] + q[4] - zc
    alpha = np.arctan((dx0 * dz - dz0 * dx) / (dx0 * dx + dz0 * dz))
    c, s = np.cos(alpha), np.sin(alpha)
    for j in range(d.shape[0]):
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
    return alpha, c, s, dx, dz, dx * dx + dz * dz


@callee
def _pull_back(X0, nn, nq, sv, d, c, s, dx, dz, L2, f):
    """f (p,) = (∂d/∂q)ᵀ·sv: a force sv on the local coordinates d (``_frame``'s, with its
    cos α, sin α, chord and length²) carried to the coordinates q."""
    for j in range(f.shape[0]):
        f[j] = 0.0
    g = -0.0 * c                                          # coefficient of ∂α/∂q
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


@kernel
def _half_force(X0, nn, nq, q, K, H, off, order2, kr, f, d, dl, sv, s0, hd):
    """Internal force f (complex, (p,)) and linear-equivalent local coordinates dl of one
    co-rotated half-body at coordinates q (complex, (p,)); returns the chord rotation α.

    d: the measured local coordinates (``_frame``). With
    ``order2`` the linear body sees dl = d + c(d), c_i = ½ (dᵀH_i,x d, dᵀH_i,z d) + ½ θ̄_i² o_i
    at node i: the second-order shortening of the path from C to node i when its sections
    turn by φ(s) = Σ φ_j(s) d_j (−½φ² t₀ per unit length, H = ∫ φφᵀ t₀ ds) and of the node's
    offset o_i from the centroid line, which a body linear in the chord frame misses when
    the camber flattens. Energy ½ dlᵀ K dl, f = (∂d/∂q)ᵀ (∂dl/∂d)ᵀ (K dl + kr), kr = β_d K ḋl
    the structural damping. ``sv``, ``s0``, ``hd`` are scratch."""
    alpha, c, s, dx, dz, L2 = _frame(X0, nn, nq, q, d)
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
    _pull_back(X0, nn, nq, sv, d, c, s, dx, dz, L2, f)
    return alpha


@kernel
def corotated_halves(X0, n_node, n_q, U, K, H, off, order2, V, beta_d, c_factor):
    """All half-bodies at once: internal force (n_h, p), tangent (n_h, p, p), linear-
    equivalent local coordinates (n_h, p) and chord rotations α (n_h,).
    U, V (n_h, p) their coordinates and velocities; ``order2``: with the second-order terms
    H, off. Stiffness-proportional damping as the beam kernel: β_d·K·ḋl added to the elastic
    local forces (ḋl by a complex step along V), c_factor·β_d·K to the tangent.

    The tangent in the local coordinates is analytic: with J = ∂dl/∂d (the identity and the
    rows Hd + θ̄·o of the second-order terms) and s = K·dl + kr, K_d = Jᵀ·K·J +
    Σ s_i·∂²dl_i/∂d²; carried to q as Tᵀ·K_d·T + ∂(Tᵀ·f_d)/∂q at f_d held (the frame's own
    stiffness), T = ∂d/∂q and that last term by complex steps of the cheap frame alone."""
    n_h, p = U.shape
    h = COMPLEX_STEP
    f = np.zeros((n_h, p))
    Kt = np.zeros((n_h, p, p))
    d_out = np.zeros((n_h, p))
    alpha_out = np.zeros(n_h)
    qc = np.zeros(p, dtype=np.complex128)
    fc = np.zeros(p, dtype=np.complex128)
    dc = np.zeros(p, dtype=np.complex128)
    dlc = np.zeros(p, dtype=np.complex128)
    sv = np.zeros(p, dtype=np.complex128)
    s0 = np.zeros(p, dtype=np.complex128)
    kc = np.zeros(p, dtype=np.complex128)
    fdc = np.zeros(p, dtype=np.complex128)
    hdc = np.zeros((X0.shape[1], 2, p), dtype=np.complex128)
    d = np.zeros(p)
    dl = np.zeros(p)
    kr = np.zeros(p)
    fd = np.zeros(p)
    fq = np.zeros(p)
    sl = np.zeros(p)
    hd = np.zeros((X0.shape[1], 2, p))
    dJ = np.zeros((2 * X0.shape[1], p))
    Kd = np.zeros((p, p))
    T = np.zeros((p, p))
    KJ = np.zeros((p, p))
    KdT = np.zeros((p, p))
    nz = np.zeros(p, dtype=np.int64)                      # nonzeros of each column of T
    rows = np.zeros((p, p), dtype=np.int64)               # and their rows
    for e in range(n_h):
        nq, nn = n_q[e], n_node[e]
        Ke, He, oe = K[e], H[e], off[e]
        for j in range(p):
            kr[j] = 0.0
            kc[j] = 0.0
        if beta_d > 0.0:
            vmax = 0.0
            for j in range(nq):
                vmax = max(vmax, abs(V[e, j]))
            if vmax > 0.0:
                for j in range(p):
                    qc[j] = U[e, j] + 1j * h * V[e, j]
                _half_force(X0[e], nn, nq, qc, Ke, He, oe, order2, kc, fc, dc, dlc, sv, s0, hdc)
                for a in range(nq):
                    t = 0.0
                    for b in range(nq):
                        t += Ke[a, b] * dlc[b].imag / h
                    kr[a] = beta_d * t
        # the force at U: d, dl, s = K·dl + kr, f_d = Jᵀ·s and the products H·d (real)
        alpha = _half_force(X0[e], nn, nq, U[e], Ke, He, oe, order2, kr, fq, d, dl, fd, sl, hd)
        # J = I + dJ, dJ the rows H·d + θ̄·o of the nodes' x and z (3i, 3i + 1, i ≥ 1)
        n_rows = 2 * (nn - 1) if order2 else 0
        for m in range(n_rows):
            i, k = 1 + m // 2, m % 2
            for b in range(nq):
                dJ[m, b] = hd[i, k, b]
            dJ[m, 3 * i + 2] += d[3 * i + 2] * oe[i, k]
        # K_d = Jᵀ·K·J + Σ s_r ∂²dl_r/∂d²: KJ = K + K·dJ, K_d = KJ + dJᵀ·KJ + Σ s_r H_r
        for a in range(nq):
            for b in range(nq):
                KJ[a, b] = Ke[a, b]
            for m in range(n_rows):
                w = Ke[a, 3 * (1 + m // 2) + m % 2]
                for b in range(nq):
                    KJ[a, b] += w * dJ[m, b]
        for a in range(nq):
            for b in range(nq):
                Kd[a, b] = KJ[a, b]
        for m in range(n_rows):
            i, k = 1 + m // 2, m % 2
            r = 3 * i + k
            w = sl[r]
            for a in range(nq):
                v = dJ[m, a]
                for b in range(nq):
                    Kd[a, b] += v * KJ[r, b] + w * He[i, k, a, b]
            Kd[3 * i + 2, 3 * i + 2] += w * oe[i, k]
        # T = ∂d/∂q and the frame's stiffness ∂(Tᵀ f_d)/∂q, by complex steps of the frame
        for j in range(nq):
            fdc[j] = fd[j]
        for k in range(nq):
            for j in range(p):
                qc[j] = U[e, j]
            qc[k] += 1j * h
            ac, cc, sc, dxc, dzc, L2c = _frame(X0[e], nn, nq, qc, dc)
            for j in range(nq):
                T[j, k] = dc[j].imag / h
            _pull_back(X0[e], nn, nq, fdc, dc, cc, sc, dxc, dzc, L2c, fc)
            for j in range(nq):
                Kt[e, j, k] = fc[j].imag / h
        # T has a few entries per column (a node's rotation block; the chord's columns)
        for b in range(nq):
            nz[b] = 0
            for r in range(nq):
                if T[r, b] != 0.0:
                    rows[b, nz[b]] = r
                    nz[b] += 1
        for a in range(nq):
            for b in range(nq):
                t = 0.0
                for m in range(nz[b]):
                    r = rows[b, m]
                    t += Kd[a, r] * T[r, b]
                KdT[a, b] = t
        scale = 1.0 + c_factor * beta_d
        for a in range(nq):
            for b in range(nq):
                t = Kt[e, a, b]
                for m in range(nz[a]):
                    r = rows[a, m]
                    t += T[r, a] * KdT[r, b]
                Kt[e, a, b] = scale * t
        for j in range(nq):
            f[e, j] = fq[j]
            d_out[e, j] = dl[j]
        alpha_out[e] = alpha
    return f, Kt, d_out, alpha_out
