"""The records that cross the compiled boundary, each field named once.

Named tuples: numba compiles an attribute read of one (``ev.F_n``) to the same field
access as an index, so the kernels read every field by its name and no caller counts
positions; the ``System``, which most kernels take, is a structref (its docstring says
why). The arrays' shapes are stated per field; n = unknowns, n_all = all DOFs,
n_c = contacts, nk = known DOFs, ldab = kl + ku + 1.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.experimental import structref


class Control(NamedTuple):
    """Integrator and Newton settings of a step."""
    mass: np.ndarray          # (n, 2km + 1) mass rows: M[i, i + j − km] at [i, j] (lumped: km = 0)
    alpha_m: float
    alpha_f: float
    beta: float
    gamma: float
    rtol: float               # residual tolerance relative to the reaction force scale
    force_floor: float        # N: smallest force scale
    max_iter: int
    contraction: float        # renew the Jacobian when the residual falls slower than this
    min_step: float           # shortest backtracked Newton step
    secant_min_dz: float      # m: smallest seat increment that updates the secant du/dz
    substep_tolerance: float  # m: local error of a dynamic step above which it is sub-stepped
    event_substeps: int       # sub-steps of a dynamic step with a stick-slip/open-close transition
    max_substeps: int         # most sub-steps of a step (1: none; quasi-static steps: 1)
    longest_trial: float      # s: the longest dynamic step tried whole (longer: in parts)


class BeamLeaves(NamedTuple):
    """Co-rotational beam elements (the leaves of the beam fidelity, the shackle link)."""
    dofs: np.ndarray          # (m, 6) int
    X0a: np.ndarray           # (m, 2) free positions of the first and second nodes
    X0b: np.ndarray
    EA: np.ndarray            # (m,)
    kb: np.ndarray            # (m, 2, 2) bending stiffness
    targets: np.ndarray       # (m, 6, 6) ``assembly.scatter_targets``


class ModalLeaves(NamedTuple):
    """Co-rotated Craig–Bampton half-leaf bodies (the modal fidelity, ``solid/corotated.py``)."""
    dofs: np.ndarray          # (n_h, p) int (padding repeats the first DOF)
    X0: np.ndarray            # (n_h, n_node_max, 2) interface nodes, clamp and chord tip first
    n_node: np.ndarray        # (n_h,)
    n_q: np.ndarray           # (n_h,)
    K: np.ndarray             # (n_h, p, p)
    H: np.ndarray             # (n_h, n_node_max, 2, p, p) second-order path terms
    offset: np.ndarray        # (n_h, n_node_max, 2)
    second_order: bool
    targets: np.ndarray       # (n_h, p, p)


class Contacts(NamedTuple):
    """Node-to-segment contacts (``contact._contact_kernel``)."""
    X0: np.ndarray            # (n_c, 4, 2) slave, master a, b, c
    offset: np.ndarray        # (n_c, 4, 2)
    dofs: np.ndarray          # (n_c, 12)
    arc0: np.ndarray          # (n_c, 2) arc start of the master segments a–b, b–c
    len0: np.ndarray          # (n_c, 2) their free lengths (0: no segment b–c)
    side: np.ndarray          # (n_c,) ±1.0
    targets: np.ndarray       # (n_c, 12, 12)


# ``LeafSpring.leaf_gaps()``: one row per contact (a node of a lower leaf inside the overlap)
LEAF_GAP_DTYPE = np.dtype([("upper", np.int64), ("lower", np.int64), ("x", np.float64),
                           ("gap", np.float64)])


class ContactLaw(NamedTuple):
    """Normal contact law and friction law parameters (SI)."""
    stiffness: float          # k of F = k·g^e
    exponent: float
    linear_stiffness: float
    damping: float
    damping_ramp: float
    stick_stiffness: float    # k_t of the elastic-slip law
    stiction_velocity: float
    transition_velocity: float


class Slider(NamedTuple):
    """The rear-eye slider: its (x, z) DOFs, or none (shackle)."""
    dofs: np.ndarray          # (2,) or (0,) int
    targets: np.ndarray       # (1, 2, 2) or (0, 2, 2)
    penalty: float = 1e11     # N/m: the vertical spring (``joints.SLIDER_PENALTY``, or a bushing)


class Bushings(NamedTuple):
    """Eye bushings: linear springs and dampers from a frame node to an eye node
    (``assembly.bushing_forces``); none: rigid pins."""
    dofs: np.ndarray          # (m, 6) int: the frame node's x, z, θ, then the eye node's
    rate: np.ndarray          # (m, 3) N/m, N/m, N·m/rad
    damping: np.ndarray       # (m, 3) N·s/m, N·s/m, N·m·s/rad
    targets: np.ndarray       # (m, 6, 6)


class Clamp(NamedTuple):
    """The clamp turning with the seat (``assembly.fill_clamp``) and its U-bolts (``u_bolt``)."""
    slots: np.ndarray         # (n_clamp, 2) int: the clamp nodes' own x, z slots (known; z -1:
                              # a centre bolt's, x only)
    arm: np.ndarray           # (n_clamp, 2) their free positions relative to the seat point (m)
    seat: np.ndarray          # (3,) int: the seat's x, z and rotation DOFs
    bolt: np.ndarray          # (2,) int: the top plate's z and the seat's z; (0,): no U-bolts
    bolt_targets: np.ndarray  # (1, 2, 2) or (0, 2, 2) ``assembly.scatter_targets`` of ``bolt``
    preload: float            # N: the U-bolts' tension at the lift ``lift0``
    rate: float               # N/m: their axial stiffness
    lift0: float              # m: the plate's lift (plate z − seat z) at the preload


@structref.register
class SystemType(types.StructRef):
    """numba's type of a ``System``."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class System(structref.StructRefProxy):
    """What an evaluation of the structure takes besides (u, v): ``assembly.assemble_system``.
    Its fields (``SYSTEM_FIELDS``), read by name in compiled code (``system.leaves``):

    - beta_d: stiffness-proportional damping;
    - leaves: ``BeamLeaves`` or ``ModalLeaves``; link: ``BeamLeaves``, the shackle link (no
      elements with a slider); contact: ``Contacts``; law: ``ContactLaw``;
    - mu_s, mu_d: (n_c,) interleaf friction coefficients; friction_code:
      ``friction.MODEL_CODES``; slider: ``Slider``; slider_mu_s, slider_mu_d;
    - n (unknowns), kl, ku, n_known; reach: (n,) the envelope of the LU without pivoting
      (``DofMap.reach``);
    - clamp: ``Clamp``, the clamp nodes and the seat they follow; bushings: ``Bushings``,
      the eye bushings (no elements: rigid pins); pin_radius: m, the shackle link's pins
      (0: frictionless).

    A structref, not a named tuple: a compiled function that takes a named tuple increfs
    and decrefs every array in it on entry and on exit wherever numba's reference-count
    pruning cannot pair the two (around the kernels' raise paths), so each call that
    handed the System's ~35 arrays on cost ~70 atomic operations; a structref is one
    pointer (a fifth of a step's reference counting, docs/architecture.md). Made by
    ``structure.make_system``; Python reads none of its fields."""


SYSTEM_FIELDS = ("beta_d", "leaves", "link", "contact", "law", "mu_s", "mu_d", "friction_code",
                 "slider", "slider_mu_s", "slider_mu_d", "n", "kl", "ku", "n_known", "reach",
                 "clamp", "bushings", "pin_radius")
structref.define_proxy(System, SystemType, list(SYSTEM_FIELDS))


class History(NamedTuple):
    """The committed friction history a step starts from."""
    f: np.ndarray             # (n_c,) contact friction force
    S: np.ndarray             # (n_c,) slip coordinate
    stick: np.ndarray         # (n_c,) bool
    elem: np.ndarray          # (n_c,) int master element
    slider: np.ndarray        # (9,) the slider's [f, S, stick], then the shackle pins'
                              # (eye, frame) [f_e, f_f, S_e, S_f, stick_e, stick_f]


class Evaluation(NamedTuple):
    """The structure at (u, v): forces, tangents and what the outputs are recovered from."""
    R: np.ndarray             # (n_all,) internal force
    band: np.ndarray          # (n, ldab) tangent of the unknowns (empty without tangent)
    K_uk: np.ndarray          # (n, nk)
    K_ku: np.ndarray          # (nk, n)
    K_kk: np.ndarray          # (nk, nk)
    local: np.ndarray         # beam: (n_e, 3) elastic local forces; modal: (n_h, p) local coordinates
    length: np.ndarray        # beam: (n_e,) element lengths; modal: (n_h,) chord rotations
    f_e: np.ndarray           # the leaves' element forces (beam (n_e, 6), modal (n_h, p))
    gap: np.ndarray           # (n_c,)
    F_n: np.ndarray           # (n_c,) contact normal force
    S: np.ndarray             # (n_c,) slip coordinate
    f_t: np.ndarray           # (n_c,) friction force
    stick: np.ndarray         # (n_c,) bool
    xi: np.ndarray            # (n_c,) segment coordinate
    slider_f_t: float
    slider_S: float
    slider_stick: bool
    slider_N: float
    pin_f_t: np.ndarray       # (2,) the shackle pins' friction force (eye, frame)
    pin_S: np.ndarray         # (2,) their slip coordinate (m on the pin)
    pin_stick: np.ndarray     # (2,) bool
    pin_N: np.ndarray         # (2,) their normal force: the link's axial force


class Motion(NamedTuple):
    """Displacements, velocities and accelerations of all DOFs, (n_all,) each."""
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray


class Jacobian(NamedTuple):
    """A factorised Jacobian (``solver.factor``): factors, pivots, whether it is valid."""
    lu: np.ndarray
    piv: np.ndarray
    have: bool


class StepResult(NamedTuple):
    """What ``step_kernel.advance`` returns (the carried vector only if it converged)."""
    status: int               # ``solver.CONVERGED`` …
    iterations: int
    norm: float               # residual norm (N)
    scale: float              # force scale of the tolerance (N)
    carried: np.ndarray       # ``step_kernel.CarriedLayout``
    lu: np.ndarray            # the factorised Jacobian kept for the next step
    piv: np.ndarray
    have_lu: bool
    stick: np.ndarray         # the new friction history besides the carried f and S (the
    elem: np.ndarray          # old one's arrays where they did not change)
    slider: np.ndarray
    stiffness: float          # static dFz/dz (N/m), NaN unless asked for
    substeps: int             # sub-steps taken (those of the failed attempt if it failed)
    before: tuple             # the History the last sub-step started from (static tangent)
    h_last: float             # s: the size of the last sub-step


class BeamOutputs(NamedTuple):
    """How the beam fidelity's outputs are recovered (``step_kernel.leaf_outputs``)."""
    support: np.ndarray       # (9,) int: ``step_kernel.support_outputs``' DOFs
    clamp_elems: np.ndarray   # (n_half,) the clamp-edge element of each half-leaf
    clamp_X0: np.ndarray      # (n_half, 2) their clamp nodes' free positions
    clamp_dofs: np.ndarray    # (n_half, 3)
    seat_point0: np.ndarray   # (2,) the seat point of the wind-up moment My
    stations: tuple           # ``stress.StressRecovery.stations``
    gauges: tuple             # ``stress.StressRecovery.gauge_data``


class ModalOutputs(NamedTuple):
    """How the modal fidelity's outputs are recovered (``step_kernel.leaf_outputs``)."""
    support: np.ndarray       # (9,) int
    seat_point0: np.ndarray   # (2,)
    clamp_X0: np.ndarray      # (n_h, 2) the clamp node of each half-body
    stress_shapes: np.ndarray  # (n_h, p, n_max, 6) Pa per unit local coordinate
    node_valid: np.ndarray    # (n_h, n_max) bool: a node of the half (not padding)
    node_x0: np.ndarray       # (n_h, n_max) free x of each node
    half_leaf: np.ndarray     # (n_h,) int the leaf of each half-body
    gauge_half: np.ndarray    # (n_g,) int the half-body of each gauge
    gauge_vectors: np.ndarray  # (n_g, p) gauge stress per unit local coordinate
    clamp_dofs: np.ndarray    # (n_h, 2) int: the x, z slots of each half-body's clamp node
