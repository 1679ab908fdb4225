"""Completion of the modelDescription.xml that pythonfmu writes.

pythonfmu declares names, causality, variability and start values only. From the
variable table this adds what FMI 2.0 tools and ``fmpy.validation`` expect: UnitDefinitions
(with display units mm, MPa, ...), TypeDefinitions, unit/declaredType/min/max per
variable, and a ModelStructure with dependencies.

Dependencies: outputs are results of the last doStep, so in step mode they depend on no
input directly (``dependencies=""``: no algebraic loop for the master). In initialization
mode they follow the installed deflection ``z``, rotation ``theta`` and the model
parameters.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from .variables import UNITS, Variable


def _number(value) -> str:
    return format(value, ".16g") if isinstance(value, float) else str(value)


def complete_model_description(xml: bytes, variables: tuple[Variable, ...]) -> bytes:
    """Return ``xml`` (pythonfmu's modelDescription.xml) completed from ``variables``."""
    root = ET.fromstring(xml)
    scalars = list(root.find("ModelVariables"))
    names = [sv.get("name") for sv in scalars]
    table = {v.name: v for v in variables}
    if names != [v.name for v in variables]:
        raise ValueError(f"pythonfmu wrote the variables {names}, expected {list(table)}")

    used = [u for u in UNITS.values() if any(v.unit == u.name for v in variables)]
    units = ET.Element("UnitDefinitions")
    types = ET.Element("TypeDefinitions")
    for u in used:
        unit = ET.SubElement(units, "Unit", name=u.name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in u.base.items()})
        for name, factor in u.display:
            ET.SubElement(unit, "DisplayUnit", name=name, factor=_number(factor))
        simple = ET.SubElement(types, "SimpleType", name=u.type_name)
        ET.SubElement(simple, "Real", quantity=u.quantity, unit=u.name)
    at = list(root).index(root.find("CoSimulation")) + 1
    root.insert(at, units)
    root.insert(at + 1, types)

    for sv in scalars:
        v = table[sv.get("name")]
        typed = sv[0]
        attrib = {}
        if v.unit:
            attrib.update(declaredType=UNITS[v.unit].type_name, unit=v.unit)
        if v.display_unit:
            attrib["displayUnit"] = v.display_unit
        for key in ("min", "max"):
            if getattr(v, key) is not None:
                attrib[key] = _number(getattr(v, key))
        attrib.update(typed.attrib)          # pythonfmu's start value last
        typed.attrib = attrib

    index = {name: str(i) for i, name in enumerate(names, start=1)}
    outputs = [v for v in variables if v.causality == "output"]
    structure = root.find("ModelStructure")
    structure.clear()
    node = ET.SubElement(structure, "Outputs")
    for v in outputs:
        ET.SubElement(node, "Unknown", index=index[v.name], dependencies="")
    node = ET.SubElement(structure, "InitialUnknowns")
    # the quasi-static path to the installed z (and theta) depends on them and the model
    # parameters
    known = [v.name for v in variables
             if v.name in ("z", "theta") or (v.causality == "parameter" and v.key)]
    dependencies = " ".join(sorted((index[name] for name in known), key=int))
    for v in outputs:
        ET.SubElement(node, "Unknown", index=index[v.name], dependencies=dependencies)

    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
