"""Frame joints of the eyes: the rear eye's fore-aft slider with Coulomb friction (paper)
and swinging shackle link (a pinned axial link, built from the beam kernel), and the eye
bushings (``bushing_elements``: linear springs and dampers from a frame node to the eye,
``assembly.bushing_forces``). A rigid front eye pin and the seat are DOF constraints
(assembly.py).

Slider: the eye's vertical DOF is held by a stiff penalty spring k_p (its force is the
joint's normal force N = k_p·|u_z|); the fore-aft DOF carries the friction force of the
design's shackle coefficients, with the same laws as the interleaf contacts.
"""
from __future__ import annotations

import numpy as np

from .friction import friction_force
from .jit import callee
from .records import Bushings

SLIDER_PENALTY = 1e11           # N/m: 0.15 µm of play at 15 kN
SHACKLE_AXIAL_STIFFNESS = 1e10  # N (EA of the link)


@callee
def slider(ux, uz, f_old, S_old, stick_old, mu_s, mu_d, model, k_t, dt, v_s, v_t,
           vz=0.0, beta_d=0.0, c_factor=0.0, penalty=SLIDER_PENALTY):
    """Slider forces at the rear eye displacement (ux, uz) and vertical velocity vz; the
    vertical spring ``penalty`` (N/m: SLIDER_PENALTY, or the rear eye's bushing rate) is
    damped like the leaves (β_d·k_p, c_factor = ∂u̇/∂u for the tangent).
    Returns f (2,) = [friction, normal], K (2, 2), f_t, S, stick, N."""
    h = 1e-30
    K = np.zeros((2, 2))
    f = np.zeros(2)
    f_t0, stick0, N0 = 0.0, True, 0.0
    for p in range(2):
        x = ux + (1j * h if p == 0 else 0.0)
        z = uz + (1j * h if p == 1 else 0.0)
        N = penalty * (z if z.real >= 0.0 else -z)
        f_t, stick = friction_force(model, f_old + 0.0j, x - S_old, N, stick_old, mu_s, mu_d,
                                    k_t, dt, v_s, v_t)
        K[0, p] = f_t.imag / h
        K[1, p] = penalty * z.imag / h
        if p == 0:
            f[0] = f_t.real
            f[1] = penalty * (uz + beta_d * vz)
            f_t0, stick0, N0 = f_t.real, stick, N.real
    K[1, 1] += penalty * beta_d * c_factor
    return f, K, f_t0, ux, stick0, N0


@callee
def shackle_pins(ue, X0a, X0b, EA, f_old, S_old, stick_old, mu_s, mu_d, model, k_t, dt, v_s, v_t,
                 radius):
    """Coulomb friction in the shackle link's two pins (0: the eye's, 1: the frame's), each
    with the link's axial force N as its normal force and the slip s = radius·α on the pin
    surface, α the pin's relative rotation: the eye against the link (θ_eye − Δβ), the
    link against the frame (Δβ, β the link's angle). The friction force f_t (the laws of
    the interleaf contacts, conjugate to s) gives the moment f_t·radius on both sides of a
    pin; as generalised forces f_t·∂s/∂u on the link's DOFs ue (6,) (frame pin x, z, θ,
    eye x, z, θ). f_old, S_old, stick_old (2,): the committed history. Returns f (6,),
    K (6, 6) (complex step: exact), f_t, S, stick, N (2,) each."""
    h = 1e-30
    f = np.zeros(6)
    K = np.zeros((6, 6))
    f_t0 = np.zeros(2)
    S0 = np.zeros(2)
    stick0 = np.ones(2, dtype=np.bool_)
    N0 = np.zeros(2)
    dx0, dz0 = X0b[0] - X0a[0], X0b[1] - X0a[1]
    l0 = np.sqrt(dx0 * dx0 + dz0 * dz0)
    for j in range(6):
        u = ue + 0.0j
        u[j] += 1j * h
        dx, dz = dx0 + u[3] - u[0], dz0 + u[4] - u[1]
        l2 = dx * dx + dz * dz
        N = EA * (np.sqrt(l2) - l0) / l0
        N = N if N.real >= 0.0 else -N
        dbeta = np.arctan((dx0 * dz - dz0 * dx) / (dx0 * dx + dz0 * dz))
        grad = np.zeros(6, dtype=np.complex128)         # ∂Δβ/∂ue
        grad[0], grad[1], grad[3], grad[4] = dz / l2, -dx / l2, -dz / l2, dx / l2
        gen = np.zeros(6, dtype=np.complex128)
        for p in range(2):
            alpha = u[5] - dbeta if p == 0 else dbeta
            s = radius * alpha
            f_t, stick = friction_force(model, f_old[p] + 0.0j, s - S_old[p], N, stick_old[p],
                                        mu_s, mu_d, k_t, dt, v_s, v_t)
            sign = -1.0 if p == 0 else 1.0
            for i in range(6):
                gen[i] += f_t * radius * sign * grad[i]
            if p == 0:
                gen[5] += f_t * radius
            if j == 0:
                f_t0[p], S0[p], stick0[p], N0[p] = f_t.real, s.real, stick, N.real
        for i in range(6):
            K[i, j] = gen[i].imag / h
            if j == 0:
                f[i] = gen[i].real
    return f, K, f_t0, S0, stick0, N0


def slider_penalty(mounting) -> float:
    """The slider's vertical spring (N/m): the rear eye's radial bushing rate, else
    SLIDER_PENALTY (a rigid eye pin on the slider). The bushing's fore-aft compliance, in
    series with the slider's friction, is left out."""
    radial = mounting.rear_bushing.radial
    return SLIDER_PENALTY if radial is None else float(radial)


def shackle_axial_stiffness(mounting) -> float:
    """EA (N) of the shackle link: SHACKLE_AXIAL_STIFFNESS, in series with the rear eye's
    radial bushing rate along the link (the link carries an axial force only)."""
    radial = mounting.rear_bushing.radial
    if radial is None:
        return SHACKLE_AXIAL_STIFFNESS
    length = mounting.shackle_length
    return length / (length / SHACKLE_AXIAL_STIFFNESS + 1.0 / radial)


def bushing_elements(mounting, nodes, targets) -> Bushings:
    """The eye bushings of ``mounting`` as ``records.Bushings``. nodes: side ("front",
    "rear") → (the frame node's DOFs (3,), the eye node's DOFs (3,)) of every eye with a
    bushing; targets: ``BandedAssembler.targets``. The front eye's bushing acts in x, z
    (radial rate and damping) and about the pin (torsional); the rear eye's radial rate
    is the slider's vertical spring or in the shackle link (``slider_penalty``,
    ``shackle_axial_stiffness``), so its element acts about the pin only."""
    dofs, rate, damping = [], [], []
    for side, (frame, eye) in nodes.items():
        b = mounting.front_bushing if side == "front" else mounting.rear_bushing
        radial = 0.0 if b.radial is None or side == "rear" else b.radial
        c = 0.0 if side == "rear" else b.damping
        dofs.append(np.concatenate([frame, eye]))
        rate.append([radial, radial, b.torsional])
        damping.append([c, c, 0.0])
    dofs = np.array(dofs, dtype=np.int64).reshape(-1, 6)
    return Bushings(dofs, np.array(rate, dtype=float).reshape(-1, 3),
                    np.array(damping, dtype=float).reshape(-1, 3), targets(dofs))
