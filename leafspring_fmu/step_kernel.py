"""The beam spring's time step in one compiled call: predictor, Newton, friction commit,
outputs and (on request) the static stiffness (``advance``), and the rig run that loops
over the samples in one call (``run``). ``LeafSpring.step``, ``dynamic`` and
``quasi_static`` spend their time here; Python around it checks the inputs, wraps the
results in a State and cuts a step that does not converge.

The outputs of a step are one vector (SI) laid out as ``outputs.OutputLayout`` (the
scalars, then the per-leaf stress maxima and the gauge stresses); the kernels write the
scalars at the positions ``outputs`` names (``FZ`` …, the block of ``stress.summarise``
from ``STRESS`` on).

What a step carries to the next (its floating-point state) comes back as one vector laid
out by ``CarriedLayout``: handing a new array from compiled code to Python costs about
half a microsecond per array, a view of one costs a fifth of that.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from numba import config as numba_config
from numba import types
from numba.experimental import structref

from .assembly import TANGENT, assemble_system
from .friction import commit as friction_commit
from .jit import callee, inlined, kernel
from .outputs import ENERGY, FRONT_FX, FRONT_FZ, FX, FZ, MY, REAR_FX, REAR_FZ, STRESS, TRAVEL
from .joints import SLIDER_PENALTY
from .solver import (CONVERGED, copy_into, factor, newmark_predict, newton_solve,
                     pivoted_factor, profile_bilinear, same_values, solve)
from .stress import summarise

# support DOF indices (an int array): seat z, seat x, whether seat x is prescribed, front
# eye x and z, rear eye x and z, shackle pivot x and z (-1 without a shackle)
SEAT_Z, SEAT_X, X_PRESCRIBED, FRONT_X, FRONT_Z, REAR_X, REAR_Z, PIVOT_X, PIVOT_Z = range(9)
# the parts of a carried vector, in order (``CarriedLayout``)
(C_U, C_V, C_A, C_F0, C_DUDZ, C_CONTACT_F, C_CONTACT_S, C_OUTPUTS, C_LOCAL, C_LENGTH,
 C_ENERGY) = range(11)
WITH_STIFFNESS = np.True_       # ``advance``'s flag from ``run`` (numpy: see assembly.TANGENT)


class CarriedLayout:
    """Where the parts of a step's carried vector sit: u, v, a, f0 (n_all,), du/dz (n,),
    committed contact friction force and slip (n_c,), outputs (n_out,), elastic local
    beam forces (n_e, 3), element lengths (n_e,), dissipated energy (1,).
    ``offsets`` (12,) int: the start of each part and the total length, for the kernels."""

    def __init__(self, n_all: int, n: int, n_c: int, n_out: int, n_e: int):
        sizes = (n_all, n_all, n_all, n_all, n, n_c, n_c, n_out, 3 * n_e, n_e, 1)
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self._slices = [slice(int(a), int(b)) for a, b in zip(self.offsets[:-1], self.offsets[1:])]
        self._n_e = n_e

    def pack(self, parts) -> np.ndarray:
        """The carried vector of ``parts`` (in the order above)."""
        return np.concatenate([np.ravel(part) for part in parts])

    def views(self, carried: np.ndarray) -> list:
        """The parts of ``carried`` (views, in the order above; ``local`` as
        (n_e, 3), ``energy`` as a float)."""
        parts = [carried[s] for s in self._slices]
        parts[C_LOCAL] = parts[C_LOCAL].reshape(self._n_e, 3)
        parts[C_ENERGY] = float(parts[C_ENERGY][0])
        return parts


@structref.register
class _StepConstantsType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class StepConstants(structref.StructRefProxy):
    """What stays the same from step to step (the system and the output spec of
    ``advance``) as one compiled object: handing it to a kernel unboxes one argument, not
    the ~55 arrays of the tuples (6 µs per call). Made by ``step_constants``."""


structref.define_proxy(StepConstants, _StepConstantsType, ["system", "spec"])


@kernel
def _compiled_step_constants(system, spec):
    return StepConstants(system, spec)


def step_constants(system, spec):
    """The StepConstants of ``system`` and ``spec`` (as ``advance``); with numba's JIT
    disabled (NUMBA_DISABLE_JIT=1, for debugging) a plain namespace of the two."""
    if numba_config.DISABLE_JIT:
        return SimpleNamespace(system=system, spec=spec)
    return _compiled_step_constants(system, spec)


@inlined
def carried_part(carried, offsets, part):
    """Part ``part`` (one of C_U … C_ENERGY) of a carried vector (a view, 1-D); inlined
    (as a kernel of its own it would be compiled once per value of ``part``)."""
    return carried[offsets[part]:offsets[part + 1]]


@callee
def unchanged_or(old, new):
    """``old`` if ``new`` holds the same values (handing an input array back to Python
    costs nothing), else ``new``."""
    return old if same_values(old, new) else new


@kernel
def support_outputs(R, u, idx, slider_ft, slider_N, energy, out):
    """Seat force, frame loads at the eyes, shackle travel and friction work into ``out``
    (the outputs that do not depend on how the leaves are modelled). R, u: (n_all,)."""
    out[FZ] = R[idx[SEAT_Z]]
    out[FX] = R[idx[SEAT_X]] if idx[X_PRESCRIBED] else 0.0
    out[FRONT_FX] = -R[idx[FRONT_X]]
    out[FRONT_FZ] = -R[idx[FRONT_Z]]
    if idx[PIVOT_X] >= 0:
        out[REAR_FX] = -R[idx[PIVOT_X]]
        out[REAR_FZ] = -R[idx[PIVOT_Z]]
    else:
        out[REAR_FX] = slider_ft if slider_N > 0.0 else 0.0
        out[REAR_FZ] = SLIDER_PENALTY * u[idx[REAR_Z]]
    out[TRAVEL] = u[idx[REAR_X]]
    out[ENERGY] = energy


@callee
def seat_moment(f_e, clamp_elems, X0, dofs, u, seat0, ix, iz):
    """Wind-up moment My (N·m, counter-clockwise in x–z) about the seat point from the
    end forces of the clamp-edge elements at their clamp nodes (X0, dofs: (n_half, ...))."""
    sx, sz = seat0[0] + u[ix], seat0[1] + u[iz]
    M = 0.0
    for k in range(clamp_elems.shape[0]):
        e = clamp_elems[k]
        rx = X0[k, 0] + u[dofs[k, 0]] - sx
        rz = X0[k, 1] + u[dofs[k, 1]] - sz
        M += f_e[e, 2] + rx * f_e[e, 1] - rz * f_e[e, 0]
    return M


@kernel
def beam_outputs(ev, u, energy, spec, out):
    """All outputs of an evaluation tuple of ``assemble_system`` at u (n_all,) into
    ``out``; spec = (support DOF indices, (clamp elements, their clamp-node X0 and DOFs,
    seat point), stations, gauges)."""
    idx, clamp, stations, gauges = spec
    support_outputs(ev[0], u, idx, ev[14], ev[17], energy, out)
    clamp_elems, clamp_X0, clamp_dofs, seat0 = clamp
    out[MY] = seat_moment(ev[7], clamp_elems, clamp_X0, clamp_dofs, u, seat0,
                          idx[SEAT_X], idx[SEAT_Z])
    summarise(ev[5], ev[6], stations, gauges, out[STRESS:])


@kernel
def commit_history(F_n, f_t, stick, S, xi, slider_ft, slider_S, slider_stick, slider_N, history,
                   model, k_t, cand_lo, cand_hi):
    """Friction history after a converged step from the evaluation there (contact normal
    force, friction force, stick flag, slip, segment coordinate (n_c,); the slider's
    friction force, slip, stick flag and normal force) and the ``history`` the step
    started from = (contact f, S, stick, element (n_c,), slider [f, S, stick]).
    Returns the new history (5 entries) and the friction work of the step (J). A contact
    that slid off its master segment moves to the neighbour (within cand_lo..cand_hi);
    without a slider (shackle) its entries are zero and it commits nothing."""
    f_old, S_old, _, elem_old, slider_old = history
    f, stick_new, S_new, work = friction_commit(model, k_t, f_old, S_old, F_n, f_t, stick, S)
    elem = elem_old.copy()
    for c in range(elem.shape[0]):
        move = -1 if xi[c] < 0.0 else (1 if xi[c] > 1.0 else 0)
        elem[c] = min(max(elem_old[c] + move, cand_lo[c]), cand_hi[c])
    sf, sstick, sS, sw = friction_commit(
        model, k_t, slider_old[0:1], slider_old[1:2], np.array([slider_N]), np.array([slider_ft]),
        np.array([slider_stick]), np.array([slider_S]))
    slider = np.array([sf[0], sS[0], 1.0 if sstick[0] else 0.0])
    return f, S_new, stick_new, elem, slider, work + sw


@kernel
def advance(u0, v0, a0, f0, dudz0, energy0, z_end, x_end, h, quasi_static, control, lu, piv,
            have_lu, constants, history, layout, with_stiffness):
    """One step of size h (s) from (u0, v0, a0, f0) (n_all,) while the seat ramps to
    z_end (and x_end if prescribed): predictor, modified Newton (``solver.newton_solve``
    with the kept factors lu/piv if ``have_lu``), friction commit, outputs.

    control = (lumped mass (n,), α_m, α_f, β, γ, rtol, force floor (N), max iterations,
    contraction, shortest step, smallest seat increment for the secant du/dz (m));
    system = (β_d, beam, link, contact, contact params, (μ_s, μ_d), law code, slider,
    slider (μ_s, μ_d), n, kl, ku, n_known, candidate element range lo, hi, LU envelope)
    as ``assembly.assemble_system`` and ``solver.factor`` and spec as ``beam_outputs``,
    both in ``constants`` (``StepConstants``); history = (contact f, S, stick, element,
    slider [f, S, stick]); layout: the ``CarriedLayout.offsets``.
    Returns (status, iterations, residual norm, force scale, carried vector (u, v, a, the
    new f0, du/dz, contact f and S, outputs, local forces, lengths, energy), lu, piv,
    have_lu, stick, element, slider [f, S, stick] (the history's own arrays where they did
    not change), static stiffness (N/m, ``static_stiffness``; NaN unless
    ``with_stiffness``)). The carried vector is only meaningful if the step converged."""
    _, _, _, beta, gamma, _, _, _, _, _, secant_min_dz = control
    system, spec = constants.system, constants.spec
    _, _, _, _, cparams, _, model, _, _, n, _, _, _, cand_lo, cand_hi, _ = system
    idx = spec[0]
    iz, ix = idx[SEAT_Z], idx[SEAT_X]
    carried = np.zeros(layout[-1])
    u = carried_part(carried, layout, C_U)
    v = carried_part(carried, layout, C_V)
    a = carried_part(carried, layout, C_A)
    copy_into(u[:n], u0[:n])
    u[iz] = z_end
    if idx[X_PRESCRIBED]:
        u[ix] = x_end
    dz = z_end - u0[iz]
    if quasi_static:
        for i in range(n):
            u[i] = u0[i] + dudz0[i] * dz
    else:
        for i in range(n, u.shape[0]):
            v[i] = (u[i] - u0[i]) / h
        newmark_predict(u, v, a, u0, v0, a0, dudz0, dz - h * v0[iz], h, beta, gamma, n)
    f_c, S_c, stick_c, elem_c, slider_c = history
    status, its, ev, lu, piv, have_lu, norm, scale = newton_solve(
        u, v, a, u0, v0, a0, f0, h, quasi_static, control, lu, piv, have_lu, system,
        (f_c, S_c, stick_c), slider_c)
    if status != CONVERGED:
        return (status, its, norm, scale, carried, lu, piv, have_lu, stick_c, elem_c, slider_c,
                np.nan)
    if quasi_static:
        v[:] = 0.0
        a[:] = 0.0
    copy_into(carried_part(carried, layout, C_F0), ev[0])
    dudz = carried_part(carried, layout, C_DUDZ)
    if abs(dz) > secant_min_dz:
        for i in range(n):
            dudz[i] = (u[i] - u0[i]) / dz          # secant predictor of the next step
    else:
        copy_into(dudz, dudz0)
    f, S, stick, elem, slider_new, work = commit_history(
        ev[9], ev[11], ev[12], ev[10], ev[13], ev[14], ev[15], ev[16], ev[17], history, model,
        cparams[5], cand_lo, cand_hi)
    copy_into(carried_part(carried, layout, C_CONTACT_F), f)
    copy_into(carried_part(carried, layout, C_CONTACT_S), S)
    copy_into(carried_part(carried, layout, C_LOCAL), ev[5].ravel())
    copy_into(carried_part(carried, layout, C_LENGTH), ev[6])
    energy = energy0 + work
    carried_part(carried, layout, C_ENERGY)[0] = energy
    beam_outputs(ev, u, energy, spec, carried_part(carried, layout, C_OUTPUTS))
    stiffness = static_stiffness(u, h, system, history, iz) if with_stiffness else np.nan
    return (status, its, norm, scale, carried, lu, piv, have_lu, unchanged_or(stick_c, stick),
            unchanged_or(elem_c, elem), unchanged_or(slider_c, slider_new), stiffness)


@inlined
def static_stiffness(u, h, system, history, seat_z):
    """Static tangent dFz/dz (N/m) at u (n_all,) with the friction law's tangent of a
    step of size h from ``history`` (sticking contacts stick), no inertia, no damping:
    K_zz − K_zu·K_uu⁻¹·K_uz (one assembly and factorisation). NaN if K_uu is singular.
    system, history as ``advance``; seat_z: the seat's DOF. Inlined into ``advance`` (as
    ``newton_solve``); called from Python it is a kernel of its own."""
    (beta_d, beam, link, contact, cparams, cmu, model, slider, smu, n, kl, ku, nk, _, _,
     reach) = system
    f_c, S_c, stick_c, _, slider_c = history
    ev = assemble_system(u, np.zeros_like(u), h, 0.0, beta_d, beam, link, contact,
                         (f_c, S_c, stick_c), cparams, cmu, model, slider, slider_c, smu, n, kl,
                         ku, nk, TANGENT)
    lu, piv, ok = factor(ev[1], 1.0, np.zeros(n), kl, ku, reach)
    if not ok:                                      # needs pivoting: K_uu again
        band = assemble_system(u, np.zeros_like(u), h, 0.0, beta_d, beam, link, contact,
                               (f_c, S_c, stick_c), cparams, cmu, model, slider, slider_c, smu,
                               n, kl, ku, nk, TANGENT)[1]
        lu, piv, ok = pivoted_factor(band, 1.0, np.zeros(n), kl, ku)
    if not ok:
        return np.nan
    iz = seat_z - n
    K_uz = np.ascontiguousarray(ev[2][:, iz])
    if piv[0] == 0:                                  # unpivoted: the seat's half of a solve
        return ev[4][iz, iz] - profile_bilinear(lu, kl, ku, reach, K_uz, ev[3][iz])
    return ev[4][iz, iz] - np.dot(ev[3][iz], solve(lu, kl, ku, reach, piv, K_uz))


@kernel
def run(k0, h, z, x, quasi_static, carried, jacobian, control, constants, layout, record):
    """Steps k0, k0 + 1, … of a rig run in one call: step k goes from sample k − 1 to
    sample k, of size h[k] (s), the seat to z[k] (and x[k] if prescribed) (arrays (n,)),
    and is recorded at index k of ``record`` = (outputs (n, n_out), static stiffness, t,
    z, x (n,), slip, stick, friction force (n, n_c)).

    carried = (carried vector (``CarriedLayout``), t, history) at sample k0 − 1;
    jacobian = (lu, piv, have_lu, step size it is for); control, constants, layout as
    ``advance``. Stops after the last sample, at a step that does not converge (for
    Python to cut it) or after a step that moved a contact to another segment (the
    system changes). Returns (next k, whether it stopped at a failure, carried, jacobian,
    the history and size of the last step)."""
    flat, t, history = carried
    lu, piv, have_lu, h_lu = jacobian
    outputs, stiffness, t_rec, z_rec, x_rec, slip, stick, friction = record
    idx = constants.spec[0]
    before, h_last = history, 0.0
    for k in range(k0, h.shape[0]):
        keep = have_lu and (quasi_static or h[k] == h_lu)
        r = advance(carried_part(flat, layout, C_U), carried_part(flat, layout, C_V),
                    carried_part(flat, layout, C_A), carried_part(flat, layout, C_F0),
                    carried_part(flat, layout, C_DUDZ), carried_part(flat, layout, C_ENERGY)[0],
                    z[k], x[k], h[k], quasi_static, control, lu, piv, keep, constants, history,
                    layout, WITH_STIFFNESS)
        if r[0] != CONVERGED:
            return (k, True, (flat, t, history), (lu, piv, have_lu, h_lu), before, h_last)
        flat, lu, piv, have_lu = r[4], r[5], r[6], r[7]
        before, h_last, h_lu = history, h[k], h[k]
        history = (carried_part(flat, layout, C_CONTACT_F), carried_part(flat, layout, C_CONTACT_S),
                   r[8], r[9], r[10])
        t += h[k]
        copy_into(outputs[k], carried_part(flat, layout, C_OUTPUTS))
        stiffness[k] = r[11]
        u = carried_part(flat, layout, C_U)
        t_rec[k], z_rec[k], x_rec[k] = t, u[idx[SEAT_Z]], u[idx[SEAT_X]]
        copy_into(friction[k], history[0])
        copy_into(slip[k], history[1])
        copy_into(stick[k], history[2])
        if np.any(history[3] != before[3]):
            return (k + 1, False, (flat, t, history), (lu, piv, have_lu, h_lu), before, h_last)
    return (h.shape[0], False, (flat, t, history), (lu, piv, have_lu, h_lu), before, h_last)
