"""A ``Design`` written back as a design file (TOML, mm/N/MPa/GPa keys as
``design.py`` reads them), with comments: a header and one per chosen key.

``load_design`` of the written file gives the same design (the test checks every
field); comments of the file the design was read from are not carried over.
"""
from __future__ import annotations

import json
import math

from ..design import Contact

MM = 1e-3


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))
    return json.dumps(str(v), ensure_ascii=False)     # a TOML basic string


def design_to_toml(design, header=(), comments=None) -> str:
    """TOML text of ``design``; ``header``: comment lines on top; ``comments``: dict
    "table.key" → comment written after that key."""
    comments = comments or {}
    d, m, g, mt, c, fr = design, design.material, design.geometry, design.mounting, design.contact, design
    lines = [f"# {h}" if h else "#" for h in header]
    lines += [f"name = {_value(d.name)}", f"description = {_value(d.description)}", ""]

    def table(name, items):
        lines.append(f"[{name}]")
        for key, v in items:
            note = comments.get(f"{name}.{key}")
            lines.append(f"{key} = {_value(v)}" + (f"    # {note}" if note else ""))
        lines.append("")

    table("material", [("youngs_modulus_GPa", m.youngs_modulus / 1e9), ("poisson_ratio", m.poisson_ratio),
                       ("density_kg_m3", m.density), ("tensile_strength_MPa", m.tensile_strength / 1e6),
                       ("fatigue_strength_coefficient_MPa", m.fatigue_strength_coefficient / 1e6),
                       ("fatigue_strength_exponent", m.fatigue_strength_exponent),
                       ("damping_ratio", m.damping_ratio), ("damping_frequency_Hz", m.damping_frequency)])
    table("geometry", [("width_mm", g.width / MM), ("clamp_length_mm", g.clamp_length / MM),
                       ("camber_mm", g.camber / MM), ("seat", g.seat)])
    for leaf in d.leaves:
        lines.append("[[leaf]]")
        items = [("front_length_mm", leaf.front_length / MM), ("rear_length_mm", leaf.rear_length / MM),
                 ("thickness_centre_mm", leaf.thickness_centre / MM), ("thickness_end_mm", leaf.thickness_end / MM),
                 ("taper", leaf.taper)]
        if leaf.taper != "none":
            items += [("taper_start_mm", leaf.taper_start / MM), ("taper_end_mm", leaf.taper_end / MM)]
        items.append(("eyes", bool(leaf.eyes)))
        lines += [f"{k} = {_value(v)}" for k, v in items] + [""]
    mounting = [("front", mt.front), ("rear", mt.rear), ("shackle_length_mm", mt.shackle_length / MM),
                ("pin_radius_mm", mt.pin_radius / MM)]
    for side, b in (("front_", mt.front_bushing), ("rear_", mt.rear_bushing)):
        if b.radial is not None:
            mounting.append((f"{side}bushing_radial_N_per_mm", b.radial / 1e3))
        if b.torsional > 0.0:
            mounting.append((f"{side}bushing_torsional_N_m_per_deg", math.radians(b.torsional)))
        if b.damping > 0.0:
            mounting.append((f"{side}bushing_damping_N_s_per_mm", b.damping / 1e3))
    if mt.clamp != "rigid":
        mounting += [("clamp", mt.clamp), ("u_bolt_preload_N", mt.u_bolt_preload),
                     ("u_bolt_stiffness_N_per_mm", mt.u_bolt_stiffness / 1e3),
                     ("clamp_plate_mass_kg", mt.clamp_plate_mass)]
    table("mounting", mounting)
    k_mm = c.stiffness / Contact.stiffness_from_mm(1.0, c.exponent)
    table("contact", [("stiffness_N_per_mm", k_mm), ("exponent", c.exponent),
                      ("linear_stiffness_N_per_mm", c.linear_stiffness / 1e3),
                      ("damping_Ns_per_mm", c.damping / 1e3), ("damping_ramp_mm", c.damping_ramp / MM)])
    table("friction", [("model", fr.friction.model), ("interleaf_static", fr.friction.interleaf_static),
                       ("interleaf_dynamic", fr.friction.interleaf_dynamic),
                       ("shackle_static", fr.friction.shackle_static),
                       ("shackle_dynamic", fr.friction.shackle_dynamic),
                       ("stick_stiffness_N_per_mm", fr.friction.stick_stiffness * MM),
                       ("stiction_velocity_mm_s", fr.friction.stiction_velocity / MM),
                       ("transition_velocity_mm_s", fr.friction.transition_velocity / MM)])
    table("mesh", [("elements_per_half_leaf", int(d.elements_per_half_leaf))]
          + ([("elements_per_half_clamp", int(d.elements_per_half_clamp))] if mt.clamp != "rigid" else []))
    table("travel", [("jounce_limit_mm", d.jounce_limit / MM), ("rebound_limit_mm", d.rebound_limit / MM),
                     ("windup_limit_deg", round(math.degrees(d.windup_limit), 12))])
    for gauge in d.gauges:
        lines += ["[[gauge]]", f"leaf = {int(gauge.leaf)}", f"x_mm = {_value(gauge.x / MM)}",
                  f"fibre = {_value(gauge.fibre)}", ""]
    return "\n".join(lines)
