"""FMI 2.0 co-simulation facade of :class:`LeafSpring` for pythonfmu: variables in, one
model step, outputs out. No physics here.

Rules of the facade (issue 3):

- No Python exception reaches the FMI layer (it would answer fmi2Error and the master
  would stop): bad input, a bad parameter or non-convergence is logged
  through the FMI logger, naming the value and the allowed range, and ``do_step`` answers
  fmi2Discard with the instance in its last good state.
- All mutable state is per instance; the design (and, modal fidelity, the reduced leaves)
  is read from this FMU's own resources: the FMU never reduces nor writes a cache.
- The FMU state (get/set/serialize) is an :class:`~.state_codec.FmuState`: the design
  digest, the variable values and flags, and the model's ``state_arrays()``, all plain
  arrays. Serialized it is data only (``state_codec``); a state that is not one of this
  FMU is refused by setFMUstate, logged as fmi2Error, and the instance keeps its state.
"""
from __future__ import annotations

import functools
import hashlib
import math
import sys
import traceback
from pathlib import Path

import numpy as np
from pythonfmu import Boolean, DefaultExperiment, Fmi2Slave, Integer, Real
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability

from .. import __version__
from ..design import load_design
from ..errors import ConvergenceError, DesignError
from ..limits import (parameter_problems, seat_problems, seat_rotation_problems, seat_rotation_range,
                      seat_travel)
from ..outputs import OutputLayout
from .state_codec import FmuState, StateError, UnreadableState, decode, encode
from .variables import fmu_variables

DESIGN_FILE = "design.toml"     # in the FMU's resources/
REDUCED_BODY_FILE = "reduced_body.npz"    # in resources/ of a modal FMU: the Craig-Bampton leaves
MAX_READ_PLANS = 64             # value-reference lists of fmi2GetReal remembered per instance
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_warmed_up = []                 # the WarmupReport of this process, once the kernels are ready
_STATE_DTYPES = {"Real": np.float64, "Integer": np.int64, "Boolean": np.bool_}   # of values in a state
MODEL = "model."                # prefix of the model's arrays in an FMU state


def _never_raise(fallback):
    """Wrap an FMI callback: an unexpected exception is logged as fmi2Error and the
    callback returns ``fallback(*args)`` instead of raising into pythonfmu."""
    def decorate(method):
        @functools.wraps(method)
        def callback(self, *args):
            try:
                return method(self, *args)
            except Exception:
                self.log(f"{method.__name__} failed and was ignored:\n{traceback.format_exc()}",
                         Fmi2Status.error)
                return fallback(*args)
        return callback
    return decorate


def _nothing(*args):
    return None


def _find_imports_in(resources: Path) -> None:
    """Let the modules of this package copy that are not imported yet be found in the copy
    in ``resources`` too (``__path__`` of each of its packages). FMUs of the same code share
    one import, and the folder it came from may be gone: hosts unpack each run into a
    temporary folder and delete it afterwards."""
    top = __package__.split(".")[0]
    for name, module in list(sys.modules.items()):
        if (name == top or name.startswith(top + ".")) and hasattr(module, "__path__"):
            folder = str(resources.joinpath(*name.split(".")))
            if folder not in module.__path__:
                module.__path__.append(folder)


def _is_number(array, dtype) -> bool:
    """``array`` is one number (a 0-d array) of ``dtype``."""
    return isinstance(array, np.ndarray) and array.dtype == dtype and array.shape == ()


class LeafSpringSlave(Fmi2Slave):
    """The leaf spring of ``resources/design.toml`` as an FMI 2.0 co-simulation slave.

    The build generates, per FMU, an entry script with a unique module name holding a
    subclass that sets ``model_identifier`` and ``fidelity``.
    """
    model_identifier = "leafspring"
    fidelity = "beam"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        _find_imports_in(Path(self.resources))
        design_file = Path(self.resources) / DESIGN_FILE
        digest = hashlib.sha256(design_file.read_bytes())
        digest.update(self.fidelity.encode())
        if self.fidelity == "modal":       # a state is of this design, fidelity and reduction
            body = Path(self.resources) / REDUCED_BODY_FILE    # missing: reported at initialization
            digest.update(body.read_bytes() if body.is_file() else b"")
        self._design_digest = digest.hexdigest()
        self.design = load_design(design_file)
        self.modelName = self.model_identifier
        self.description = (f"Taper leaf spring '{self.design.name}' ({self.fidelity} fidelity): "
                            "seat displacement in; forces, stresses out (SI)")
        self.version = __version__
        self.license = "MIT"
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=1.0, step_size=1e-3)

        self._variables = fmu_variables(self.design)
        self._travel = seat_travel(self.design)     # the seat deflections the design accepts
        self._rotation = seat_rotation_range(self.design)     # and the seat rotations
        self._output_layout = OutputLayout(len(self.design.leaves), len(self.design.gauges))
        self._values = {v.name: v.start for v in self._variables if v.causality != "output"}
        self._parameters = {v.name: v for v in self._variables if v.key and v.causality == "parameter"}
        self._output_of_reference = {}  # value reference → Variable of each output
        self._spring = None             # LeafSpring, made when initialization ends
        self._options = None            # (quasi_static, seat_x_prescribed) of self._spring
        self._initialized = False       # exitInitializationMode has been called
        self._stale = True              # inputs changed since the spring was brought to them
        self._parameters_dirty = False  # parameters changed since the last step
        self._stiffness_wanted = False  # the master reads the stiffness output
        for v in self._variables:
            self._register(v)
        # the hot path of fmi2GetReal/fmi2SetReal (every output and input at every step):
        # the getters and setters by value reference
        self._real_getters = {vr: var.getter for vr, var in self.vars.items() if isinstance(var, Real)}
        self._real_setters = {vr: var.setter for vr, var in self.vars.items()
                              if isinstance(var, Real) and var.setter is not None}
        self._read_plans = {}           # fmi2GetReal's value-reference lists → ``_read_plan``

    # ------------------------------------------------------------------ variables

    def _register(self, v):
        """Register one table entry with pythonfmu; getters read ``_values`` or the
        model's outputs (``_output_vector``)."""
        if v.causality == "output":
            getter = self._read_stiffness if v.key == "stiffness" else (
                lambda v=v: self._output_vector()[self._output_position(v)])
            setter = None
        else:
            getter = lambda name=v.name: self._values[name]
            setter = lambda value, name=v.name: self._set(name, value)
        scalar = _TYPES[v.type](
            v.name, start=v.start, causality=Fmi2Causality[v.causality],
            variability=Fmi2Variability[v.variability],
            initial=Fmi2Initial[v.initial] if v.initial else None,
            description=v.description, getter=getter, setter=setter)
        self.register_variable(scalar, nested=False)
        if v.causality == "output":
            self._output_of_reference[scalar.value_reference] = v

    def _read_stiffness(self):
        """The stiffness output; once the master reads it, the next steps compute it within
        the model's step (cheaper than on request)."""
        self._stiffness_wanted = True
        return 0.0 if self._spring is None else self._spring.stiffness()

    def _set(self, name, value):
        if self._initialized and name in ("quasi_static", "seat_x_prescribed"):
            self.log(f"{name} = {value!r}: a fixed parameter cannot change after "
                     f"initialization; it stays {self._values[name]!r}", Fmi2Status.error)
            return
        self._values[name] = value
        if not self._initialized:
            self._stale = True
        elif name in self._parameters:
            self._parameters_dirty = True

    # ------------------------------------------------------------------ FMI callbacks

    @_never_raise(_nothing)
    def exit_initialization_mode(self):
        self._initialized = True
        if self._stale:
            self._initialize()

    @_never_raise(lambda t, h: False)
    def do_step(self, current_time, step_size):
        if self._stale and not self._initialize():
            return False
        v = self._values
        z_end = v["z"] + v["vz"] * step_size
        x_end = v["x"] + v["vx"] * step_size
        theta_end = v["theta"] + v["vtheta"] * step_size
        lo, hi = self._travel
        r_lo, r_hi = self._rotation
        if not (0.0 < step_size < math.inf and lo <= v["z"] <= hi and lo <= z_end <= hi
                and math.isfinite(x_end) and r_lo <= v["theta"] <= r_hi
                and r_lo <= theta_end <= r_hi):
            return self._discard(current_time, self._input_problems(step_size, z_end, theta_end))
        if self._parameters_dirty:
            problems = self._parameter_problems()
            if problems:
                return self._discard(current_time, problems)
            try:
                self._spring.set_parameters(**self._model_parameters())
            except DesignError as exc:
                return self._discard(current_time, exc.problems)
            self._parameters_dirty = False
        try:
            self._spring.advance(step_size, z_end, x_end if self._options[1] else None,
                                 stiffness=self._stiffness_wanted, theta_end=theta_end)
        except (ConvergenceError, ValueError) as exc:
            return self._discard(current_time, [str(exc)])
        return True

    @_never_raise(lambda vrs: [math.nan] * len(vrs))
    def get_real(self, vrs):
        self._follow_inputs(vrs)
        key = tuple(vrs)
        plan = self._read_plans.get(key)
        if plan is None:
            plan = self._read_plan(key)
            if len(self._read_plans) < MAX_READ_PLANS:
                self._read_plans[key] = plan
        positions, stiffness_at = plan
        if positions is not None:                   # outputs only: one gather
            values = self._output_vector()[positions].tolist()
            for i in stiffness_at:
                values[i] = self._read_stiffness()
            return values
        getters = self._real_getters
        try:
            return [float(getters[vr]()) for vr in vrs]
        except KeyError:
            bad = [vr for vr in vrs if vr not in getters]
            raise TypeError(f"valueReference {bad[0]} is not a Real variable of this FMU") from None

    def _read_plan(self, vrs):
        """How fmi2GetReal answers ``vrs`` (a master asks for the same list at every step):
        (their positions in the model's outputs vector (int array; ``stiffness`` at 0), the
        indices in ``vrs`` of ``stiffness``) if all are Real outputs, else (None, ())."""
        positions, stiffness_at = [], []
        for i, vr in enumerate(vrs):
            v = self._output_of_reference.get(vr)
            if v is None or v.type != "Real":
                return None, ()
            if v.key == "stiffness":
                stiffness_at.append(i)
                positions.append(0)
            else:
                positions.append(self._output_position(v))
        return np.array(positions, dtype=np.intp), tuple(stiffness_at)

    def _output_position(self, v) -> int:
        """Where output ``v`` (not ``stiffness``) sits in the model's outputs vector."""
        return self._output_layout.position(v.key, v.index or 0)

    def _output_vector(self):
        """The model's outputs vector (``outputs.OutputLayout``) of its current state;
        before there is a model (and if its initialization failed) zeros with
        stress.max_leaf 1."""
        if self._spring is None:
            return self._no_outputs
        return self._spring.output_vector

    @_never_raise(lambda vrs: [0] * len(vrs))
    def get_integer(self, vrs):
        self._follow_inputs(vrs)
        return Fmi2Slave.get_integer(self, vrs)

    get_boolean = _never_raise(lambda vrs: [False] * len(vrs))(Fmi2Slave.get_boolean)
    get_string = _never_raise(lambda vrs: [""] * len(vrs))(Fmi2Slave.get_string)
    @_never_raise(_nothing)
    def set_real(self, vrs, values):
        setters = self._real_setters
        for vr, value in zip(vrs, values):
            setter = setters.get(vr)
            if setter is None:
                raise TypeError(f"valueReference {vr} is not a Real input or parameter of this FMU")
            setter(value)
    set_integer = _never_raise(_nothing)(Fmi2Slave.set_integer)
    set_boolean = _never_raise(_nothing)(Fmi2Slave.set_boolean)
    set_string = _never_raise(_nothing)(Fmi2Slave.set_string)

    # ------------------------------------------------------------------ initialization

    def _follow_inputs(self, vrs):
        """Before initialization ends, outputs asked for follow the inputs set so far
        (they are InitialUnknowns depending on z and the parameters)."""
        if (self._stale and not self._initialized
                and not self._output_of_reference.keys().isdisjoint(vrs)):
            self._initialize()

    def _initialize(self) -> bool:
        """Bring a new spring quasi-statically from the free shape to input ``z`` (with
        the friction history of that loading path). False, logged, if that fails."""
        v = self._values
        problems = (self._parameter_problems() + seat_problems(self.design, v["z"], "z")
                    + seat_rotation_problems(self.design, v["theta"], "theta"))
        if not problems:
            try:
                spring = self._new_spring((bool(v["quasi_static"]), bool(v["seat_x_prescribed"])),
                                          self._step_control(v))
                spring.set_parameters(**self._model_parameters())
                x = v["x"] if v["seat_x_prescribed"] else None
                if v["z"] != 0.0 or v["theta"] != 0.0 or x:
                    spring.preload(v["z"], theta=v["theta"], x=x)
            except DesignError as exc:
                problems += exc.problems
            except (ConvergenceError, ValueError, OSError) as exc:
                problems.append(str(exc))
        if problems:
            self.log("initialization to the installed deflection failed, the spring stays "
                     "in its free shape; doStep retries: " + "; ".join(problems), Fmi2Status.error)
            return False
        self._spring = spring
        self._options = (bool(v["quasi_static"]), bool(v["seat_x_prescribed"]))
        self._stale = self._parameters_dirty = False
        return True

    @classmethod
    def warm_up(cls, resources):
        """Compile, or load from the kernel cache, every kernel an FMU of this class with
        ``resources`` runs (``warmup.warm_kernels`` on its design and fidelity)."""
        from ..warmup import warm_kernels   # lazy: the build needs no model
        resources = Path(resources)
        reduced_body = resources / REDUCED_BODY_FILE if cls.fidelity == "modal" else None
        return warm_kernels(resources / DESIGN_FILE, cls.fidelity, reduced_body)

    def _warm_up_once(self) -> None:
        """Before the first spring of this process: the kernels from the cache (or
        compiled into it), logged with what was loaded and compiled."""
        if _warmed_up:
            return
        try:
            report = self.warm_up(self.resources)
        except Exception as exc:     # the spring's own initialization reports the cause
            self.log(f"kernel warm-up failed: {exc!r}", Fmi2Status.warning)
            return
        _warmed_up.append(report)
        self.log(report.message(), Fmi2Status.warning if report.problems else Fmi2Status.ok)

    @staticmethod
    def _step_control(values):
        """The ``substeps.StepControl`` of the parameters ``substeps.tolerance``,
        ``substeps.max`` and ``substeps.longest_trial`` in ``values`` (ValueError naming a
        bad one)."""
        from ..substeps import EVENT_SUBSTEPS, StepControl
        most = int(values["substeps.max"])
        return StepControl(tolerance=float(values["substeps.tolerance"]),
                           event_substeps=min(EVENT_SUBSTEPS, max(most, 1)), max_substeps=most,
                           longest_trial=float(values["substeps.longest_trial"]))

    def _new_spring(self, options, step_control):
        """A LeafSpring of this design and fidelity; options = (quasi_static,
        seat_x_prescribed), step_control its ``substeps.StepControl``. Modal: the reduced
        leaves of this FMU's resources."""
        from ..model import LeafSpring   # lazy: the build needs no model
        self._warm_up_once()
        quasi_static, seat_x_prescribed = options
        extra = {}
        if self.fidelity == "modal":
            extra["reduced_body"] = Path(self.resources) / REDUCED_BODY_FILE
        return LeafSpring(self.design, quasi_static=quasi_static, seat_x_prescribed=seat_x_prescribed,
                          fidelity=self.fidelity, step_control=step_control, **extra)

    @functools.cached_property
    def _no_outputs(self):
        """The outputs vector before there is a model: zeros, stress.max_leaf 1."""
        return self._output_layout.empty()

    def _model_parameters(self) -> dict:
        return {p.key: float(self._values[name]) for name, p in self._parameters.items()}

    # ------------------------------------------------------------------ checks and log

    def _input_problems(self, h, z_end, theta_end) -> list[str]:
        v = self._values
        problems = []
        if not 0.0 < h < math.inf:
            problems.append(f"step size = {h!r} s: allowed range (0, inf) s")
        problems += seat_problems(self.design, v["z"], "z")
        problems += seat_rotation_problems(self.design, v["theta"], "theta")
        for name, unit in (("vz", "m/s"), ("x", "m"), ("vx", "m/s"), ("vtheta", "rad/s")):
            if not math.isfinite(v[name]):
                problems.append(f"{name} = {v[name]!r} {unit}: must be finite")
        if problems == []:
            problems += seat_problems(self.design, z_end, "z + vz*h",
                                      f" (z = {v['z']!r} m, vz = {v['vz']!r} m/s, h = {h!r} s)")
            problems += seat_rotation_problems(
                self.design, theta_end, "theta + vtheta*h",
                f" (theta = {v['theta']!r} rad, vtheta = {v['vtheta']!r} rad/s, h = {h!r} s)")
        return problems

    def _parameter_problems(self) -> list[str]:
        """The problems of the parameters set (``limits.parameter_problems``, by the FMU's
        variable names)."""
        values = {p.key: self._values[name] for name, p in self._parameters.items()}
        return parameter_problems(values, {p.key: name for name, p in self._parameters.items()})

    def _discard(self, t, problems) -> bool:
        self.log(f"doStep from t = {t!r} s discarded, the state is unchanged: " + "; ".join(problems),
                 Fmi2Status.discard)
        return False

    # ------------------------------------------------------------------ FMU state

    @_never_raise(lambda: None)
    def _get_fmu_state(self):
        arrays = {"fmu.stale": np.array(self._stale), "fmu.has_model": np.array(self._spring is not None)}
        arrays.update((f"value.{name}", np.array(self._values[name], dtype=_STATE_DTYPES[v.type]))
                      for name, v in self._value_variables.items())
        if self._spring is not None:
            arrays["fmu.quasi_static"], arrays["fmu.seat_x_prescribed"] = map(np.array, self._options)
            arrays.update((MODEL + name, a) for name, a in self._spring.state_arrays().items())
        return FmuState(self._design_digest, arrays)

    @_never_raise(lambda state: False)
    def _set_fmu_state(self, state) -> bool:
        """Take ``state``; False (fmi2SetFMUstate answers fmi2Error), logged, for a state
        that is refused: the instance keeps its own."""
        try:
            self._restore(state)
        except StateError as exc:
            self.log(f"setFMUstate refused, the instance keeps its state: {exc}", Fmi2Status.error)
            return False
        return True

    def _restore(self, state) -> None:
        """Take ``state`` or raise StateError, changing nothing."""
        if isinstance(state, UnreadableState):
            raise StateError(state.reason)
        if not isinstance(state, FmuState):
            raise StateError(f"not a state of this FMU ({type(state).__name__})")
        if state.design_digest != self._design_digest:
            raise StateError(f"not a state of this FMU: state of design digest {state.design_digest[:16]}, "
                             f"this FMU is {self._design_digest[:16]} (another design, fidelity or "
                             f"reduced body; written by leafspring_fmu {state.package_version})")
        arrays = state.arrays
        problems = self._state_layout_problems(arrays)
        if problems:
            raise StateError(problems)
        spring, options = None, None
        if arrays["fmu.has_model"]:
            options = (bool(arrays["fmu.quasi_static"]), bool(arrays["fmu.seat_x_prescribed"]))
            values = {name: arrays[f"value.{name}"].item() for name in self._value_variables}
            try:
                control = self._step_control(values)
            except ValueError as exc:
                raise StateError(f"value: {exc}") from None
            spring = (self._spring if self._spring is not None and self._options == options
                      and self._spring.integrator.step_control == control
                      else self._new_spring(options, control))
            try:
                spring.set_state_arrays({name[len(MODEL):]: a for name, a in arrays.items()
                                         if name.startswith(MODEL)})
            except ValueError as exc:
                raise StateError(f"model state: {exc}") from None
        self._spring, self._options = spring, options
        self._values = {name: arrays[f"value.{name}"].item() for name in self._value_variables}
        self._stale = bool(arrays["fmu.stale"])
        # the next step applies the state's parameters, whatever the spring had before
        self._parameters_dirty = spring is not None

    def _state_layout_problems(self, arrays) -> list[str]:
        """Problems of the FMU's own arrays of a state: flags and values, each one number
        of its dtype (any value, as a master may set it: doStep checks them); model
        arrays (``MODEL``…) only with ``fmu.has_model``, checked by the model."""
        has_model = _is_number(arrays.get("fmu.has_model"), np.bool_) and bool(arrays["fmu.has_model"])
        expected = {"fmu.stale": np.bool_, "fmu.has_model": np.bool_}
        if has_model:
            expected.update({"fmu.quasi_static": np.bool_, "fmu.seat_x_prescribed": np.bool_})
        expected.update((f"value.{name}", _STATE_DTYPES[v.type]) for name, v in self._value_variables.items())
        problems = [f"array {name!r} missing" for name in expected if name not in arrays]
        problems += [f"array {name!r}: not part of a state of this FMU" for name in arrays
                     if name not in expected and not (has_model and name.startswith(MODEL))]
        problems += [f"array {name!r} is {getattr(arrays[name], 'dtype', type(arrays[name]).__name__)} "
                     f"of shape {getattr(arrays[name], 'shape', '?')}, expected one {np.dtype(dtype)}"
                     for name, dtype in expected.items()
                     if name in arrays and not _is_number(arrays[name], dtype)]
        return problems

    @functools.cached_property
    def _value_variables(self) -> dict:
        """Name → Variable of every input and parameter (what ``_values`` holds)."""
        return {v.name: v for v in self._variables if v.causality != "output"}

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            return encode(state)
        except Exception:
            return b""     # deserializes to an unreadable state, which setFMUstate reports

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        try:
            return decode(data)
        except StateError as exc:
            return UnreadableState(str(exc))
        except Exception as exc:
            return UnreadableState(f"unreadable ({exc!r})")
