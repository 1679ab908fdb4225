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

from .jit import kernel


@kernel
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
    T = (0, 1, 3, 4)                            # translational DOFs; θ_a, θ_b are 2 and 5
    for e in range(n):
        e0x, e0z = X0b[e, 0] - X0a[e, 0], X0b[e, 1] - X0a[e, 1]
        ex, ez = e0x + db[e, 0] - da[e, 0], e0z + db[e, 1] - da[e, 1]
        l0 = np.sqrt(e0x * e0x + e0z * e0z)
        l = np.sqrt(ex * ex + ez * ez)
        c, s = ex / l, ez / l
        alpha = np.arctan2(e0x * ez - e0z * ex, e0x * ex + e0z * ez)
        t1, t2 = da[e, 2] - alpha, db[e, 2] - alpha
        ka = EA[e] / l0
        k11, k12, k22 = kb[e, 0, 0], kb[e, 0, 1], kb[e, 1, 1]
        N = ka * (l - l0)
        Ma = k11 * t1 + k12 * t2
        Mb = kb[e, 1, 0] * t1 + k22 * t2
        fl[e, 0], fl[e, 1], fl[e, 2] = N, Ma, Mb
        lengths[e] = l
        # f = Bᵀ[N, M_a, M_b] written out, with the damping forces of the rates B·ḋ
        Nd, Mad, Mbd = N, Ma, Mb
        if va is not None:
            dvx, dvz = vb[e, 0] - va[e, 0], vb[e, 1] - va[e, 1]
            zr = (c * dvz - s * dvx) / l
            r1, r2 = va[e, 2] - zr, vb[e, 2] - zr
            Nd += beta_d * ka * (c * dvx + s * dvz)
            Mad += beta_d * (k11 * r1 + k12 * r2)
            Mbd += beta_d * (kb[e, 1, 0] * r1 + k22 * r2)
        q = (Mad + Mbd) / l
        f[e, 0], f[e, 1], f[e, 2] = -c * Nd - s * q, -s * Nd + c * q, Mad
        f[e, 3], f[e, 4], f[e, 5] = c * Nd + s * q, s * Nd - c * q, Mbd
        if not with_tangent:
            continue
        # K = kd·BᵀK_l B + (N/l)·z zᵀ + ((M_a + M_b)/l²)·(r zᵀ + z rᵀ), written out on the
        # translational entries of r and z (kb symmetric)
        kd = 1.0 + c_factor * beta_d if va is not None else 1.0
        r4 = (-c, -s, c, s)
        z4 = (s, -c, -s, c)
        g_zz = kd * (k11 + 2.0 * k12 + k22) / (l * l) + N / l
        g_rz = (Ma + Mb) / (l * l)
        ga, gb = -kd * (k11 + k12) / l, -kd * (k12 + k22) / l
        for a in range(4):
            i = T[a]
            for b in range(a, 4):
                kij = kd * ka * r4[a] * r4[b] + g_zz * z4[a] * z4[b] + g_rz * (r4[a] * z4[b] + z4[a] * r4[b])
                K[e, i, T[b]] = kij
                K[e, T[b], i] = kij
            K[e, i, 2] = K[e, 2, i] = ga * z4[a]
            K[e, i, 5] = K[e, 5, i] = gb * z4[a]
        K[e, 2, 2] = kd * k11
        K[e, 2, 5] = K[e, 5, 2] = kd * k12
        K[e, 5, 5] = kd * k22
    return f, K, fl, lengths
