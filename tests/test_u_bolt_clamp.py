"""The U-bolt clamp (``mounting.clamp = "u_bolt"``) against references computed here:

- equilibrium: the seat pad carries the U-bolts' tension plus the seat force, the top
  plate carries the tension, and the seat force equals the eye reactions (a two-leaf
  spring with friction, loaded beyond its free shape); the tension is the preload in the
  unloaded spring; the seat work balances strain energy and friction;
- convergence to the rigid clamp: a flat leaf whose clamp contacts stiffen (and whose
  preload grows) approaches the rigid clamp's rate 2·3EI/a³;
- a closed form: a flat leaf pressed between the rigid plate and pad by linear contacts
  of stiffness k_n at nodes h apart is, inside the clamp, a beam on an elastic
  foundation k_f = 2k_n/h (both faces stay closed under the preload): with the symmetry
  at the centre bolt (w' = w''' = 0) its deflection is A·cosh βx·cos βx + B·sinh βx·sin βx,
  4β⁴ = k_f/EI, loaded at the clamp edge x = b by the outer span's shear R and moment
  R·a; the eye deflection is w(b) + w'(b)·a + R·a³/(3EI) and the rate 2R over it;
- bad design values refused, naming the key, the value and the allowed range.
"""
from __future__ import annotations

import numpy as np
import pytest

from leafspring_fmu import DesignError, LeafSpring
from leafspring_fmu.design import design_from_dict

E = 200e9                   # Pa, the designs' default
MM = 1e-3
WIDTH = 0.090               # m
L, T = 0.500, 0.020         # m: half length, thickness of the flat leaf
CLAMP = 0.200               # m
EI = E * WIDTH * T**3 / 12.0
FRICTIONLESS = {"interleaf_static": 0.0, "interleaf_dynamic": 0.0,
                "shackle_static": 0.0, "shackle_dynamic": 0.0}


def flat_leaf(clamp: dict, contact: dict, n_clamp: int = 16) -> dict:
    """A flat constant-thickness leaf (front pin, rear frictionless slider)."""
    return {"name": "flat", "geometry": {"width_mm": WIDTH / MM, "clamp_length_mm": CLAMP / MM,
                                         "camber_mm": 0.0},
            "leaf": [{"front_length_mm": L / MM, "thickness_centre_mm": T / MM}],
            "mounting": clamp, "contact": contact, "friction": dict(FRICTIONLESS),
            "mesh": {"elements_per_half_leaf": 16, "elements_per_half_clamp": n_clamp}}


def linear_contact(k_N_per_mm: float) -> dict:
    return {"exponent": 1.0, "stiffness_N_per_mm": k_N_per_mm, "linear_stiffness_N_per_mm": 0.0}


def u_bolt(preload_N: float, stiffness_N_per_mm: float = 1e9) -> dict:
    return {"clamp": "u_bolt", "u_bolt_preload_N": preload_N,
            "u_bolt_stiffness_N_per_mm": stiffness_N_per_mm}


def initial_rate(doc: dict) -> float:
    """The static rate dFz/dz (N/m) of the spring 0.05 mm from its reset state (preloaded)."""
    spring = LeafSpring(design_from_dict(doc), quasi_static=True)
    return float(spring.quasi_static([0.05 * MM], increment=0.05 * MM).stiffness[-1])


def test_preloaded_clamp_equilibrium():
    """Seat pad = U-bolts + seat force Fz, plate = U-bolts, Fz = the eye reactions."""
    doc = {"name": "two", "geometry": {"camber_mm": 60.0, "clamp_length_mm": 150.0},
           "leaf": [{"front_length_mm": 700.0, "thickness_centre_mm": 20.0, "eyes": True},
                    {"front_length_mm": 560.0, "thickness_centre_mm": 16.0}],
           "mounting": u_bolt(80e3, 5e5), "mesh": {"elements_per_half_leaf": 10}}
    spring = LeafSpring(design_from_dict(doc), quasi_static=True)
    structure = spring.structure
    assert structure.clamp_forces(spring.state)["u_bolt"] == pytest.approx(80e3, rel=1e-6)
    for z in (0.0, 20 * MM, 40 * MM):
        if z > 0.0:
            spring.quasi_static([z], increment=2 * MM)
        forces = structure.clamp_forces(spring.state)
        out = spring.outputs()
        tolerance = 1e-6 * forces["u_bolt"]
        assert forces["seat_pad"] == pytest.approx(forces["u_bolt"] + out["Fz"], abs=tolerance)
        assert forces["plate"] == pytest.approx(forces["u_bolt"], abs=tolerance)
        assert out["Fz"] == pytest.approx(out["front_eye_Fz"] + out["rear_eye_Fz"], abs=tolerance)
        if z > 0.0:
            assert out["Fz"] > 1e3                          # loaded: the pad takes more than the bolts
    # every contact inside the clamp is closed, and the stress is recovered along it
    inside = np.abs(structure.mesh.X0[structure.mesh.contact_slave, 0]) <= 75 * MM
    gaps = structure.evaluate(spring.state.u, spring.state.v, spring.state, 1.0)["contact"].gap
    assert np.all(gaps[inside] < 0.0)
    field = spring.stress_field()
    assert np.any((np.abs(field.x0) < 75 * MM - 1e-9) & (field.leaf == 0) & (field.von_mises > 0.0))


def test_quasi_static_loading_balances_seat_work_with_strain_energy_and_friction():
    """From the preloaded spring the seat work (the trapezoid of Fz over z) goes into the
    strain energy (leaves, contacts, U-bolts, stick springs) and friction."""
    doc = {"name": "two", "geometry": {"camber_mm": 60.0, "clamp_length_mm": 150.0},
           "leaf": [{"front_length_mm": 700.0, "thickness_centre_mm": 20.0, "eyes": True},
                    {"front_length_mm": 560.0, "thickness_centre_mm": 16.0}],
           "mounting": u_bolt(150e3, 5e5), "mesh": {"elements_per_half_leaf": 10}}
    r = LeafSpring(design_from_dict(doc), quasi_static=True).quasi_static([40 * MM], increment=1 * MM)
    W = r.energy_input[-1] - r.energy_input[0]
    assert W == pytest.approx(np.trapezoid(r.Fz, r.z), rel=1e-5)
    stored = r.energy_strain[-1] - r.energy_strain[0] + r.energy_dissipated[-1] - r.energy_dissipated[0]
    assert r.energy_dissipated[-1] - r.energy_dissipated[0] > 0.01 * W
    assert stored == pytest.approx(W, rel=1e-3)


def test_stiff_preloaded_clamp_approaches_rigid_rate():
    """The rate's gap to the rigid clamp's shrinks as contact stiffness and preload grow:
    on the foundation k_f = 2k_n/h the leaf is held from about 1/β inside the clamp edge
    (4β⁴ = k_f/EI), a cantilever ≈ a + 1/β long, so the gap falls as ≈ 3/(β·a) ∝ k_n^(-1/4)
    (a factor 0.56 a decade) until 1/β reaches the node spacing h."""
    a = L - CLAMP / 2.0
    k_rigid = initial_rate(flat_leaf({}, linear_contact(1e4)))
    assert k_rigid == pytest.approx(6.0 * EI / a**3, rel=0.01)        # the rigid clamp itself
    gaps = []
    for k_n in (1e4, 1e5, 1e6, 1e7, 1e8):
        k = initial_rate(flat_leaf(u_bolt(min(k_n, 1e6)), linear_contact(k_n)))
        gaps.append(1.0 - k / k_rigid)
    assert all(g > 0.0 for g in gaps)                                 # contact is softer
    assert all(g1 < 0.7 * g0 for g0, g1 in zip(gaps, gaps[1:])), gaps  # and converges
    assert gaps[-1] < 0.05, gaps


def elastic_foundation_rate(k_node: float, h: float) -> float:
    """The rate (N/m) of the flat leaf on the clamp's elastic foundation (module docstring)."""
    b, a = CLAMP / 2.0, L - CLAMP / 2.0
    beta = (2.0 * k_node / h / (4.0 * EI)) ** 0.25
    x = beta * b
    C, S, c, s = np.cosh(x), np.sinh(x), np.cos(x), np.sin(x)
    f = np.array([C * c, S * s])
    df = beta * np.array([S * c - C * s, C * s + S * c])
    d2f = beta**2 * np.array([-2.0 * S * s, 2.0 * C * c])
    d3f = beta**3 * np.array([-2.0 * (C * s + S * c), 2.0 * (S * c - C * s)])
    R = 1.0
    A = np.linalg.solve(EI * np.array([d2f, d3f]), [R * a, -R])
    delta = A @ f + (A @ df) * a + R * a**3 / (3.0 * EI)
    return 2.0 * R / delta


@pytest.mark.parametrize("k_node_N_per_mm", [1e3, 2e3])
def test_contact_clamp_is_a_beam_on_elastic_foundation(k_node_N_per_mm):
    n_clamp = 32
    h = CLAMP / 2.0 / n_clamp
    k_ref = elastic_foundation_rate(k_node_N_per_mm * 1e3, h)
    k_rigid = 6.0 * EI / (L - CLAMP / 2.0) ** 3
    assert k_ref < 0.9 * k_rigid                       # the foundation's compliance matters
    k = initial_rate(flat_leaf(u_bolt(20e3), linear_contact(k_node_N_per_mm), n_clamp))
    assert k == pytest.approx(k_ref, rel=0.01), (k, k_ref, k_rigid)


@pytest.mark.parametrize("mounting, mesh, message", [
    ({"clamp": "bolted"}, {}, "mounting.clamp = 'bolted': allowed values 'rigid', 'u_bolt'"),
    ({"clamp": "u_bolt"}, {}, "mounting.u_bolt_preload_N: missing (required)"),
    (u_bolt(0.0), {}, "mounting.u_bolt_preload_N = 0.0: allowed range (0, 5e+06]"),
    (u_bolt(-5.0), {}, "mounting.u_bolt_preload_N = -5.0: allowed range (0, 5e+06]"),
    (u_bolt(1e4, -1.0), {}, "mounting.u_bolt_stiffness_N_per_mm = -1.0: allowed range [0, 1e+09]"),
    ({**u_bolt(1e4), "clamp_plate_mass_kg": 0.0}, {},
     "mounting.clamp_plate_mass_kg = 0.0: allowed range (0, 1000]"),
    ({"u_bolt_preload_N": 1e4}, {}, "mounting.u_bolt_preload_N = 10000.0: only with clamp = 'u_bolt'"),
    (u_bolt(1e4), {"elements_per_half_clamp": 0},
     "mesh.elements_per_half_clamp = 0: allowed range [1, 100]"),
])
def test_bad_u_bolt_values_refused(mounting, mesh, message):
    doc = flat_leaf(mounting, linear_contact(1e4))
    doc["mesh"].update(mesh)
    with pytest.raises(DesignError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]").replace("+", r"\+")):
        design_from_dict(doc)


def test_gauges_inside_the_clamp_only_with_the_u_bolt_clamp():
    for clamp, ok in (({}, False), (u_bolt(1e4), True)):
        doc = flat_leaf(clamp, linear_contact(1e4))
        doc["gauge"] = [{"leaf": 1, "x_mm": 50.0}]
        if ok:
            spring = LeafSpring(design_from_dict(doc), quasi_static=True)
            spring.quasi_static([0.1 * MM], increment=0.1 * MM)
            field = spring.stress_field().leaf_view(0)        # the bottom fibre at x = 50 mm
            assert spring.outputs()["gauge"][0] == pytest.approx(
                np.interp(50 * MM, field["x0"], field["sigma_bottom"]), rel=0.05)
        else:
            with pytest.raises(DesignError, match=r"gauge\[1\].x_mm = 50.0: allowed \|x\| in \[100, 500\]"):
                design_from_dict(doc)


def test_u_bolt_needs_a_clamp_length():
    doc = flat_leaf(u_bolt(1e4), linear_contact(1e4))
    doc["geometry"]["clamp_length_mm"] = 0.0
    with pytest.raises(DesignError, match="needs geometry.clamp_length_mm > 0"):
        design_from_dict(doc)


def test_modal_fidelity_refuses_the_u_bolt_clamp():
    from leafspring_fmu.solid.modal_spring import ModalStructure
    design = design_from_dict(flat_leaf(u_bolt(1e4), linear_contact(1e4)))
    with pytest.raises(DesignError, match="mounting.clamp = 'u_bolt': the modal fidelity has the rigid clamp only"):
        ModalStructure(design, None, False)
