"""Fixed-step co-simulation master: truck ride model + one leaf-spring FMU per axle.

The FMUs are driven through fmpy's ``FMU2Slave`` as any FMI master would. Communication
step ``dt`` (default 1 ms), integer step counter (t = k·dt). Per step k → k+1:

1. The vehicle equations are integrated over [t_k, t_k+1] (one classical RK4 step, road
   input at t_k, t_k + dt/2, t_k+1) with each axle's spring force linearised about the FMU's last outputs,
   F(d) = Fz_k + stiffness_k · (d − d_k): the FMU's own tangent makes the coupling
   linearly implicit, so a stiff spring does not destabilise the explicit exchange.
2. Each FMU gets its start deflection ``z = d_k`` and the rate ``vz = (d_k+1 − d_k)/dt``,
   so its seat ramps to the vehicle's new deflection, and ``doStep(t_k, dt)`` runs.
3. If an FMU answers fmi2Discard, the step is retried as 2, 4, … sub-steps on the same
   ramp (at most ``max_halvings``), each retry from the saved FMU state of the step's start.

The static equilibrium of the vehicle sets each FMU's installed ``z``: the deflection at
which the FMU (initialised quasi-statically along the loading path) carries the static
axle load, found by a secant iteration on fresh FMU instances.
"""
from __future__ import annotations

import functools
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from .roads import RoadProfile, axle_inputs, envelope, fade_in, iso8608_profile
from .vehicles import Vehicle, half_truck

DISCARD = 2          # fmi2Discard


class CosimError(RuntimeError):
    """The co-simulation cannot continue (an FMU failed even with the smallest sub-step)."""


# --------------------------------------------------------------------- one FMU instance

# Every communication step whole (no internal sub-steps): the vehicle runs keep their
# cost at the whole step's error (docs/time_step.md). Measured on the half truck, class C
# road, 60 km/h, 6 s, against substeps.max = 64 (15.9 sub-steps per step, 2.0x the wall
# time): seat a_w 1.220 vs 1.209 m/s² (+0.9 %), peak spring force −0.7 / −0.9 %, peak
# stress +1.9 / +1.1 % (front / rear). A case's own ``parameters`` override it.
VEHICLE_FMU_PARAMETERS = {"substeps.max": 1}


class SpringFMU:
    """One leaf-spring FMU instance (fmpy ``FMU2Slave``) with named SI outputs.

    ``parameters``: FMU parameter name → value (e.g. ``{"friction.interleaf.static": 0.0,
    "quasi_static": True}``), set before initialization. The FMU's log messages are kept
    in ``messages`` and quoted in errors.
    """

    def __init__(self, fmu_path, instance_name: str, parameters: Optional[dict] = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.path = Path(fmu_path)
        self.md = read_model_description(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        missing = [n for n in ("z", "vz", "Fz", "stiffness") if n not in self.vars]
        if missing:
            raise ValueError(f"{self.path.name}: FMU lacks variable(s) {missing} (docs/specification.md §6)")
        outs = [v for v in self.md.modelVariables if v.causality == "output"]
        self._real_out = [v for v in outs if v.type == "Real"]
        self._int_out = [v for v in outs if v.type in ("Integer", "Boolean")]
        self.output_names = [v.name for v in self._real_out + self._int_out]
        self.units = {v.name: (v.unit or (v.declaredType.unit if v.declaredType else None) or "-")
                      for v in self._real_out + self._int_out}
        self._vr_real = [v.valueReference for v in self._real_out]
        self._vr_int = [v.valueReference for v in self._int_out]
        self._vr_in = [self.vars["z"].valueReference, self.vars["vz"].valueReference]
        self.i_fz = self.output_names.index("Fz")
        self.i_k = self.output_names.index("stiffness")
        # the frame loads at the eyes (+ up): the seat force and the leaves' inertia
        self.i_eyes = [self.output_names.index(n) for n in ("front_eye.Fz", "rear_eye.Fz")
                       if n in self.output_names]
        self.messages: list[str] = []
        self._callbacks = _callbacks(self.messages)
        self.unzip_dir = str(extract(str(self.path)))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        defaults = {k: v for k, v in VEHICLE_FMU_PARAMETERS.items() if k in self.vars}
        self._set_parameters({**defaults, **(parameters or {})})
        self.retries = 0
        self.z = 0.0

    def last_message(self) -> str:
        return self.messages[-1] if self.messages else "(no FMU log message)"

    def _set_parameters(self, parameters: dict):
        for name, value in parameters.items():
            if name not in self.vars or self.vars[name].causality != "parameter":
                allowed = sorted(n for n, v in self.vars.items() if v.causality == "parameter")
                raise ValueError(f"FMU parameter {name!r}: unknown; allowed {allowed}")
            v = self.vars[name]
            if v.type == "Boolean":
                self.slave.setBoolean([v.valueReference], [bool(value)])
            elif v.type == "Integer":
                self.slave.setInteger([v.valueReference], [int(value)])
            else:
                self.slave.setReal([v.valueReference], [float(value)])

    def initialize(self, z0: float, start_time: float = 0.0):
        """Bring the spring from its free shape to the installed deflection ``z0`` (m);
        :class:`CosimError` with the FMU's message if it reports an error."""
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.slave.setReal(self._vr_in, [float(z0), 0.0])
        self.slave.exitInitializationMode()
        errors = [m for m in self.messages if m.startswith(("[ERROR]", "[FATAL]"))]
        if errors:
            raise CosimError(f"{self.path.name}: initialisation at z = {z0:.5g} m failed: {errors[-1]}")
        self.z = float(z0)

    def outputs(self) -> np.ndarray:
        """All outputs (SI), shape (n_outputs,), in the order of ``output_names``."""
        real = self.slave.getReal(self._vr_real)
        ints = self.slave.getInteger(self._vr_int) if self._vr_int else []
        return np.array(list(real) + list(ints), dtype=float)

    def step(self, t: float, h: float, z_end: float, max_halvings: int = 4, save_state: bool = False):
        """Advance from ``t`` by ``h`` (s), the seat ramping from ``self.z`` to ``z_end`` (m).

        On fmi2Discard the step is retried in 2, 4, …, 2**max_halvings sub-steps on the
        same ramp, each retry starting from the FMU state of the step's start; then
        :class:`CosimError`. That state is saved before every step if ``save_state``,
        else at the first Discard: the FMU contract (docs/specification.md §6) leaves a discarded
        step in its last good state, and a getFMUstate per step costs ~20 % of a step.
        """
        from fmpy.fmi1 import FMICallException
        state = self.slave.getFMUstate() if save_state else None
        z0 = self.z
        try:
            for level in range(max_halvings + 1):
                n = 2 ** level
                try:
                    for i in range(n):
                        za = z0 + (z_end - z0) * i / n
                        zb = z0 + (z_end - z0) * (i + 1) / n
                        self.slave.setReal(self._vr_in, [za, (zb - za) / (h / n)])
                        self.slave.doStep(t + i * h / n, h / n)
                    self.z = float(z_end)
                    return
                except FMICallException as exc:
                    if exc.status != DISCARD:
                        raise CosimError(f"{self.slave.instanceName}: {exc} at t = {t:.6f} s, "
                                         f"z = {z0:.6g} → {z_end:.6g} m; FMU: {self.last_message()}") from exc
                    self.retries += 1
                    if state is None:
                        state = self.slave.getFMUstate()
                    else:
                        self.slave.setFMUstate(state)
            raise CosimError(f"{self.slave.instanceName}: step at t = {t:.6f} s (z = {z0:.6g} → "
                             f"{z_end:.6g} m) discarded even in {2 ** max_halvings} sub-steps; "
                             f"FMU: {self.last_message()}")
        finally:
            if state is not None:
                self.slave.freeFMUstate(state)

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzip_dir, ignore_errors=True)


def _callbacks(messages: list):
    """fmi2CallbackFunctions whose logger appends '[STATUS] message' to ``messages``."""
    from ctypes import byref
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    def log(component, instance, status, category, message):
        label = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")[status] if 0 <= status < 6 else status
        messages.append(f"[{label}] {message.decode('utf-8', 'replace')}")
        del messages[:-50]                                   # keep the last 50

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    return cb


def static_deflection(fmu_path, force: float, parameters: Optional[dict] = None,
                      z_guess: float = 0.05, rtol: float = 1e-4, max_iter: int = 8
                      ) -> tuple[float, float]:
    """Installed deflection (m) at which one FMU spring carries ``force`` (N).

    Secant iteration on fresh instances, each initialised quasi-statically from the free
    shape along the loading path (as the FMU does). Returns ``(z, Fz(z))``.
    """
    path = Path(fmu_path).resolve()
    return _remembered_static(str(path), path.stat().st_mtime_ns, float(force),
                              tuple(sorted((parameters or {}).items())), z_guess, rtol, max_iter)


@functools.lru_cache(maxsize=64)
def _remembered_static(fmu_path: str, mtime_ns: int, force: float, parameters: tuple,
                       z_guess: float, rtol: float, max_iter: int) -> tuple[float, float]:
    """``_secant_static`` remembered for the process. The reason: one solution costs up
    to ``max_iter`` FMU instantiations, and every case of a campaign with the same
    spring and axle load needs the same one. The key holds the FMU file's modification
    time, so a rebuilt FMU is solved again; the values are immutable tuples."""
    return _secant_static(fmu_path, force, dict(parameters), z_guess, rtol, max_iter)


def _secant_static(fmu_path, force, parameters, z_guess, rtol, max_iter):
    def fz(z):
        fmu = SpringFMU(fmu_path, "static", parameters)
        try:
            fmu.initialize(z)
            return float(fmu.outputs()[fmu.i_fz])
        finally:
            fmu.close()

    z0, f0 = z_guess, fz(z_guess)
    z1 = z0 * force / f0 if f0 > 0 else 2 * z0
    f1 = fz(z1)
    for _ in range(max_iter):
        if abs(f1 - force) <= rtol * force:
            return z1, f1
        if f1 == f0:
            break
        z0, f0, z1 = z1, f1, z1 + (force - f1) * (z1 - z0) / (f1 - f0)
        f1 = fz(z1)
    raise CosimError(f"{Path(fmu_path).name}: no static deflection for {force:.1f} N within "
                     f"{max_iter} iterations (last z = {z1:.5g} m, Fz = {f1:.1f} N)")


# --------------------------------------------------------------------- results

@dataclass
class CosimResult:
    """Time histories of one run. ``vehicle``: structured array, field names with units
    (``time_s``, ``a_seat_m_s2`` …); ``springs[axle]``: structured array of ``time_s``,
    ``z`` (m), ``vz`` (m/s) and every FMU output under its FMU name (SI, ``units``)."""
    model: Vehicle
    speed_m_s: float
    dt: float
    vehicle: np.ndarray
    springs: dict
    units: dict
    static_deflection_m: dict
    retries: int = 0
    wall_time_s: float = 0.0

    @property
    def fs(self) -> float:
        return 1.0 / self.dt

    def to_csv(self, directory, stem: str = "ride") -> list[Path]:
        """``{stem}_vehicle.csv`` and ``{stem}_spring_{axle}.csv``, units in the headers."""
        return write_run_csv(directory, stem, self.vehicle, self.springs, self.units)


_UNIT_SUFFIX = {"m": "_m", "m/s": "_m_s", "N": "_N", "N.m": "_Nm", "Pa": "_Pa", "J": "_J",
                "N/m": "_N_per_m", "-": ""}     # "-": dimensionless (a leaf number)


def write_run_csv(directory, stem: str, vehicle: np.ndarray, springs: dict, units: dict) -> list[Path]:
    """A run's ``{stem}_vehicle.csv`` and ``{stem}_spring_{axle}.csv`` (structured arrays,
    the springs' ``units`` in the headers) in ``directory``; the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [_write_structured(directory / f"{stem}_vehicle.csv", vehicle, {})]
    for axle, arr in springs.items():
        paths.append(_write_structured(directory / f"{stem}_spring_{axle}.csv", arr, units))
    return paths


def _write_structured(path: Path, arr: np.ndarray, units: dict) -> Path:
    """CSV of a structured array; FMU variable names get their unit appended (``Fz_N``)."""
    names = arr.dtype.names
    header = [n + _UNIT_SUFFIX.get(units[n], "_" + units[n]) if n in units else n for n in names]
    data = np.column_stack([arr[n] for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    return path


# --------------------------------------------------------------------- the master

def _vehicle_fields(model: Vehicle) -> list[str]:
    """Column names (with units) of the vehicle history, in the order :func:`simulate` fills."""
    u = ["rad" if n == "pitch" else "m" for n in model.dof_names]
    fields = ["time_s", "x_m"]
    fields += [f"{n}_{x}" for n, x in zip(model.dof_names, u)]
    fields += [f"{n}_v_{x}_s" for n, x in zip(model.dof_names, u)]
    fields += [f"{n}_a_{x}_s2" for n, x in zip(model.dof_names, u)]
    for what, unit in (("road", "m"), ("tyre", "N"), ("damper", "N"), ("spring", "N"), ("deflection", "m")):
        fields += [f"{what}_{a.name}_{unit}" for a in model.axles]
    return fields + ["a_seat_m_s2", "a_floor_m_s2", "a_floor_x_m_s2"]


def _structured(buf: np.ndarray, names) -> np.ndarray:
    """View a (n, len(names)) float array as a structured array with those field names."""
    return np.ascontiguousarray(buf).view(np.dtype([(n, float) for n in names])).reshape(-1)


def simulate(model: Vehicle, road: RoadProfile, speed_m_s: float, duration_s: float,
             fmu_paths: dict, *, dt: float = 1e-3, parameters: Optional[dict] = None,
             use_stiffness: bool = True, save_state: bool = False,
             q0: Optional[np.ndarray] = None, v0: Optional[np.ndarray] = None,
             x_start_m: Optional[float] = None, progress: bool = True,
             static_z: Optional[dict] = None, label: str = "") -> CosimResult:
    """Co-simulate ``model`` driving over ``road`` at ``speed_m_s`` for ``duration_s``.

    ``fmu_paths``: axle name → FMU file (one instance each). ``parameters``: axle name →
    FMU parameter dict. ``use_stiffness``: linearise the spring force with the FMU's
    ``stiffness`` output over a step (else hold ``Fz``). ``save_state``: save the FMU
    state before every step for Discard retries (else at a Discard, :meth:`SpringFMU.step`). ``q0``/``v0``: initial offsets from
    static equilibrium (free-response tests). ``x_start_m``: road position of the front
    axle at t = 0 (default: the wheelbase, so that every axle starts on the profile).
    ``static_z``: axle name → installed deflection (m), to skip the static search.
    ``label``: progress-bar text (default: model and speed).
    """
    from tqdm import tqdm
    if not dt > 0:
        raise ValueError(f"dt = {dt!r} s: must be > 0")
    if not duration_s > 0:
        raise ValueError(f"duration = {duration_s!r} s: must be > 0")
    names = [a.name for a in model.axles]
    missing = [n for n in names if n not in fmu_paths]
    if missing:
        raise ValueError(f"fmu_paths lacks axle(s) {missing}; axles are {names}")
    parameters = parameters or {}
    wall0 = time.perf_counter()
    n_steps = int(round(duration_s / dt))
    n_springs = np.array([a.springs for a in model.axles], float)
    loads = model.static_loads() / n_springs                       # N per spring
    static_z = dict(static_z or {})
    for a, load in zip(model.axles, loads):
        if a.name not in static_z:
            static_z[a.name] = static_deflection(fmu_paths[a.name], load, parameters.get(a.name))[0]
    d_static = np.array([static_z[n] for n in names])
    x0 = model.axle_offsets[-1] if x_start_m is None else x_start_m
    t_half = np.arange(2 * n_steps + 1) * (0.5 * dt)                # RK4 stage times
    zr_h, vr_h = axle_inputs(road, speed_m_s, t_half, model.axle_offsets, x0)   # (n_axles, 2n+1)
    fmus = []
    try:
        for a in model.axles:
            fmus.append(SpringFMU(fmu_paths[a.name], f"spring_{a.name}", parameters.get(a.name)))
        q = np.zeros(model.n_dof) if q0 is None else np.array(q0, float)
        v = np.zeros(model.n_dof) if v0 is None else np.array(v0, float)
        for fmu, dz in zip(fmus, d_static + model.deflection(q)):
            fmu.initialize(dz)
        veh = np.empty((n_steps + 1, len(_vehicle_fields(model))))
        spr = [np.empty((n_steps + 1, 3 + len(f.output_names))) for f in fmus]
        i_fz = [f.i_fz for f in fmus]
        i_k = [f.i_k for f in fmus]

        def frame_loads(out):       # per spring: the eyes' frame loads (Fz without them)
            return np.array([o[f.i_eyes].sum() if len(f.i_eyes) == 2 else o[f.i_fz]
                             for o, f in zip(out, fmus)])

        def record(k, q, v, out, vz):
            t = k * dt
            z = np.array([f.z for f in fmus])
            force = n_springs * np.array([o[i] for o, i in zip(out, i_fz)])
            acc, tyre, damper = model.accelerations(q, v, force, zr_h[:, 2 * k], vr_h[:, 2 * k],
                                                    n_springs * frame_loads(out))
            a_x = -model.seat.height * acc[1] if model.has_pitch else 0.0
            veh[k] = np.concatenate(([t, x0 + speed_m_s * t], q, v, acc, zr_h[:, 2 * k], tyre, damper,
                                     force, z, [acc[-1], model.floor_motion(acc), a_x]))
            for j, o in enumerate(out):
                spr[j][k, :3] = t, z[j], vz[j]
                spr[j][k, 3:] = o
            return force

        out = [f.outputs() for f in fmus]
        record(0, q, v, out, np.zeros(len(fmus)))
        bar = tqdm(total=n_steps, desc=label or f"{model.name} {speed_m_s * 3.6:.0f} km/h", unit="step",
                   disable=not progress, mininterval=0.5)
        for k in range(n_steps):
            fz = np.array([o[i] for o, i in zip(out, i_fz)])
            fe = frame_loads(out)
            kz = np.array([max(o[i], 0.0) for o, i in zip(out, i_k)]) if use_stiffness else 0.0
            z_k = np.array([f.z for f in fmus])

            def rhs(j, qq, vv):      # j: index on the half-step grid
                dk = kz * (d_static + model.deflection(qq) - z_k)
                return vv, model.accelerations(qq, vv, n_springs * (fz + dk), zr_h[:, j], vr_h[:, j],
                                               n_springs * (fe + dk))[0]

            k1q, k1v = rhs(2 * k, q, v)
            k2q, k2v = rhs(2 * k + 1, q + 0.5 * dt * k1q, v + 0.5 * dt * k1v)
            k3q, k3v = rhs(2 * k + 1, q + 0.5 * dt * k2q, v + 0.5 * dt * k2v)
            k4q, k4v = rhs(2 * k + 2, q + dt * k3q, v + dt * k3v)
            q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            d_new = d_static + model.deflection(q)
            for f, dz in zip(fmus, d_new):
                f.step(k * dt, dt, float(dz), save_state=save_state)
            out = [f.outputs() for f in fmus]
            record(k + 1, q, v, out, (d_new - z_k) / dt)
            bar.update()
        bar.close()
        units = dict(fmus[0].units, z="m", vz="m/s")
        springs = {n: _structured(a, ["time_s", "z", "vz"] + f.output_names)
                   for n, a, f in zip(names, spr, fmus)}
        retries = sum(f.retries for f in fmus)
    finally:
        for f in fmus:
            f.close()
    return CosimResult(model, speed_m_s, dt, _structured(veh, _vehicle_fields(model)), springs, units,
                       dict(zip(names, d_static)), retries, time.perf_counter() - wall0)


# --------------------------------------------------------------------- FMUs and the standard run

def build_fmus(designs, directory) -> dict:
    """Build one FMU per design name into ``directory`` (reused if present); name → path."""
    from leafspring_fmu.fmu.build import build_fmu
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = {}
    for design in dict.fromkeys(designs):
        path = directory / f"{Path(design).stem}.fmu"
        if not path.exists():
            build_fmu(design, path)
        paths[design] = path
    return paths


def standard_road(road_class: str, speed_m_s: float, duration_s: float, seed: int = 1,
                  wheelbase_m: float = 4.8, run_in_m: float = 10.0) -> RoadProfile:
    """ISO 8608 road long enough for the run, faded in over ``run_in_m`` (m) and
    enveloped by a 0.25 m tyre contact patch (:func:`roads.envelope`)."""
    length = wheelbase_m + speed_m_s * duration_s + 20.0
    road = iso8608_profile(road_class, length, 0.05, seed)
    return envelope(fade_in(road, wheelbase_m + run_in_m), 0.25)


def run_half_truck(road: RoadProfile, speed_m_s: float, duration_s: float, *,
                   front_design: str = "taper-4leaf", rear_design: str = "taper-rear",
                   parameters: Optional[dict] = None, dt: float = 1e-3,
                   fmu_dir=None, progress: bool = True) -> CosimResult:
    """The default half truck with leaf-spring FMUs of the given designs on ``road``.

    FMUs are built into ``fmu_dir`` (reused when present) or a temporary directory.
    ``parameters``: ``{"front": {...}, "rear": {...}}`` FMU parameters per axle.
    """
    model = half_truck(front_design, rear_design)
    with tempfile.TemporaryDirectory(prefix="vehicle_demo_fmu_") as tmp:
        paths = build_fmus([front_design, rear_design], fmu_dir or tmp)
        return simulate(model, road, speed_m_s, duration_s,
                        {"front": paths[front_design], "rear": paths[rear_design]},
                        dt=dt, parameters=parameters, progress=progress)


def spring_histories(road: RoadProfile, speed_m_s: float, duration_s: float, **kwargs) -> dict:
    """Every FMU output per axle of the half truck on ``road``: ``{"front": arr, "rear": arr}``.

    Each ``arr`` is a structured array (n_steps + 1,) with fields ``time_s``, ``z`` (m),
    ``vz`` (m/s) and the FMU outputs under their FMU names, SI: ``Fz``, ``Fx``, ``My``,
    ``front_eye.Fx`` … ``rear_eye.Fz``, ``shackle.travel``, ``stress.max``,
    ``stress.max_leaf``, ``stress.max_position``, ``stress.leaf[i]``, ``gauge[i]``,
    ``energy.dissipated``, ``stiffness``. Keyword arguments as :func:`run_half_truck`.
    """
    return run_half_truck(road, speed_m_s, duration_s, **kwargs).springs
