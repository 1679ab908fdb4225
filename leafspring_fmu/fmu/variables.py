"""The FMU's model variables (docs/specification.md §6) and their units, in one table.

The slave registers the variables in this order (value reference = position); the build
writes units, declared types and limits from the same table into modelDescription.xml,
so the two cannot drift apart. Everything is SI. The limits are the numbers of
``limits.py``, which also checks them (the slave and the model alike).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Union

from ..design import Design
from ..limits import (CONTACT_EXPONENT_RANGE, MU_RANGE, PARAMETER_BOUNDS, seat_rotation_range,
                      seat_travel)
from ..substeps import ERROR_TOLERANCE, FMU_LONGEST_TRIAL, MAX_SUBSTEPS


@dataclass(frozen=True)
class Unit:
    """An FMI unit: SI base-unit exponents, its declared type and display units."""
    name: str
    base: dict             # base unit -> exponent, e.g. {"kg": 1, "m": 1, "s": -2}
    type_name: str         # SimpleType declared for variables of this unit
    quantity: str
    display: tuple = ()    # (name, factor): display value = factor * value


UNITS = {u.name: u for u in (
    Unit("m", {"m": 1}, "Length", "Length", (("mm", 1e3),)),
    Unit("m/s", {"m": 1, "s": -1}, "Velocity", "Velocity", (("mm/s", 1e3),)),
    Unit("N", {"kg": 1, "m": 1, "s": -2}, "Force", "Force", (("kN", 1e-3),)),
    Unit("N.m", {"kg": 1, "m": 2, "s": -2}, "Torque", "Torque", (("N.mm", 1e3),)),
    Unit("Pa", {"kg": 1, "m": -1, "s": -2}, "Stress", "Pressure", (("MPa", 1e-6),)),
    Unit("J", {"kg": 1, "m": 2, "s": -2}, "Energy", "Energy", ()),
    Unit("s", {"s": 1}, "Time", "Time", (("ms", 1e3),)),
    Unit("N/m", {"kg": 1, "s": -2}, "TranslationalStiffness", "TranslationalSpringConstant",
         (("N/mm", 1e-3),)),
    Unit("rad", {"rad": 1}, "Angle", "Angle", (("deg", 180.0 / math.pi),)),
    Unit("rad/s", {"rad": 1, "s": -1}, "AngularVelocity", "AngularVelocity",
         (("deg/s", 180.0 / math.pi),)),
)}


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable and where its value lives in the model."""
    name: str
    causality: str                 # "input" | "output" | "parameter"
    variability: str               # "continuous" | "discrete" | "tunable" | "fixed"
    type: str                      # "Real" | "Integer" | "Boolean"
    description: str
    unit: Optional[str] = None     # a key of UNITS
    display_unit: Optional[str] = None
    min: Optional[float] = None
    max: Optional[float] = None
    start: Union[float, bool, None] = None
    key: Optional[str] = None      # output: key of LeafSpring.outputs(); parameter: of set_parameters
    index: Optional[int] = None    # 0-based element of an array output

    @property
    def initial(self) -> Optional[str]:
        return {"output": "calculated", "parameter": "exact"}.get(self.causality)


def fmu_variables(design: Design) -> tuple[Variable, ...]:
    """All variables of the FMU of ``design``, in value-reference order."""
    n_leaves = len(design.leaves)
    f, c = design.friction, design.contact

    def out(name, key, unit, description, **kw):
        return Variable(name, "output", "continuous", "Real", description, unit, key=key, **kw)

    v = [
        Variable("z", "input", "continuous", "Real",
                 "seat vertical displacement relative to the frame, + = compression (jounce), "
                 "0 = free shape; within a step of size h the seat ramps linearly to z + vz*h",
                 "m", "mm", *seat_travel(design), 0.0),
        Variable("vz", "input", "continuous", "Real",
                 "rate of z, used to ramp the seat within a step (0 = the step ends at z)",
                 "m/s", "mm/s", start=0.0),
        Variable("x", "input", "continuous", "Real",
                 "seat fore-aft displacement, + forward; used only when seat_x_prescribed "
                 "(initialization loads the spring to z with the seat moving linearly to x; "
                 "within a step the seat ramps to x + vx*h)",
                 "m", "mm", start=0.0),
        out("Fz", "Fz", "N", "vertical spring force at the seat, + when carrying load"),
        out("Fx", "Fx", "N", "fore-aft force at the seat"),
        out("My", "My", "N.m", "wind-up moment at the seat"),
        out("front_eye.Fx", "front_eye_Fx", "N", "frame load at the front eye (pin), fore-aft"),
        out("front_eye.Fz", "front_eye_Fz", "N", "frame load at the front eye (pin), vertical"),
        out("rear_eye.Fx", "rear_eye_Fx", "N", "frame load at the rear eye, fore-aft"),
        out("rear_eye.Fz", "rear_eye_Fz", "N", "frame load at the rear eye, vertical"),
        out("shackle.travel", "shackle_travel", "m", "rear-eye fore-aft travel from the free shape",
            display_unit="mm"),
        out("stress.max", "stress_max", "Pa", "maximum von Mises stress in the spring",
            display_unit="MPa", min=0.0),
        Variable("stress.max_leaf", "output", "discrete", "Integer",
                 "leaf holding stress.max (1 = main leaf)", min=1, max=n_leaves,
                 key="stress_max_leaf"),
        out("stress.max_position", "stress_max_position", "m",
            "x of stress.max (x forward, 0 = spring centre)", display_unit="mm"),
    ]
    v += [out(f"stress.leaf[{i + 1}]", "stress_leaf", "Pa",
              f"maximum von Mises stress in leaf {i + 1}" + (" (main leaf)" if i == 0 else ""),
              display_unit="MPa", min=0.0, index=i) for i in range(n_leaves)]
    v += [out(f"gauge[{j + 1}]", "gauge", "Pa",
              f"bending stress of leaf {g.leaf}, {g.fibre} fibre, at x = {g.x * 1e3:g} mm",
              display_unit="MPa", index=j) for j, g in enumerate(design.gauges)]
    v += [
        out("energy.dissipated", "energy_dissipated", "J",
            "friction work since the free shape, the installation path included "
            "(interleaf contacts and rear eye)", min=0.0),
        out("stiffness", "stiffness", "N/m", "tangent stiffness dFz/dz at the current state",
            display_unit="N/mm"),
    ]
    mu = [("friction.interleaf.static", "interleaf_static", f.interleaf_static,
           "static friction coefficient between leaves"),
          ("friction.interleaf.dynamic", "interleaf_dynamic", f.interleaf_dynamic,
           "dynamic friction coefficient between leaves (<= static)"),
          ("friction.shackle.static", "shackle_static", f.shackle_static,
           "static friction coefficient of the rear eye joint"),
          ("friction.shackle.dynamic", "shackle_dynamic", f.shackle_dynamic,
           "dynamic friction coefficient of the rear eye joint (<= static)")]
    v += [Variable(name, "parameter", "tunable", "Real", desc, min=MU_RANGE[0], max=MU_RANGE[1], start=value,
                   key=key) for name, key, value, desc in mu]
    v += [
        Variable("contact.stiffness", "parameter", "tunable", "Real",
                 "k of the interleaf normal contact law F = k*g^e, SI: N/m^e "
                 "(1.0e5 N/mm^2 = 1.0e11 N/m^2 for e = 2)", min=PARAMETER_BOUNDS["contact_stiffness"][1], start=c.stiffness,
                 key="contact_stiffness"),
        Variable("contact.exponent", "parameter", "tunable", "Real",
                 "exponent e of the interleaf normal contact law F = k*g^e",
                 min=CONTACT_EXPONENT_RANGE[0], max=CONTACT_EXPONENT_RANGE[1], start=c.exponent,
                 key="contact_exponent"),
        Variable("quasi_static", "parameter", "fixed", "Boolean",
                 "no inertia: every step is a static equilibrium", start=False),
        Variable("seat_x_prescribed", "parameter", "fixed", "Boolean",
                 "the seat follows input x fore-aft (else it is free fore-aft)", start=False),
        # added after the first release: at the end, so that the value references above stay
        Variable("vx", "input", "continuous", "Real",
                 "rate of x: within a step of size h the seat ramps to x + vx*h (0 = the step "
                 "ends at x)", "m/s", "mm/s", start=0.0),
        Variable("theta", "input", "continuous", "Real",
                 "seat (axle) rotation about the lateral axis, ISO 8855 pitch sign: + = front "
                 "of the seat down; the clamp turns rigidly about the seat point; within a "
                 "step the seat ramps to theta + vtheta*h; 0 = the free shape's level seat",
                 "rad", "deg", *seat_rotation_range(design), 0.0),
        Variable("vtheta", "input", "continuous", "Real",
                 "rate of theta, used to ramp the seat rotation within a step (0 = the step "
                 "ends at theta)", "rad/s", "deg/s", start=0.0),
    ]
    # the energy balance (docs/specification.md §4.8) and the sub-step count, after every
    # other variable so that their value references stay as they were
    v += [
        out("energy.input", "energy_input", "J",
            "work done on the spring at the seat and the eyes since the free shape"),
        out("energy.kinetic", "energy_kinetic", "J", "kinetic energy of the leaves", min=0.0),
        out("energy.strain", "energy_strain", "J",
            "strain energy: leaves, contact penalty, stick springs, rear eye penalty", min=0.0),
        out("energy.damping", "energy_damping", "J",
            "work of the structural and contact damping since the free shape"),
        out("energy.numerical", "energy_numerical", "J",
            "numerical dissipation of the generalized-alpha integrator since the free shape"),
        Variable("substeps", "output", "discrete", "Integer",
                 "internal sub-steps of the last communication step (1: none)", min=1,
                 key="substeps"),
        Variable("substeps.tolerance", "parameter", "fixed", "Real",
                 "local error (m) above which a step is taken again in sub-steps; stick-slip "
                 "and open-close transitions are sub-stepped too (docs/time_step.md)",
                 "m", min=0.0, start=ERROR_TOLERANCE),
        Variable("substeps.max", "parameter", "fixed", "Integer",
                 "most sub-steps of a communication step (1: none, every step whole: the "
                 "cost of one step, the error of the step size)", min=1, start=MAX_SUBSTEPS),
        Variable("substeps.longest_trial", "parameter", "fixed", "Real",
                 "longest part of a communication step tried whole (a longer step is taken "
                 "in equal parts, each sub-stepped as it needs; docs/time_step.md)",
                 "s", min=0.0, start=FMU_LONGEST_TRIAL),
    ]
    return tuple(v)
