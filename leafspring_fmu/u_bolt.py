"""The U-bolts of the U-bolt clamp (``mounting.clamp = "u_bolt"``, docs/specification.md §4.4):
a preloaded axial spring between the top plate and the seat.

The plate's lift w = u_plate,z − u_seat,z (m, the plate moves with the seat's x and
rotation, ``assembly.contact_dofs``) stretches the U-bolts: tension
T = P + k·(w − w_P) (``u_bolt_tension``; a clamp whose U-bolts unload completely is
outside the model's range: T is not limited to ≥ 0). P is the preload, k the legs'
total axial stiffness and w_P the lift at which the tension is P in the unloaded
spring (the stack compressed by P alone: estimated by ``preload_compressions``, then
corrected at the reset, ``beam_structure.BeamStructure.preload_displacements``), so that
tightening the nuts to P is what the design's preload means. The internal force is ∂V/∂u of the potential
V = P·(w − w_P) + ½k·(w − w_P)²: +T on the plate's z, −T on the seat's.
"""
from __future__ import annotations

import numpy as np

from .jit import callee, inlined


@inlined
def u_bolt_tension(clamp, u):
    """The U-bolts' total tension T = P + k·(w − w_P) (N) at u (n_all,) (``records.Clamp``
    with U-bolts; compiled callers inline it, Python calls it as a kernel of its own)."""
    return clamp.preload + clamp.rate * (u[clamp.bolt[0]] - u[clamp.bolt[1]] - clamp.lift0)


@callee
def u_bolt_forces(clamp, u):
    """Forces (1, 2) and tangent (1, 2, 2) of the U-bolts (``records.Clamp``) on
    [plate z, seat z] at u (n_all,)."""
    k = clamp.rate
    T = u_bolt_tension(clamp, u)
    f = np.empty((1, 2))
    f[0, 0] = T
    f[0, 1] = -T
    K = np.empty((1, 2, 2))
    K[0, 0, 0] = k
    K[0, 1, 1] = k
    K[0, 0, 1] = -k
    K[0, 1, 0] = -k
    return f, K


@callee
def u_bolt_energy(clamp, u):
    """The U-bolts' potential V = P·s + ½k·s² (J), s = w − w_P; 0 without U-bolts."""
    if clamp.bolt.shape[0] == 0:
        return 0.0
    s = u[clamp.bolt[0]] - u[clamp.bolt[1]] - clamp.lift0
    return clamp.preload * s + 0.5 * clamp.rate * s * s


def preload_compressions(mesh, law, preload: float, half_clamp: float) -> dict:
    """How far the preload P alone compresses the interfaces inside the clamp (m) by the
    ``Mesh.contact_master_leaf`` above each (-1 the plate on the main leaf, k leaf k on the
    next, n_leaf the lowest leaf on the seat pad): g with n·(k·g^e + k_lin·g) = P over
    its n contacts there (flat, equally loaded: every contact inside the clamp of one
    interface has the same stiffness and the clamped leaves hardly bend). ``law``:
    ``design.Contact``; half_clamp: c/2 (m). The plate's lift w_P is minus their sum."""
    inside = np.abs(mesh.X0[mesh.contact_slave, 0]) <= half_clamp * (1.0 + 1e-9)
    compressions = {}
    for master in np.unique(mesh.contact_master_leaf[inside]):
        n = int(np.sum(inside & (mesh.contact_master_leaf == master)))
        force = preload / n
        lo, hi = 0.0, 1.0
        for _ in range(200):                               # bisection: F(g) is increasing
            g = 0.5 * (lo + hi)
            if law.stiffness * g**law.exponent + law.linear_stiffness * g > force:
                hi = g
            else:
                lo = g
        compressions[int(master)] = 0.5 * (lo + hi)
    return compressions
