"""Spring designs: frozen dataclasses in SI, loaded from TOML files in mm/N and validated.

A design file uses mm, N, MPa, GPa with the unit in every key (docs/specification.md §3). Loading
collects every problem and raises one :class:`DesignError` that names each bad field,
its value and the allowed range. Everything past this module is SI (m, N, Pa, kg, s).
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Optional

from .errors import DesignError
from .geometry import free_shape_problems
from .limits import (CONTACT_EXPONENT_RANGE, FRICTION_PARAMETERS, MU_RANGE, WINDUP_LIMIT_DEG,
                     friction_order_problems)

DESIGNS_DIR = Path(__file__).with_name("designs")
MM = 1e-3
TAPERS = ("parabolic", "linear", "none")
FRICTION_MODELS = ("elastic-slip", "velocity-regularised")
REAR_MOUNTS = ("slider", "shackle")
CLAMPS = ("rigid", "u_bolt")
U_BOLT_KEYS = ("u_bolt_preload_N", "u_bolt_stiffness_N_per_mm", "clamp_plate_mass_kg")
FIBRES = ("top", "bottom")


@dataclass(frozen=True)
class Material:
    """Linear-elastic steel and its fatigue data (Pa, kg/m³)."""
    youngs_modulus: float = 200e9
    poisson_ratio: float = 0.3
    density: float = 7850.0
    tensile_strength: float = 1600e6
    fatigue_strength_coefficient: float = 2000e6   # Basquin sigma'_f
    fatigue_strength_exponent: float = -0.09       # Basquin b
    damping_ratio: float = 0.02                    # structural, stiffness proportional
    damping_frequency: float = 100.0               # Hz where the leaves have damping_ratio

    @property
    def stiffness_damping(self) -> float:
        """β_d (s) of the stiffness-proportional damping: ζ(f) = damping_ratio·f/f_ref."""
        import math
        return 2.0 * self.damping_ratio / (2.0 * math.pi * self.damping_frequency)

    @property
    def shear_modulus(self) -> float:
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))


@dataclass(frozen=True)
class Leaf:
    """One leaf, lengths measured horizontally from the spring centre (m)."""
    front_length: float
    rear_length: float
    thickness_centre: float
    thickness_end: float
    taper: str = "none"
    taper_start: float = 0.0
    taper_end: float = 0.0
    eyes: bool = False

    def length(self, side: int) -> float:
        """Centre-to-end length of the front (side=+1) or rear (side=-1) half (m)."""
        return self.front_length if side > 0 else self.rear_length

    def thickness(self, d):
        """Thickness (m) at horizontal distance ``d`` (m, array) from the centre."""
        import numpy as np
        d = np.abs(np.asarray(d, dtype=float))
        t0, t1 = self.thickness_centre, self.thickness_end
        if self.taper == "none" or t1 == t0:
            return np.full_like(d, t0)
        a, b = self.taper_start, self.taper_end
        s = np.clip((d - a) / (b - a), 0.0, 1.0)
        if self.taper == "linear":
            return t0 + (t1 - t0) * s
        # parabolic: t^2 falls linearly with distance, t = t1 at d = b
        return np.sqrt(t0**2 + (t1**2 - t0**2) * s)


@dataclass(frozen=True)
class Geometry:
    width: float = 0.09
    clamp_length: float = 0.15
    camber: float = 0.0      # eye centres above the main leaf's neutral line at the centre
    seat: str = "below"


@dataclass(frozen=True)
class Bushing:
    """A rubber bushing in an eye (SI); ``radial`` None: a rigid pin."""
    radial: Optional[float] = None   # N/m, the same in x and z
    torsional: float = 0.0           # N·m/rad about the pin
    damping: float = 0.0             # N·s/m radial (and the torsional rate's β-equivalent: none)

    @property
    def rigid(self) -> bool:
        return self.radial is None and self.torsional == 0.0


@dataclass(frozen=True)
class Mounting:
    front: str = "pin"
    rear: str = "slider"
    shackle_length: float = 0.12
    front_bushing: Bushing = field(default_factory=Bushing)
    rear_bushing: Bushing = field(default_factory=Bushing)
    pin_radius: float = 0.0          # m, shackle link pins (friction torque μ·|F|·r)
    clamp: str = "rigid"             # "rigid": leaves tied to the seat at the clamp edges;
                                     # "u_bolt": leaves through the clamp, pressed by the U-bolts
    u_bolt_preload: float = 0.0      # N, total tension of the U-bolts in the unloaded spring
    u_bolt_stiffness: float = 5e8    # N/m, total axial stiffness of the U-bolt legs
    clamp_plate_mass: float = 2.0    # kg, the top plate (it moves with the clamped stack)


@dataclass(frozen=True)
class Contact:
    """Normal law F = k·g^e (g in m, F in N, k in N/m^e) + linear first-touch term + damping."""
    stiffness: float = 1e11          # N/m^e (1.0e5 N/mm^2 for e = 2)
    exponent: float = 2.0
    linear_stiffness: float = 1e6    # N/m, active from first touch
    damping: float = 1e4             # N·s/m
    damping_ramp: float = 1e-4       # m of penetration over which damping is ramped in

    @staticmethod
    def stiffness_from_mm(k_N_per_mm: float, exponent: float) -> float:
        """Convert k of F[N] = k·g[mm]^e to SI: F[N] = k_SI·g[m]^e."""
        return k_N_per_mm * 1000.0 ** exponent


@dataclass(frozen=True)
class Friction:
    model: str = "elastic-slip"
    interleaf_static: float = 0.25
    interleaf_dynamic: float = 0.15
    shackle_static: float = 0.4
    shackle_dynamic: float = 0.3
    stick_stiffness: float = 2e8          # N/m, elastic-slip tangential stiffness
    stiction_velocity: float = 1e-4       # m/s, velocity-regularised law
    transition_velocity: float = 1e-3     # m/s, velocity-regularised law


@dataclass(frozen=True)
class Gauge:
    """A strain gauge: bending-fibre stress of ``leaf`` (1 = main) at x (m)."""
    leaf: int
    x: float
    fibre: str = "bottom"


@dataclass(frozen=True)
class Design:
    name: str
    leaves: tuple[Leaf, ...]
    description: str = ""
    material: Material = field(default_factory=Material)
    geometry: Geometry = field(default_factory=Geometry)
    mounting: Mounting = field(default_factory=Mounting)
    contact: Contact = field(default_factory=Contact)
    friction: Friction = field(default_factory=Friction)
    elements_per_half_leaf: int = 12
    elements_per_half_clamp: int = 4  # elements over 0 <= |x| <= c/2 (U-bolt clamp only)
    jounce_limit: float = 0.2        # m, largest compression the spring accepts
    rebound_limit: float = 0.1       # m, largest extension below the free shape
    windup_limit: float = math.radians(WINDUP_LIMIT_DEG)   # rad, largest seat rotation |θ|
    gauges: tuple[Gauge, ...] = ()
    source: Optional[str] = None

    def with_friction(self, **kwargs) -> "Design":
        return replace(self, friction=replace(self.friction, **kwargs))

    def with_mesh(self, elements_per_half_leaf: int) -> "Design":
        return replace(self, elements_per_half_leaf=int(elements_per_half_leaf))


# --------------------------------------------------------------------------- loading

class _Reader:
    """Reads typed, range-checked values from a TOML table, collecting problems."""

    def __init__(self, problems: list[str]):
        self.problems = problems

    def number(self, table: dict, path: str, key: str, default, lo=None, hi=None,
               lo_open=False, integer=False):
        name = f"{path}.{key}" if path else key
        if key not in table:
            if default is None:
                self.problems.append(f"{name}: missing (required)")
                return float("nan")
            return default
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.problems.append(f"{name} = {value!r}: must be a number")
            return float("nan")
        if integer and int(value) != value:
            self.problems.append(f"{name} = {value!r}: must be an integer")
        bad_lo = lo is not None and (value <= lo if lo_open else value < lo)
        bad_hi = hi is not None and value > hi
        if bad_lo or bad_hi or value != value:
            lo_s = "-inf" if lo is None else f"{lo:g}"
            hi_s = "inf" if hi is None else f"{hi:g}"
            br = "(" if lo_open else "["
            self.problems.append(f"{name} = {value!r}: allowed range {br}{lo_s}, {hi_s}]")
        return int(value) if integer else float(value)

    def choice(self, table: dict, path: str, key: str, default, choices):
        name = f"{path}.{key}" if path else key
        value = table.get(key, default)
        if value not in choices:
            self.problems.append(f"{name} = {value!r}: allowed values {', '.join(map(repr, choices))}")
        return value

    def boolean(self, table: dict, path: str, key: str, default: bool):
        value = table.get(key, default)
        if not isinstance(value, bool):
            self.problems.append(f"{path}.{key} = {value!r}: must be true or false")
            return default
        return value

    def unknown(self, table: dict, path: str, known: set):
        for key in table:
            if key not in known:
                self.problems.append(f"{path + '.' if path else ''}{key}: unknown key "
                                     f"(allowed: {', '.join(sorted(known))})")


BUSHING_KEYS = ("bushing_radial_N_per_mm", "bushing_torsional_N_m_per_deg", "bushing_damping_N_s_per_mm")


def _bushing(r: "_Reader", mt: dict, side: str) -> Bushing:
    """The eye bushing of ``side`` ("front_" or "rear_"): its own keys, else the ones of
    both eyes (no prefix); no radial rate: a rigid pin."""
    def value(key, lo_open):
        name = side + key if side + key in mt else key
        if name not in mt:
            return None
        return r.number(mt, "mounting", name, None, 0.0, 1e9, lo_open=lo_open)
    radial = value("bushing_radial_N_per_mm", True)
    torsional = value("bushing_torsional_N_m_per_deg", True)
    damping = value("bushing_damping_N_s_per_mm", False)
    return Bushing(radial=None if radial is None else radial * 1e3,
                   torsional=0.0 if torsional is None else math.degrees(torsional),
                   damping=0.0 if damping is None else damping * 1e3)


def _clamp(r: "_Reader", mt: dict, geometry: Geometry) -> dict:
    """The clamp fields of ``Mounting``: ``clamp`` and, for "u_bolt" (which needs a clamp
    length > 0 and the preload), the U-bolt keys; those keys with "rigid" are refused."""
    clamp = r.choice(mt, "mounting", "clamp", "rigid", CLAMPS)
    if clamp != "u_bolt":
        for key in U_BOLT_KEYS:
            if key in mt:
                r.problems.append(f"mounting.{key} = {mt[key]!r}: only with clamp = 'u_bolt' "
                                  f"(clamp = {clamp!r})")
        return dict(clamp=clamp)
    if geometry.clamp_length <= 0.0:
        r.problems.append(f"mounting.clamp = 'u_bolt': needs geometry.clamp_length_mm > 0 "
                          f"(got {geometry.clamp_length / MM:g})")
    return dict(
        clamp=clamp,
        u_bolt_preload=r.number(mt, "mounting", "u_bolt_preload_N", None, 0.0, 5e6, lo_open=True),
        u_bolt_stiffness=r.number(mt, "mounting", "u_bolt_stiffness_N_per_mm", 5e5, 0.0, 1e9) * 1e3,
        clamp_plate_mass=r.number(mt, "mounting", "clamp_plate_mass_kg", 2.0, 0.0, 1000.0,
                                  lo_open=True))


def _table(doc: dict, key: str, problems: list[str]) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        problems.append(f"[{key}] must be a table, got {value!r}")
        return {}
    return value


def design_from_dict(doc: dict, source: Optional[str] = None) -> Design:
    """Build and validate a :class:`Design` from a parsed TOML document (mm/N units)."""
    p: list[str] = []
    r = _Reader(p)
    r.unknown(doc, "", {"name", "description", "material", "geometry", "leaf", "mounting",
                        "contact", "friction", "mesh", "travel", "gauge"})
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        p.append(f"name = {name!r}: must be a non-empty string")
        name = "unnamed"

    m = _table(doc, "material", p)
    r.unknown(m, "material", {"youngs_modulus_GPa", "poisson_ratio", "density_kg_m3",
                              "tensile_strength_MPa", "fatigue_strength_coefficient_MPa",
                              "fatigue_strength_exponent", "damping_ratio", "damping_frequency_Hz"})
    material = Material(
        youngs_modulus=r.number(m, "material", "youngs_modulus_GPa", 200.0, 1.0, 1000.0) * 1e9,
        poisson_ratio=r.number(m, "material", "poisson_ratio", 0.3, 0.0, 0.5),
        density=r.number(m, "material", "density_kg_m3", 7850.0, 0.0, 30000.0, lo_open=True),
        tensile_strength=r.number(m, "material", "tensile_strength_MPa", 1600.0, 0.0, 5000.0, lo_open=True) * 1e6,
        fatigue_strength_coefficient=r.number(m, "material", "fatigue_strength_coefficient_MPa", 2000.0, 0.0, 10000.0, lo_open=True) * 1e6,
        fatigue_strength_exponent=r.number(m, "material", "fatigue_strength_exponent", -0.09, -0.5, 0.0, lo_open=False),
        damping_ratio=r.number(m, "material", "damping_ratio", 0.02, 0.0, 1.0),
        damping_frequency=r.number(m, "material", "damping_frequency_Hz", 100.0, 0.0, 1e5, lo_open=True),
    )
    if material.fatigue_strength_exponent >= 0:
        p.append(f"material.fatigue_strength_exponent = {material.fatigue_strength_exponent!r}: allowed range [-0.5, 0)")

    g = _table(doc, "geometry", p)
    r.unknown(g, "geometry", {"width_mm", "clamp_length_mm", "camber_mm", "seat"})
    geometry = Geometry(
        width=r.number(g, "geometry", "width_mm", 90.0, 0.0, 500.0, lo_open=True) * MM,
        clamp_length=r.number(g, "geometry", "clamp_length_mm", 150.0, 0.0, 1000.0) * MM,
        camber=r.number(g, "geometry", "camber_mm", 0.0, -300.0, 400.0) * MM,
        seat=r.choice(g, "geometry", "seat", "below", ("below",)),
    )

    raw_leaves = doc.get("leaf", [])
    if not isinstance(raw_leaves, list) or not raw_leaves:
        p.append("leaf: at least one [[leaf]] table is required")
        raw_leaves = []
    leaves = []
    for i, lt in enumerate(raw_leaves, start=1):
        path = f"leaf[{i}]"
        if not isinstance(lt, dict):
            p.append(f"{path} must be a table")
            continue
        r.unknown(lt, path, {"front_length_mm", "rear_length_mm", "thickness_centre_mm",
                             "thickness_end_mm", "taper", "taper_start_mm", "taper_end_mm", "eyes"})
        front = r.number(lt, path, "front_length_mm", None, 0.0, 5000.0, lo_open=True)
        rear = r.number(lt, path, "rear_length_mm", front if front == front else None, 0.0, 5000.0, lo_open=True)
        tc = r.number(lt, path, "thickness_centre_mm", None, 0.0, 200.0, lo_open=True)
        te = r.number(lt, path, "thickness_end_mm", tc if tc == tc else None, 0.0, 200.0, lo_open=True)
        taper = r.choice(lt, path, "taper", "none", TAPERS)
        half_clamp = geometry.clamp_length / MM / 2
        shortest = min(front, rear) if front == front and rear == rear else float("inf")
        if taper != "none":
            ts = r.number(lt, path, "taper_start_mm", half_clamp, 0.0, shortest)
            tend = r.number(lt, path, "taper_end_mm", shortest, 0.0, shortest)
            if ts == ts and tend == tend and tend <= ts:
                p.append(f"{path}.taper_end_mm = {tend!r}: must exceed taper_start_mm = {ts!r}")
            if ts == ts and ts < half_clamp:
                p.append(f"{path}.taper_start_mm = {ts!r}: allowed range [{half_clamp:g} (half clamp), {shortest:g}]")
            if te == te and tc == tc and te > tc:
                p.append(f"{path}.thickness_end_mm = {te!r}: allowed range (0, {tc:g}] (a taper thins the leaf)")
        else:
            ts, tend = half_clamp, shortest
            if te == te and tc == tc and te != tc:
                p.append(f"{path}.thickness_end_mm = {te!r}: must equal thickness_centre_mm = {tc!r} for taper = 'none'")
        eyes = r.boolean(lt, path, "eyes", i == 1 and len(raw_leaves) > 1)
        if half_clamp >= shortest:
            p.append(f"{path}: lengths {front!r}/{rear!r} mm must exceed half the clamp length {half_clamp:g} mm")
        leaves.append(Leaf(front * MM, rear * MM, tc * MM, te * MM, taper, ts * MM, tend * MM, eyes))
    for i in range(1, len(leaves)):
        for side, key in ((1, "front_length_mm"), (-1, "rear_length_mm")):
            if leaves[i].length(side) > leaves[i - 1].length(side) + 1e-12:
                p.append(f"leaf[{i + 1}].{key} = {leaves[i].length(side) / MM:g}: allowed range "
                         f"(0, {leaves[i - 1].length(side) / MM:g}] (not longer than the leaf above)")

    mt = _table(doc, "mounting", p)
    r.unknown(mt, "mounting", {"front", "rear", "shackle_length_mm", "pin_radius_mm", "clamp",
                               *U_BOLT_KEYS, *(f"{side}{key}" for side in ("", "front_", "rear_")
                                               for key in BUSHING_KEYS)})
    mounting = Mounting(
        front=r.choice(mt, "mounting", "front", "pin", ("pin",)),
        rear=r.choice(mt, "mounting", "rear", "slider", REAR_MOUNTS),
        shackle_length=r.number(mt, "mounting", "shackle_length_mm", 120.0, 0.0, 1000.0, lo_open=True) * MM,
        front_bushing=_bushing(r, mt, "front_"), rear_bushing=_bushing(r, mt, "rear_"),
        pin_radius=r.number(mt, "mounting", "pin_radius_mm", 0.0, 0.0, 100.0) * MM,
        **_clamp(r, mt, geometry),
    )

    c = _table(doc, "contact", p)
    r.unknown(c, "contact", {"stiffness_N_per_mm", "exponent", "damping_Ns_per_mm",
                             "linear_stiffness_N_per_mm", "damping_ramp_mm"})
    exponent = r.number(c, "contact", "exponent", 2.0, *CONTACT_EXPONENT_RANGE)
    k_mm = r.number(c, "contact", "stiffness_N_per_mm", 1.0e5, 0.0, 1e9, lo_open=True)
    contact = Contact(
        stiffness=Contact.stiffness_from_mm(k_mm, exponent if exponent == exponent else 2.0),
        exponent=exponent,
        linear_stiffness=r.number(c, "contact", "linear_stiffness_N_per_mm", 1.0e3, 0.0, 1e9) * 1e3,
        damping=r.number(c, "contact", "damping_Ns_per_mm", 10.0, 0.0, 1e6) * 1e3,
        damping_ramp=r.number(c, "contact", "damping_ramp_mm", 0.1, 0.0, 10.0, lo_open=True) * MM,
    )

    f = _table(doc, "friction", p)
    r.unknown(f, "friction", {"model", "interleaf_static", "interleaf_dynamic", "shackle_static",
                              "shackle_dynamic", "stick_stiffness_N_per_mm",
                              "stiction_velocity_mm_s", "transition_velocity_mm_s"})
    friction = Friction(
        model=r.choice(f, "friction", "model", "elastic-slip", FRICTION_MODELS),
        interleaf_static=r.number(f, "friction", "interleaf_static", 0.25, *MU_RANGE),
        interleaf_dynamic=r.number(f, "friction", "interleaf_dynamic", 0.15, *MU_RANGE),
        shackle_static=r.number(f, "friction", "shackle_static", 0.4, *MU_RANGE),
        shackle_dynamic=r.number(f, "friction", "shackle_dynamic", 0.3, *MU_RANGE),
        stick_stiffness=r.number(f, "friction", "stick_stiffness_N_per_mm", 2.0e5, 0.0, 1e9, lo_open=True) * 1e3,
        stiction_velocity=r.number(f, "friction", "stiction_velocity_mm_s", 0.1, 0.0, 1e4, lo_open=True) * MM,
        transition_velocity=r.number(f, "friction", "transition_velocity_mm_s", 1.0, 0.0, 1e4, lo_open=True) * MM,
    )
    p += friction_order_problems({key: getattr(friction, key) for key in FRICTION_PARAMETERS})
    if friction.transition_velocity <= friction.stiction_velocity:
        p.append(f"friction.transition_velocity_mm_s = {friction.transition_velocity / MM!r}: "
                 f"must exceed stiction_velocity_mm_s = {friction.stiction_velocity / MM!r}")

    me = _table(doc, "mesh", p)
    r.unknown(me, "mesh", {"elements_per_half_leaf", "elements_per_half_clamp"})
    n_el = r.number(me, "mesh", "elements_per_half_leaf", 12, 2, 400, integer=True)
    n_clamp = r.number(me, "mesh", "elements_per_half_clamp", 4, 1, 100, integer=True)

    tr = _table(doc, "travel", p)
    r.unknown(tr, "travel", {"jounce_limit_mm", "rebound_limit_mm", "windup_limit_deg"})
    default_jounce = max(200.0, 1.6 * geometry.camber / MM) if geometry.camber == geometry.camber else 200.0
    jounce = r.number(tr, "travel", "jounce_limit_mm", default_jounce, 0.0, 2000.0, lo_open=True) * MM
    rebound = r.number(tr, "travel", "rebound_limit_mm", 100.0, 0.0, 2000.0) * MM
    windup = math.radians(r.number(tr, "travel", "windup_limit_deg", WINDUP_LIMIT_DEG, 0.0, 45.0,
                                   lo_open=True))

    gauges = []
    raw_gauges = doc.get("gauge", [])
    if not isinstance(raw_gauges, list):
        p.append("gauge: must be an array of tables [[gauge]]")
        raw_gauges = []
    for j, gt in enumerate(raw_gauges, start=1):
        path = f"gauge[{j}]"
        r.unknown(gt, path, {"leaf", "x_mm", "fibre"})
        leaf_no = r.number(gt, path, "leaf", 1, 1, max(len(leaves), 1), integer=True)
        x = r.number(gt, path, "x_mm", None, -5000.0, 5000.0)
        fibre = r.choice(gt, path, "fibre", "bottom", FIBRES)
        if leaves and 1 <= leaf_no <= len(leaves) and x == x:
            lf = leaves[leaf_no - 1]
            u_bolt = mounting.clamp == "u_bolt"      # its leaves run through the clamp
            start = 0.0 if u_bolt else geometry.clamp_length / MM / 2
            lim = lf.front_length / MM if x >= 0 else lf.rear_length / MM
            if not (start <= abs(x) <= lim):
                p.append(f"{path}.x_mm = {x!r}: allowed |x| in [{start:g}, {lim:g}] "
                         f"({'' if u_bolt else 'outside the clamp, '}on leaf {leaf_no})")
        gauges.append(Gauge(int(leaf_no), x * MM, fibre))

    if p:
        raise DesignError(p)
    design = Design(name=name, description=str(doc.get("description", "")), leaves=tuple(leaves),
                    material=material, geometry=geometry, mounting=mounting, contact=contact,
                    friction=friction, elements_per_half_leaf=int(n_el),
                    elements_per_half_clamp=int(n_clamp), jounce_limit=jounce,
                    rebound_limit=rebound, windup_limit=windup, gauges=tuple(gauges),
                    source=source)
    p += free_shape_problems(design)            # leaves that overlap, pads off the leaf above
    if p:
        raise DesignError(p)
    return design


def builtin_designs() -> list[str]:
    """Names of the designs shipped in ``leafspring_fmu/designs``."""
    return sorted(path.stem for path in DESIGNS_DIR.glob("*.toml"))


def design_path(name_or_path: str | Path) -> Path:
    """Resolve a built-in design name or a path to a ``.toml`` file."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise DesignError(f"design file {str(path)!r}: not found")
        return path
    builtin = DESIGNS_DIR / f"{name_or_path}.toml"
    if not builtin.is_file():
        raise DesignError(f"design {str(name_or_path)!r}: not a built-in design "
                          f"(allowed: {', '.join(builtin_designs())}) and not a .toml file")
    return builtin


def load_design(name_or_path: str | Path | Design) -> Design:
    """Load and validate a design: a built-in name (``"taper-4leaf"``) or a TOML path."""
    if isinstance(name_or_path, Design):
        return name_or_path
    path = design_path(name_or_path)
    try:
        doc: dict[str, Any] = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise DesignError(f"{path}: not valid TOML ({exc})") from None
    return design_from_dict(doc, source=str(path))
