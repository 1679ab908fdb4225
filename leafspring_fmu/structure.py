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
``cand_lo``, ``cand_hi``, ``friction_code``    starts on and may move within, the law
``jacobian_key_prefix``                        tags the kept Jacobian of this back end
``set_laws(design)``                           friction or contact parameters changed
``evaluate(u, v, state, dt, damping)``         forces and tangents (a dict, see below)
``outputs(state, ev)``                         the outputs vector of an evaluation
``step(state, h, z, x, quasi_static, k)``      one trial step: the new State, or raises
                                               ``NotConverged`` (``state`` untouched)
``run(state, k, h, z, x, quasi_static, rec)``  steps k… of a path (as many as it does in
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
from typing import Optional

import numpy as np

from .step_kernel import commit_history

MAX_NEWTON = 25
MAX_CUTS = 10                   # step cut down to h / 2**10
RTOL_STATIC = 1e-8              # Newton tolerance relative to the reaction force scale: rig paths
RTOL_DYNAMIC = 1e-5             # and time steps (0.3 N at 30 kN)
SECANT_MIN_DZ = 1e-8            # m: smallest seat increment that updates the secant predictor
SECANT_MIN_DZ_DYNAMIC = 1e-5    # m: in dynamics (smaller increments carry leaf vibration)
MIN_STEP_LENGTH = 1.0 / 16     # shortest backtracked Newton step
CONTRACTION = 0.2               # renew the Jacobian when the residual falls slower than this
FORCE_FLOOR = 1e3               # N: smallest force scale (so an unloaded spring converges)


class NotConverged(Exception):
    """A trial step that did not converge (the driver cuts it)."""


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
    dudz: np.ndarray         # (n_unknown,) secant du/dz of the last quasi-static step (predictor)
    stiffness: Optional[float] = None   # static dFz/dz, computed on request from ``tangent``
    tangent: tuple = ()      # (FrictionHistory the step started from, step size): what the
                             # static tangent is taken with
    jacobian: object = None  # factorised Jacobian kept for modified Newton
    jacobian_key: tuple = ()  # (quasi_static, h) it belongs to
    outputs: np.ndarray = None  # outputs vector (``outputs.OutputLayout``)
    field_forces: tuple = ()  # (local beam forces, element lengths) for the stress field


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

    @classmethod
    def of(cls, state) -> "FrictionHistory":
        return cls(state.contact_f, state.contact_S, state.contact_stick, state.contact_elem,
                   state.slider_f, state.slider_S, state.slider_stick)


def history_arrays(state) -> tuple:
    """The friction history of ``state`` (a State or FrictionHistory) as the compiled
    kernels take it: (contact f, S, stick, element (n_c,), slider [f, S, stick])."""
    return (state.contact_f, state.contact_S, state.contact_stick, state.contact_elem,
            np.array([state.slider_f, state.slider_S, float(state.slider_stick)]))


def commit(structure, state, ev) -> None:
    """Friction history and dissipated energy of the converged evaluation ``ev`` of
    ``structure`` into ``state`` (which holds the previous step's history on entry)."""
    c = ev["contact"]
    s_ft, s_S, s_stick, s_N = ev["slider"] if ev["slider"] is not None else (0.0, 0.0, True, 0.0)
    f, S, stick, elem, slider, work = commit_history(
        c.F_n, c.f_t, c.stick, c.S, c.xi, s_ft, s_S, s_stick, s_N, history_arrays(state),
        structure.friction_code, structure.design.friction.stick_stiffness, structure.cand_lo,
        structure.cand_hi)
    state.contact_f, state.contact_S, state.contact_stick, state.contact_elem = f, S, stick, elem
    state.slider_f, state.slider_S, state.slider_stick = (float(slider[0]), float(slider[1]),
                                                          bool(slider[2] > 0.5))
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
