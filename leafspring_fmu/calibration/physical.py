"""Fit of the physical model's friction parameters to a measured rig test.

The model (``LeafSpring``, quasi-static) is driven along the measured deflection path
and the friction coefficients — interleaf and shackle (rear-eye joint), static and
dynamic — and, if asked, the stick stiffness of the elastic-slip law and a zero offset
of the rig's deflection are found by bounded least squares on the force
(``scipy.optimize.least_squares``, trust-region reflective).

Loading history (an assumption, stated in every report): before the first row the
spring was loaded monotonically from its free shape to the first measured deflection.
Each model run starts from one stored loaded state (``get_state``/``set_state``):
the spring is loaded once with the start parameters to ``RESEAT`` short of the lowest
start the offset bounds allow, and every run continues from there, with its own
parameters, over the last ``RESEAT`` (or more) of the loading to the record's first
row. While loading, the interleaf contacts slip, so this last stretch replaces the
friction forces of the start parameters by those of the run's (the test
``test_reseated_start_matches_a_run_from_the_free_shape`` measures the difference).

The path between turning points is run in equal increments of at most ``increment``
(m); the model force at a measured row is interpolated along its leg in deflection.
Bounds: friction coefficients in [0, ``MU_MAX``] with dynamic ≤ static (when both are
fitted: the dynamic value in [0, ``MU_MAX``] and the static excess μ_s − μ_d in
[0, ``MU_MAX``], so a static coefficient the data do not see has its own zero column
and does not drift with the dynamic one), stick stiffness in
[``STICK_MIN``, ``STICK_MAX``] (fitted as its log10), offset in ±``OFFSET_MAX``.
The fit has two stages: the dynamic coefficients and the offset first (the force is
smooth in them), then every asked parameter from there. The optimizer's Jacobian is by
forward differences of fixed steps (``STEP``): the force is only piecewise smooth in the
coefficients (a contact breaks away one increment earlier or later), so a step much
smaller than these would see the jumps, not the trend. The Jacobian the uncertainty is
computed from is by central differences over ±``PROBE``, in the reported parameters.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..limits import FRICTION_PARAMETERS, seat_travel
from .record import REVERSAL_TOLERANCE, RigRecord, turning_points
from .statistics import Uncertainty, uncertainty

MM = 1e-3
FRICTION = FRICTION_PARAMETERS
PARAMETERS = FRICTION + ("stick_stiffness_N_per_mm", "deflection_offset_mm")
DEFAULT_PARAMETERS = FRICTION
MU_MAX = 1.0                   # steel on steel, greased to dry and rusty: well inside [0, 1]
STICK_MIN, STICK_MAX = 1e3, 1e7       # N/mm
OFFSET_MAX = 5.0               # mm
RESEAT = 3e-3                  # m of loading every run makes with its own parameters
STEP = {"mu": 0.01, "excess": 0.01, "log10": 0.05, "mm": 0.02}     # forward-difference steps
SCALE = {"mu": 0.1, "excess": 0.1, "log10": 0.5, "mm": 1.0}         # typical changes (x_scale)
HISTORY = ("before the first row the spring was loaded monotonically from its free shape to "
           "the first measured deflection")


@dataclass
class PathModel:
    """The model on the measured path: ``force(values)`` runs it and returns the force
    (N) at every measured row (n,); ``values`` in report units (PARAMETERS)."""
    design: object
    record: RigRecord
    increment: float = 0.5e-3                  # m
    tolerance: float = REVERSAL_TOLERANCE      # m
    offset_bounds: tuple = (-OFFSET_MAX * MM, OFFSET_MAX * MM)   # m
    fidelity: str = "beam"
    runs: int = 0
    run_time: float = 0.0
    _springs: dict = field(default_factory=dict)
    _reference: object = None

    def __post_init__(self):
        self.turns = turning_points(self.record.z, self.tolerance)
        z0 = float(self.record.z[0])
        sign = 1.0 if z0 >= 0.0 else -1.0
        nearest = z0 + (self.offset_bounds[0] if sign > 0 else self.offset_bounds[1])
        z_ref = nearest - sign * RESEAT
        self._z_reference = z_ref if sign * z_ref > 0.0 else None   # None: from the free shape
        self.rig_rate = self.record.rate() or 1.5e-3

    def _spring(self, stick_stiffness: float):
        """A LeafSpring with the stick stiffness (N/m) (one per value, kept: a new one
        costs ~10 ms, the law's constant cannot be changed by ``set_parameters``)."""
        key = float(stick_stiffness)
        if key not in self._springs:
            from ..model import LeafSpring
            if len(self._springs) > 16:
                self._springs.pop(next(iter(self._springs)))
            self._springs[key] = LeafSpring(self.design.with_friction(stick_stiffness=key),
                                            rig_rate=self.rig_rate, fidelity=self.fidelity)
        return self._springs[key]

    def _start(self, spring) -> None:
        """Put ``spring`` into the stored loaded state (made on first use)."""
        if self._z_reference is None:
            spring.reset()
            return
        if self._reference is None:
            first = self._spring(self.design.friction.stick_stiffness)
            first.reset()
            fr = self.design.friction
            first.set_parameters(interleaf_static=fr.interleaf_static, interleaf_dynamic=fr.interleaf_dynamic,
                                 shackle_static=fr.shackle_static, shackle_dynamic=fr.shackle_dynamic)
            first.quasi_static([self._z_reference], increment=self.increment)
            self._reference = first.get_state()
        spring.set_state(self._reference)

    def force(self, values: dict) -> np.ndarray:
        """Model force (N) at the measured rows for ``values`` (report units)."""
        t0 = time.perf_counter()
        spring = self._spring(values["stick_stiffness_N_per_mm"] / MM)
        self._start(spring)
        spring.set_parameters(**{k: values[k] for k in FRICTION})
        offset = values["deflection_offset_mm"] * MM
        z = self.record.z + offset
        points: list[float] = []
        turn_sample = []                          # result sample of each turning point

        def leg(z_from, z_to):
            n = int(math.ceil(abs(z_to - z_from) / self.increment - 1e-9)) if z_to != z_from else 0
            points.extend(z_from + (z_to - z_from) * k / n for k in range(1, n + 1))

        current = spring.z
        leg(current, z[self.turns[0]])
        turn_sample.append(len(points))
        for a, b in zip(self.turns[:-1], self.turns[1:]):
            leg(z[a], z[b])
            turn_sample.append(len(points))
        steps = np.diff(np.concatenate([[current], points]))
        cap = float(np.max(np.abs(steps))) * (1.0 + 1e-6) + 1e-12
        result = spring.quasi_static(points, increment=cap)
        if len(result.z) != len(points) + 1 or np.max(np.abs(result.z[1:] - points)) > 1e-9:
            raise RuntimeError(f"LeafSpring.quasi_static gave {len(result.z)} samples for {len(points)} "
                               f"path points of at most one increment each: the sampling of "
                               f"quasi_static changed; calibration.physical must follow")
        zs, Fs = np.asarray(result.z), np.asarray(result.Fz)
        out = np.empty(self.record.n)
        for j, (a, b) in enumerate(zip(self.turns[:-1], self.turns[1:])):
            s0, s1 = turn_sample[j], turn_sample[j + 1]
            zl, Fl = zs[s0:s1 + 1], Fs[s0:s1 + 1]
            if zl[-1] < zl[0]:
                zl, Fl = zl[::-1], Fl[::-1]
            out[a:b + 1] = np.interp(z[a:b + 1], zl, Fl)
        if len(self.turns) == 1:
            out[:] = Fs[turn_sample[0]]
        self.runs += 1
        self.run_time += time.perf_counter() - t0
        return out


@dataclass(frozen=True)
class _Coordinate:
    """One fitted coordinate θ_i (``kind`` a key of STEP) within [lower, upper]."""
    label: str
    kind: str
    lower: float
    upper: float
    start: float

    @property
    def parameter(self) -> str:
        """The parameter (PARAMETERS) this coordinate moves on its own."""
        if self.kind == "excess":
            return self.label.split("-")[0]
        return "stick_stiffness_N_per_mm" if self.kind == "log10" else self.label


def start_values(design) -> dict:
    """The design's parameters in report units (PARAMETERS), offset 0."""
    fr = design.friction
    return {"interleaf_static": fr.interleaf_static, "interleaf_dynamic": fr.interleaf_dynamic,
            "shackle_static": fr.shackle_static, "shackle_dynamic": fr.shackle_dynamic,
            "stick_stiffness_N_per_mm": fr.stick_stiffness * MM, "deflection_offset_mm": 0.0}


def parameter_bounds(name: str, values: dict, offset_bounds) -> tuple[float, float]:
    """Bounds of parameter ``name`` (report units) with the others at ``values``."""
    if name.endswith("_static"):
        dynamic = values[name.replace("_static", "_dynamic")]
        return dynamic, dynamic + MU_MAX
    if name.endswith("_dynamic"):
        return 0.0, values[name.replace("_dynamic", "_static")]
    if name == "stick_stiffness_N_per_mm":
        return STICK_MIN, STICK_MAX
    return offset_bounds[0] / MM, offset_bounds[1] / MM


def _coordinates(fitted, start: dict, offset_bounds) -> list[_Coordinate]:
    coords = []
    for kind in ("interleaf", "shackle"):
        s, d = f"{kind}_static", f"{kind}_dynamic"
        if s in fitted and d in fitted:
            mu_d = min(max(start[d], 0.0), MU_MAX)
            excess = min(max(start[s] - mu_d, 0.0), MU_MAX)
            coords += [_Coordinate(d, "mu", 0.0, MU_MAX, mu_d),             # first: the excess
                       _Coordinate(f"{s}-{d}", "excess", 0.0, MU_MAX, excess)]  # adds to it
        elif s in fitted or d in fitted:
            name = s if s in fitted else d
            lo, hi = parameter_bounds(name, start, offset_bounds)
            coords.append(_Coordinate(name, "mu", lo, hi, min(max(start[name], lo), hi)))
    if "stick_stiffness_N_per_mm" in fitted:
        k = min(max(start["stick_stiffness_N_per_mm"], STICK_MIN), STICK_MAX)
        coords.append(_Coordinate("log10(stick_stiffness_N_per_mm)", "log10", math.log10(STICK_MIN),
                                  math.log10(STICK_MAX), math.log10(k)))
    if "deflection_offset_mm" in fitted:
        lo, hi = offset_bounds[0] / MM, offset_bounds[1] / MM
        coords.append(_Coordinate("deflection_offset_mm", "mm", lo, hi,
                                  min(max(start["deflection_offset_mm"], lo), hi)))
    return coords


def _values_of(theta, coords, start: dict) -> dict:
    v = dict(start)
    for x, c in zip(theta, coords):
        if c.kind == "excess":
            static, dynamic = c.label.split("-")
            v[static] = v[dynamic] + float(x)
        elif c.kind == "log10":
            v["stick_stiffness_N_per_mm"] = 10.0 ** float(x)
        else:
            v[c.label] = float(x)
    for kind in ("interleaf", "shackle"):          # rounding must not break dynamic <= static
        v[f"{kind}_dynamic"] = min(v[f"{kind}_dynamic"], v[f"{kind}_static"])
    return v


@dataclass(frozen=True)
class PhysicalFit:
    """The result (report units: PARAMETERS)."""
    fitted: tuple
    values: dict                  # every parameter, fitted or kept
    start: dict
    bounds: dict                  # fitted name -> (lower, upper) at the optimum
    uncertainty: Uncertainty      # of ``fitted``
    force: np.ndarray             # (n,) model force at the rows, N
    rms: float                    # N
    runs: int
    seconds: float
    increment: float              # m
    status: str
    design: object                # the calibrated Design
    kept: tuple = ()              # fitted names without influence, put back to their start value

    def at_bound(self, name: str) -> bool:
        lo, hi = self.bounds[name]
        v, tol = self.values[name], 1e-6 * max(1.0, abs(hi - lo))
        return bool(v - lo <= tol or hi - v <= tol)

    def report(self) -> dict:
        sigma = dict(zip(self.uncertainty.names, self.uncertainty.sigma))
        params = {}
        for name in PARAMETERS:
            entry = {"value": float(self.values[name]), "start": float(self.start[name]),
                     "fitted": name in self.fitted}
            if name in self.fitted:
                s = sigma[name]
                entry.update(sigma=None if not np.isfinite(s) else float(s),
                             lower=float(self.bounds[name][0]), upper=float(self.bounds[name][1]),
                             at_bound=self.at_bound(name), kept_at_start=name in self.kept)
            params[name] = entry
        return {"parameters": params, "rms_force_error_N": self.rms,
                "identifiability": self.uncertainty.as_dict(), "model_runs": self.runs,
                "fit_time_s": self.seconds, "increment_mm": self.increment / MM,
                "optimizer_status": self.status, "loading_history": HISTORY}


def calibrated_design(design, values: dict):
    """``design`` with the friction parameters of ``values`` (report units)."""
    return design.with_friction(**{k: float(values[k]) for k in FRICTION},
                                stick_stiffness=float(values["stick_stiffness_N_per_mm"]) / MM)


def fit_physical(design, record: RigRecord, parameters=DEFAULT_PARAMETERS, increment: float = 0.5e-3,
                 tolerance: float = REVERSAL_TOLERANCE, max_evaluations: int = 30,
                 fidelity: str = "beam", progress: bool = False) -> PhysicalFit:
    """Fit ``parameters`` (names of PARAMETERS) of ``design`` to ``record``."""
    from tqdm import tqdm

    unknown = [p for p in parameters if p not in PARAMETERS]
    if unknown or not parameters:
        raise ValueError(f"parameters {unknown or list(parameters)}: allowed {', '.join(PARAMETERS)} "
                         f"(at least one)")
    fitted = tuple(p for p in PARAMETERS if p in parameters)
    if record.n <= len(fitted) + 1:
        raise ValueError(f"{record.n} rows for {len(fitted)} parameters: need more rows than parameters + 1")
    lo_t, hi_t = seat_travel(design)
    off = (max(-OFFSET_MAX * MM, lo_t - float(record.z.min())), min(OFFSET_MAX * MM, hi_t - float(record.z.max())))
    if "deflection_offset_mm" not in fitted:
        off = (0.0, 0.0)
    model = PathModel(design, record, increment=increment, tolerance=tolerance, offset_bounds=off,
                      fidelity=fidelity)
    start = start_values(design)
    bar = tqdm(desc="calibrate", unit="run", disable=not progress, leave=False)
    t0 = time.perf_counter()
    # Stage 1: the dynamic coefficients and the offset, which set the slip forces along
    # both branches and the force level (the force is smooth in them); stage 2: all, from
    # there (the static coefficients and the stick stiffness act only around break-away,
    # where the force is rough in them and a far start can end in a poor local minimum).
    smooth = tuple(p for p in fitted if p.endswith("_dynamic") or p == "deflection_offset_mm")
    values, message = dict(start), ""
    for stage in ((smooth, fitted) if smooth and smooth != fitted else (fitted,)):
        values, message = _solve(model, record, stage, values, off, max_evaluations, bar)
    r = model.force(values) - record.F
    J_p = _natural_jacobian(model, values, fitted, r + record.F, off)
    bar.close()
    unc = uncertainty(J_p, r, fitted)
    reset = ()
    if unc.no_influence:
        # the data say nothing about these here: back to their start values (within the
        # bounds of the others) if that leaves the fit as good, so the design does not
        # carry a value the optimizer drifted to
        kept = dict(values)
        for name in unc.no_influence:
            lo, hi = parameter_bounds(name, kept, off)
            kept[name] = min(max(start[name], lo), hi)
        r_kept = model.force(kept) - record.F
        if r_kept @ r_kept <= (1.0 + 1e-6) * (r @ r):
            values, r = kept, r_kept
            reset = unc.no_influence
    bounds = {name: parameter_bounds(name, values, off) for name in fitted}
    return PhysicalFit(fitted=fitted, values=values, start=start, bounds=bounds, uncertainty=unc,
                       force=r + record.F, rms=float(np.sqrt(np.mean(r ** 2))), runs=model.runs,
                       seconds=time.perf_counter() - t0, increment=increment,
                       status=message, design=calibrated_design(design, values), kept=reset)


def _solve(model: PathModel, record: RigRecord, fitted, start: dict, off, max_evaluations: int, bar):
    """Bounded least squares of ``fitted`` from ``start`` (report units); (values, message)."""
    from scipy.optimize import least_squares
    coords = [c for c in _coordinates(fitted, start, off) if c.upper > c.lower]   # no room: held
    if not coords:
        return dict(start), "no parameter has room between its bounds"
    cache: dict = {}

    def residual(theta):
        key = np.asarray(theta, float).tobytes()
        if key not in cache:
            if len(cache) > 64:
                cache.clear()
            cache[key] = model.force(_values_of(theta, coords, start)) - record.F
            bar.update(1)
        return cache[key]

    def jacobian(theta):
        theta = np.asarray(theta, float)
        r0 = residual(theta)
        J = np.empty((r0.size, theta.size))
        for i, c in enumerate(coords):
            h = STEP[c.kind] if theta[i] + STEP[c.kind] <= c.upper else -STEP[c.kind]
            t = theta.copy()
            t[i] += h
            J[:, i] = (residual(t) - r0) / h
        return J

    sol = least_squares(residual, np.array([c.start for c in coords]), jac=jacobian,
                        bounds=(np.array([c.lower for c in coords]), np.array([c.upper for c in coords])),
                        x_scale=np.array([SCALE[c.kind] for c in coords]), method="trf",
                        ftol=1e-4, xtol=1e-4, gtol=1e-8, max_nfev=max_evaluations)
    return _values_of(sol.x, coords, start), str(sol.message)


PROBE = {"mu": 0.02, "log10": 0.05, "mm": 0.02}    # half-width of the final Jacobian's differences


def _natural_jacobian(model: PathModel, values: dict, fitted, force, offset_bounds) -> np.ndarray:
    """∂F/∂p (n, len(fitted)) in report units at ``values``: central differences over
    ±PROBE (one-sided where a bound, e.g. dynamic ≤ static, leaves no room). The force is
    a staircase in a static coefficient (a break-away moves by whole increments), so the
    probe is wider than the optimizer's step: a secant over several stairs."""
    J = np.zeros((force.size, len(fitted)))
    for i, name in enumerate(fitted):
        lo, hi = parameter_bounds(name, values, offset_bounds)
        x = values[name]
        if name == "stick_stiffness_N_per_mm":
            f = 10.0 ** PROBE["log10"]
            points = [p for p in (x / f, x * f) if lo <= p <= hi]
        else:
            h = PROBE["mm"] if name == "deflection_offset_mm" else PROBE["mu"]
            points = [p for p in (x - h, x + h) if lo - 1e-12 <= p <= hi + 1e-12]
        if not points:
            continue                             # no room to probe: counted as no influence
        F = []
        for p in points:
            v = dict(values)
            v[name] = p
            F.append(model.force(v))
        J[:, i] = ((F[1] - F[0]) / (points[1] - points[0]) if len(points) == 2
                   else (F[0] - force) / (points[0] - x))
    return J
