"""Eye bushings and the shackle link (docs/specification.md §4.4) against closed forms.

A flat constant-thickness leaf (front eye, rear slider, rigid clamp of length c, no
friction) loaded at the seat: each half is a cantilever of length a = L − c/2 from the
clamp edge with the eye load F/2 at its end, k_leaf = 2·3EI/a³ (tests/test_closed_forms.py).

- radial bushings: the seat is held level, so each half is in series with its eye's
  bushing and the halves are in parallel, k = Σ 1/(a³/(3EI) + 1/k_b); with k_b at both
  eyes each eye sinks by F/(2k_b) and 1/k = 1/k_leaf + 1/(2k_b);
- torsional bushings k_t at both eyes (radially rigid): each half is a cantilever whose
  end is held vertically and turned back by k_t. With w = A s² + B s³ (clamped at s = 0),
  w(a) = δ and EI·w''(a) = −k_t·w'(a): k_half = 12·EI·(EI + k_t·a) / (a³·(4EI + k_t·a)),
  which is 3EI/a³ for k_t = 0 and 12EI/a³ (guided end) for k_t → ∞.
"""
from __future__ import annotations

import math

import pytest

from leafspring_fmu import DesignError, LeafSpring
from leafspring_fmu.design import design_from_dict

E, WIDTH, MM = 200e9, 0.090, 1e-3
L, T, CLAMP = 0.500, 0.020, 0.100
EI = E * WIDTH * T**3 / 12.0
A = L - 0.5 * CLAMP
K_LEAF = 2.0 * 3.0 * EI / A**3
FRICTIONLESS = {"interleaf_static": 0.0, "interleaf_dynamic": 0.0,
                "shackle_static": 0.0, "shackle_dynamic": 0.0}


def flat(mounting: dict):
    return design_from_dict({
        "name": "flat", "geometry": {"width_mm": WIDTH / MM, "clamp_length_mm": CLAMP / MM,
                                     "camber_mm": 0.0},
        "leaf": [{"front_length_mm": L / MM, "thickness_centre_mm": T / MM}],
        "friction": dict(FRICTIONLESS), "mesh": {"elements_per_half_leaf": 24},
        "mounting": mounting})


def rate(mounting: dict) -> tuple[float, object]:
    spring = LeafSpring(flat(mounting))
    z = 0.1 * MM
    r = spring.quasi_static([z], increment=z)
    return r.Fz[-1] / r.z[-1], r


@pytest.mark.parametrize("keys, k_front, k_rear", [
    ({"bushing_radial_N_per_mm": 2000.0}, 2e6, 2e6),
    ({"front_bushing_radial_N_per_mm": 1500.0}, 1.5e6, math.inf),
    ({"rear_bushing_radial_N_per_mm": 1000.0}, math.inf, 1e6),
    ({"bushing_radial_N_per_mm": 2000.0, "rear_bushing_radial_N_per_mm": 800.0}, 2e6, 0.8e6),
], ids=["both eyes", "front eye", "rear eye (slider)", "rear overrides both"])
def test_radial_bushings_are_springs_in_series_with_the_leaf(keys, k_front, k_rear):
    """The seat is held level, so each half (3EI/a³) is in series with its own eye's
    bushing and the halves are in parallel; for equal bushings k_b this is the series
    form 1/k = 1/k_leaf + 1/(2k_b)."""
    k, r = rate(keys)
    k_half = 3.0 * EI / A**3
    k_f, k_r = (1.0 / (1.0 / k_half + 1.0 / k_b) for k_b in (k_front, k_rear))
    k_ref = k_f + k_r
    if k_front == k_rear:
        assert k_ref == pytest.approx(1.0 / (1.0 / K_LEAF + 1.0 / (2.0 * k_front)), rel=1e-12)
    assert k_ref < 0.95 * K_LEAF                         # the bushings matter here
    assert k == pytest.approx(k_ref, rel=0.01), (k, k_ref)
    assert r.stiffness[-1] == pytest.approx(k_ref, rel=0.01)
    # each eye carries its half's load; the frame loads are the bushings' forces
    assert r.front_eye_Fz[-1] == pytest.approx(k_f / k_ref * r.Fz[-1], rel=0.01)
    assert r.rear_eye_Fz[-1] == pytest.approx(k_r / k_ref * r.Fz[-1], rel=0.01)


def test_torsional_bushings_turn_the_eyes_back():
    k_t = EI / A                                          # N·m/rad: k_t·a/EI = 1
    k, _ = rate({"bushing_torsional_N_m_per_deg": k_t * math.pi / 180.0})
    k_half = 12.0 * EI * (EI + k_t * A) / (A**3 * (4.0 * EI + k_t * A))
    assert k_half == pytest.approx(3.0 * EI / A**3 * 8.0 / 5.0)      # 12·2/(4+1)/3 = 8/5
    assert k == pytest.approx(2.0 * k_half, rel=0.01), (k, 2 * k_half)


def test_rigid_pins_without_bushing_keys():
    k, _ = rate({})
    assert k == pytest.approx(K_LEAF, rel=0.01)
    assert flat({}).mounting.front_bushing.rigid and flat({}).mounting.rear_bushing.rigid


@pytest.mark.parametrize("key, value", [
    ("bushing_radial_N_per_mm", 0.0), ("front_bushing_radial_N_per_mm", -5.0),
    ("rear_bushing_torsional_N_m_per_deg", 0.0), ("bushing_damping_N_s_per_mm", -1.0),
])
def test_bad_bushing_rate_names_key_and_value(key, value):
    with pytest.raises(DesignError, match=rf"mounting\.{key} = {value!r}: allowed range"):
        flat({key: value})


def test_modal_fidelity_refuses_bushings():
    with pytest.raises(DesignError, match="front_bushing: the modal fidelity has rigid eye pins"):
        LeafSpring(flat({"bushing_radial_N_per_mm": 2000.0}), fidelity="modal")


# ---------------------------------------------------------------- shackle link and its pins

PIN_RADIUS_MM = 15.0


def shackle_spring(pin_radius_mm: float, fidelity: str = "beam", **options) -> LeafSpring:
    """taper-4leaf on a tension shackle (120 mm), no interleaf friction: the pins are
    the only friction (shackle coefficients 0.4 / 0.3 of the design)."""
    from dataclasses import replace
    from leafspring_fmu import load_design
    d = load_design("taper-4leaf")
    d = replace(d, mounting=replace(d.mounting, rear="shackle", pin_radius=pin_radius_mm * MM))
    spring = LeafSpring(d, fidelity=fidelity, **options)
    spring.set_parameters(interleaf_static=0.0, interleaf_dynamic=0.0)
    return spring


def loop(spring, preload=0.05, amplitude=0.01):
    spring.quasi_static([preload], increment=2e-3)
    r = spring.quasi_static([preload + amplitude, preload - amplitude, preload + amplitude,
                             preload - amplitude], increment=1e-3)
    from leafspring_fmu import rig
    cycle = rig.last_cycle(r.z)
    return r, rig.loop_metrics(r.z[cycle], r.Fz[cycle]), cycle


@pytest.mark.parametrize("fidelity", ["beam", "modal"])
def test_shackle_pin_friction_dissipates_its_loop_and_slips_at_coulomb(fidelity, tmp_path_factory):
    options = {"cache_dir": tmp_path_factory.mktemp("reduced")} if fidelity == "modal" else {}
    spring = shackle_spring(PIN_RADIUS_MM, fidelity, **options)
    r, m, cycle = loop(spring)
    dissipated = r.energy_dissipated[cycle.stop - 1] - r.energy_dissipated[cycle.start]
    assert m.loop_area > 0.5                                      # J
    assert m.loop_area == pytest.approx(dissipated, rel=0.03), (m.loop_area, dissipated)
    # the last leg unloads: both pins slip, each at μ_d·N with N the link's axial force
    f_eye, f_frame, _, _, stick_eye, stick_frame = spring.state.pins
    N = math.hypot(r.rear_eye_Fx[-1], r.rear_eye_Fz[-1])
    assert not stick_eye and not stick_frame
    assert abs(f_eye) == pytest.approx(0.3 * N, rel=0.01)
    assert abs(f_frame) == pytest.approx(0.3 * N, rel=0.01)
    # without a pin radius the pins do not rub: no loop
    free, mf, _ = loop(shackle_spring(0.0, fidelity, **options))
    assert abs(mf.loop_area) < 0.01 * m.loop_area
    assert free.energy_dissipated[-1] == pytest.approx(0.0, abs=1e-6)


def test_bad_pin_radius_names_key_and_value():
    with pytest.raises(DesignError, match=r"mounting\.pin_radius_mm = -1\.0: allowed range \[0, 100\]"):
        flat({"rear": "shackle", "pin_radius_mm": -1.0})
