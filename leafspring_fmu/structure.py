"""What the driver (``model.LeafSpring``) and its structure back ends share.

A *structure back end* is the leaves of one fidelity — ``beam_structure.BeamStructure``
(co-rotational beams) or ``solid.modal_spring.ModalStructure`` (Craig–Bampton bodies) —
with everything that depends on how the leaves are modelled. The driver holds one and
owns the rest: the ``State``, trial and commit, step cutting, paths, recording and
results. The interface a back end supplies (docs/architecture.md has the whole picture):

=============================================  =========================================
``fidelity``, ``design``, ``dofs``, ``asm``    its name, design, DOF map, band assembler
``output_layout``                              ``outputs.OutputLayout`` of its outputs
``n_contacts``, ``contact_elem0``,             the contacts, the master element each
``friction_code``                              keeps (its window, ``geometry``), the law
``jacobian_key_prefix``                        tags the kept Jacobian of this back end
``set_laws(design)``                           friction or contact parameters changed
``preload_displacements(state)``               u of a preloaded clamp's equilibrium at
                                               reset (None: the free shape)
``evaluate(u, v, state, dt, damping)``         forces and tangents (a dict, see below)
``outputs(state, ev)``                         the outputs vector of an evaluation
``step(state, h, z, x, qs, k, rot, m)``        one trial step in at most m sub-steps: the
                                               new State, or raises ``NotConverged``
                                               (``state`` untouched); rot: the seat
                                               rotation (counter-clockwise)
``run(state, k, h, z, x, qs, rec, rot)``       steps k… of a path (as many as it does in
                                               one call), recorded into ``rec``
``static_stiffness(u, before, h)``             dFz/dz at u from the history ``before``
``stress_field(state)``, ``mass``,             results that depend on the structure
``nodal_displacements(u)``, ``mass_matrix``
``jacobian_arrays``, ``jacobian_of``,          the kept Jacobian as plain arrays (FMU
``pivot_problems``                             state) and back
=============================================  =========================================

``evaluate`` returns a dict: ``R`` (n_all,) internal force, ``band`` (kl+ku+1, n) the
tangent of the unknowns (``assembly.BandedAssembler`` storage), ``K_uk``, ``K_ku``,
``K_kk`` the couplings to the known DOFs, ``local``, ``length`` (what the stress field is
recovered from), ``contact`` (``contact.ContactResult``), ``slider`` ((f_t, S, stick, N) or
None) and ``f_e``.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Optional

import numpy as np
from numba import config as numba_config

from . import step_kernel
from .assembly import assemble_system
from .contact import ContactResult
from .jit import kernel
from .records import (SYSTEM_FIELDS, BeamLeaves, Bushings, Clamp, ContactLaw, Control, History,
                      Jacobian, System)
from .solver import CONVERGED, NON_FINITE, NOT_CONVERGED, SINGULAR
from .step_kernel import (balance_outputs, commit_history, run, state_energies, static_stiffness,
                          write_outputs)

MAX_NEWTON = 25
MAX_CUTS = 10                   # step cut down to h / 2**10
RTOL_STATIC = 1e-8              # Newton tolerance relative to the reaction force scale: rig paths
RTOL_DYNAMIC = 1e-5             # and time steps (0.3 N at 30 kN)
SECANT_MIN_DZ = 1e-8            # m: smallest seat increment that updates the secant predictor
SECANT_MIN_DZ_DYNAMIC = 1e-5    # m: in dynamics (smaller increments carry leaf vibration)
MIN_STEP_LENGTH = 1.0 / 16     # shortest backtracked Newton step
CONTRACTION = 0.2               # renew the Jacobian when the residual falls slower than this
FORCE_FLOOR = 1e3               # N: smallest force scale (so an unloaded spring converges)


NEWTON_FAILURES = {NOT_CONVERGED: "no convergence in {} iterations",
                   SINGULAR: "singular Jacobian", NON_FINITE: "non-finite residual"}
NO_LINK = BeamLeaves(np.zeros((0, 6), dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2)),
                     np.zeros(0), np.zeros((0, 2, 2)), np.zeros((0, 6, 6), dtype=np.int64))


def controls(mass_rows: np.ndarray, integrator) -> dict:
    """The ``records.Control`` of quasi-static (True) and dynamic (False) steps with the
    mass rows (n, 2km + 1) of a structure and its generalized-α ``integrator``."""
    ga, sc = integrator, integrator.step_control
    return {qs: Control(np.ascontiguousarray(mass_rows), ga.alpha_m, ga.alpha_f, ga.beta,
                        ga.gamma, RTOL_STATIC if qs else RTOL_DYNAMIC, FORCE_FLOOR, MAX_NEWTON,
                        CONTRACTION, MIN_STEP_LENGTH,
                        SECANT_MIN_DZ if qs else SECANT_MIN_DZ_DYNAMIC, float(sc.tolerance),
                        int(sc.event_substeps), 1 if qs else int(sc.max_substeps),
                        float(sc.longest_trial))
            for qs in (False, True)}


NO_BUSHINGS = Bushings(np.zeros((0, 6), dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)),
                       np.zeros((0, 6, 6), dtype=np.int64))


def make_clamp(structure, clamp_arm, u_bolt_lift0: float = 0.0) -> Clamp:
    """The ``records.Clamp`` of ``structure``: clamp_arm (n_clamp, 2): the clamp nodes' free
    positions relative to the seat point (m), in the order of ``DofMap.clamp_slots``;
    u_bolt_lift0: the U-bolt clamp's ``u_bolt.preload_lift`` (m)."""
    d, dofs, asm = structure.design, structure.dofs, structure.asm
    bolt = np.array([dofs.plate_z, dofs.seat_z] if dofs.plate_z >= 0 else [], dtype=np.int64)
    return Clamp(dofs.clamp_slots, np.ascontiguousarray(clamp_arm, dtype=float),
                 np.array([dofs.seat_x, dofs.seat_z, dofs.seat_theta], dtype=np.int64),
                 bolt, asm.targets(bolt.reshape(-1, 2)), float(d.mounting.u_bolt_preload),
                 float(d.mounting.u_bolt_stiffness), float(u_bolt_lift0))


def make_system(structure, leaves, link, contacts, slider, clamp_arm,
                bushings=NO_BUSHINGS, u_bolt_lift0: float = 0.0) -> System:
    """The ``records.System`` of ``structure`` (its design's laws, DOFs and band) with
    these leaves, shackle link, contacts and slider, and the clamp of ``make_clamp``;
    with numba's JIT disabled (NUMBA_DISABLE_JIT=1) a plain namespace of its fields."""
    d = structure.design
    c, fr = d.contact, d.friction
    law = ContactLaw(c.stiffness, c.exponent, c.linear_stiffness, c.damping, c.damping_ramp,
                     fr.stick_stiffness, fr.stiction_velocity, fr.transition_velocity)
    n_c = structure.n_contacts
    asm = structure.asm
    fields = (d.material.stiffness_damping, leaves, link, contacts, law,
              np.full(n_c, fr.interleaf_static), np.full(n_c, fr.interleaf_dynamic),
              structure.friction_code, slider, fr.shackle_static, fr.shackle_dynamic,
              structure.dofs.n_unknown, asm.kl, asm.ku, asm.n_known, structure.dofs.reach,
              make_clamp(structure, clamp_arm, u_bolt_lift0), bushings,
              d.mounting.pin_radius if link.dofs.shape[0] else 0.0)
    if numba_config.DISABLE_JIT:
        return SimpleNamespace(**dict(zip(SYSTEM_FIELDS, fields)))
    return _compiled_system(*fields)


@kernel
def _compiled_system(*fields):
    """A ``records.System`` of ``fields`` (``records.SYSTEM_FIELDS``, in order) made in
    compiled code (a kernel, so its compile is cached; the proxy's own constructor would
    compile in every process)."""
    return System(*fields)


def evaluation_dict(ev, with_slider: bool) -> dict:
    """The dict of ``evaluate`` (the interface above) of a ``records.Evaluation``."""
    contact = ContactResult(f=None, K=None, C=None, gap=ev.gap, F_n=ev.F_n, S=ev.S, f_t=ev.f_t,
                            stick=ev.stick, xi=ev.xi)
    slider = (ev.slider_f_t, ev.slider_S, ev.slider_stick, ev.slider_N) if with_slider else None
    return dict(R=ev.R, band=ev.band.T, K_uk=ev.K_uk, K_ku=ev.K_ku, K_kk=ev.K_kk, local=ev.local,
                length=ev.length, contact=contact, slider=slider, f_e=ev.f_e, raw=ev)


class NotConverged(Exception):
    """A trial step that did not converge (the driver cuts it); ``substeps``: the sub-steps
    it was taken in."""

    def __init__(self, message: str, substeps: int = 1):
        super().__init__(message)
        self.substeps = substeps


@dataclass
class State:
    """Everything that evolves; ``copy.deepcopy`` of it is a complete snapshot."""
    u: np.ndarray            # (n_all,) displacements
    v: np.ndarray            # (n_all,) velocities
    a: np.ndarray            # (n_all,) accelerations
    f0: np.ndarray           # (n_all,) internal force at this state (generalized-α memory)
    t: float
    contact_f: np.ndarray    # (n_c,) committed friction force
    contact_S: np.ndarray    # (n_c,) committed slip coordinate
    contact_stick: np.ndarray
    contact_elem: np.ndarray  # (n_c,) current master element
    slider_f: float
    slider_S: float
    slider_stick: bool
    energy: float
    pins: np.ndarray         # (6,) the shackle pins' [f_e, f_f, S_e, S_f, stick_e, stick_f]
    dudz: np.ndarray         # (n_unknown,) secant du/dz of the last quasi-static step (predictor)
    stiffness: Optional[float] = None   # static dFz/dz, computed on request from ``tangent``
    tangent: tuple = ()      # (FrictionHistory the step started from, step size): what the
                             # static tangent is taken with
    jacobian: object = None  # factorised Jacobian kept for modified Newton
    jacobian_key: tuple = ()  # (quasi_static, h) it belongs to
    outputs: np.ndarray = None  # outputs vector (``outputs.OutputLayout``)
    field_forces: tuple = ()  # (local beam forces, element lengths) for the stress field
    work: np.ndarray = None  # (3,) cumulative input, damping and numerical work (J, ``energy``)
    contact_gap: np.ndarray = None        # (n_c,) gaps (m) and damping forces (N) of the
    contact_damping_f: np.ndarray = None  # contacts: the contact damping work's start values
    strain_rates: np.ndarray = None  # the leaves' strain rates (``energy.strain_rates``)


@dataclass
class FrictionHistory:
    """The committed friction history a step starts from (what the return mapping and
    so the tangent depend on); the fields of ``State`` of the same names. Not changed
    once made (not frozen: a frozen dataclass costs a microsecond more per step)."""
    contact_f: np.ndarray
    contact_S: np.ndarray
    contact_stick: np.ndarray
    contact_elem: np.ndarray
    slider_f: float
    slider_S: float
    slider_stick: bool
    pins: np.ndarray         # (6,) as State.pins

    @classmethod
    def of(cls, state) -> "FrictionHistory":
        return cls(state.contact_f, state.contact_S, state.contact_stick, state.contact_elem,
                   state.slider_f, state.slider_S, state.slider_stick, state.pins)


def history_arrays(state) -> History:
    """The friction history of ``state`` (a State or FrictionHistory) as the compiled
    kernels take it (``records.History``)."""
    return History(state.contact_f, state.contact_S, state.contact_stick, state.contact_elem,
                   np.concatenate(([state.slider_f, state.slider_S, float(state.slider_stick)],
                                   state.pins)))


def commit(structure, state, ev) -> None:
    """Friction history and dissipated energy of the converged evaluation ``ev`` of
    ``structure`` into ``state`` (which holds the previous step's history on entry)."""
    new, work = commit_history(ev["raw"], history_arrays(state), structure.friction_code,
                               structure.design.friction.stick_stiffness)
    state.contact_f, state.contact_S, state.contact_stick, state.contact_elem = (
        new.f, new.S, new.stick, new.elem)
    state.slider_f, state.slider_S, state.slider_stick = (float(new.slider[0]), float(new.slider[1]),
                                                          bool(new.slider[2] > 0.5))
    state.pins = new.slider[3:].copy()
    state.energy += work


def keep_tangent(state, before, h) -> None:
    """Keep what the static tangent dFz/dz of ``state`` needs (the friction history the
    step started from and its size); it is assembled and factorised on first request."""
    state.tangent = (FrictionHistory.of(before), h)
    state.stiffness = None


def range_problems(name, values, lo, hi, what) -> list:
    """[the first value of integer array ``values`` outside [lo, hi] (element-wise)] or []."""
    bad = np.flatnonzero((values < lo) | (values > hi))
    if not bad.size:
        return []
    i = int(bad[0])
    return [f"array {name!r}[{i}] = {int(values[i])}: allowed range [{int(lo[i])}, {int(hi[i])}] ({what})"]


class CompiledStructure:
    """What the back ends share: the evaluation (``assembly.assemble_system``), the trial
    step (``step_kernel.advance``: predictor, Newton, friction commit and outputs of the
    step and of its sub-steps), the rig loop (``step_kernel.run``), the static stiffness
    and the kept Jacobian's arrays, all on the ``records`` a back end builds. A subclass sets
    ``dofs``, ``asm``, ``n_contacts``, ``contact_elem0``, ``friction_code``,
    ``has_slider``, ``_control`` (``controls``), ``_layout`` (``step_kernel.CarriedLayout``),
    ``_output_spec``, ``_no_factors`` and supplies ``_system(state)`` and
    ``_constants(state)`` (the ``records.System`` and ``step_kernel.StepConstants`` for
    the master elements of ``state``)."""
    jacobian_key_prefix = ()        # jacobian_key = prefix + (quasi_static, h)

    def preload_displacements(self, state):
        """None: the free shape is in equilibrium (a preloaded clamp's back end returns
        the displacements of its preload's equilibrium, ``model.LeafSpring.reset``)."""
        return None

    def evaluate(self, u, v, state, dt, damping_factor=0.0) -> dict:
        """Internal forces and tangents at u, v with the friction history of ``state``
        (the dict of ``structure.py``; the compiled ``records.Evaluation`` under "raw")."""
        return evaluation_dict(assemble_system(u, v, dt, damping_factor, self._system(state),
                                               history_arrays(state), True),
                               with_slider=self.has_slider)

    def outputs(self, state, ev) -> np.ndarray:
        """The outputs vector of the evaluation ``ev`` at ``state`` (its work terms
        ``state.work``, one sub-step)."""
        out = np.zeros(self.output_layout.size)
        write_outputs(ev["raw"], state.u, state.energy, self._output_spec, out)
        T, V, _, _ = self.energies(state, ev)
        balance_outputs(out, state.work, T, V, 1.0)
        return out

    def energies(self, state, ev) -> tuple:
        """(kinetic, strain energy (J), the contacts' damping forces (n_c,), the leaves'
        strain rates) of the evaluation ``ev`` at ``state`` (``energy.py``)."""
        return state_energies(ev["raw"], state.u, state.v, self._system(state),
                              self._control[False].mass, state.contact_f,
                              history_arrays(state).slider)

    def static_stiffness(self, u, before, h) -> float:
        """dFz/dz at u after a step of size h from the friction history ``before``."""
        return float(static_stiffness(u, h, self._system(before), history_arrays(before),
                                      self.dofs.seat_z))

    # ------------------------------------------------------------------ stepping
    def step(self, state, h, z_end, x_end, quasi_static, with_stiffness=False, rot_end=0.0,
             substeps=1) -> State:
        """One step in the compiled kernel (``step_kernel.advance``; with the static
        stiffness in the same call if ``with_stiffness``) with the seat rotation ramping to
        rot_end (rad, counter-clockwise in x–z), in at most ``substeps`` sub-steps (1: whole;
        ``substeps.py``). Returns the new State; raises NotConverged (its ``substeps``: those
        of the attempt that failed)."""
        lu, piv, have_lu, h_lu = self._kept_jacobian(state, quasi_static)
        before = history_arrays(state)
        r = step_kernel.advance(
            state.u, state.v, state.a, state.f0, state.dudz, state.energy, z_end, x_end, rot_end, h,
            quasi_static, lu, piv, have_lu, h_lu, self._constants(state), *before,
            self._layout.offsets, with_stiffness, state.field_forces[0].ravel(), state.work,
            state.contact_gap, state.contact_damping_f, state.strain_rates.ravel(), substeps)
        if r.status != CONVERGED:
            control = self._control[quasi_static]
            raise NotConverged(f"{NEWTON_FAILURES[r.status].format(control.max_iter)} (residual "
                               f"{r.norm:.3g} N, tolerance {control.rtol * r.scale:.3g} N)",
                               int(r.substeps))
        return self._state_of(r.carried, state.t + h, r, Jacobian(r.lu, r.piv, r.have_lu),
                              r.before, r.h_last, quasi_static,
                              r.stiffness if with_stiffness else None)

    def run(self, state, k, h, z, x, quasi_static, record, rot=None) -> tuple:
        """Steps k, k + 1, … of a path in the compiled loop (``step_kernel.run``) into the
        recorder's arrays, the seat rotation (counter-clockwise) along ``rot`` (None: 0);
        returns (next k, whether step ``next k`` failed, the State)."""
        rot = np.zeros(len(h)) if rot is None else rot
        lu, piv, have_lu, h_lu = self._kept_jacobian(state, quasi_static)
        k_next, failed, (carried, t, history), (jacobian, _), before, h_last = run(
            k, h, z, x, rot, quasi_static, (self._carried(state), state.t, history_arrays(state)),
            (Jacobian(lu, piv, have_lu), h_lu), self._constants(state), self._layout.offsets,
            record.arrays)
        if k_next > k:
            state = self._state_of(carried, t, history, jacobian, before, h_last,
                                   quasi_static, record.stiffness[k_next - 1])
        return k_next, failed, state

    def _kept_jacobian(self, state, quasi_static) -> tuple:
        """(lu, piv, whether they are valid for steps of this kind, the step size (s) they
        are for) of the Jacobian ``state`` keeps (read only: a renewal allocates new
        factors)."""
        key = state.jacobian_key
        if state.jacobian is None or key[:-1] != self.jacobian_key_prefix + (quasi_static,):
            return (*self._no_factors, False, 0.0)
        return (*state.jacobian, True, key[-1])

    def _carried(self, state) -> np.ndarray:
        """The carried vector (``step_kernel.CarriedLayout``) of ``state``."""
        local, length = state.field_forces
        return self._layout.pack([state.u, state.v, state.a, state.f0, state.dudz,
                                  state.contact_f, state.contact_S, state.outputs, local,
                                  length, state.energy, state.work, state.contact_gap,
                                  state.contact_damping_f, state.strain_rates])

    def _state_of(self, carried, t, history, jacobian, before, h, quasi_static,
                  stiffness) -> State:
        """The State after a compiled step (``step_kernel.advance``, ``run``): its carried
        vector, time, the new friction history (``records.History``; f and S are the carried
        vector's), the ``records.Jacobian``, ``before`` the history the last step (of size
        h) started from; stiffness None if not computed."""
        (u, v, a, f0, dudz, f, S, outputs, local, length, energy, work, gap, damping_f,
         rates) = self._layout.views(carried)
        stick, elem, slider = history.stick, history.elem, history.slider
        lu, piv, have_lu = jacobian
        f_b, S_b, stick_b, elem_b, slider_b = before
        slider_f, slider_S, slider_stick = slider[:3].tolist()
        slider_f_b, slider_S_b, slider_stick_b = slider_b[:3].tolist()
        return State(u=u, v=v, a=a, f0=f0, t=t, contact_f=f, contact_S=S, contact_stick=stick,
                     contact_elem=elem, slider_f=slider_f, slider_S=slider_S,
                     slider_stick=slider_stick > 0.5, energy=energy, pins=slider[3:], dudz=dudz,
                     stiffness=None if stiffness is None else float(stiffness),
                     tangent=(FrictionHistory(f_b, S_b, stick_b, elem_b, slider_f_b, slider_S_b,
                                              slider_stick_b > 0.5, slider_b[3:]), h),
                     jacobian=(lu, piv) if have_lu else None,
                     jacobian_key=(True, 0.0) if quasi_static else (False, h),
                     outputs=outputs, field_forces=(local, length), work=work, contact_gap=gap,
                     contact_damping_f=damping_f, strain_rates=rates)

    # ------------------------------------------------------------------ the kept Jacobian
    def jacobian_arrays(self, jacobian) -> tuple:
        """The kept Jacobian's factors (None: zeros) as (lu (n, 2kl+ku+1), piv (n,) int32):
        LAPACK's pivoted band LU (``solver.lapack_band``, 1-based pivots), or the LU
        without pivoting (n, kl+ku+1) in its last columns with piv all 0."""
        n, kl, ku = self.dofs.n_unknown, self.asm.kl, self.asm.ku
        lu, piv = np.zeros((n, 2 * kl + ku + 1)), np.zeros(n, dtype=np.int32)
        if jacobian is not None:
            factors, pivots = jacobian
            lu[:, lu.shape[1] - factors.shape[1]:] = factors
            piv[:] = pivots
        return lu, piv

    def jacobian_of(self, lu, piv):
        """The kept Jacobian of the arrays of ``jacobian_arrays``."""
        return (lu, piv) if piv.any() else (np.ascontiguousarray(lu[:, self.asm.kl:]), piv)

    def pivot_problems(self, piv) -> list:
        """Problems of the pivots (n,) of ``jacobian_arrays``: all 0, or LAPACK's (row
        j + 1 swapped with row piv[j] in [j + 1, min(n, j + 1 + kl)], 1-based)."""
        if not piv.any():
            return []
        first = np.arange(1, len(piv) + 1)
        return range_problems("jacobian.piv", piv, first, np.minimum(len(piv), first + self.asm.kl),
                              "LAPACK's 1-based band pivots, or all 0")

