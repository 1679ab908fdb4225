"""LeafSpring: the spring on a rig — the driver of a structure back end.

The driver owns what does not depend on how the leaves are modelled: the state and its
snapshots, trial and commit, step cutting, the rig paths, recording and results. The
leaves themselves — DOFs, forces, the compiled step — are a *structure back end*
(``structure.py`` states the interface): ``beam_structure.BeamStructure`` for
``fidelity="beam"``, ``solid.modal_spring.ModalStructure`` for ``fidelity="modal"``.

The spring keeps its state between calls like a spring on a rig (deformation, friction
history, integrator memory). ``step`` is the single way time advances; ``quasi_static``
and ``dynamic`` are loops over it that record results. Friction history is committed
only after Newton has converged; a failed step leaves the state as it was.
"""
from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from functools import cached_property
from typing import Optional

import numpy as np

from .beam_structure import BeamStructure
from .design import Design, load_design
from .errors import ConvergenceError, DesignError
from .limits import (FRICTION_PARAMETERS, parameter_problems, seat_problems, seat_rotation_problems,
                     seat_rotation_range, seat_travel)
from .outputs import (B_SUBSTEPS, BALANCE_NAMES, SCALAR_OUTPUTS, UNITS,  # noqa: F401  (public
                      OutputLayout)                                      # here too)
from .solver import GeneralizedAlpha
from .substeps import StepControl
from .structure import (MAX_CUTS, FrictionHistory, NotConverged, State, commit, keep_tangent,
                        range_problems)

FIDELITIES = ("beam", "modal")
RIG_ARM = 0.1        # m: a quasi-static rotation path is taken at rig_rate / RIG_ARM (rad/s)


def make_structure(fidelity: str, design: Design, integrator, seat_x_prescribed: bool, **options):
    """The structure back end of ``fidelity`` ("beam" or "modal"; ``options`` are the modal
    fidelity's: resolution, cutoff_hz, reduced_body, cache_dir, second_order)."""
    if fidelity not in FIDELITIES:
        raise ValueError(f"fidelity = {fidelity!r}: allowed values 'beam', 'modal'")
    if fidelity == "beam":
        if options:
            raise TypeError(f"options of the modal fidelity for the beam: {', '.join(options)}")
        return BeamStructure(design, integrator, seat_x_prescribed)
    from .solid.modal_spring import ModalStructure      # lazy: the beam needs no reduction
    return ModalStructure(design, integrator, seat_x_prescribed, **options)


def stiffness_of(structure, state) -> float:
    """The static stiffness of ``state`` (``LeafSpring.stiffness``), computed by
    ``structure`` on first request and kept in ``state``."""
    if state.stiffness is None:
        before, h = state.tangent
        state.stiffness = structure.static_stiffness(state.u, before, h)
    return state.stiffness


class Outputs(Mapping):
    """The outputs of a step by name (SI; ``outputs.OutputLayout``), ``stiffness``
    included: it costs one factorisation of the static tangent, which a master may not
    need, so it is computed when it is first read (``outputs["stiffness"]``,
    ``outputs.get("stiffness")``, iterating) and kept in the spring's state."""

    def __init__(self, values: dict, spring: "LeafSpring"):
        self._values = values
        self._spring = spring

    def __getitem__(self, key):
        if key == "stiffness" and key not in self._values:
            self._values["stiffness"] = self._spring.stiffness()
        return self._values[key]

    def __iter__(self):
        yield from self._values
        if "stiffness" not in self._values:
            yield "stiffness"

    def __len__(self):
        return len(self._values) + ("stiffness" not in self._values)

    def __repr__(self):
        return f"Outputs({dict(self)!r})"


_STATE_ARRAY_FIELDS = ("u", "v", "a", "f0", "t", "contact_f", "contact_S", "contact_stick",
                       "contact_elem", "slider_f", "slider_S", "slider_stick", "energy", "pins", "dudz",
                       "outputs", "work", "contact_gap", "contact_damping_f", "strain_rates")
                       # the State fields that are an array or a number as they are


class _Recorder:
    """The samples of a run on ``spring``, into preallocated arrays (n samples)."""

    def __init__(self, spring: "LeafSpring", n: int):
        self.spring = spring
        n_c = spring.structure.n_contacts
        self.vectors = np.empty((n, spring.output_layout.size))
        self.stiffness, self.t, self.z, self.x, self.theta = (np.empty(n) for _ in range(5))
        self.slip, self.friction = np.empty((n, n_c)), np.empty((n, n_c))
        self.stick = np.empty((n, n_c), dtype=bool)

    @property
    def arrays(self) -> tuple:
        """The arrays in the order of ``step_kernel.run``'s record."""
        return (self.vectors, self.stiffness, self.t, self.z, self.x, self.slip, self.stick,
                self.friction)

    def sample(self, k: int, state: Optional[State] = None) -> None:
        """Record ``state`` (default: the spring's current state) as sample k."""
        spring = self.spring
        st = spring.state if state is None else state
        self.vectors[k] = st.outputs
        self.stiffness[k] = stiffness_of(spring.structure, st)
        self.t[k], self.z[k], self.x[k] = st.t, st.u[spring.dofs.seat_z], st.u[spring.dofs.seat_x]
        self.theta[k] = 0.0 - st.u[spring.dofs.seat_theta]
        self.slip[k], self.stick[k], self.friction[k] = st.contact_S, st.contact_stick, st.contact_f

    def result(self, t=None, z=None) -> "Result":
        """The Result; t, z: the prescribed times and deflections, if the run had them."""
        data = self.spring.output_layout.columns(self.vectors)
        data["stiffness"] = self.stiffness
        return Result(t=self.t if t is None else t, z=self.z if z is None else z, x=self.x,
                      data=data, field=self.spring.stress_field(),
                      contacts={"slip_m": self.slip, "stick": self.stick, "friction_N": self.friction},
                      theta=self.theta)


@dataclass
class Result:
    """Named arrays in SI, one entry per sample; ``field`` = stress field of the last one."""
    t: np.ndarray
    z: np.ndarray
    x: np.ndarray
    data: dict
    field: object = None
    contacts: dict = None
    theta: np.ndarray = None     # seat rotation (rad, ISO 8855 pitch: + = front of the seat down)

    def __getattr__(self, name):
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def to_csv(self, path) -> None:
        """Write every scalar output with its unit in the column name."""
        cols = {"t_s": self.t, "z_m": self.z, "x_m": self.x}
        if self.theta is not None:
            cols["theta_rad"] = self.theta
        for name in SCALAR_OUTPUTS:
            cols[f"{name}_{UNITS[name]}"] = self.data[name]
        for i in range(self.data["stress_leaf"].shape[1]):
            cols[f"stress_leaf{i + 1}_Pa"] = self.data["stress_leaf"][:, i]
        for i in range(self.data["gauge"].shape[1]):
            cols[f"gauge{i + 1}_Pa"] = self.data["gauge"][:, i]
        for name in BALANCE_NAMES:
            cols[f"{name}_{UNITS[name]}"] = self.data[name]
        header = ",".join(cols)
        np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=header,
                   comments="", fmt="%.10g")


class LeafSpring:
    """The spring of ``design`` (a Design, built-in name or TOML path) on a rig.

    fidelity: the structure back end, "beam" (co-rotational beams, default) or "modal"
    (Craig–Bampton leaves; its ``options``: resolution, cutoff_hz, reduced_body,
    cache_dir, second_order, see ``solid.modal_spring.ModalStructure``).
    quasi_static: each step a static equilibrium (no inertia); seat_x_prescribed: the
    seat's fore-aft position is an input instead of free; rho_inf: spectral radius of
    the generalized-α integrator; step_control: the sub-stepping of dynamic steps
    (``substeps.StepControl``; ``StepControl.off()``: every step whole); rig_rate:
    deflection rate (m/s) the quasi-static path is taken at (time of the rig test;
    matters for the velocity-regularised law only).
    """

    def __init__(self, design, *, quasi_static: bool = False, seat_x_prescribed: bool = False,
                 rho_inf: float = 0.8, rig_rate: float = 1.5e-3, fidelity: str = "beam",
                 step_control: Optional[StepControl] = None, **options):
        design = load_design(design)
        self.quasi_static_mode = bool(quasi_static)
        self.seat_x_prescribed = bool(seat_x_prescribed)
        self.integrator = GeneralizedAlpha(rho_inf, step_control or StepControl())
        self.rig_rate = rig_rate
        self.structure = make_structure(fidelity, design, self.integrator, self.seat_x_prescribed,
                                        **options)
        self._travel = seat_travel(design)      # the seat deflections it accepts (limits.py)
        self._rotation = seat_rotation_range(design)   # and the seat rotations
        self.reset()

    # ------------------------------------------------------------------ the back end
    @property
    def fidelity(self) -> str:
        return self.structure.fidelity

    @property
    def design(self) -> Design:
        return self.structure.design

    @property
    def dofs(self):
        """The DOF map of the structure (``assembly.DofMap``: seat_z, seat_x, …)."""
        return self.structure.dofs

    @property
    def output_layout(self) -> OutputLayout:
        """Names, units and positions of the outputs vector (``outputs.OutputLayout``)."""
        return self.structure.output_layout

    @property
    def output_vector(self) -> np.ndarray:
        """The outputs of the current state as one vector laid out by ``output_layout``
        (the state's own array: read it, do not change it); ``stiffness`` is not in it."""
        return self.state.outputs

    # ------------------------------------------------------------------ parameters
    def set_parameters(self, *, interleaf_static=None, interleaf_dynamic=None, shackle_static=None,
                       shackle_dynamic=None, contact_stiffness=None, contact_exponent=None) -> None:
        """Change friction coefficients or the contact law (SI: stiffness in N/m^e);
        bounds as ``limits.PARAMETER_BOUNDS`` (every problem in one DesignError)."""
        fr, co = self.design.friction, self.design.contact
        values = {key: getattr(fr, key) for key in FRICTION_PARAMETERS}
        values.update(contact_stiffness=co.stiffness, contact_exponent=co.exponent)
        given = dict(interleaf_static=interleaf_static, interleaf_dynamic=interleaf_dynamic,
                     shackle_static=shackle_static, shackle_dynamic=shackle_dynamic,
                     contact_stiffness=contact_stiffness, contact_exponent=contact_exponent)
        values.update({key: float(value) for key, value in given.items() if value is not None})
        problems = parameter_problems(values)
        if problems:
            raise DesignError(problems)
        design = replace(self.design,
                         friction=replace(fr, **{key: values[key] for key in FRICTION_PARAMETERS}),
                         contact=replace(co, stiffness=values["contact_stiffness"],
                                         exponent=values["contact_exponent"]))
        self.structure.set_laws(design)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the free shape at t = 0 with no friction history (a U-bolt clamp: in
        equilibrium under its preload at z = 0, ``preload_displacements``)."""
        s = self.structure
        n_all, n_c = s.dofs.n_all, s.n_contacts
        zeros = np.zeros(n_all)
        self.state = State(u=zeros.copy(), v=zeros.copy(), a=zeros.copy(), f0=zeros.copy(), t=0.0,
                           contact_f=np.zeros(n_c), contact_S=np.zeros(n_c),
                           contact_stick=np.ones(n_c, dtype=bool),
                           contact_elem=s.contact_elem0.copy(), slider_f=0.0, slider_S=0.0,
                           slider_stick=True, energy=0.0, pins=np.array([0.0, 0, 0, 0, 1, 1]),
                           dudz=np.zeros(s.dofs.n_unknown), work=np.zeros(3),
                           contact_gap=np.zeros(n_c), contact_damping_f=np.zeros(n_c))
        preload = s.preload_displacements(self.state)
        if preload is not None:         # slip is measured from the preloaded spring
            self.state.u = preload
            ev = s.evaluate(self.state.u, self.state.v, self.state, 1.0)
            self.state.contact_S = ev["contact"].S.copy()
            if ev["slider"] is not None:
                self.state.slider_S = float(ev["slider"][1])
            self.state.pins[2:4] = ev["raw"].pin_S
        ev = s.evaluate(self.state.u, self.state.v, self.state, 1.0)
        self.state.contact_S = ev["contact"].S.copy()
        before = copy.copy(self.state)
        commit(s, self.state, ev)
        keep_tangent(self.state, before, 1.0)
        self.state.f0 = ev["R"]
        self.state.contact_gap = ev["contact"].gap.copy()
        _, _, self.state.contact_damping_f, self.state.strain_rates = s.energies(self.state, ev)
        self.state.outputs = s.outputs(self.state, ev)
        self.state.field_forces = (ev["local"], ev["length"])

    def get_state(self) -> State:
        """A complete, independent snapshot of the model state (picklable)."""
        return copy.deepcopy(self.state)

    def set_state(self, state: State) -> None:
        self.state = copy.deepcopy(state)

    # ---- the state as named plain arrays (what a serialized FMU state holds) ----
    def state_arrays(self) -> dict:
        """The state as named plain arrays (copies; float64, int64, int32 or bool): the
        ``State`` fields by name, ``tangent.*`` the friction history the last step started
        from and its size ``tangent.h`` (s), ``jacobian.*`` the kept factorised Jacobian
        (the back end's ``jacobian_arrays``) and the (quasi_static, h) it is for,
        ``field_forces.0``/``.1`` the two stress-field arrays; an absent stiffness or
        Jacobian is a False ``has_*`` flag and zeros. Every state of this spring has the
        same names, dtypes and shapes; ``set_state_arrays`` is the inverse (the steps after
        a round trip are bit-identical)."""
        st = self.state
        before, tangent_h = st.tangent
        has_jacobian = st.jacobian is not None
        lu, piv = self.structure.jacobian_arrays(st.jacobian)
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
        s = self.structure
        self.state = State(
            **{name: a[name] for name in _STATE_ARRAY_FIELDS},
            stiffness=a["stiffness"] if a["has_stiffness"] else None,
            tangent=(FrictionHistory(**{f.name: a[f"tangent.{f.name}"] for f in fields(FrictionHistory)}),
                     a["tangent.h"]),
            jacobian=s.jacobian_of(a["jacobian.lu"], a["jacobian.piv"]) if a["has_jacobian"] else None,
            jacobian_key=(s.jacobian_key_prefix + (a["jacobian.quasi_static"], a["jacobian.h"])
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
        s = self.structure
        for name in ("contact_elem", "tangent.contact_elem"):
            problems += range_problems(name, arrays[name], s.contact_elem0, s.contact_elem0,
                                       "the contact's master elements")
        if arrays["has_jacobian"]:
            problems += s.pivot_problems(arrays["jacobian.piv"])
        return problems

    @cached_property
    def _state_layout(self) -> dict:
        """Name → (dtype, shape) of ``state_arrays()``: the same for every state."""
        return {name: (a.dtype, a.shape) for name, a in self.state_arrays().items()}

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
    def theta(self) -> float:
        """The seat rotation θ (rad, ISO 8855 pitch sign: + = front of the seat down; the
        model's counter-clockwise rotation DOF is −θ)."""
        return 0.0 - float(self.state.u[self.dofs.seat_theta])     # 0.0, not −0.0

    @property
    def n_leaves(self) -> int:
        return len(self.design.leaves)

    @property
    def n_gauges(self) -> int:
        return len(self.design.gauges)

    @property
    def mass(self) -> float:
        """Mass of the leaves outside the clamp (kg)."""
        return self.structure.mass

    # ------------------------------------------------------------------ results of a state
    def nodal_displacements(self, u) -> np.ndarray:
        """(n_node, 3) nodal (ux, uz, θ) of the structure's nodes from the DOF vector."""
        return self.structure.nodal_displacements(u)

    def stiffness(self) -> float:
        """Static tangent dFz/dz (N/m) at the current state: the friction law's tangent of
        the last step (sticking contacts stick), no inertia, no damping:
        K_zz − K_zu·K_uu⁻¹·K_uz. One assembly and factorisation, cached in the state."""
        return stiffness_of(self.structure, self.state)

    def outputs(self) -> dict:
        """Current outputs (SI), keys as docs/model_api.md (``stiffness`` included)."""
        out = self.output_layout.named(self.state.outputs)
        out["stiffness"] = self.stiffness()
        return out

    def stress_field(self):
        """The stress field of the current state (``stress.StressField``, or the modal
        fidelity's 3D ``ModalStressField``)."""
        return self.structure.stress_field(self.state)

    def leaf_gaps(self) -> np.ndarray:
        """The gaps between neighbouring leaves at the current state: a numpy structured
        array (``records.LEAF_GAP_DTYPE``), one row per node of a lower leaf inside the
        overlap: ``upper``, ``lower`` (leaf numbers, 1 = main leaf), ``x`` (m, the node's
        free position) and ``gap`` (m, + open, − penetration; at a tip, the pad's)."""
        return self.structure.leaf_gaps(self.state)

    # ------------------------------------------------------------------ stepping
    def _advance(self, state, h, z_end, x_end, quasi_static, with_stiffness=False,
                 rot_end=0.0):
        """The step of the back end from ``state`` (rot_end: the seat rotation,
        counter-clockwise, = −θ) in the sub-steps it wants (``substeps.py``; the compiled
        step takes them, ``step_kernel.advance``); the new State, its ``substeps`` output
        the sub-steps taken. A step that does not converge is taken
        here in the sub-steps it failed in, each cut in halves where it does not converge
        (``_trial``). ``state`` is never changed."""
        try:
            return self.structure.step(state, h, z_end, x_end, quasi_static, with_stiffness,
                                       rot_end, self.integrator.step_control.max_substeps)
        except (NotConverged, ZeroDivisionError, FloatingPointError) as exc:
            m = getattr(exc, "substeps", 1)
        if m == 1:
            new, taken = self._halves(state, h, z_end, x_end, quasi_static, 0, with_stiffness,
                                      rot_end)
        else:
            z0, x0 = self._z_of(state), float(state.u[self.dofs.seat_x])
            r0 = float(state.u[self.dofs.seat_theta])
            new, taken = state, 0
            for i in range(1, m + 1):
                new, cuts = self._trial(new, h / m, z0 + (z_end - z0) * i / m,
                                        x0 + (x_end - x0) * i / m, quasi_static, 1,
                                        with_stiffness and i == m, r0 + (rot_end - r0) * i / m)
                taken += cuts
        new.outputs[B_SUBSTEPS] = taken
        return new

    def _trial(self, state, h, z_end, x_end, quasi_static, depth, with_stiffness=False,
               rot_end=0.0):
        """The step from ``state`` taken whole (no sub-steps), cut in halves if it does not
        converge, down to h / 2**MAX_CUTS. Returns (the new State, the steps taken)."""
        try:
            return self.structure.step(state, h, z_end, x_end, quasi_static, with_stiffness,
                                       rot_end), 1
        except (NotConverged, ZeroDivisionError, FloatingPointError) as exc:
            if depth >= MAX_CUTS:
                raise ConvergenceError(
                    f"step not converged at t = {state.t:.6g} s, z = {self._z_of(state):.6g} m -> "
                    f"{z_end:.6g} m after cutting the step to {h:.3g} s: {exc}") from None
        return self._halves(state, h, z_end, x_end, quasi_static, depth, with_stiffness, rot_end)

    def _halves(self, state, h, z_end, x_end, quasi_static, depth, with_stiffness, rot_end):
        """The step from ``state`` as two halves (``_trial`` each, at depth + 1)."""
        z0, x0 = self._z_of(state), float(state.u[self.dofs.seat_x])
        zm, xm = 0.5 * (z0 + z_end), 0.5 * (x0 + x_end)
        rm = 0.5 * (float(state.u[self.dofs.seat_theta]) + rot_end)
        mid, first = self._trial(state, 0.5 * h, zm, xm, quasi_static, depth + 1, rot_end=rm)
        new, second = self._trial(mid, 0.5 * h, z_end, x_end, quasi_static, depth + 1,
                                  with_stiffness, rot_end)
        return new, first + second

    def _z_of(self, state) -> float:
        return float(state.u[self.dofs.seat_z])

    def step(self, h: float, z_end: float, x_end: Optional[float] = None,
             quasi_static: Optional[bool] = None, stiffness: bool = False,
             theta_end: Optional[float] = None) -> Outputs:
        """Advance by h (s) while the seat ramps linearly to z_end (m) [and x_end] and its
        rotation to theta_end (rad, ISO 8855 pitch: + = front of the seat down; None: it
        stays where it is, 0 unless set).
        Returns the outputs (``Outputs``); ``stiffness`` costs one assembly and
        factorisation and is computed when first read, or within the step if
        ``stiffness`` (cheaper when it will be read anyway). On failure the state is
        unchanged."""
        self.advance(h, z_end, x_end, quasi_static, stiffness, theta_end)
        return Outputs(self.output_layout.named(self.state.outputs), self)

    def advance(self, h: float, z_end: float, x_end: Optional[float] = None,
                quasi_static: Optional[bool] = None, stiffness: bool = False,
                theta_end: Optional[float] = None) -> None:
        """``step`` without making the outputs (a master reading the outputs vector
        ``state.outputs``, laid out by ``output_layout``, saves its cost)."""
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size h = {h!r} s: must be finite and > 0")
        lo, hi = self._travel
        if not lo <= z_end <= hi:                # also NaN: the problem as limits states it
            raise ValueError(seat_problems(self.design, z_end)[0])
        if x_end is None:
            x_end = float(self.state.u[self.dofs.seat_x]) if self.seat_x_prescribed else 0.0
        elif not math.isfinite(x_end):
            raise ValueError(f"seat fore-aft position x = {x_end!r} m: must be finite")
        if theta_end is None:                    # the seat stays turned as it is
            rot_end = float(self.state.u[self.dofs.seat_theta])
        elif not self._rotation[0] <= theta_end <= self._rotation[1]:     # also NaN
            raise ValueError(seat_rotation_problems(self.design, theta_end)[0])
        else:
            rot_end = -float(theta_end)          # the model's counter-clockwise rotation
        qs = self.quasi_static_mode if quasi_static is None else bool(quasi_static)
        self.state = self._advance(self.state, float(h), float(z_end), float(x_end), qs,
                                   with_stiffness=stiffness, rot_end=rot_end)

    # ------------------------------------------------------------------ experiments
    def quasi_static(self, path, increment: float = 0.5e-3, *, theta=None,
                     theta_increment: float = 0.5e-3) -> Result:
        """Static equilibria along the deflection path (m), visited in order, in steps
        of at most ``increment`` (m); with ``theta`` (rad, ISO 8855 pitch, as long as
        ``path``) the seat rotation goes to theta[k] with path[k], in steps of at most
        ``theta_increment`` (rad); without, it stays where it is. The first sample is the
        current state."""
        h, z, rot = self._quasi_static_samples(path, increment, theta, theta_increment)
        return self._run(np.array(h), np.array(z), None, quasi_static=True, theta=np.array(rot))

    def preload(self, z: float, increment: float = 0.5e-3, theta: Optional[float] = None,
                x: Optional[float] = None) -> None:
        """Load the spring quasi-statically to the deflection z (m) by the steps of
        ``quasi_static([z], increment)``, to the same state, without recording them: one
        compiled step (``advance``) at a time, so a fresh process compiles only the step
        (the FMU's initialization), not the rig loop as well. The last step computes the
        static stiffness (an FMU's initial outputs include it). With ``theta`` (rad, ISO
        pitch) the seat turns to it along the same steps, and with ``x`` (m; a spring with
        ``seat_x_prescribed``) it moves fore-aft to it linearly with them."""
        h, path, rot = self._quasi_static_samples([z], increment,
                                                  None if theta is None else [theta])
        x0, n = self.x, len(h) - 1
        for k in range(1, len(h)):
            self.advance(h[k], path[k], None if x is None else x0 + (x - x0) * k / n,
                         quasi_static=True, stiffness=k == len(h) - 1, theta_end=rot[k])

    def _quasi_static_samples(self, path, increment, theta=None, theta_increment=0.5e-3) -> tuple:
        """The step sizes (s), seat deflections (m) and rotations (rad, ISO sign) (lists,
        the current state first) of ``quasi_static(path, increment, theta=…)``."""
        path = [float(p) for p in np.atleast_1d(path)]
        if not (increment > 0 and np.isfinite(increment)):
            raise ValueError(f"increment = {increment!r} m: must be > 0")
        if theta is None:
            theta = [self.theta] * len(path)
        theta = [float(p) for p in np.atleast_1d(theta)]
        if len(theta) != len(path):
            raise ValueError(f"theta has {len(theta)} values, the path {len(path)}: one "
                             "rotation for every deflection")
        if not (theta_increment > 0 and np.isfinite(theta_increment)):
            raise ValueError(f"theta_increment = {theta_increment!r} rad: must be > 0")
        legs, z0, r0 = [], self.z, self.theta
        for target, r1 in zip(path, theta):
            n = max(int(np.ceil(abs(target - z0) / increment - 1e-9)),
                    int(np.ceil(abs(r1 - r0) / theta_increment - 1e-9)))
            legs.append((z0, target, r0, r1, n))
            z0, r0 = target, r1
        h, z, rot = [0.0], [self.z], [self.theta]
        for z0, target, r0, r1, n in legs:
            h += [max(abs(target - z0) / max(n, 1) / self.rig_rate,
                      abs(r1 - r0) * RIG_ARM / max(n, 1) / self.rig_rate, 1e-9)] * n
            z += [z0 + (target - z0) * k / n for k in range(1, n + 1)]
            rot += [r0 + (r1 - r0) * k / n for k in range(1, n + 1)]
        return h, z, rot

    def dynamic(self, t, z, x=None, theta=None) -> Result:
        """Prescribed seat motion z(t) [and fore-aft x(t) with seat_x_prescribed] [and
        rotation theta(t), rad, ISO 8855 pitch; None: it stays where it is] (arrays in s,
        m and rad, linear between samples); ``z[0]`` must equal the current deflection.
        Generalized-α with inertia unless the spring was made with quasi_static=True."""
        t = np.asarray(t, float)
        z = np.asarray(z, float)
        if t.ndim != 1 or t.shape != z.shape or len(t) < 2:
            raise ValueError(f"t and z must be 1-D arrays of the same length >= 2, got {t.shape} and {z.shape}")
        if x is not None and np.shape(x) != t.shape:
            raise ValueError(f"x must be a 1-D array as long as t ({t.shape}), got {np.shape(x)}")
        if theta is not None and np.shape(theta) != t.shape:
            raise ValueError(f"theta must be a 1-D array as long as t ({t.shape}), got {np.shape(theta)}")
        if abs(z[0] - self.z) > 1e-9:
            raise ValueError(f"z[0] = {z[0]!r} m must equal the current deflection {self.z!r} m "
                             f"(use quasi_static([z[0]]) first)")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        return self._run(np.concatenate([[0.0], np.diff(t)]), z,
                         None if x is None else np.asarray(x, float), self.quasi_static_mode, t,
                         None if theta is None else np.asarray(theta, float))

    def _run(self, h, z, x, quasi_static, t=None, theta=None) -> Result:
        """A run from the current state (sample 0) through samples 1… reached by steps
        of h[k] (s) with the seat at z[k] [and x[k]] and rotated to theta[k] (rad, ISO
        sign; None: as it is) (arrays (n,)), recorded."""
        lo, hi = seat_travel(self.design)
        bad = np.flatnonzero(~(np.isfinite(z) & (z >= lo) & (z <= hi)))
        if len(bad):
            k = int(bad[0])
            raise ValueError(seat_problems(self.design, float(z[k]), name=f"seat deflection z[{k}]")[0])
        if x is not None and not np.all(np.isfinite(x)):
            raise ValueError("seat fore-aft positions x must be finite")
        if x is None:
            x = np.full(len(h), self.x if self.seat_x_prescribed else 0.0)
        if theta is None:
            theta = np.full(len(h), self.theta)
        lo, hi = self._rotation
        bad = np.flatnonzero(~((theta >= lo) & (theta <= hi)))
        if len(bad):
            k = int(bad[0])
            raise ValueError(seat_rotation_problems(self.design, float(theta[k]),
                                                    name=f"seat rotation theta[{k}]")[0])
        rot = np.ascontiguousarray(-theta, dtype=float)      # the model's counter-clockwise DOF
        record = _Recorder(self, len(h))
        record.sample(0)
        k, n, qs = 1, len(h), bool(quasi_static)
        while k < n:          # the back end steps as far as it can in one call; a step that
            k, failed, self.state = self.structure.run(self.state, k, h, z, x, qs, record, rot)
            if failed:        # did not converge there is cut here (``advance``)
                self.advance(h[k], z[k], x[k], quasi_static=qs, theta_end=float(theta[k]))
                record.sample(k)
                k += 1
        record.theta[1:] = theta[1:]                  # prescribed, reached exactly
        return record.result(t, None if t is None else z)

    # ------------------------------------------------------------------ modes
    def modes(self, n: int = 6):
        """Natural frequencies (Hz, (n,)) and mode shapes ((n_unknown, n)) about the
        current state with the eyes pinned and the seat fixed."""
        from scipy.linalg import eigh
        s = self.structure
        ev = s.evaluate(self.state.u, np.zeros(self.dofs.n_all), self.state, 1.0)
        nu = self.dofs.n_unknown
        kl, ku = s.asm.kl, s.asm.ku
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
        Mr = s.mass_matrix(keep)
        w2, vec = eigh(Kr, Mr, subset_by_index=[0, n - 1])
        shapes = np.zeros((nu, n))
        shapes[keep] = vec
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi), shapes
