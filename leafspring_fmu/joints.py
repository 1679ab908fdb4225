"""Frame joints of the rear eye: the fore-aft slider with Coulomb friction (paper) and
the swinging shackle link (a pinned axial link, built from the beam kernel in model.py).
The front eye pin and the seat are DOF constraints (assembly.py).

Slider: the eye's vertical DOF is held by a stiff penalty spring k_p (its force is the
joint's normal force N = k_p·|u_z|); the fore-aft DOF carries the friction force of the
design's shackle coefficients, with the same laws as the interleaf contacts.
"""
from __future__ import annotations

import numpy as np

from .friction import friction_force
from .jit import kernel

SLIDER_PENALTY = 1e11           # N/m: 0.15 µm of play at 15 kN
SHACKLE_AXIAL_STIFFNESS = 1e10  # N (EA of the link)


@kernel
def slider(ux, uz, f_old, S_old, stick_old, mu_s, mu_d, model, k_t, dt, v_s, v_t,
           vz=0.0, beta_d=0.0, c_factor=0.0):
    """Slider forces at the rear eye displacement (ux, uz) and vertical velocity vz; the
    penalty spring is damped like the leaves (β_d·k_p, c_factor = ∂u̇/∂u for the tangent).
    Returns f (2,) = [friction, normal], K (2, 2), f_t, S, stick, N."""
    h = 1e-30
    K = np.zeros((2, 2))
    f = np.zeros(2)
    f_t0, stick0, N0 = 0.0, True, 0.0
    for p in range(2):
        x = ux + (1j * h if p == 0 else 0.0)
        z = uz + (1j * h if p == 1 else 0.0)
        N = SLIDER_PENALTY * (z if z.real >= 0.0 else -z)
        f_t, stick = friction_force(model, f_old + 0.0j, x - S_old, N, stick_old, mu_s, mu_d,
                                    k_t, dt, v_s, v_t)
        K[0, p] = f_t.imag / h
        K[1, p] = SLIDER_PENALTY * z.imag / h
        if p == 0:
            f[0] = f_t.real
            f[1] = SLIDER_PENALTY * (uz + beta_d * vz)
            f_t0, stick0, N0 = f_t.real, stick, N.real
    K[1, 1] += SLIDER_PENALTY * beta_d * c_factor
    return f, K, f_t0, ux, stick0, N0
