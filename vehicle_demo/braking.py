"""Braking and traction of the half truck: the leaf springs as axle locators.

The ride model (``vehicles.Vehicle``) with, for every axle, its pitch (wind-up) and its
fore-aft position relative to the frame, the vehicle decelerating (braking) or
accelerating (traction) at a prescribed rate. The leaf-spring FMUs locate the axles (a
Hotchkiss layout): each gets the seat's deflection ``z``, its fore-aft position ``x``
(``seat_x_prescribed``) and its rotation ``theta`` (ISO 8855 pitch: + = front of the seat
down), with their rates, and returns the seat force ``Fz``, the fore-aft force ``Fx`` and
the wind-up moment ``My`` besides the eye loads and stresses.

Coordinates (SI, small displacements from the installed state, x forward, z up, the
vehicle's pitch + = nose up, i.e. counter-clockwise in x–z as the spring model's
rotations): ``q = [z_body, pitch, z_axle_j…, x_axle_j…, pitch_axle_j…, z_seat]``; x_axle
relative to the frame, pitch_axle absolute. For spring j (per spring; ``springs`` in
parallel):

    z_j     = z0_j + z_axle_j − (z_body + x_j·pitch)             (deflection, as the ride)
    x_j     = x0_j + x_axle_j − h_s·(pitch_axle_j − pitch)       (the seat point turns about
    theta_j = −(pitch_axle_j − pitch)                              the axle centre, h_s below)

(x0_j: where the free seat sits at the installed deflection z0_j.) On axle j, with the
ground's fore-aft force F_j (+ forward, at the wheel radius R below the axle centre) and
the vehicle's deceleration a (d'Alembert force m·a forward on every mass):

    m_a·ẍ_axle  = F_j + m_a·a − n·Fx
    I_a·φ̈_axle = R·F_j + n·(−(My − My0) + h_s·(Fx − Fx0) + h_s·φ_rel·Fz)

(My, Fx as the FMU defines them: what the seat applies to the spring; the reference My0,
Fx0 of the installed state is held by the axle's installed attitude.) The body takes the
frame loads at the eyes: their vertical loads at the eyes' x (the wind-up couple reaches
the frame as a couple of eye loads), their fore-aft loads at the eye height. The ground
forces are F_j = −share_j·M·a with M the vehicle's total mass. Within a communication
step the FMUs' forces follow the state through their tangent K = ∂(Fz, Fx, −My)/∂(z, x,
θ), estimated once at the installed state from the Python model (central differences,
quasi-static), as the ride's ``stiffness`` output does for z alone.

At steady deceleration every axle balances: the brake (or drive) moment R·F_j against
the springs' moments and seat forces (``axle_balance``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from .cosim import CosimError, SpringFMU, _structured, static_deflection, write_run_csv
from .vehicles import Vehicle, half_truck

# Longitudinal geometry of the default truck (ASSUMPTIONS, laden 18 t two-axle truck):
CG_HEIGHT = 1.4          # m, body CG above the ground
WHEEL_RADIUS = 0.5       # m, loaded radius of a 315/80 R22.5 tyre
SEAT_HEIGHT = 0.15       # m, spring seat above the axle centre (axle beam and seat pad)
AXLE_PITCH_INERTIA = {"front": 60.0, "rear": 110.0}    # kg·m², axle housing about its centre
BRAKE_SHARE = {"front": 0.42, "rear": 0.58}            # of the braking force (≈ static loads)
DRIVE_SHARE = {"front": 0.0, "rear": 1.0}              # rear-wheel drive
RAMP_START_S, RAMP_S = 0.2, 0.5                        # the deceleration ramps in smoothly


@dataclass(frozen=True)
class AxleLayout:
    """One axle's fore-aft and pitch data (SI)."""
    pitch_inertia: float                 # kg·m²
    wheel_radius: float = WHEEL_RADIUS
    seat_height: float = SEAT_HEIGHT     # spring seat above the axle centre
    eye_front: float = 0.0               # m, front eye ahead of the seat point
    eye_rear: float = 0.0                # m, rear eye behind the seat point
    eye_height: float = 0.0              # m, eyes above the seat point when installed


@dataclass(frozen=True)
class LongitudinalTruck:
    """The ride model with the axles' wind-up and fore-aft DOFs (module doc)."""
    vehicle: Vehicle
    layouts: tuple
    cg_height: float = CG_HEIGHT

    @property
    def n(self) -> int:
        return self.vehicle.n_axles

    @property
    def n_dof(self) -> int:
        return 3 + 3 * self.n

    def mass_vector(self) -> np.ndarray:
        v = self.vehicle
        m = v.mass_vector()                   # [body, pitch, axles…, seat]
        axles = m[2:2 + self.n]
        return np.concatenate([m[:2], axles, axles, [lay.pitch_inertia for lay in self.layouts],
                               m[-1:]])

    def slices(self):
        n = self.n
        return slice(2, 2 + n), slice(2 + n, 2 + 2 * n), slice(2 + 2 * n, 2 + 3 * n)

    def spring_inputs(self, q, z0, x0) -> np.ndarray:
        """(n_axles, 3): each axle's spring z, x (m) and theta (rad, ISO) at state q."""
        iz, ix, ip = self.slices()
        v = self.vehicle
        rel = q[ip] - q[1]
        hs = np.array([lay.seat_height for lay in self.layouts])
        z = z0 + q[iz] - (q[0] + v.axle_x * q[1])
        x = x0 + q[ix] - hs * rel
        return np.column_stack([z, x, -rel])


def layout_of(design: str, pitch_inertia: float, z_installed: float) -> AxleLayout:
    """The spring's eye positions and height above its seat point (from the design's free
    shape, the eyes lowered by the installed deflection)."""
    from leafspring_fmu.design import load_design
    from leafspring_fmu.geometry import build_mesh
    d = load_design(design)
    mesh = build_mesh(d)
    seat_z = mesh.seat_point0[1]
    front, rear = mesh.X0[mesh.front_eye], mesh.X0[mesh.rear_eye]
    return AxleLayout(pitch_inertia, eye_front=float(front[0]), eye_rear=float(-rear[0]),
                      eye_height=float(0.5 * (front[1] + rear[1]) - seat_z - z_installed))


def spring_tangent(design: str, z0: float, x0: float) -> np.ndarray:
    """K = ∂(Fz, Fx, −My)/∂(z, x, theta) (N/m, N/m, N/rad; N, N, N·m per m and rad), (3, 3),
    of one spring at the installed state (z0, x0), quasi-static central differences of the
    Python model loaded as the FMU is."""
    from leafspring_fmu import LeafSpring
    spring = LeafSpring(design, seat_x_prescribed=True, quasi_static=True)
    spring.preload(z0, x=x0)
    base = spring.get_state()
    K = np.zeros((3, 3))
    steps = (1e-4, 2e-5, 1e-4)
    for j, h in enumerate(steps):
        sides = []
        for sign in (1.0, -1.0):
            spring.set_state(base)
            d = sign * h * np.eye(3)[j]
            spring.advance(1.0, z0 + d[0], x0 + d[1], theta_end=d[2])
            o = spring.outputs()
            sides.append(np.array([o["Fz"], o["Fx"], -o["My"]]))
        K[:, j] = (sides[0] - sides[1]) / (2 * h)
    return K


def free_seat_x(design: str, z0: float) -> float:
    """Where the free seat sits (m) when the spring is loaded from its free shape to z0."""
    from leafspring_fmu import LeafSpring
    spring = LeafSpring(design, quasi_static=True)
    spring.preload(z0)
    return spring.x


def deceleration(t, a_target: float) -> np.ndarray:
    """The prescribed deceleration (m/s², + = braking) at t (s): 0, then a smooth ramp to
    ``a_target`` over RAMP_S from RAMP_START_S, then held."""
    s = np.clip((np.asarray(t, float) - RAMP_START_S) / RAMP_S, 0.0, 1.0)
    return a_target * s * s * (3.0 - 2.0 * s)


@dataclass
class BrakeResult:
    """Histories of a braking or traction run: ``vehicle`` and ``springs[axle]`` structured
    arrays (SI, units in the field names of ``vehicle``; FMU names in the springs'), the
    model and the tangents used."""
    model: LongitudinalTruck
    mode: str
    a_target: float
    dt: float
    vehicle: np.ndarray
    springs: dict
    units: dict
    shares: dict
    wall_time_s: float = 0.0
    tangents: dict = field(default_factory=dict)

    def to_csv(self, directory, stem: str) -> list[Path]:
        """``{stem}_vehicle.csv`` and ``{stem}_spring_{axle}.csv``, units in the headers."""
        return write_run_csv(directory, stem, self.vehicle, self.springs, self.units)


def simulate_longitudinal(fmu_paths: dict, a_target: float, mode: str = "brake",
                          duration_s: float = 3.0, dt: float = 1e-3,
                          model: Optional[Vehicle] = None, progress: bool = False) -> BrakeResult:
    """The half truck braking (``mode="brake"``, ``a_target`` the deceleration, m/s²) or
    accelerating (``mode="drive"``, ``a_target`` the acceleration) on a flat road from
    its static equilibrium; ``fmu_paths``: axle name → FMU file."""
    from tqdm import tqdm
    if mode not in ("brake", "drive"):
        raise ValueError(f"mode = {mode!r}: allowed 'brake', 'drive'")
    if not (np.isfinite(a_target) and 0.0 < a_target <= 10.0):
        raise ValueError(f"a_target = {a_target!r} m/s²: allowed range (0, 10]")
    wall0 = time.perf_counter()
    veh = model or half_truck()
    names = [a.name for a in veh.axles]
    n_springs = np.array([a.springs for a in veh.axles], float)
    loads = veh.static_loads() / n_springs
    z0 = np.array([static_deflection(fmu_paths[nm], f)[0] for nm, f in zip(names, loads)])
    x0 = np.array([free_seat_x(a.spring_design, z) for a, z in zip(veh.axles, z0)])
    K = [spring_tangent(a.spring_design, z, x) for a, z, x in zip(veh.axles, z0, x0)]
    layouts = tuple(layout_of(a.spring_design, AXLE_PITCH_INERTIA.get(a.name, 80.0), z)
                    for a, z in zip(veh.axles, z0))
    truck = LongitudinalTruck(veh, layouts)
    shares = (BRAKE_SHARE if mode == "brake" else DRIVE_SHARE)
    share = np.array([shares.get(nm, 0.0) for nm in names])
    sign = 1.0 if mode == "brake" else -1.0             # a > 0: deceleration
    total = veh.total_mass()
    R = np.array([lay.wheel_radius for lay in layouts])
    hs = np.array([lay.seat_height for lay in layouts])
    Lf = np.array([lay.eye_front for lay in layouts])
    Lr = np.array([lay.eye_rear for lay in layouts])
    h_eye = np.array([lay.wheel_radius + lay.seat_height + lay.eye_height for lay in layouts])
    mass = truck.mass_vector()
    iz, ix, ip = truck.slices()
    g = veh.gravity
    arrays = veh._arrays
    k_t, c_t = arrays["k_t"], arrays["c_t"]
    static_tyre, weight = arrays["static_tyre"], arrays["weight"]
    seat = veh.seat
    n_steps = int(round(duration_s / dt))

    fmus = []
    try:
        for a, z, x in zip(veh.axles, z0, x0):
            f = SpringFMU(fmu_paths[a.name], f"{mode}_{a.name}", {"seat_x_prescribed": True})
            f.slave.setupExperiment(startTime=0.0)
            f.slave.enterInitializationMode()
            _set(f, {"z": z, "vz": 0.0, "x": x, "vx": 0.0, "theta": 0.0, "vtheta": 0.0})
            f.slave.exitInitializationMode()
            errors = [m for m in f.messages if m.startswith(("[ERROR]", "[FATAL]"))]
            if errors:
                raise CosimError(f"{f.path.name}: initialisation failed: {errors[-1]}")
            fmus.append(f)
        out_names = fmus[0].output_names
        col = {nm: out_names.index(nm) for nm in ("Fz", "Fx", "My", "front_eye.Fz", "rear_eye.Fz",
                                                  "front_eye.Fx", "rear_eye.Fx")}
        out = [f.outputs() for f in fmus]
        ref = [{k: o[c] for k, c in col.items()} for o in out]   # the installed state

        def forces(o_k, inp_k, inp):
            """Per axle (per spring): Fz, Fx, My and the eyes' loads, linearised from the
            FMU outputs o_k at inputs inp_k to inputs inp (n_axles, 3)."""
            res = []
            for j in range(len(fmus)):
                dF = K[j] @ (inp[j] - inp_k[j])
                o = {k: o_k[j][c] for k, c in col.items()}
                Fz, Fx, My = o["Fz"] + dF[0], o["Fx"] + dF[1], o["My"] - dF[2]
                split = 0.5 * dF[0]
                couple = dF[2] / (Lf[j] + Lr[j])     # the wind-up moment as eye loads
                res.append((Fz, Fx, My, o["front_eye.Fz"] + split - couple,
                            o["rear_eye.Fz"] + split + couple,
                            o["front_eye.Fx"] + o["rear_eye.Fx"] + dF[1]))
            return res

        def accelerations(t, q, v, res):
            a = sign * deceleration(t, a_target)      # > 0: the vehicle slows down
            F_ground = -sign * share * total * deceleration(t, a_target)
            damper = veh.damper_forces(v[iz] - (v[0] + veh.axle_x * v[1]))
            tyre = np.maximum(0.0, static_tyre + k_t * (0.0 - q[iz]) + c_t * (0.0 - v[iz]))
            floor = q[0] + seat.x * q[1]
            f_seat = seat.mass * g + seat.stiffness * (floor - q[-1]) + seat.damping * (
                v[0] + seat.x * v[1] - v[-1])
            f = np.zeros(truck.n_dof)
            moment = 0.0
            for j, (Fz, Fx, My, eF, eR, eX) in enumerate(res):
                n = n_springs[j]
                x_j = veh.axle_x[j]
                rel = q[ip][j] - q[1]
                f[0] += n * (eF + eR) + damper[j]
                couple = (eF * Lf[j] - eR * Lr[j]) - (ref[j]["front_eye.Fz"] * Lf[j]
                                                      - ref[j]["rear_eye.Fz"] * Lr[j])
                moment += (n * ((eF + eR) * x_j + couple) + damper[j] * x_j
                           - n * (eX - (ref[j]["front_eye.Fx"] + ref[j]["rear_eye.Fx"]))
                           * (h_eye[j] - truck.cg_height))
                f[iz][j] = tyre[j] - n * Fz - damper[j] - weight[j]
                f[ix][j] = F_ground[j] + mass[ix][j] * a - n * (Fx - ref[j]["Fx"])
                f[ip][j] = R[j] * F_ground[j] + n * (-(My - ref[j]["My"]) + hs[j] * (Fx - ref[j]["Fx"])
                                                     + hs[j] * rel * Fz)
            f[0] -= f_seat + veh.body_mass * g
            f[1] = moment - seat.x * f_seat - seat.height * seat.mass * a
            f[-1] = f_seat - seat.mass * g
            return f / mass, tyre, F_ground

        fields = (["time_s", "deceleration_m_s2"] + [f"{nm}_m" for nm in _dof_names(truck)]
                  + [f"tyre_{nm}_N" for nm in names] + [f"ground_fx_{nm}_N" for nm in names]
                  + [f"windup_{nm}_deg" for nm in names] + [f"balance_{nm}_Nm" for nm in names]
                  + [f"brake_moment_{nm}_Nm" for nm in names])
        rec_v = np.empty((n_steps + 1, len(fields)))
        rec_s = [np.empty((n_steps + 1, 4 + len(out_names))) for _ in fmus]
        q, v = np.zeros(truck.n_dof), np.zeros(truck.n_dof)
        inp = truck.spring_inputs(q, z0, x0)

        def record(k, q, v, out, inp):
            t = k * dt
            res = forces(out, inp, inp)
            _, tyre, Fg = accelerations(t, q, v, res)
            balance = []
            for j, o in enumerate(out):
                Fz, Fx, My = o[col["Fz"]], o[col["Fx"]], o[col["My"]]
                rel = q[ip][j] - q[1]
                balance.append(R[j] * Fg[j] + n_springs[j] * (-(My - ref[j]["My"])
                                                              + hs[j] * (Fx - ref[j]["Fx"])
                                                              + hs[j] * rel * Fz))
                rec_s[j][k, :4] = t, *inp[j]
                rec_s[j][k, 4:] = o
            rec_v[k] = np.concatenate([[t, sign * deceleration(t, a_target)], q, tyre, Fg,
                                       np.degrees(inp[:, 2]), balance, R * Fg])

        record(0, q, v, out, inp)
        bar = tqdm(total=n_steps, desc=f"{mode} {a_target:g} m/s²", unit="step", disable=not progress,
                   mininterval=0.5)
        for k in range(n_steps):
            t = k * dt
            inp_k = inp

            def rhs(tt, qq, vv):
                return vv, accelerations(tt, qq, vv, forces(out, inp_k, truck.spring_inputs(qq, z0, x0)))[0]

            k1q, k1v = rhs(t, q, v)
            k2q, k2v = rhs(t + 0.5 * dt, q + 0.5 * dt * k1q, v + 0.5 * dt * k1v)
            k3q, k3v = rhs(t + 0.5 * dt, q + 0.5 * dt * k2q, v + 0.5 * dt * k2v)
            k4q, k4v = rhs(t + dt, q + dt * k3q, v + dt * k3v)
            q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            inp = truck.spring_inputs(q, z0, x0)
            for j, f in enumerate(fmus):
                rate = (inp[j] - inp_k[j]) / dt
                _set(f, {"z": inp_k[j, 0], "vz": rate[0], "x": inp_k[j, 1], "vx": rate[1],
                         "theta": inp_k[j, 2], "vtheta": rate[2]})
                try:
                    f.slave.doStep(t, dt)
                except Exception as exc:
                    raise CosimError(f"{f.slave.instanceName}: step at t = {t:.4f} s failed: "
                                     f"{f.last_message()}") from exc
            out = [f.outputs() for f in fmus]
            record(k + 1, q, v, out, inp)
            bar.update()
        bar.close()
        units = dict(fmus[0].units, z="m", x="m", theta="rad")
        springs = {nm: _structured(a, ["time_s", "z", "x", "theta"] + out_names)
                   for nm, a in zip(names, rec_s)}
    finally:
        for f in fmus:
            f.close()
    return BrakeResult(truck, mode, a_target, dt, _structured(rec_v, fields), springs, units,
                       dict(zip(names, share)), time.perf_counter() - wall0,
                       dict(zip(names, K)))


def _set(fmu: SpringFMU, values: dict) -> None:
    vrs = [fmu.vars[name].valueReference for name in values]
    fmu.slave.setReal(vrs, [float(x) for x in values.values()])


def _dof_names(truck: LongitudinalTruck) -> list[str]:
    names = [a.name for a in truck.vehicle.axles]
    return (["body_z", "pitch_rad"] + [f"{n}_axle_z" for n in names] + [f"{n}_axle_x" for n in names]
            + [f"{n}_axle_pitch_rad" for n in names] + ["seat_z"])


def axle_balance(result: BrakeResult, window_s: float = 1.0) -> dict:
    """Per axle, averaged over the last ``window_s`` (whole tramp periods average out):
    the brake (drive) moment R·F_j and what the springs put on the axle (their moments
    and the seat forces' moments about the axle centre), N·m; and their sum relative to
    the brake moment."""
    v = result.vehicle
    last = v["time_s"] >= v["time_s"][-1] - window_s
    out = {}
    for name in result.springs:
        brake = float(np.mean(v[f"brake_moment_{name}_Nm"][last]))
        springs = float(np.mean(v[f"balance_{name}_Nm"][last])) - brake
        out[name] = dict(brake_moment_Nm=brake, spring_moment_Nm=springs,
                         closure=(brake + springs) / abs(brake) if brake else None)
    return out


TRAMP_BAND_HZ = 5.0      # the axles' wind-up modes lie above the body's bounce and pitch


def tramp(result: BrakeResult, name: str, window_s: float = 0.5) -> dict:
    """The wind-up oscillation of axle ``name`` (axle tramp in the pitch plane) in the
    ``window_s`` after the deceleration is reached: the wind-up angle less its 0.1 s
    moving mean (what is left above ~TRAMP_BAND_HZ), its frequency (Hz, the largest
    spectral peak above TRAMP_BAND_HZ) and peak-to-peak amplitude (deg)."""
    v = result.vehicle
    t = v["time_s"]
    sel = (t >= RAMP_START_S + RAMP_S) & (t <= RAMP_START_S + RAMP_S + window_s)
    w = v[f"windup_{name}_deg"][sel]
    n_avg = max(int(round(0.1 / result.dt)), 1)
    if len(w) < 4 * n_avg:
        return dict(frequency_Hz=float("nan"), peak_to_peak_deg=0.0)
    mean = np.convolve(w, np.ones(n_avg) / n_avg, mode="same")
    fast = (w - mean)[n_avg:-n_avg]
    spec = np.abs(np.fft.rfft(fast * np.hanning(len(fast))))
    freq = np.fft.rfftfreq(len(fast), result.dt)
    band = freq >= TRAMP_BAND_HZ
    k = int(np.argmax(np.where(band, spec, 0.0)))
    return dict(frequency_Hz=float(freq[k]), peak_to_peak_deg=float(np.ptp(fast)))
