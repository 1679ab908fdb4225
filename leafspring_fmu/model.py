"""LeafSpring: the flexible multi-body spring on a rig — state, trial and commit, results.

The spring keeps its state between calls like a spring on a rig (deformation, friction
history, integrator memory). ``step`` is the single way time advances; ``quasi_static``
and ``dynamic`` are loops over it that record results. Friction history is committed
only after Newton has converged; a failed step leaves the state as it was.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, fields, replace
from functools import cached_property
from typing import Optional

import numpy as np

from . import joints
from .assembly import BandedAssembler, assemble_system, build_dof_map
from .contact import ContactResult, NormalLaw
from .design import Design, load_design
from .errors import ConvergenceError, DesignError
from .friction import MODEL_CODES
from .geometry import build_mesh
from .solver import CONVERGED, NON_FINITE, NOT_CONVERGED, SINGULAR, GeneralizedAlpha
from . import step_kernel
from .step_kernel import (N_SCALAR, OUTPUT_NAMES, CarriedLayout, beam_outputs,
                          commit_history, run, step_constants,
                          static_stiffness, support_outputs)
from .stress import StressRecovery

SCALAR_OUTPUTS = OUTPUT_NAMES + ("stiffness",)
UNITS = {"Fz": "N", "Fx": "N", "My": "N_m", "front_eye_Fx": "N", "front_eye_Fz": "N",
         "rear_eye_Fx": "N", "rear_eye_Fz": "N", "shackle_travel": "m", "stress_max": "Pa",
         "stress_max_leaf": "1", "stress_max_position": "m", "energy_dissipated": "J",
         "stiffness": "N_per_m"}
CONTACT_CANDIDATES = 0          # master elements either side a contact may move onto: 0 keeps each
                                # on the element the mesh centres on it (slips are a few mm on
                                # 60–80 mm segments; beyond its ends the segment is extended)
MAX_NEWTON = 25
MAX_CUTS = 10                   # step cut down to h / 2**10
RTOL_STATIC = 1e-8              # Newton tolerance relative to the reaction force scale: rig paths
RTOL_DYNAMIC = 1e-5             # and time steps (0.3 N at 30 kN)
SECANT_MIN_DZ = 1e-8            # m: smallest seat increment that updates the secant predictor
SECANT_MIN_DZ_DYNAMIC = 1e-5    # m: in dynamics (smaller increments carry leaf vibration)
MIN_STEP_LENGTH = 1.0 / 16     # shortest backtracked Newton step
CONTRACTION = 0.2               # renew the Jacobian when the residual falls slower than this
FORCE_FLOOR = 1e3               # N: smallest force scale (so an unloaded spring converges)


class _NotConverged(Exception):
    pass


NEWTON_FAILURES = {NOT_CONVERGED: f"no convergence in {MAX_NEWTON} iterations",
                   SINGULAR: "singular Jacobian", NON_FINITE: "non-finite residual"}


class Outputs(dict):
    """The outputs of a step; ``stiffness`` is computed on first access (it costs one
    factorisation of the static tangent, which a master may not need)."""

    def __init__(self, values, spring):
        super().__init__(values)
        self._spring = spring

    def __missing__(self, key):
        if key != "stiffness":
            raise KeyError(key)
        value = self["stiffness"] = self._spring.stiffness()
        return value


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
    outputs: np.ndarray = None  # outputs vector (``step_kernel`` layout)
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


_STATE_ARRAY_FIELDS = ("u", "v", "a", "f0", "t", "contact_f", "contact_S", "contact_stick",
                       "contact_elem", "slider_f", "slider_S", "slider_stick", "energy", "dudz",
                       "outputs")     # the State fields that are an array or a number as they are


def _range_problems(name, values, lo, hi, what) -> list:
    """[the first value of integer array ``values`` outside [lo, hi] (element-wise)] or []."""
    bad = np.flatnonzero((values < lo) | (values > hi))
    if not bad.size:
        return []
    i = int(bad[0])
    return [f"array {name!r}[{i}] = {int(values[i])}: allowed range [{int(lo[i])}, {int(hi[i])}] ({what})"]


class _Recorder:
    """The samples of a run on ``spring``, into preallocated arrays (n samples)."""

    def __init__(self, spring: "LeafSpring", n: int):
        self.spring = spring
        n_c = len(spring.mesh.contact_slave)
        self.vectors = np.empty((n, spring._output_size()))
        self.stiffness, self.t, self.z, self.x = (np.empty(n) for _ in range(4))
        self.slip, self.friction = np.empty((n, n_c)), np.empty((n, n_c))
        self.stick = np.empty((n, n_c), dtype=bool)

    @property
    def arrays(self) -> tuple:
        """The arrays in the order of ``step_kernel.run``'s record."""
        return (self.vectors, self.stiffness, self.t, self.z, self.x, self.slip, self.stick,
                self.friction)

    def sample(self, k: int) -> None:
        """Record the spring's current state as sample k."""
        spring, st = self.spring, self.spring.state
        self.vectors[k] = st.outputs
        self.stiffness[k] = spring.stiffness()
        self.t[k], self.z[k], self.x[k] = st.t, st.u[spring.dofs.seat_z], st.u[spring.dofs.seat_x]
        self.slip[k], self.stick[k], self.friction[k] = st.contact_S, st.contact_stick, st.contact_f

    def result(self, t=None, z=None) -> "Result":
        """The Result; t, z: the prescribed times and deflections, if the run had them."""
        v, n_leaf = self.vectors, self.spring.n_leaves
        data = {name: v[:, i].copy() for i, name in enumerate(OUTPUT_NAMES)}
        data["stiffness"] = self.stiffness
        data["stress_leaf"] = v[:, N_SCALAR:N_SCALAR + n_leaf].copy()
        data["gauge"] = v[:, N_SCALAR + n_leaf:].copy()
        return Result(t=self.t if t is None else t, z=self.z if z is None else z, x=self.x,
                      data=data, field=self.spring.stress_field(),
                      contacts={"slip_m": self.slip, "stick": self.stick, "friction_N": self.friction})


@dataclass
class Result:
    """Named arrays in SI, one entry per sample; ``field`` = stress field of the last one."""
    t: np.ndarray
    z: np.ndarray
    x: np.ndarray
    data: dict
    field: object = None
    contacts: dict = None

    def __getattr__(self, name):
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def to_csv(self, path) -> None:
        """Write every scalar output with its unit in the column name."""
        cols = {"t_s": self.t, "z_m": self.z, "x_m": self.x}
        for name in SCALAR_OUTPUTS:
            cols[f"{name}_{UNITS[name]}"] = self.data[name]
        for i in range(self.data["stress_leaf"].shape[1]):
            cols[f"stress_leaf{i + 1}_Pa"] = self.data["stress_leaf"][:, i]
        for i in range(self.data["gauge"].shape[1]):
            cols[f"gauge{i + 1}_Pa"] = self.data["gauge"][:, i]
        header = ",".join(cols)
        np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=header,
                   comments="", fmt="%.10g")


class LeafSpring:
    """The spring of ``design`` (a Design, built-in name or TOML path) on a rig.

    quasi_static: each step a static equilibrium (no inertia); seat_x_prescribed: the
    seat's fore-aft position is an input instead of free; rho_inf: spectral radius of
    the generalized-α integrator; rig_rate: deflection rate (m/s) the quasi-static path
    is taken at (time of the rig test; matters for the velocity-regularised law only).
    """

    # ---- fidelity factory hook (issue 7): fidelity="modal" makes the Craig–Bampton leaves of
    # solid/modal_spring.py (a subclass); "beam" (default) is this class, unchanged ----
    fidelity = "beam"

    def __new__(cls, *args, fidelity: str = "beam", **kwargs):
        if fidelity not in ("beam", "modal"):
            raise ValueError(f"fidelity = {fidelity!r}: allowed values 'beam', 'modal'")
        if fidelity == "modal" and cls is LeafSpring:
            from .solid.modal_spring import ModalLeafSpring
            cls = ModalLeafSpring
        return super().__new__(cls)
    # ---- end of the fidelity hook (plus the ignored ``fidelity`` keyword of __init__) ----

    def __init__(self, design, *, quasi_static: bool = False, seat_x_prescribed: bool = False,
                 rho_inf: float = 0.8, rig_rate: float = 1.5e-3, fidelity: str = "beam"):
        self.design: Design = load_design(design)
        self.quasi_static_mode = bool(quasi_static)
        self.seat_x_prescribed = bool(seat_x_prescribed)
        self.integrator = GeneralizedAlpha(rho_inf)
        self.rig_rate = rig_rate
        self.mesh = mesh = build_mesh(self.design)
        d = self.design
        self.shackle = d.mounting.rear == "shackle"
        eye = mesh.X0[mesh.rear_eye]
        # tension shackle: the frame pin hangs the link below the eye
        self._extra_X0 = (np.array([[eye[0], eye[1] - d.mounting.shackle_length]])
                          if self.shackle else np.zeros((0, 2)))
        n_c = len(mesh.contact_slave)
        half_of_elem = np.zeros(mesh.n_elem, dtype=int)
        for h, elems in enumerate(mesh.half_elems):
            half_of_elem[elems] = h
        self._elem_first = np.array([mesh.half_elems[half_of_elem[e]][0] for e in range(mesh.n_elem)])
        self._elem_last = np.array([mesh.half_elems[half_of_elem[e]][-1] for e in range(mesh.n_elem)])
        cand = np.array([np.clip(np.arange(e - CONTACT_CANDIDATES, e + CONTACT_CANDIDATES + 1),
                                 self._elem_first[e], self._elem_last[e]) for e in mesh.contact_elem0],
                        dtype=int).reshape(n_c, 2 * CONTACT_CANDIDATES + 1)
        self._cand_lo, self._cand_hi = cand.min(axis=1), cand.max(axis=1)
        self.dofs = build_dof_map(mesh, self._extra_X0, seat_x_prescribed=self.seat_x_prescribed,
                                  rear_fixed_z=not self.shackle, contact_elems=cand)
        self.asm = BandedAssembler(self.dofs)
        self._slider_dofs = np.array([self.dofs.rear_eye])
        nd = self.dofs.node_dofs
        self._elem_dofs = nd[mesh.conn].reshape(mesh.n_elem, 6)
        self._X0a, self._X0b = mesh.X0[mesh.conn[:, 0]], mesh.X0[mesh.conn[:, 1]]
        if self.shackle:
            pivot = mesh.n_node
            self._link_dofs = np.concatenate([nd[pivot], nd[mesh.rear_eye]])[None, :]
            self._link_X0 = (self._extra_X0, mesh.X0[[mesh.rear_eye]])
        n_u = self.dofs.n_unknown
        mass = np.zeros(self.dofs.n_all)
        for j, m in ((0, mesh.mass_node), (1, mesh.mass_node), (2, mesh.inertia_node)):
            np.add.at(mass, nd[:mesh.n_node, j], m)
        self._mass = mass[:n_u]
        self.stress = StressRecovery(self.design, mesh)
        lowest = len(d.leaves) - 1
        self._seat_point0 = np.array([0.0, mesh.X0[mesh.clamp_nodes[2 * lowest], 1]
                                      - 0.5 * d.leaves[lowest].thickness_centre])
        # outputs: support DOFs, My from the clamp-edge element ends, stresses
        clamp_elems = np.array([elems[0] for elems in mesh.half_elems])
        clamp_nodes = mesh.conn[clamp_elems, 0]
        self._output_spec = (self._support_index, (clamp_elems, mesh.X0[clamp_nodes],
                                                   self.dofs.node_dofs[clamp_nodes], self._seat_point0),
                             self.stress.stations, self.stress.gauge_data)
        ga = self.integrator
        self._control = {qs: (self._mass, ga.alpha_m, ga.alpha_f, ga.beta, ga.gamma,
                              RTOL_STATIC if qs else RTOL_DYNAMIC, FORCE_FLOOR, MAX_NEWTON,
                              CONTRACTION, MIN_STEP_LENGTH,
                              SECANT_MIN_DZ if qs else SECANT_MIN_DZ_DYNAMIC) for qs in (False, True)}
        self._no_factors = (np.zeros((self.dofs.n_unknown, self.asm.ldab)),
                            np.zeros(self.dofs.n_unknown, dtype=np.int32))
        self._contact_side = mesh.contact_side.astype(float)
        self._beam_sys = (self._elem_dofs, self._X0a, self._X0b, mesh.EA, mesh.kb,
                          self.asm.targets(self._elem_dofs))
        self._layout = CarriedLayout(self.dofs.n_all, self.dofs.n_unknown, n_c,
                                     self._output_size(), len(self._elem_dofs))
        if self.shackle:
            self._link_sys = (self._link_dofs, self._link_X0[0], self._link_X0[1],
                              np.array([joints.SHACKLE_AXIAL_STIFFNESS]), np.zeros((1, 2, 2)),
                              self.asm.targets(self._link_dofs))
            slider = np.zeros(0, dtype=np.int64)
        else:
            self._link_sys = (np.zeros((0, 6), dtype=np.int64), np.zeros((0, 2)), np.zeros((0, 2)),
                              np.zeros(0), np.zeros((0, 2, 2)), np.zeros((0, 6, 6), dtype=np.int64))
            slider = np.array(self.dofs.rear_eye, dtype=np.int64)
        self._slider_sys = (slider, self.asm.targets(slider.reshape(-1, 2)))
        self._set_laws()
        self.reset()

    # ------------------------------------------------------------------ parameters
    def _set_laws(self):
        self._systems = {}              # compiled systems by master elements (``_system``)
        self._step_constants = {}       # their StepConstants (``_constants``)
        d = self.design
        c = d.contact
        self._law = NormalLaw(c.stiffness, c.exponent, c.linear_stiffness, c.damping, c.damping_ramp)
        n_c = len(self.mesh.contact_slave)
        self._mu_s = np.full(n_c, d.friction.interleaf_static)
        self._mu_d = np.full(n_c, d.friction.interleaf_dynamic)
        self._friction_code = MODEL_CODES[d.friction.model]
        self._beta_d = d.material.stiffness_damping
        fr = d.friction
        self._cparams = np.array([c.stiffness, c.exponent, c.linear_stiffness, c.damping,
                                  c.damping_ramp, fr.stick_stiffness, fr.stiction_velocity,
                                  fr.transition_velocity])
        self._smu = (fr.shackle_static, fr.shackle_dynamic)

    def set_parameters(self, *, interleaf_static=None, interleaf_dynamic=None, shackle_static=None,
                       shackle_dynamic=None, contact_stiffness=None, contact_exponent=None) -> None:
        """Change friction coefficients or the contact law (SI: stiffness in N/m^e)."""
        fr, co = self.design.friction, self.design.contact
        new_f = dict(interleaf_static=fr.interleaf_static, interleaf_dynamic=fr.interleaf_dynamic,
                     shackle_static=fr.shackle_static, shackle_dynamic=fr.shackle_dynamic)
        for key, value in (("interleaf_static", interleaf_static), ("interleaf_dynamic", interleaf_dynamic),
                           ("shackle_static", shackle_static), ("shackle_dynamic", shackle_dynamic)):
            if value is not None:
                new_f[key] = float(value)
        problems = []
        for key, value in new_f.items():
            if not (0.0 <= value <= 2.0):
                problems.append(f"friction.{key} = {value!r}: allowed range [0, 2]")
        for kind in ("interleaf", "shackle"):
            if new_f[f"{kind}_dynamic"] > new_f[f"{kind}_static"]:
                problems.append(f"friction.{kind}_dynamic = {new_f[kind + '_dynamic']!r}: allowed range "
                                f"[0, {new_f[kind + '_static']:g}] (not above {kind}_static)")
        k = co.stiffness if contact_stiffness is None else float(contact_stiffness)
        e = co.exponent if contact_exponent is None else float(contact_exponent)
        if not (k > 0.0 and np.isfinite(k)):
            problems.append(f"contact.stiffness = {k!r}: allowed range (0, inf) N/m^e")
        if not (1.0 <= e <= 4.0):
            problems.append(f"contact.exponent = {e!r}: allowed range [1, 4]")
        if problems:
            raise DesignError(problems)
        self.design = replace(self.design, friction=replace(fr, **new_f),
                              contact=replace(co, stiffness=k, exponent=e))
        self._set_laws()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the free shape at t = 0 with no friction history."""
        n_all, n_c = self.dofs.n_all, len(self.mesh.contact_slave)
        zeros = np.zeros(n_all)
        self.state = State(u=zeros.copy(), v=zeros.copy(), a=zeros.copy(), f0=zeros.copy(), t=0.0,
                           contact_f=np.zeros(n_c), contact_S=np.zeros(n_c),
                           contact_stick=np.ones(n_c, dtype=bool),
                           contact_elem=self.mesh.contact_elem0.copy(), slider_f=0.0, slider_S=0.0,
                           slider_stick=True, energy=0.0, dudz=np.zeros(self.dofs.n_unknown))
        ev = self._evaluate(self.state.u, self.state.v, self.state, 1.0)
        self.state.contact_S = ev["contact"].S.copy()
        before = copy.copy(self.state)
        self._commit(self.state, ev)
        self._keep_tangent(self.state, before, 1.0)
        self.state.f0 = ev["R"]
        self.state.outputs = self._outputs(self.state, ev)
        self.state.field_forces = (ev["local"], ev["length"])

    def get_state(self) -> State:
        """A complete, independent snapshot of the model state (picklable)."""
        return copy.deepcopy(self.state)

    def set_state(self, state: State) -> None:
        self.state = copy.deepcopy(state)

    # ---- the state as named plain arrays (what a serialized FMU state holds) ----
    _jacobian_key_prefix = ()       # jacobian_key = prefix + (quasi_static, h)

    def state_arrays(self) -> dict:
        """The state as named plain arrays (copies; float64, int64, int32 or bool): the
        ``State`` fields by name, ``tangent.*`` the friction history the last step started
        from and its size ``tangent.h`` (s), ``jacobian.*`` the kept factorised Jacobian
        (``_jacobian_arrays``) and the (quasi_static, h) it is for, ``field_forces.0``/``.1``
        the two stress-field arrays; an absent stiffness or Jacobian is a False ``has_*``
        flag and zeros. Every state of this spring has the same names, dtypes and shapes;
        ``set_state_arrays`` is the inverse (the steps after a round trip are bit-identical)."""
        st = self.state
        before, tangent_h = st.tangent
        has_jacobian = st.jacobian is not None
        lu, piv = self._jacobian_arrays(st.jacobian)
        jacobian_qs, jacobian_h = st.jacobian_key[-2:] if has_jacobian else (False, 0.0)
        arrays = {name: getattr(st, name) for name in _STATE_ARRAY_FIELDS}
        arrays.update({"has_stiffness": st.stiffness is not None,
                       "stiffness": 0.0 if st.stiffness is None else st.stiffness})
        arrays.update({f"tangent.{f.name}": getattr(before, f.name) for f in fields(FrictionHistory)})
        arrays.update({"tangent.h": tangent_h, "has_jacobian": has_jacobian, "jacobian.lu": lu,
                       "jacobian.piv": piv, "jacobian.quasi_static": jacobian_qs,
                       "jacobian.h": jacobian_h, "field_forces.0": st.field_forces[0],
                       "field_forces.1": st.field_forces[1]})
        return {name: np.array(value) for name, value in arrays.items()}

    def set_state_arrays(self, arrays: dict) -> None:
        """Set the state from named arrays as ``state_arrays`` gives them. Checked first,
        every problem reported in one ValueError (the state then unchanged): the names,
        dtypes and shapes of this spring's ``state_arrays()``, every float finite (but
        ``stiffness``: NaN where K_uu is singular), contact segments and pivots in range."""
        problems = self._state_array_problems(arrays)
        if problems:
            raise ValueError("; ".join(problems))
        # own writable C-order copies; numbers (0-d) as the Python float or bool State holds
        a = {name: value.item() if value.ndim == 0 else np.array(value) for name, value in arrays.items()}
        self.state = State(
            **{name: a[name] for name in _STATE_ARRAY_FIELDS},
            stiffness=a["stiffness"] if a["has_stiffness"] else None,
            tangent=(FrictionHistory(**{f.name: a[f"tangent.{f.name}"] for f in fields(FrictionHistory)}),
                     a["tangent.h"]),
            jacobian=self._jacobian_of(a["jacobian.lu"], a["jacobian.piv"]) if a["has_jacobian"] else None,
            jacobian_key=(self._jacobian_key_prefix + (a["jacobian.quasi_static"], a["jacobian.h"])
                          if a["has_jacobian"] else ()),
            field_forces=(a["field_forces.0"], a["field_forces.1"]))

    def _state_array_problems(self, arrays: dict) -> list:
        """What keeps ``set_state_arrays`` from taking ``arrays`` (empty: nothing)."""
        layout = self._state_layout
        problems = [f"array {name!r} missing" for name in layout if name not in arrays]
        problems += [f"array {name!r}: not part of a state of this spring"
                     for name in arrays if name not in layout]
        for name, (dtype, shape) in layout.items():
            value = arrays.get(name)
            if value is None:
                continue
            if not isinstance(value, np.ndarray) or value.dtype != dtype:
                problems.append(f"array {name!r} is {getattr(value, 'dtype', type(value).__name__)}, "
                                f"expected {dtype}")
            elif value.shape != shape:
                problems.append(f"array {name!r} has {value.size} values, expected {shape[0]}"
                                if value.ndim == len(shape) == 1 else
                                f"array {name!r} has shape {value.shape}, expected {shape}")
            elif value.dtype.kind == "f" and name != "stiffness" and not np.isfinite(value).all():
                i = int(np.argmin(np.isfinite(value).ravel()))
                problems.append(f"array {name!r}: value {value.ravel()[i].item()!r} at flat index {i}, "
                                "must be finite")
        if problems:
            return problems
        for name in ("contact_elem", "tangent.contact_elem"):
            problems += _range_problems(name, arrays[name], self._cand_lo, self._cand_hi,
                                        "the contact's master elements")
        if arrays["has_jacobian"]:
            problems += self._pivot_problems(arrays["jacobian.piv"])
        return problems

    @cached_property
    def _state_layout(self) -> dict:
        """Name → (dtype, shape) of ``state_arrays()``: the same for every state."""
        return {name: (a.dtype, a.shape) for name, a in self.state_arrays().items()}

    def _jacobian_arrays(self, jacobian) -> tuple:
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

    def _jacobian_of(self, lu, piv):
        """The kept Jacobian of the arrays of ``_jacobian_arrays``."""
        return (lu, piv) if piv.any() else (np.ascontiguousarray(lu[:, self.asm.kl:]), piv)

    def _pivot_problems(self, piv) -> list:
        """Problems of the pivots (n,) of ``_jacobian_arrays``: all 0, or LAPACK's (row
        j + 1 swapped with row piv[j] in [j + 1, min(n, j + 1 + kl)], 1-based)."""
        if not piv.any():
            return []
        first = np.arange(1, len(piv) + 1)
        return _range_problems("jacobian.piv", piv, first, np.minimum(len(piv), first + self.asm.kl),
                               "LAPACK's 1-based band pivots, or all 0")

    @property
    def t(self) -> float:
        return self.state.t

    @property
    def z(self) -> float:
        return float(self.state.u[self.dofs.seat_z])

    @property
    def x(self) -> float:
        return float(self.state.u[self.dofs.seat_x])

    @property
    def n_leaves(self) -> int:
        return len(self.design.leaves)

    @property
    def n_gauges(self) -> int:
        return len(self.design.gauges)

    @property
    def mass(self) -> float:
        """Mass of the leaves outside the clamp (kg); the clamp region moves with the seat."""
        return float(self.mesh.mass_node.sum())

    # ------------------------------------------------------------------ physics
    def nodal_displacements(self, u) -> np.ndarray:
        """(n_node, 3) nodal (ux, uz, θ) from the DOF vector (fixed DOFs are zero)."""
        return u[self.dofs.node_dofs[:self.mesh.n_node]]

    def _system(self, state) -> tuple:
        """The compiled system (``step_kernel.advance``) for the master elements of
        ``state`` (cached: they change only when a contact moves to another segment)."""
        key = state.contact_elem.tobytes()
        system = self._systems.get(key)
        if system is None:
            X0c, offc, dofs_c, arc0, len0 = self._build_contact_arrays(state.contact_elem)
            system = self._systems[key] = (
                self._beta_d, self._beam_sys, self._link_sys,
                (X0c, offc, dofs_c, arc0, len0, self._contact_side, self.asm.targets(dofs_c)),
                self._cparams,
                (self._mu_s, self._mu_d), self._friction_code, self._slider_sys, self._smu,
                self.dofs.n_unknown, self.asm.kl, self.asm.ku, self.asm.n_known,
                self._cand_lo, self._cand_hi, self.dofs.reach)
        return system

    def _constants(self, state):
        """``step_kernel.StepConstants`` of ``_system(state)`` and the output spec (cached
        with the system)."""
        key = state.contact_elem.tobytes()
        constants = self._step_constants.get(key)
        if constants is None:
            constants = self._step_constants[key] = step_constants(self._system(state),
                                                                   self._output_spec)
        return constants

    def _build_contact_arrays(self, elem):
        m = self.mesh
        a, b = m.conn[elem, 0], m.conn[elem, 1]
        s = m.contact_slave
        nodes = np.stack([s, a, b], axis=1)                                  # (n_c, 3)
        X0 = m.X0[nodes]                                                      # (n_c, 3, 2)
        off = np.stack([m.contact_offset0, m.fibre_offset0[a], m.fibre_offset0[b]], axis=1)
        dofs = self.dofs.node_dofs[nodes].reshape(len(s), 9)
        return X0, off, dofs, m.fibre_arc0[elem], m.fibre_len0[elem]

    @staticmethod
    def _history(state) -> tuple:
        """The friction history of ``state`` as the compiled kernels take it."""
        return (state.contact_f, state.contact_S, state.contact_stick, state.contact_elem,
                np.array([state.slider_f, state.slider_S, float(state.slider_stick)]))

    def _system_args(self, state):
        """``assembly.assemble_system``'s inputs after (u, v, dt, c_factor) for the
        friction history of ``state``."""
        (beta_d, beam, link, contact, cparams, cmu, model, slider, smu, n, kl, ku, nk,
         *_) = self._system(state)
        history = self._history(state)
        return (beta_d, beam, link, contact, history[:3], cparams, cmu, model, slider,
                history[4], smu, n, kl, ku, nk)

    def _ev_dict(self, ev):
        """The evaluation tuple of the compiled system as a dict of named results (the
        tuple itself under "raw")."""
        (R, band, K_uk, K_ku, K_kk, local, length, f_e, gap, Fn, S, ft, stick, xi,
         s_ft, s_S, s_stick, s_N) = ev
        contact = ContactResult(f=None, K=None, C=None, gap=gap, F_n=Fn, S=S, f_t=ft,
                                stick=stick, xi=xi)
        slider = None if self.shackle else (s_ft, s_S, s_stick, s_N)
        return dict(R=R, band=band.T, K_uk=K_uk, K_ku=K_ku, K_kk=K_kk, local=local,
                    length=length, contact=contact, slider=slider, f_e=f_e, raw=ev)

    def _evaluate(self, u, v, state, dt, damping_factor=0.0):
        """Internal forces and tangents at u, v with the friction history of ``state``."""
        return self._ev_dict(assemble_system(u, v, dt, damping_factor, *self._system_args(state),
                                             True))

    def _commit(self, state, ev):
        """Friction history and dissipated energy of the converged evaluation ``ev`` into
        ``state`` (which holds the previous step's history on entry)."""
        c = ev["contact"]
        s_ft, s_S, s_stick, s_N = ev["slider"] if ev["slider"] is not None else (0.0, 0.0, True, 0.0)
        f, S, stick, elem, slider, work = commit_history(
            c.F_n, c.f_t, c.stick, c.S, c.xi, s_ft, s_S, s_stick, s_N, self._history(state),
            self._friction_code, self.design.friction.stick_stiffness, self._cand_lo, self._cand_hi)
        state.contact_f, state.contact_S, state.contact_stick, state.contact_elem = f, S, stick, elem
        state.slider_f, state.slider_S, state.slider_stick = (float(slider[0]), float(slider[1]),
                                                              bool(slider[2] > 0.5))
        state.energy += work

    def _keep_tangent(self, state, before, h):
        """Keep what the static tangent dFz/dz of ``state`` needs (the friction history the
        step started from and its size); it is assembled and factorised on first request."""
        state.tangent = (FrictionHistory.of(before), h)
        state.stiffness = None

    def stiffness(self) -> float:
        """Static tangent dFz/dz (N/m) at the current state: the friction law's tangent of
        the last step (sticking contacts stick), no inertia, no damping:
        K_zz − K_zu·K_uu⁻¹·K_uz. One assembly and factorisation, cached."""
        st = self.state
        if st.stiffness is None:
            before, h = st.tangent
            st.stiffness = self._static_stiffness(st.u, before, h)
        return st.stiffness

    def _static_stiffness(self, u, before, h) -> float:
        """``stiffness`` at u after a step of size h from the friction history ``before``."""
        return float(static_stiffness(u, h, self._system(before), self._history(before),
                                      self.dofs.seat_z))

    @cached_property
    def _support_index(self) -> np.ndarray:
        """The support DOFs of ``step_kernel.support_outputs``."""
        d = self.dofs
        pivot = d.node_dofs[self.mesh.n_node] if self.shackle else (-1, -1)
        return np.array([d.seat_z, d.seat_x, self.seat_x_prescribed, *d.front_eye, *d.rear_eye,
                         *pivot[:2]], dtype=np.int64)

    def _named(self, out) -> dict:
        """The outputs vector of ``step_kernel`` as a dict (arrays for the per-leaf maxima
        and the gauges)."""
        named = dict(zip(OUTPUT_NAMES, out[:N_SCALAR].tolist()))
        named["stress_leaf"] = out[N_SCALAR:N_SCALAR + self.n_leaves]
        named["gauge"] = out[N_SCALAR + self.n_leaves:]
        return named

    def _output_size(self) -> int:
        return N_SCALAR + self.n_leaves + self.n_gauges

    def _outputs(self, state, ev) -> np.ndarray:
        """The outputs vector (``step_kernel`` layout) of the evaluation ``ev`` at ``state``."""
        out = np.zeros(self._output_size())
        beam_outputs(ev["raw"], state.u, state.energy, self._output_spec, out)
        return out

    def _support_outputs(self, state, ev, out) -> None:
        """Seat force, frame loads at the eyes, shackle travel and friction work into the
        outputs vector ``out`` (what does not depend on how the leaves are modelled)."""
        s_ft, _, _, s_N = ev["slider"] if ev["slider"] is not None else (0.0, 0.0, True, 0.0)
        support_outputs(ev["R"], state.u, self._support_index, s_ft, s_N, state.energy, out)

    # ------------------------------------------------------------------ stepping
    def _try_step(self, state, h, z_end, x_end, quasi_static, with_stiffness=False):
        """One step in the compiled kernel (with the static stiffness in the same call if
        ``with_stiffness``); the new State. Raises _NotConverged."""
        key = (True, 0.0) if quasi_static else (False, h)
        have_lu = state.jacobian is not None and state.jacobian_key == key
        lu, piv = state.jacobian if have_lu else self._no_factors   # read only: a renewal
        before = self._history(state)                               # allocates new factors
        (status, _, norm, scale, carried, lu, piv, have_lu, stick, elem, slider,
         stiffness) = step_kernel.advance(
            state.u, state.v, state.a, state.f0, state.dudz, state.energy, z_end, x_end, h,
            quasi_static, self._control[quasi_static], lu, piv, have_lu, self._constants(state),
            before, self._layout.offsets, with_stiffness)
        if status != CONVERGED:
            rtol = self._control[quasi_static][5]
            raise _NotConverged(f"{NEWTON_FAILURES[status]} (residual {norm:.3g} N, "
                                f"tolerance {rtol * scale:.3g} N)")
        return self._state_of(carried, state.t + h, (stick, elem, slider), (lu, piv, have_lu),
                              before, h, quasi_static, stiffness if with_stiffness else None)

    def _advance(self, state, h, z_end, x_end, quasi_static, depth=0, with_stiffness=False):
        try:
            return self._try_step(state, h, z_end, x_end, quasi_static, with_stiffness)
        except (_NotConverged, ZeroDivisionError, FloatingPointError) as exc:
            if depth >= MAX_CUTS:
                raise ConvergenceError(
                    f"step not converged at t = {state.t:.6g} s, z = {self._z_of(state):.6g} m -> "
                    f"{z_end:.6g} m after cutting the step to {h:.3g} s: {exc}") from None
        z0, x0 = self._z_of(state), float(state.u[self.dofs.seat_x])
        zm, xm = 0.5 * (z0 + z_end), 0.5 * (x0 + x_end)
        mid = self._advance(state, 0.5 * h, zm, xm, quasi_static, depth + 1)
        return self._advance(mid, 0.5 * h, z_end, x_end, quasi_static, depth + 1)

    def _z_of(self, state) -> float:
        return float(state.u[self.dofs.seat_z])

    def step(self, h: float, z_end: float, x_end: Optional[float] = None,
             quasi_static: Optional[bool] = None, stiffness: bool = False) -> dict:
        """Advance by h (s) while the seat ramps linearly to z_end (m) [and x_end].
        Returns the outputs; ``stiffness`` costs one assembly and factorisation and is
        computed when first read, or within the step if ``stiffness`` (cheaper when it
        will be read anyway). On failure the state is unchanged."""
        self.advance(h, z_end, x_end, quasi_static, stiffness)
        return Outputs(self._named(self.state.outputs), self)

    def advance(self, h: float, z_end: float, x_end: Optional[float] = None,
                quasi_static: Optional[bool] = None, stiffness: bool = False) -> None:
        """``step`` without making the outputs dict (a master reading the outputs
        vector ``state.outputs`` saves its cost)."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size h = {h!r} s: must be finite and > 0")
        if not math.isfinite(z_end):
            raise ValueError(f"seat deflection z = {z_end!r} m: must be finite")
        lo, hi = -self.design.rebound_limit, self.design.jounce_limit
        if not (lo <= z_end <= hi):
            raise ValueError(f"seat deflection z = {z_end!r} m: allowed range [{lo:g}, {hi:g}] m "
                             f"(the design's rebound and jounce limits)")
        if x_end is None:
            x_end = float(self.state.u[self.dofs.seat_x]) if self.seat_x_prescribed else 0.0
        elif not math.isfinite(x_end):
            raise ValueError(f"seat fore-aft position x = {x_end!r} m: must be finite")
        qs = self.quasi_static_mode if quasi_static is None else bool(quasi_static)
        self.state = self._advance(self.state, float(h), float(z_end), float(x_end), qs,
                                   with_stiffness=stiffness)

    def outputs(self) -> dict:
        """Current outputs (SI), keys as docs/model_api.md (``stiffness`` included)."""
        out = self._named(self.state.outputs)
        out["stiffness"] = self.stiffness()
        return out

    def stress_field(self):
        """The von Mises field of the current state (stress.StressField)."""
        local, length = self.state.field_forces
        return self.stress.field(local, length, self.nodal_displacements(self.state.u))

    # ------------------------------------------------------------------ experiments
    def quasi_static(self, path, increment: float = 0.5e-3) -> Result:
        """Static equilibria along the deflection path (m), visited in order, in steps
        of at most ``increment`` (m). The first sample is the current state."""
        h, z = self._quasi_static_samples(path, increment)
        return self._run(np.array(h), np.array(z), None, quasi_static=True)

    def preload(self, z: float, increment: float = 0.5e-3) -> None:
        """Load the spring quasi-statically to the deflection z (m) by the steps of
        ``quasi_static([z], increment)``, to the same state, without recording them: one
        compiled step (``advance``) at a time, so a fresh process compiles only the step
        (the FMU's initialization), not the rig loop as well. The last step computes the
        static stiffness (an FMU's initial outputs include it)."""
        h, path = self._quasi_static_samples([z], increment)
        for k in range(1, len(h)):
            self.advance(h[k], path[k], quasi_static=True, stiffness=k == len(h) - 1)

    def _quasi_static_samples(self, path, increment) -> tuple:
        """The step sizes (s) and seat deflections (m) (lists, the current state first) of
        ``quasi_static(path, increment)``."""
        path = [float(p) for p in np.atleast_1d(path)]
        if not (increment > 0 and np.isfinite(increment)):
            raise ValueError(f"increment = {increment!r} m: must be > 0")
        legs, z0 = [], self.z
        for target in path:
            legs.append((z0, target, int(np.ceil(abs(target - z0) / increment - 1e-9))))
            z0 = target
        h, z = [0.0], [self.z]
        for z0, target, n in legs:
            h += [max(abs(target - z0) / max(n, 1) / self.rig_rate, 1e-9)] * n
            z += [z0 + (target - z0) * k / n for k in range(1, n + 1)]
        return h, z

    def dynamic(self, t, z, x=None) -> Result:
        """Prescribed seat motion z(t) [and fore-aft x(t) with seat_x_prescribed] (arrays
        in s and m, linear between samples); ``z[0]`` must equal the current deflection.
        Generalized-α with inertia unless the spring was made with quasi_static=True."""
        t = np.asarray(t, float)
        z = np.asarray(z, float)
        if t.ndim != 1 or t.shape != z.shape or len(t) < 2:
            raise ValueError(f"t and z must be 1-D arrays of the same length >= 2, got {t.shape} and {z.shape}")
        if x is not None and np.shape(x) != t.shape:
            raise ValueError(f"x must be a 1-D array as long as t ({t.shape}), got {np.shape(x)}")
        if abs(z[0] - self.z) > 1e-9:
            raise ValueError(f"z[0] = {z[0]!r} m must equal the current deflection {self.z!r} m "
                             f"(use quasi_static([z[0]]) first)")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        return self._run(np.concatenate([[0.0], np.diff(t)]), z,
                         None if x is None else np.asarray(x, float), self.quasi_static_mode, t)

    def _run(self, h, z, x, quasi_static, t=None) -> Result:
        """A run from the current state (sample 0) through samples 1… reached by steps
        of h[k] (s) with the seat at z[k] [and x[k]] (arrays (n,)), recorded."""
        lo, hi = -self.design.rebound_limit, self.design.jounce_limit
        bad = np.flatnonzero(~(np.isfinite(z) & (z >= lo) & (z <= hi)))
        if len(bad):
            raise ValueError(f"seat deflection z[{bad[0]}] = {z[bad[0]]!r} m: allowed range "
                             f"[{lo:g}, {hi:g}] m (the design's rebound and jounce limits)")
        if x is not None and not np.all(np.isfinite(x)):
            raise ValueError("seat fore-aft positions x must be finite")
        if x is None:
            x = np.full(len(h), self.x if self.seat_x_prescribed else 0.0)
        record = _Recorder(self, len(h))
        record.sample(0)
        self._run_steps(record, h, z, x, quasi_static)
        return record.result(t, None if t is None else z)

    def _run_steps(self, record, h, z, x, quasi_static) -> None:
        """Steps 1… of ``_run`` in the compiled loop (``step_kernel.run``); a step that
        does not converge there is cut in Python (``step``)."""
        k, n, qs = 1, len(h), bool(quasi_static)
        while k < n:
            st = self.state
            key = (True, 0.0) if qs else (False, float(h[k]))
            have_lu = st.jacobian is not None and st.jacobian_key == key
            lu, piv = st.jacobian if have_lu else self._no_factors
            k_next, failed, (carried, t, history), jacobian, before, h_last = run(
                k, h, z, x, qs, (self._carried(st), st.t, self._history(st)),
                (lu, piv, have_lu, key[1]), self._control[qs], self._constants(st),
                self._layout.offsets, record.arrays)
            if k_next > k:
                self.state = self._state_of(carried, t, history[2:], jacobian[:3], before, h_last,
                                            qs, record.stiffness[k_next - 1])
            k = k_next
            if failed:
                self.advance(h[k], z[k], x[k], quasi_static=qs)      # cuts the step
                record.sample(k)
                k += 1

    def _carried(self, state) -> np.ndarray:
        """The carried vector (``step_kernel.CarriedLayout``) of ``state``."""
        local, length = state.field_forces
        return self._layout.pack([state.u, state.v, state.a, state.f0, state.dudz,
                                  state.contact_f, state.contact_S, state.outputs, local,
                                  length, state.energy])

    def _state_of(self, carried, t, history, jacobian, before, h, quasi_static,
                  stiffness) -> State:
        """The State after a compiled step (``step_kernel.advance``, ``run``): its carried
        vector, time, the friction history's (stick, element, slider [f, S, stick]),
        jacobian = (lu, piv, have_lu), ``before`` the history the last step (of size h)
        started from; stiffness None if not computed."""
        u, v, a, f0, dudz, f, S, outputs, local, length, energy = self._layout.views(carried)
        stick, elem, slider = history
        lu, piv, have_lu = jacobian
        f_b, S_b, stick_b, elem_b, slider_b = before
        slider_f, slider_S, slider_stick = slider.tolist()
        slider_f_b, slider_S_b, slider_stick_b = slider_b.tolist()
        return State(u=u, v=v, a=a, f0=f0, t=t, contact_f=f, contact_S=S, contact_stick=stick,
                     contact_elem=elem, slider_f=slider_f, slider_S=slider_S,
                     slider_stick=slider_stick > 0.5, energy=energy, dudz=dudz,
                     stiffness=None if stiffness is None else float(stiffness),
                     tangent=(FrictionHistory(f_b, S_b, stick_b, elem_b, slider_f_b, slider_S_b,
                                              slider_stick_b > 0.5), h),
                     jacobian=(lu, piv) if have_lu else None,
                     jacobian_key=(True, 0.0) if quasi_static else (False, h),
                     outputs=outputs, field_forces=(local, length))

    def _modal_mass(self, keep):
        """Mass matrix of the kept unknowns (lumped) for ``modes``."""
        return np.diag(self._mass[keep])

    def modes(self, n: int = 6):
        """Natural frequencies (Hz, (n,)) and mode shapes ((n_unknown, n)) about the
        current state with the eyes pinned and the seat fixed."""
        from scipy.linalg import eigh
        ev = self._evaluate(self.state.u, np.zeros(self.dofs.n_all), self.state, 1.0)
        nu = self.dofs.n_unknown
        kl, ku = self.asm.kl, self.asm.ku
        i, j = np.meshgrid(np.arange(nu), np.arange(nu), indexing="ij")
        inside = np.abs(i - j) <= kl
        K = np.zeros((nu, nu))
        K[inside] = ev["band"][(ku + i - j)[inside], j[inside]]
        keep = np.ones(nu, dtype=bool)
        rx, _ = self.dofs.rear_eye
        for dof in (self.dofs.seat_x, rx):
            if dof < nu:
                keep[dof] = False
        Kr = 0.5 * (K + K.T)[np.ix_(keep, keep)]
        Mr = self._modal_mass(keep)
        w2, vec = eigh(Kr, Mr, subset_by_index=[0, n - 1])
        shapes = np.zeros((nu, n))
        shapes[keep] = vec
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi), shapes
