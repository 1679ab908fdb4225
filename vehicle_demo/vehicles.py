"""Quarter- and half-truck ride models in the pitch plane (SI; z up, x forward).

Generalised coordinates ``q`` (displacements from static equilibrium):
``[z_body, pitch, z_axle_1 .. z_axle_n, z_seat]`` for the half truck (pitch in rad,
+ = nose up, so a body point x ahead of the CG rises by ``x * pitch``); the quarter
truck has no pitch coordinate. Suspension deflection of axle j (m, + = compression, the
FMU's ``z``) is ``d_j = d_j0 + z_axle_j - (z_body + x_j * pitch)``.

Per axle the leaf springs (``springs`` of them, left and right, in parallel) come from
the FMU; dampers are degressive and asymmetric; the tyres lose contact (force ≥ 0).

Spring mass, counted once: an axle's ``mass`` is the vehicle's data (axle, wheels and half
the springs), but the FMU's leaves outside the clamp (``leaf_mass`` per spring) move in
the FMU. The rigid axle is therefore ``mass − springs·leaf_mass``; the FMU computes the
leaves' inertia relative to the frame (its eyes are fixed), and their motion with the
frame is the body's: ``leaf_mass`` rides with the body in ``mass_vector`` (and the pitch
inertia, at the axle's x). The body takes the frame loads at the eyes, the axle the seat
force; the two differ by the leaves' relative inertia. Gravity stays as in the data (the
FMU has none): the leaves' weight is on the axle, so the static spring and tyre loads are
the data's.
The driver sits on a suspended seat on the cab floor ahead of the front axle
(cab-over); the cab is rigid on the frame.

Default parameters: a laden two-axle 18 t rigid truck (4x2, twin rear tyres). The issue
(#5) gives the targets (14 t sprung, ~60 t·m², 4.8 m, axles 0.8 t / 1.3 t, tyres
~0.9 MN/m each); the remaining values are ASSUMPTIONS in the ranges of Cebon,
"Handbook of Vehicle–Road Interaction" (1999) (truck suspensions and tyres)
and Gillespie, "Fundamentals of Vehicle Dynamics" (1992), ch. 5 (ride): damper ratios
ζ ≈ 0.1–0.2 with rebound/compression ≈ 3, seat suspension 1.2–1.6 Hz.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Optional

import numpy as np

GRAVITY = 9.80665          # m/s²

# Payload of the default truck (half_truck): its 14 t sprung mass is taken as
# 6 t of frame, cab and body plus NOMINAL_PAYLOAD_KG of load (ASSUMPTION: an 18 t rigid
# truck's kerb weight is about 8 t with the 2.1 t of axles). The payload is a uniform
# block of PAYLOAD_LENGTH_M whose centroid is PAYLOAD_BEHIND_FRONT_M behind the front
# axle (ASSUMPTION: a box body from behind the cab over the rear axle), so a quarter of
# it goes to the front axle.
NOMINAL_PAYLOAD_KG = 8000.0
PAYLOAD_BEHIND_FRONT_M = 3.6
PAYLOAD_LENGTH_M = 6.0


@dataclass(frozen=True)
class Tyre:
    """Point-contact tyres of one axle: radial stiffness and damping, summed (N/m, N·s/m).
    The load never pulls: the tyres lift off (see :meth:`Vehicle.accelerations`)."""
    stiffness: float
    damping: float


@dataclass(frozen=True)
class Damper:
    """Degressive, asymmetric dampers of one axle, summed (N·s/m, m/s).

    Below ``knee`` the force is c·v (c = ``compression`` for v > 0, ``rebound`` for
    v < 0); above the knee the slope falls to ``high_speed_ratio``·c.
    """
    compression: float
    rebound: float
    knee: float = 0.15
    high_speed_ratio: float = 0.35

    def force(self, v) -> np.ndarray:
        """Force (N, + pushes the body up) at deflection rate ``v`` (m/s, + = compression)."""
        v = np.asarray(v, float)
        c = np.where(v > 0, self.compression, self.rebound)
        a = np.abs(v)
        mag = np.where(a <= self.knee, c * a, c * (self.knee + self.high_speed_ratio * (a - self.knee)))
        return np.sign(v) * mag

    @property
    def linear(self) -> float:
        """Low-speed damping (N·s/m) of the linearised model: mean of both directions."""
        return 0.5 * (self.compression + self.rebound)


@dataclass(frozen=True)
class Axle:
    name: str
    x: float                # m, axle position ahead of the body CG (rear: negative)
    mass: float             # kg, unsprung (axle, wheels, half the springs)
    tyre: Tyre
    damper: Damper
    spring_design: str      # leaf-spring design of this axle (name or TOML path)
    springs: int = 2        # leaf springs in parallel (left + right)
    leaf_mass: float = 0.0  # kg per spring: the leaves outside the clamp, which the FMU moves

    @property
    def rigid_mass(self) -> float:
        """The axle's rigid mass (kg): ``mass`` less the leaves the FMUs carry."""
        return self.mass - self.springs * self.leaf_mass


@dataclass(frozen=True)
class Seat:
    """Suspended driver seat: driver + seat top on a spring and damper on the cab floor."""
    mass: float = 90.0          # kg: ~70 % of a 75 kg driver + 35 kg seat top (assumption)
    stiffness: float = 7.0e3    # N/m: f = 1.40 Hz with 90 kg (air seat, assumption)
    damping: float = 0.8e3      # N·s/m: ζ ≈ 0.5 (assumption)
    x: float = 3.05             # m ahead of the body CG: cab-over, 0.3 m ahead of the front axle
    height: float = 1.2         # m above the body CG: lever of pitch into fore-aft floor motion


@dataclass(frozen=True)
class Vehicle:
    """A truck ride model: rigid body (+ pitch), axles, seat. Quarter truck: one axle, no pitch."""
    name: str
    body_mass: float                    # kg
    pitch_inertia: Optional[float]      # kg·m² about the CG; None: no pitch DOF
    axles: tuple[Axle, ...]
    seat: Seat
    gravity: float = GRAVITY

    def __post_init__(self):
        problems = []
        if not self.body_mass > 0:
            problems.append(f"body_mass = {self.body_mass!r} kg: must be > 0")
        if self.pitch_inertia is not None and not self.pitch_inertia > 0:
            problems.append(f"pitch_inertia = {self.pitch_inertia!r} kg·m²: must be > 0 or None")
        if self.pitch_inertia is None and len(self.axles) != 1:
            problems.append(f"a model without pitch needs exactly 1 axle, got {len(self.axles)}")
        if self.pitch_inertia is not None and len(self.axles) < 2:
            problems.append(f"a pitch-plane model needs >= 2 axles, got {len(self.axles)}")
        for ax in self.axles:
            for what, value in (("mass", ax.mass), ("tyre.stiffness", ax.tyre.stiffness),
                                ("springs", ax.springs), ("rigid_mass", ax.rigid_mass)):
                if not value > 0:
                    problems.append(f"axle {ax.name}: {what} = {value!r}: must be > 0")
        if problems:
            raise ValueError("; ".join(problems))

    # ----------------------------------------------------------- layout of q
    @property
    def has_pitch(self) -> bool:
        return self.pitch_inertia is not None

    @property
    def n_axles(self) -> int:
        return len(self.axles)

    @property
    def n_dof(self) -> int:
        return 2 + self.n_axles + int(self.has_pitch)

    @property
    def dof_names(self) -> list[str]:
        return (["body_z"] + (["pitch"] if self.has_pitch else [])
                + [f"{a.name}_axle_z" for a in self.axles] + ["seat_z"])

    @property
    def _axle_slice(self) -> slice:
        i0 = 1 + int(self.has_pitch)
        return slice(i0, i0 + self.n_axles)

    @property
    def axle_x(self) -> np.ndarray:
        return np.array([a.x for a in self.axles])                  # (n_axles,)

    @property
    def axle_offsets(self) -> np.ndarray:
        """Distance (m) of each axle behind the first axle: the road delay lengths."""
        return self.axle_x[0] - self.axle_x

    @property
    def leaf_masses(self) -> np.ndarray:
        """The FMU leaves' mass of each axle, all its springs (kg), (n_axles,)."""
        return np.array([a.springs * a.leaf_mass for a in self.axles])

    def mass_vector(self) -> np.ndarray:
        """Diagonal of the mass matrix (kg, kg·m²), shape (n_dof,): the body with the
        FMU leaves' mass (their motion with the frame), the rigid axles, the seat."""
        leaves = self.leaf_masses
        pitch = [self.pitch_inertia + float(np.dot(leaves, self.axle_x ** 2))] if self.has_pitch else []
        return np.array([self.body_mass + leaves.sum()] + pitch
                        + [a.rigid_mass for a in self.axles] + [self.seat.mass])

    def total_mass(self) -> float:
        """Everything that moves (kg): the translational entries of ``mass_vector`` and the
        FMU leaves (in the body's entry): equal to the data, body + axles + seat."""
        m = self.mass_vector()
        return float(m[0] + m[self._axle_slice].sum() + m[-1])

    # ----------------------------------------------------------- kinematics
    def _body_point(self, q, x):
        """Vertical displacement (m) of body points at ``x`` (m ahead of the CG)."""
        return q[0] + (q[1] * x if self.has_pitch else 0.0)

    def deflection(self, q) -> np.ndarray:
        """Suspension deflection change from static (m, + = compression), shape (n_axles,)."""
        return q[self._axle_slice] - self._body_point(q, self.axle_x)

    def floor_motion(self, q):
        """Cab floor vertical displacement under the seat (m)."""
        return self._body_point(q, self.seat.x)

    # ----------------------------------------------------------- statics
    def static_loads(self) -> np.ndarray:
        """Static suspension forces per axle (N, all springs of the axle), shape (n_axles,)."""
        g = self.gravity
        if not self.has_pitch:
            return np.array([(self.body_mass + self.seat.mass) * g])
        x = self.axle_x
        # force and moment balance about the CG; statically determinate for 2 axles
        if self.n_axles != 2:
            raise ValueError(f"static loads are defined for 2 axles, got {self.n_axles}")
        w = (self.body_mass + self.seat.mass) * g
        m_seat = self.seat.mass * g * self.seat.x
        f1 = (m_seat - w * x[1]) / (x[0] - x[1])
        return np.array([f1, w - f1])

    def static_tyre_loads(self) -> np.ndarray:
        """Static tyre loads per axle (N), shape (n_axles,)."""
        return self.static_loads() + np.array([a.mass for a in self.axles]) * self.gravity

    # ----------------------------------------------------------- dynamics
    @cached_property
    def _arrays(self) -> dict:
        """Per-axle parameters as arrays (n_axles,), for the vectorised equations."""
        ax = self.axles
        return dict(
            x=self.axle_x, weight=np.array([a.mass for a in ax]) * self.gravity,
            mass_vector=self.mass_vector(),
            k_t=np.array([a.tyre.stiffness for a in ax]), c_t=np.array([a.tyre.damping for a in ax]),
            static_tyre=self.static_tyre_loads())

    def damper_forces(self, rate) -> np.ndarray:
        """Damper force of each axle (N) at deflection rates ``rate`` (m/s, (n_axles,))."""
        return np.array([float(a.damper.force(r)) for a, r in zip(self.axles, rate)])

    def accelerations(self, q, v, spring_force, zr, vr, frame_force=None):
        """Generalised accelerations and the contact forces.

        ``q``, ``v``: (n_dof,) state; ``spring_force``: (n_axles,) total leaf-spring force
        of each axle at the seats (N, + carries load); ``frame_force``: (n_axles,) the
        springs' loads on the frame at the eyes (N, + up; None: ``spring_force``, massless
        springs); ``zr``, ``vr``: (n_axles,) road elevation and rate under each axle (m,
        m/s). Returns ``(acc (n_dof,), tyre (n_axles,), damper (n_axles,))`` in SI.
        """
        g, p, ax = self.gravity, self._arrays, self._axle_slice
        damper = self.damper_forces(v[ax] - self._body_point(v, p["x"]))
        on_axle = spring_force + damper                                # on axle (down)
        susp = (spring_force if frame_force is None else frame_force) + damper   # on body (up)
        # tyre: static load + radial compression change, no tension (lift-off)
        tyre = np.maximum(0.0, p["static_tyre"] + p["k_t"] * (zr - q[ax]) + p["c_t"] * (vr - v[ax]))
        seat = self.seat
        f_seat = (seat.mass * g + seat.stiffness * (self.floor_motion(q) - q[-1])
                  + seat.damping * (self.floor_motion(v) - v[-1]))     # on seat (up)
        f = np.empty(self.n_dof)
        f[0] = susp.sum() - f_seat - self.body_mass * g
        if self.has_pitch:
            f[1] = np.dot(p["x"], susp) - seat.x * f_seat
        f[ax] = tyre - on_axle - p["weight"]
        f[-1] = f_seat - seat.mass * g
        return f / p["mass_vector"], tyre, damper

    # ----------------------------------------------------------- linearised model
    def linear_matrices(self, spring_rate) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Mass, damping and stiffness matrices (n_dof, n_dof) about static equilibrium.

        ``spring_rate``: (n_axles,) total leaf-spring rate of each axle (N/m); tyres in
        contact; dampers at their low-speed mean rate.
        """
        n, ax = self.n_dof, self._axle_slice
        k_s = np.asarray(spring_rate, float)
        c_s = np.array([a.damper.linear for a in self.axles])
        # suspension j acts on (body point x_j, axle j): deflection = B_j · q
        b = np.zeros((self.n_axles, n))
        b[:, 0] = -1.0
        if self.has_pitch:
            b[:, 1] = -self.axle_x
        b[np.arange(self.n_axles), np.arange(n)[ax]] = 1.0
        seat_b = np.zeros(n)                                  # floor - seat
        seat_b[0] = 1.0
        if self.has_pitch:
            seat_b[1] = self.seat.x
        seat_b[-1] = -1.0
        k = b.T @ np.diag(k_s) @ b + self.seat.stiffness * np.outer(seat_b, seat_b)
        c = b.T @ np.diag(c_s) @ b + self.seat.damping * np.outer(seat_b, seat_b)
        idx = np.arange(n)[ax]
        k[idx, idx] += [a.tyre.stiffness for a in self.axles]
        c[idx, idx] += [a.tyre.damping for a in self.axles]
        return np.diag(self.mass_vector()), c, k

    def modes(self, spring_rate, damped: bool = True) -> list[dict]:
        """Modes of the linearised model, sorted by frequency.

        Each: ``name`` (dominant DOF by kinetic energy), ``f_Hz`` (undamped natural
        frequency |λ|/2π), ``zeta`` (damping ratio, 0 if ``damped`` is False), ``shape``
        ((n_dof,) real part, largest entry 1).
        """
        m, c, k = self.linear_matrices(spring_rate)
        n = self.n_dof
        if not damped:
            c = np.zeros_like(c)
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
        lam, vec = np.linalg.eig(a)
        keep = lam.imag > 1e-9                 # one of each conjugate pair (underdamped)
        out = []
        for lam_i, v_i in zip(lam[keep], vec[:n, keep].T):
            energy = np.diag(m) * np.abs(v_i) ** 2
            shape = v_i / v_i[np.argmax(np.abs(v_i))]
            out.append(dict(name=self.dof_names[int(np.argmax(energy))], f_Hz=abs(lam_i) / (2 * np.pi),
                            zeta=-lam_i.real / abs(lam_i), shape=shape.real))
        return sorted(out, key=lambda d: d["f_Hz"])


# --------------------------------------------------------------------- defaults

FRONT_SPRING = "taper-4leaf"     # built-in: 29.2 kN at 50 mm (the source paper's point)
REAR_SPRING = "taper-rear"       # built-in heavier taper spring (this project)
WHEELBASE = 4.8                  # m, issue #5
SPRUNG_MASS = 14000.0            # kg, issue #5 (frame, cab, body and payload, seat excluded)
PITCH_INERTIA = 60000.0          # kg·m², issue #5
TYRE_RATE = 0.9e6                # N/m per tyre: 315/80 R22.5 at rated load, issue #5; Cebon (1999)
TYRE_DAMPING = 0.5e3             # N·s/m per tyre (small; radial truck tyre, assumption)
# CG position: chosen so that each front spring carries the paper's 29.2 kN at static
# equilibrium with the seat on board (axle loads 6.76 t front, 9.43 t rear, incl. unsprung).
CG_TO_FRONT = 2.788              # m


def fmu_leaf_mass(design: str) -> float:
    """Mass (kg) of the leaves outside the clamp of one spring of ``design``: what its FMU
    moves (``LeafSpring.mass``, from the mesh without compiling the model)."""
    from leafspring_fmu.design import load_design
    from leafspring_fmu.geometry import build_mesh
    return float(build_mesh(load_design(design)).mass_node.sum())


def front_axle(spring: str = FRONT_SPRING) -> Axle:
    """Front beam axle: 0.8 t with half its springs, two single tyres, two dampers (issue
    #5; assumption)."""
    return Axle("front", CG_TO_FRONT, 800.0, Tyre(2 * TYRE_RATE, 2 * TYRE_DAMPING),
                Damper(compression=15e3, rebound=45e3), spring, leaf_mass=fmu_leaf_mass(spring))


def rear_axle(spring: str = REAR_SPRING) -> Axle:
    """Rear drive axle: 1.3 t with half its springs, twin tyres (4), two dampers (issue #5;
    assumption)."""
    return Axle("rear", CG_TO_FRONT - WHEELBASE, 1300.0, Tyre(4 * TYRE_RATE, 4 * TYRE_DAMPING),
                Damper(compression=25e3, rebound=75e3), spring, leaf_mass=fmu_leaf_mass(spring))


def half_truck(front_spring: str = FRONT_SPRING, rear_spring: str = REAR_SPRING,
               seat: Seat = Seat()) -> Vehicle:
    """The default laden two-axle truck in the pitch plane."""
    return Vehicle("half truck", SPRUNG_MASS, PITCH_INERTIA,
                   (front_axle(front_spring), rear_axle(rear_spring)), seat)


def payload_truck(payload_kg: float = NOMINAL_PAYLOAD_KG, front_design: str = FRONT_SPRING,
                  rear_design: str = REAR_SPRING) -> Vehicle:
    """The default half truck carrying ``payload_kg`` instead of the nominal payload.

    The payload difference dm sits at x_p (m ahead of the default CG); the body's CG
    moves forward by s = dm x_p / (m + dm), every body position (axles, seat) is
    measured from the new CG, and the pitch inertia about it is
    I + m s² + dm ((x_p - s)² + L²/12) (parallel axes; the block's own inertia L²/12).
    At the nominal payload the default truck itself is returned.
    """
    truck = half_truck(front_design, rear_design)
    dm = float(payload_kg) - NOMINAL_PAYLOAD_KG
    if dm == 0.0:
        return truck
    m, x_p = truck.body_mass, truck.axles[0].x - PAYLOAD_BEHIND_FRONT_M
    s = dm * x_p / (m + dm)
    inertia = (truck.pitch_inertia + m * s * s
               + dm * ((x_p - s) ** 2 + PAYLOAD_LENGTH_M ** 2 / 12.0))
    return replace(truck, body_mass=m + dm, pitch_inertia=inertia,
                   axles=tuple(replace(a, x=a.x - s) for a in truck.axles),
                   seat=replace(truck.seat, x=truck.seat.x - s))


def quarter_truck(spring: str = FRONT_SPRING, seat: Seat = Seat()) -> Vehicle:
    """The front corner pair of the default truck: the sprung mass the front axle carries."""
    full = half_truck(front_spring=spring)
    body = full.static_loads()[0] / GRAVITY - seat.mass
    return Vehicle("quarter truck", body, None, (replace(front_axle(spring), x=0.0),),
                   replace(seat, x=0.0))
