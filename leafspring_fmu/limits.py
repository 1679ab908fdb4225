"""The bounds of every value a user sets, checked here and only here.

The design file (``design.py``), the Python API (``LeafSpring``: ``step``, ``advance``,
the rig paths, ``set_parameters``) and the FMU (``fmu/variables.py`` declares the same
numbers as min/max, ``fmu/slave.py`` checks its inputs and parameters before a step) all
take their numbers and their messages from this module. Each check returns the problems
it finds (strings naming the value, what it is and the allowed range) so that callers
collect every problem and report them together.
"""
from __future__ import annotations

import math
from typing import Mapping, Optional

MU_RANGE = (0.0, 2.0)                   # friction coefficients (interleaf and rear eye)
CONTACT_EXPONENT_RANGE = (1.0, 4.0)     # e of the contact law F = k·g^e
FRICTION_PARAMETERS = ("interleaf_static", "interleaf_dynamic", "shackle_static", "shackle_dynamic")
CONTACT_PARAMETERS = ("contact_stiffness", "contact_exponent")
# the parameters of ``LeafSpring.set_parameters`` (the FMU's tunable parameters): name in
# messages, lower bound, upper bound, whether the lower bound is excluded, unit
PARAMETER_BOUNDS = {
    **{key: (f"friction.{key}", *MU_RANGE, False, "") for key in FRICTION_PARAMETERS},
    "contact_stiffness": ("contact.stiffness", 0.0, math.inf, True, "N/m^e"),
    "contact_exponent": ("contact.exponent", *CONTACT_EXPONENT_RANGE, False, ""),
}
TRAVEL = "design travel: the rebound and jounce limits"
WINDUP_LIMIT_DEG = 6.0      # [travel] windup_limit_deg of a design that does not set it
WINDUP = "design travel: windup_limit_deg"


def _fmt(x: float) -> str:
    return "inf" if x == math.inf else f"{x:g}"


def range_problem(name: str, value: float, lo: float, hi: float, lo_open: bool = False,
                  unit: str = "") -> Optional[str]:
    """The problem of ``value`` outside [lo, hi] (lo excluded if ``lo_open``; NaN is
    outside), or None."""
    inside = (lo < value if lo_open else lo <= value) and value <= hi and math.isfinite(value)
    if inside:
        return None
    unit = f" {unit}" if unit else ""
    return (f"{name} = {value!r}: allowed range {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}"
            f"{')' if hi == math.inf else ']'}{unit}")


def seat_travel(design) -> tuple[float, float]:
    """The seat deflections (m) the spring of ``design`` accepts: [−rebound, jounce]."""
    return -design.rebound_limit, design.jounce_limit


def seat_problems(design, z: float, name: str = "seat deflection z", detail: str = "") -> list:
    """[the problem of seat deflection ``z`` (m)] (not finite, or outside the design's
    travel) or []; ``detail`` is written after the value (e.g. how it was computed)."""
    if not math.isfinite(z):
        return [f"{name} = {z!r} m{detail}: must be finite"]
    lo, hi = seat_travel(design)
    if lo <= z <= hi:
        return []
    return [f"{name} = {z!r} m{detail}: allowed range [{lo:g}, {hi:g}] m ({TRAVEL})"]


def friction_order_problems(values: Mapping[str, float]) -> list:
    """Dynamic friction coefficients above the static ones (``values`` by the names of
    ``FRICTION_PARAMETERS``)."""
    problems = []
    for kind in ("interleaf", "shackle"):
        mu_s, mu_d = values[f"{kind}_static"], values[f"{kind}_dynamic"]
        if mu_d > mu_s:
            problems.append(f"friction.{kind}_dynamic = {mu_d!r}: allowed range [0, {mu_s:g}] "
                            f"(not above {kind}_static)")
    return problems


def parameter_problems(values: Mapping[str, float], names: Optional[Mapping[str, str]] = None) -> list:
    """Every problem of the parameters ``values`` (all of ``PARAMETER_BOUNDS``, by key):
    each bound, then the order of the friction coefficients. ``names``: key → the name to
    report (default ``PARAMETER_BOUNDS``' own: design-file names)."""
    problems = []
    for key, (name, lo, hi, lo_open, unit) in PARAMETER_BOUNDS.items():
        problem = range_problem((names or {}).get(key, name), values[key], lo, hi, lo_open, unit)
        if problem:
            problems.append(problem)
    problems += friction_order_problems(values)
    return problems


def seat_rotation_range(design) -> tuple[float, float]:
    """The seat rotations θ (rad, ISO 8855 pitch sign) the spring of ``design`` accepts:
    [−windup_limit, windup_limit]."""
    return -design.windup_limit, design.windup_limit


def seat_rotation_problems(design, theta: float, name: str = "seat rotation theta",
                           detail: str = "") -> list:
    """[the problem of seat rotation ``theta`` (rad)] (not finite, or beyond the design's
    wind-up limit) or []; ``detail`` is written after the value."""
    if not math.isfinite(theta):
        return [f"{name} = {theta!r} rad{detail}: must be finite"]
    lo, hi = seat_rotation_range(design)
    if lo <= theta <= hi:
        return []
    return [f"{name} = {theta!r} rad ({math.degrees(theta):.4g} deg){detail}: allowed range "
            f"[{lo:.6g}, {hi:.6g}] rad (±{math.degrees(hi):g} deg, {WINDUP})"]
