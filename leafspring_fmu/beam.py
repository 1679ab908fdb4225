"""Co-rotational planar Euler–Bernoulli beam kernel over all elements (numba-compiled).

Element nodes a, b with DOFs d = [x_a, z_a, θ_a, x_b, z_b, θ_b] (θ counter-clockwise in
the x–z plane, increments from the free shape). Crisfield (1991) Vol. 1 ch. 7:
local deformations u = l − l0 and end rotations relative to the chord
θ_il = θ_i − (β − β0); local forces N = EA·u/l0, [M_a, M_b] = kb @ [θ_al, θ_bl], where
``kb`` comes from the exact flexibility of the tapered section (geometry.py).
With r = [−c, −s, 0, c, s, 0], z = [s, −c, 0, −s, c, 0] and B = [r; e3 − z/l; e6 − z/l]:
f = Bᵀ[N, M_a, M_b], K = BᵀK_l B + (N/l)·z zᵀ + ((M_a + M_b)/l²)·(r zᵀ + z rᵀ).
Bending moment along the element (sagging positive): M(ξ) = −M_a·(1 − ξ) + M_b·ξ.

Structural damping is stiffness proportional in the co-rotated frame: local forces
β_d·K_l·(B·ḋ) are added to the elastic ones (β_d = 2ζ/ω_ref), and c·β_d·BᵀK_l B to the
tangent (c = ∂ḋ/∂d of the integrator). The returned local forces are the elastic ones
(stress recovery).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def corotational(X0a, X0b, da, db, EA, kb, va=None, vb=None, beta_d=0.0, c_factor=0.0,
                 with_tangent=True):
    """Internal forces and tangent of all elements.

    X0a, X0b: (n, 2) free-shape node positions; da, db: (n, 3) nodal (ux, uz, θ);
    EA: (n,); kb: (n, 2, 2); optional nodal velocities va, vb (n, 3) with the damping
    coefficient beta_d (s) and c_factor = ∂ḋ/∂d (1/s) for the tangent.
    Returns f (n, 6), K (n, 6, 6) ((0, 6, 6) unless ``with_tangent``), elastic local
    forces (n, 3) = [N, M_a, M_b], l (n,).
    """
    n = X0a.shape[0]
    f = np.empty((n, 6))
    K = np.zeros((n if with_tangent else 0, 6, 6))
    fl = np.empty((n, 3))
    lengths = np.empty(n)
    r = np.zeros(6)
    zv = np.zeros(6)
    B = np.zeros((3, 6))
    KB = np.zeros((3, 6))
    for e in range(n):
        e0x, e0z = X0b[e, 0] - X0a[e, 0], X0b[e, 1] - X0a[e, 1]
        ex, ez = e0x + db[e, 0] - da[e, 0], e0z + db[e, 1] - da[e, 1]
        l0 = np.sqrt(e0x * e0x + e0z * e0z)
        l = np.sqrt(ex * ex + ez * ez)
        c, s = ex / l, ez / l
        alpha = np.arctan2(e0x * ez - e0z * ex, e0x * ex + e0z * ez)
        t1, t2 = da[e, 2] - alpha, db[e, 2] - alpha
        N = EA[e] * (l - l0) / l0
        Ma = kb[e, 0, 0] * t1 + kb[e, 0, 1] * t2
        Mb = kb[e, 1, 0] * t1 + kb[e, 1, 1] * t2
        fl[e, 0], fl[e, 1], fl[e, 2] = N, Ma, Mb
        lengths[e] = l
        if not with_tangent:
            # f = Bᵀ[N, M_a, M_b] written out, with the damping forces of the rates B·ḋ
            if va is not None:
                dvx, dvz = vb[e, 0] - va[e, 0], vb[e, 1] - va[e, 1]
                zr = (c * dvz - s * dvx) / l
                N += beta_d * EA[e] / l0 * (c * dvx + s * dvz)
                r1, r2 = va[e, 2] - zr, vb[e, 2] - zr
                Ma, Mb = (Ma + beta_d * (kb[e, 0, 0] * r1 + kb[e, 0, 1] * r2),
                          Mb + beta_d * (kb[e, 1, 0] * r1 + kb[e, 1, 1] * r2))
            q = (Ma + Mb) / l
            f[e, 0], f[e, 1], f[e, 2] = -c * N - s * q, -s * N + c * q, Ma
            f[e, 3], f[e, 4], f[e, 5] = c * N + s * q, s * N - c * q, Mb
            continue
        r[0], r[1], r[3], r[4] = -c, -s, c, s
        zv[0], zv[1], zv[3], zv[4] = s, -c, -s, c
        for j in range(6):
            B[0, j] = r[j]
            B[1, j] = -zv[j] / l
            B[2, j] = -zv[j] / l
        B[1, 2] += 1.0
        B[2, 5] += 1.0
        ka = EA[e] / l0
        gN = N / l
        gM = (Ma + Mb) / (l * l)
        for j in range(6):                      # K_l·B, rows: axial, bending a, bending b
            KB[0, j] = ka * B[0, j]
            KB[1, j] = kb[e, 0, 0] * B[1, j] + kb[e, 0, 1] * B[2, j]
            KB[2, j] = kb[e, 1, 0] * B[1, j] + kb[e, 1, 1] * B[2, j]
        Nd, Mad, Mbd, kd = N, Ma, Mb, 1.0
        if va is not None:
            # damping: local deformation rates B·ḋ through the local stiffness
            r0 = r1 = r2 = 0.0
            for j in range(3):
                r0 += B[0, j] * va[e, j] + B[0, j + 3] * vb[e, j]
                r1 += B[1, j] * va[e, j] + B[1, j + 3] * vb[e, j]
                r2 += B[2, j] * va[e, j] + B[2, j + 3] * vb[e, j]
            Nd += beta_d * ka * r0
            Mad += beta_d * (kb[e, 0, 0] * r1 + kb[e, 0, 1] * r2)
            Mbd += beta_d * (kb[e, 1, 0] * r1 + kb[e, 1, 1] * r2)
            kd += c_factor * beta_d
        for i in range(6):
            f[e, i] = B[0, i] * Nd + B[1, i] * Mad + B[2, i] * Mbd
            for j in range(i, 6):
                kij = (kd * (B[0, i] * KB[0, j] + B[1, i] * KB[1, j] + B[2, i] * KB[2, j])
                       + gN * zv[i] * zv[j] + gM * (r[i] * zv[j] + zv[i] * r[j]))
                K[e, i, j] = kij
                K[e, j, i] = kij
    return f, K, fl, lengths
