"""The beam spring's time step in one compiled call: predictor, Newton, friction commit,
outputs and (on request) the static stiffness, of the step and of the sub-steps it
wants (``take_step``, ``advance``; ``substeps.py``), and the rig run that loops over the
samples in one call (``run``). ``LeafSpring.step``, ``dynamic`` and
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
from numba.extending import overload

from .assembly import TANGENT, assemble_system
from .energy import (N_WORK, W_DAMPING, W_INPUT, W_NUMERICAL, damping_work, kinetic_energy,
                     step_work, strain_energy, strain_rates)
from .friction import commit as friction_commit
from .jit import callee, inlined, kernel
from .outputs import (B_DAMPING, B_INPUT, B_KINETIC, B_NUMERICAL, B_STRAIN, B_SUBSTEPS, ENERGY,
                      FRONT_FX, FRONT_FZ, FX, FZ, MY, REAR_FX, REAR_FZ, STRESS, TRAVEL)
from .records import BeamOutputs, History, Jacobian, ModalOutputs, Motion, StepResult
from .solver import (CONVERGED, copy_into, factor, newmark_predict, newton_solve,
                     pivoted_factor, profile_bilinear, same_values, solve)
from .stress import summarise
from .substeps import local_error, substeps_wanted, transitions, trial_parts

# support DOF indices (an int array): seat z, seat x, whether seat x is prescribed, front
# eye x and z, rear eye x and z, shackle pivot x and z (-1 without a shackle)
SEAT_Z, SEAT_X, X_PRESCRIBED, FRONT_X, FRONT_Z, REAR_X, REAR_Z, PIVOT_X, PIVOT_Z = range(9)
# the parts of a carried vector, in order (``CarriedLayout``)
(C_U, C_V, C_A, C_F0, C_DUDZ, C_CONTACT_F, C_CONTACT_S, C_OUTPUTS, C_LOCAL, C_LENGTH,
 C_ENERGY, C_WORK, C_GAP, C_DAMPING_F, C_RATES) = range(15)
WITH_STIFFNESS = np.True_       # ``advance``'s flag from ``run`` (numpy: see assembly.TANGENT)
SUBSTEPS_ANY = np.int64(1 << 30)  # ``advance``'s substeps_most: the control's max_substeps


class CarriedLayout:
    """Where the parts of a step's carried vector sit: u, v, a, f0 (n_all,), du/dz (n,),
    committed contact friction force and slip (n_c,), outputs (n_out,), the leaves'
    ``local`` results (``local_shape``: beam (n_e, 3), modal (n_h, p)), their ``length``
    results (local_shape[0],), dissipated energy (1,) (``records.Evaluation``), the
    cumulative work terms (``energy.N_WORK``: input, damping, numerical), the contacts'
    gaps and damping forces (n_c,) (``energy.strain_energy``), the leaves' strain rates
    (``local_shape``, ``energy.strain_rates``). ``offsets`` (16,) int: the start of each
    part and the total length, for the kernels."""

    def __init__(self, n_all: int, n: int, n_c: int, n_out: int, local_shape: tuple):
        rows, cols = local_shape
        sizes = (n_all, n_all, n_all, n_all, n, n_c, n_c, n_out, rows * cols, rows, 1, N_WORK,
                 n_c, n_c, rows * cols)
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self._slices = [slice(int(a), int(b)) for a, b in zip(self.offsets[:-1], self.offsets[1:])]
        self._local_shape = (rows, cols)

    def pack(self, parts) -> np.ndarray:
        """The carried vector of ``parts`` (in the order above)."""
        return np.concatenate([np.ravel(part) for part in parts])

    def views(self, carried: np.ndarray) -> list:
        """The parts of ``carried`` (views, in the order above; ``local`` as
        ``local_shape``, ``energy`` as a float)."""
        parts = [carried[s] for s in self._slices]
        parts[C_LOCAL] = parts[C_LOCAL].reshape(self._local_shape)
        parts[C_RATES] = parts[C_RATES].reshape(self._local_shape)
        parts[C_ENERGY] = float(parts[C_ENERGY][0])
        return parts


@structref.register
class _StepConstantsType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class StepConstants(structref.StructRefProxy):
    """What stays the same from step to step (the ``records.System``, the output spec and
    the ``records.Control`` of quasi-static and dynamic steps) as one compiled object: handing it to a kernel unboxes one argument, not
    the ~55 arrays of the tuples (6 µs per call). Made by ``step_constants``."""


structref.define_proxy(StepConstants, _StepConstantsType, ["system", "spec", "static", "dynamic"])


@kernel
def _compiled_step_constants(system, spec, static, dynamic):
    return StepConstants(system, spec, static, dynamic)


def step_constants(system, spec, controls):
    """The StepConstants of ``system``, the output spec ``spec`` and the ``records.Control``
    of quasi-static (``controls[True]``) and dynamic steps (as ``advance``); with numba's
    JIT disabled (NUMBA_DISABLE_JIT=1, for debugging) a plain namespace of them."""
    if numba_config.DISABLE_JIT:
        return SimpleNamespace(system=system, spec=spec, static=controls[True],
                               dynamic=controls[False])
    return _compiled_step_constants(system, spec, controls[True], controls[False])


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


@callee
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
        out[REAR_FZ] = np.copysign(slider_N, u[idx[REAR_Z]])   # the vertical spring: k·u_z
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


def _beam_outputs(spec, ev, u, out):
    idx = spec.support
    out[MY] = seat_moment(ev.f_e, spec.clamp_elems, spec.clamp_X0, spec.clamp_dofs, u,
                          spec.seat_point0, idx[SEAT_X], idx[SEAT_Z])
    summarise(ev.local, ev.length, spec.stations, spec.gauges, out[STRESS:])


def _modal_outputs_of(spec, ev, u, out):
    _modal_outputs(spec, ev, u, out)


def leaf_outputs(spec, ev, u, out):
    """My and the stress outputs of the evaluation ``ev`` at u into ``out``, recovered as
    ``spec`` says: ``records.BeamOutputs`` (beam end forces, ``stress.summarise``) or
    ``records.ModalOutputs`` (half-body clamp forces, modal stress shapes). In compiled
    code numba picks the structure's own by the type of ``spec``."""
    (_beam_outputs if isinstance(spec, BeamOutputs) else _modal_outputs_of)(spec, ev, u, out)


@overload(leaf_outputs, inline="always")
def _leaf_outputs(spec, ev, u, out):
    kind = getattr(spec, "instance_class", None)
    return {BeamOutputs: _beam_outputs, ModalOutputs: _modal_outputs_of}.get(kind)


@callee
def _modal_outputs(spec, ev, u, out):
    """``leaf_outputs`` of the modal fidelity: My about the seat point from the half-bodies'
    forces at their clamp nodes (in the free frame, as the bodies' mass), the largest von
    Mises stress of the nodes' modal stresses (its leaf, x), per leaf, and the gauges."""
    f, local = ev.f_e, ev.local                          # (n_h, p)
    S = spec.stress_shapes                               # (n_h, p, n_max, 6)
    n_h, p, n_max, _ = S.shape
    My = 0.0
    sx, sz = u[spec.support[SEAT_X]], u[spec.support[SEAT_Z]]
    for h in range(n_h):                                 # the clamp nodes turn with the seat
        rx = spec.clamp_X0[h, 0] + u[spec.clamp_dofs[h, 0]] - sx - spec.seat_point0[0]
        rz = spec.clamp_X0[h, 1] + u[spec.clamp_dofs[h, 1]] - sz - spec.seat_point0[1]
        My += f[h, 2] + rx * f[h, 1] - rz * f[h, 0]
    out[MY] = My
    n_leaf = 0
    for h in range(n_h):
        n_leaf = max(n_leaf, spec.half_leaf[h] + 1)
    per_leaf = out[STRESS + 3:STRESS + 3 + n_leaf]
    per_leaf[:] = 0.0
    best, best_h, best_j = -1.0, 0, 0
    sig = np.zeros(6)
    for h in range(n_h):
        for j in range(n_max):
            if not spec.node_valid[h, j]:
                continue
            for c in range(6):
                t = 0.0
                for q in range(p):
                    t += local[h, q] * S[h, q, j, c]
                sig[c] = t
            vm = np.sqrt(0.5 * ((sig[0] - sig[1]) ** 2 + (sig[1] - sig[2]) ** 2
                                + (sig[2] - sig[0]) ** 2)
                         + 3.0 * (sig[3] ** 2 + sig[4] ** 2 + sig[5] ** 2))
            if vm > best:
                best, best_h, best_j = vm, h, j
            k = spec.half_leaf[h]
            if vm > per_leaf[k]:
                per_leaf[k] = vm
    out[STRESS] = best
    out[STRESS + 1] = spec.half_leaf[best_h] + 1
    out[STRESS + 2] = spec.node_x0[best_h, best_j]
    gauges = out[STRESS + 3 + n_leaf:]
    for g in range(spec.gauge_half.shape[0]):
        h = spec.gauge_half[g]
        t = 0.0
        for q in range(p):
            t += local[h, q] * spec.gauge_vectors[g, q]
        gauges[g] = t


@kernel
def balance_outputs(out, work, T, V, substeps):
    """The energy balance and the sub-step count into the tail of ``out``
    (``outputs.BALANCE_NAMES``); work: the cumulative (input, damping, numerical) (J)."""
    size = out.shape[0]
    out[size + B_INPUT] = work[W_INPUT]
    out[size + B_KINETIC] = T
    out[size + B_STRAIN] = V
    out[size + B_DAMPING] = work[W_DAMPING]
    out[size + B_NUMERICAL] = work[W_NUMERICAL]
    out[size + B_SUBSTEPS] = substeps


@kernel
def state_energies(ev, u, v, system, mass, contact_f, slider):
    """(kinetic, strain energy (J), contact damping forces (n_c,), the leaves' strain
    rates) of the evaluation ``ev`` at (u, v) with the committed stick forces of the
    contacts and of the slider and pins (``slider``: ``records.History.slider``)
    (``energy.strain_energy``, ``energy.strain_rates``)."""
    V, F_d = strain_energy(ev, u, system, contact_f, slider, system.friction_code)
    return kinetic_energy(mass, v, system.n), V, F_d, strain_rates(system.leaves, u, v)


@kernel
def write_outputs(ev, u, energy, spec, out):
    """All outputs of the evaluation ``ev`` (``records.Evaluation``) at u (n_all,) into
    ``out`` (``outputs.OutputLayout``): the supports' and the leaves' (``leaf_outputs``)."""
    support_outputs(ev.R, u, spec.support, ev.slider_f_t, ev.slider_N, energy, out)
    leaf_outputs(spec, ev, u, out)


@kernel
def commit_history(ev, history, law, k_t):
    """Friction history after a converged step from the evaluation ``ev`` there and the
    ``history`` the step started from (``records.History``), with the friction law
    ``law`` (``friction.MODEL_CODES``) of stick stiffness k_t. Returns the new History and
    the friction work of the step (J). The contacts keep their master segments (each
    contact's kernel picks within its window, ``beam_structure``); without a slider
    (shackle) its entries are zero and it commits nothing."""
    f, stick_new, S_new, work = friction_commit(law, k_t, history.f, history.S, ev.F_n, ev.f_t,
                                                ev.stick, ev.S)
    slider_old = history.slider
    sf, sstick, sS, sw = friction_commit(
        law, k_t, slider_old[0:1], slider_old[1:2], np.array([ev.slider_N]),
        np.array([ev.slider_f_t]), np.array([ev.slider_stick]), np.array([ev.slider_S]))
    pf, pstick, pS, pw = friction_commit(law, k_t, slider_old[3:5], slider_old[5:7], ev.pin_N,
                                         ev.pin_f_t, ev.pin_stick, ev.pin_S)   # shackle pins
    slider = np.array([sf[0], sS[0], 1.0 if sstick[0] else 0.0, pf[0], pf[1], pS[0], pS[1],
                       1.0 if pstick[0] else 0.0, 1.0 if pstick[1] else 0.0])
    return History(f, S_new, stick_new, history.elem, slider), work + sw + pw


@inlined
def take_step(u0, v0, a0, f0, dudz0, energy0, z_end, x_end, rot_end, h, quasi_static, jacobian,
              constants, history, layout, local0, work0, gap0, damping_f0, rates0):
    """One step of size h (s), whole, from (u0, v0, a0) (n_all,) while the seat ramps to
    z_end, x_end (if prescribed) and rot_end: predictor, modified Newton
    (``solver.newton_solve``), friction commit, outputs, energy balance (arguments as
    ``advance``; jacobian: the ``records.Jacobian`` to start from, history the
    ``records.History``). Inlined into ``advance`` (its only caller). Returns (status,
    iterations, norm, scale, carried vector, Jacobian, new History, whether a contact or
    the slider changed between stick and slip or open and closed (dynamic steps only,
    ``substeps.transitions``))."""
    start = Motion(u0, v0, a0)
    control = constants.static if quasi_static else constants.dynamic
    system, spec = constants.system, constants.spec
    n = system.n
    idx = spec.support
    iz, ix = idx[SEAT_Z], idx[SEAT_X]
    carried = np.zeros(layout[-1])
    u = carried_part(carried, layout, C_U)
    v = carried_part(carried, layout, C_V)
    a = carried_part(carried, layout, C_A)
    copy_into(u[:n], u0[:n])
    u[iz] = z_end
    if idx[X_PRESCRIBED]:
        u[ix] = x_end
    u[system.clamp.seat[2]] = rot_end
    dz = z_end - u0[iz]
    if quasi_static:
        for i in range(n):
            u[i] = u0[i] + dudz0[i] * dz
    else:
        for i in range(n, u.shape[0]):
            v[i] = (u[i] - u0[i]) / h
        newmark_predict(u, v, a, u0, v0, a0, dudz0, dz - h * v0[iz], h, control.beta,
                        control.gamma, n)
    status, its, ev, jac, norm, scale = newton_solve(
        Motion(u, v, a), start, f0, h, quasi_static, control, jacobian, system, history)
    if status != CONVERGED:
        return status, its, norm, scale, carried, jac, history, False
    if quasi_static:
        v[:] = 0.0
        a[:] = 0.0
    copy_into(carried_part(carried, layout, C_F0), ev.R)
    dudz = carried_part(carried, layout, C_DUDZ)
    if abs(dz) > control.secant_min_dz:
        for i in range(n):
            dudz[i] = (u[i] - u0[i]) / dz          # secant predictor of the next step
    else:
        copy_into(dudz, dudz0)
    new, work = commit_history(ev, history, system.friction_code, system.law.stick_stiffness)
    copy_into(carried_part(carried, layout, C_CONTACT_F), new.f)
    copy_into(carried_part(carried, layout, C_CONTACT_S), new.S)
    copy_into(carried_part(carried, layout, C_LOCAL), ev.local.ravel())
    copy_into(carried_part(carried, layout, C_LENGTH), ev.length)
    energy = energy0 + work
    carried_part(carried, layout, C_ENERGY)[0] = energy
    out = carried_part(carried, layout, C_OUTPUTS)
    write_outputs(ev, u, energy, spec, out)
    # the energy balance (``energy``): each term from its own expression
    W_in, D = step_work(control, u0, v0, a0, f0, u, v, a, ev.R, n, quasi_static)
    V, F_d = strain_energy(ev, u, system, new.f, new.slider, system.friction_code)
    rates = carried_part(carried, layout, C_RATES).reshape(ev.local.shape)
    W_d = 0.0
    if not quasi_static:
        copy_into(carried_part(carried, layout, C_RATES), strain_rates(system.leaves, u, v).ravel())
        W_d = damping_work(system, local0.reshape(ev.local.shape), ev.local,
                           rates0.reshape(ev.local.shape), rates, u0, u, v0, v, gap0, ev.gap,
                           damping_f0, F_d)
    work_terms = carried_part(carried, layout, C_WORK)
    work_terms[W_INPUT] = work0[W_INPUT] + W_in
    work_terms[W_DAMPING] = work0[W_DAMPING] + W_d
    work_terms[W_NUMERICAL] = work0[W_NUMERICAL] + D
    copy_into(carried_part(carried, layout, C_GAP), ev.gap)
    copy_into(carried_part(carried, layout, C_DAMPING_F), F_d)
    balance_outputs(out, work_terms, 0.0 if quasi_static else kinetic_energy(control.mass, v, n),
                    V, 1.0)
    event = not quasi_static and transitions(history.stick, new.stick, gap0, ev.gap,
                                             history.slider[2], new.slider[2])
    return status, its, norm, scale, carried, jac, new, event


@inlined
def carried_start(carried, layout):
    """The parts of a carried vector a step starts from, in ``take_step``'s order (u, v,
    a, f0, du/dz, energy, local results, work terms, gaps, damping forces, strain rates)."""
    return (carried_part(carried, layout, C_U), carried_part(carried, layout, C_V),
            carried_part(carried, layout, C_A), carried_part(carried, layout, C_F0),
            carried_part(carried, layout, C_DUDZ), carried_part(carried, layout, C_ENERGY)[0],
            carried_part(carried, layout, C_LOCAL), carried_part(carried, layout, C_WORK),
            carried_part(carried, layout, C_GAP), carried_part(carried, layout, C_DAMPING_F),
            carried_part(carried, layout, C_RATES))


@kernel
def advance(u0, v0, a0, f0, dudz0, energy0, z_end, x_end, rot_end, h, quasi_static, lu, piv,
            have_lu, h_lu, constants, f, S, stick, elem, slider, layout, with_stiffness, local0,
            work0, gap0, damping_f0, rates0, substeps_most):
    """One step of size h (s) from (u0, v0, a0) (n_all,) with internal force f0 while the
    seat ramps to z_end (and x_end if prescribed) and its rotation to rot_end (rad,
    counter-clockwise in x–z: the model's sign, = −pitch), in the equal parts
    ``substeps.trial_parts`` of the control's longest_trial (one part if the step is not
    longer), each taken whole (``take_step``) and, if it wants sub-steps
    (``substeps.substeps_wanted``: a transition in it, or its local error estimate), taken
    again from its start in m equal sub-steps in the same call (the seat ramping linearly
    across them), parts × m at most min(substeps_most, the control's max_substeps).
    Quasi-static steps are taken whole.

    lu/piv: the kept factorised Jacobian, valid if ``have_lu``, for steps of size h_lu
    (s; any size quasi-statically); constants (``StepConstants``): the
    ``records.System``, the output spec (``records.BeamOutputs`` or ``ModalOutputs``) and
    the ``records.Control``; the committed friction history f, S, stick, elem (n_c,),
    slider [f, S, stick, pins …]; layout: the ``CarriedLayout.offsets``; local0 the
    leaves' local results at the start (flat), work0 the cumulative work terms, gap0 and
    damping_f0 (n_c,) the contacts' gaps and damping forces there, rates0 the leaves'
    strain rates (flat) (``energy``). Plain arrays, not records, come in from Python:
    numba types a named tuple from Python field by field (tens of µs per step), an array
    in its fast path; inside, everything is a record. Returns a ``records.StepResult``:
    the carried vector (u, v, a, the new f0, du/dz, contact f and S, outputs with the
    sub-steps taken, local results, energy, work terms, gaps, damping forces) is only
    meaningful if the step converged; the new history holds the old one's arrays where
    they did not change; the static stiffness (``static_stiffness``, at the end of the
    last sub-step) is NaN unless ``with_stiffness``; ``substeps`` the sub-steps taken (if
    it failed: those of the attempt that failed)."""
    history = History(f, S, stick, elem, slider)
    control = constants.static if quasi_static else constants.dynamic
    system, spec = constants.system, constants.spec
    idx = spec.support
    iz, ix, ir = idx[SEAT_Z], idx[SEAT_X], system.clamp.seat[2]
    most = 1 if quasi_static else max(1, min(substeps_most, control.max_substeps))
    parts = trial_parts(h, control.longest_trial, most)
    h_part = h / parts
    z0, x0, r0 = u0[iz], u0[ix], u0[ir]
    its_all, taken, m = 0, 0, 1
    start, new, before = (u0, v0, a0, f0, dudz0, energy0, local0, work0, gap0, damping_f0,
                          rates0), history, history
    lu_k, piv_k, have_k, h_k = lu, piv, have_lu, h_lu     # the Jacobian kept, its step size
    jac = Jacobian(lu, piv, have_lu)
    carried = np.zeros(0)
    for p in range(parts):                  # each part a trial of its own
        z_a, x_a, r_a = z0, x0, r0
        z_b, x_b, r_b = z_end, x_end, rot_end
        if parts > 1:
            z_a, x_a, r_a = (z0 + (z_end - z0) * p / parts, x0 + (x_end - x0) * p / parts,
                             r0 + (rot_end - r0) * p / parts)
            if p + 1 < parts:
                z_b, x_b, r_b = (z0 + (z_end - z0) * (p + 1) / parts,
                                 x0 + (x_end - x0) * (p + 1) / parts,
                                 r0 + (rot_end - r0) * (p + 1) / parts)
        part_start, part_history = start, new
        m = 1
        for attempt in range(2):            # whole, then in the sub-steps it wants
            h_sub = h_part / m
            jac = Jacobian(lu_k, piv_k, have_k and (quasi_static or h_k == h_sub))
            start, new, before = part_start, part_history, part_history
            event = False
            for i in range(1, m + 1):
                zi, xi, ri = z_b, x_b, r_b
                if m > 1:
                    zi = z_a + (z_b - z_a) * i / m
                    xi = x_a + (x_b - x_a) * i / m
                    ri = r_a + (r_b - r_a) * i / m
                (u_s, v_s, a_s, f_s, dudz_s, energy_s, local_s, work_s, gap_s, damping_s,
                 rates_s) = start
                status, its, norm, scale, carried, jac, hist_i, event_i = take_step(
                    u_s, v_s, a_s, f_s, dudz_s, energy_s, zi, xi, ri, h_sub, quasi_static, jac,
                    constants, new, layout, local_s, work_s, gap_s, damping_s, rates_s)
                its_all += its
                if status != CONVERGED:
                    return StepResult(status, its_all, norm, scale, carried, jac.lu, jac.piv,
                                      jac.have, stick, elem, slider, np.nan, parts * m, history,
                                      h_sub)
                before, new = new, hist_i
                event = event or event_i
                start = carried_start(carried, layout)
            if attempt == 1 or most == 1:
                break
            m = substeps_wanted(event, local_error(part_start[2], start[2], h_part, control.beta,
                                                   system.n),
                                control.substep_tolerance, control.event_substeps, most // parts)
            if m == 1:
                break
        taken += m
        lu_k, piv_k, have_k, h_k = jac.lu, jac.piv, jac.have, h_part / m
    out = carried_part(carried, layout, C_OUTPUTS)
    out[out.shape[0] + B_SUBSTEPS] = taken
    stiffness = (static_stiffness(start[0], h_part / m, system, before, iz) if with_stiffness
                 else np.nan)
    return StepResult(status, its_all, norm, scale, carried, jac.lu, jac.piv, jac.have,
                      unchanged_or(stick, new.stick), elem,
                      unchanged_or(slider, new.slider), stiffness, taken, before, h_part / m)


@inlined
def static_stiffness(u, h, system, history, seat_z):
    """Static tangent dFz/dz (N/m) at u (n_all,) with the friction law's tangent of a
    step of size h from ``history`` (sticking contacts stick), no inertia, no damping:
    K_zz − K_zu·K_uu⁻¹·K_uz (one assembly and factorisation). NaN if K_uu is singular.
    system, history as ``advance``; seat_z: the seat's DOF. Inlined into ``advance`` (as
    ``newton_solve``); called from Python it is a kernel of its own."""
    n, kl, ku, reach = system.n, system.kl, system.ku, system.reach
    ev = assemble_system(u, np.zeros_like(u), h, 0.0, system, history, TANGENT)
    lu, piv, ok = factor(ev.band, 1.0, np.zeros(n), kl, ku, reach)
    if not ok:                                      # needs pivoting: K_uu again
        band = assemble_system(u, np.zeros_like(u), h, 0.0, system, history, TANGENT).band
        lu, piv, ok = pivoted_factor(band, 1.0, np.zeros(n), kl, ku)
    if not ok:
        return np.nan
    iz = seat_z - n
    K_uz = np.ascontiguousarray(ev.K_uk[:, iz])
    if piv[0] == 0:                                  # unpivoted: the seat's half of a solve
        return ev.K_kk[iz, iz] - profile_bilinear(lu, kl, ku, reach, K_uz, ev.K_ku[iz])
    return ev.K_kk[iz, iz] - np.dot(ev.K_ku[iz], solve(lu, kl, ku, reach, piv, K_uz))


@kernel
def run(k0, h, z, x, rot, quasi_static, carried, jacobian, constants, layout, record):
    """Steps k0, k0 + 1, … of a rig run in one call: step k goes from sample k − 1 to
    sample k, of size h[k] (s), the seat to z[k] (and x[k] if prescribed) and its rotation
    to rot[k] (``advance``'s rot_end) (arrays (n,)), each in the sub-steps ``advance``
    takes (starting with those the step before wanted), and is recorded at index k of
    ``record`` = (outputs (n, n_out), static stiffness, t, z, x (n,), slip, stick,
    friction force (n, n_c)).

    carried = (carried vector (``CarriedLayout``), t, ``records.History``) at sample
    k0 − 1; jacobian = (``records.Jacobian``, step size it is for); constants, layout as
    ``advance``. Stops after the last sample or at a step that does not converge (for
    Python to cut it). Returns (next k, whether it stopped at a failure, carried,
    jacobian, the history the last sub-step started from and its size)."""
    flat, t, history = carried
    jac, h_lu = jacobian
    outputs, stiffness, t_rec, z_rec, x_rec, slip, stick, friction = record
    idx = constants.spec.support
    before, h_last = history, 0.0
    for k in range(k0, h.shape[0]):
        r = advance(carried_part(flat, layout, C_U), carried_part(flat, layout, C_V),
                    carried_part(flat, layout, C_A), carried_part(flat, layout, C_F0),
                    carried_part(flat, layout, C_DUDZ), carried_part(flat, layout, C_ENERGY)[0],
                    z[k], x[k], rot[k], h[k], quasi_static, jac.lu, jac.piv, jac.have, h_lu,
                    constants, history.f, history.S, history.stick, history.elem, history.slider,
                    layout, WITH_STIFFNESS, carried_part(flat, layout, C_LOCAL),
                    carried_part(flat, layout, C_WORK), carried_part(flat, layout, C_GAP),
                    carried_part(flat, layout, C_DAMPING_F), carried_part(flat, layout, C_RATES),
                    SUBSTEPS_ANY)
        if r.status != CONVERGED:
            return (k, True, (flat, t, history), (jac, h_lu), before, h_last)
        flat, jac = r.carried, Jacobian(r.lu, r.piv, r.have_lu)
        before, h_last, h_lu = r.before, r.h_last, r.h_last
        history = History(carried_part(flat, layout, C_CONTACT_F),
                          carried_part(flat, layout, C_CONTACT_S), r.stick, r.elem, r.slider)
        t += h[k]
        copy_into(outputs[k], carried_part(flat, layout, C_OUTPUTS))
        stiffness[k] = r.stiffness
        u = carried_part(flat, layout, C_U)
        t_rec[k], z_rec[k], x_rec[k] = t, u[idx[SEAT_Z]], u[idx[SEAT_X]]
        copy_into(friction[k], history.f)
        copy_into(slip[k], history.S)
        copy_into(stick[k], history.stick)
    return (h.shape[0], False, (flat, t, history), (jac, h_lu), before, h_last)
