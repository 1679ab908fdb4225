"""Wind-up: the seat (axle) rotation θ as a prescribed input (docs/specification.md §4.4).

References, each computed here:

- flat constant-thickness leaf, front pin, rear frictionless slider, rigid clamp of length
  c turned by θ about the seat point: each half is a propped cantilever of length
  a = L − c/2 (clamped at the clamp edge, which rotates by θ and moves by θ·c/2, pinned
  at the eye), so the wind-up rate is k_θ = 6·EI·L²/a³ and each eye carries 3·EI·L·θ/a³
  (derivation in docs/specification.md §9, "Wind-up of a flat leaf");
- the wind-up loop of taper-4leaf with friction: over a closed cycle of θ at a fixed
  deflection the work of the seat, ∮M dθ, is the friction work the contacts and the
  rear eye commit (energy balance); without friction the loop has no area;
- bad input: θ beyond the design's [travel] windup_limit_deg.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from leafspring_fmu import DesignError, LeafSpring, load_design, rig
from leafspring_fmu.cli import main
from leafspring_fmu.design import design_from_dict
from leafspring_fmu.limits import WINDUP_LIMIT_DEG

E = 200e9
WIDTH, MM = 0.090, 1e-3
FLAT_L, FLAT_T = 0.500, 0.020
FLAT_EI = E * WIDTH * FLAT_T**3 / 12.0
FRICTIONLESS = {"interleaf_static": 0.0, "interleaf_dynamic": 0.0,
                "shackle_static": 0.0, "shackle_dynamic": 0.0}
PRELOAD = 0.05003


def flat_design(clamp_mm: float, travel: dict | None = None):
    doc = {"name": "flat", "geometry": {"width_mm": WIDTH / MM, "clamp_length_mm": clamp_mm,
                                        "camber_mm": 0.0},
           "leaf": [{"front_length_mm": FLAT_L / MM, "thickness_centre_mm": FLAT_T / MM}],
           "friction": dict(FRICTIONLESS), "mesh": {"elements_per_half_leaf": 24}}
    if travel:
        doc["travel"] = travel
    return design_from_dict(doc)


@pytest.mark.parametrize("clamp_mm", [0.0, 100.0])
def test_flat_leaf_windup_rate_is_the_propped_cantilever(clamp_mm):
    a = FLAT_L - 0.5 * clamp_mm * MM
    k_theta = 6.0 * FLAT_EI * FLAT_L**2 / a**3               # N·m/rad
    eye = 3.0 * FLAT_EI * FLAT_L / a**3                      # N/rad at each eye
    if clamp_mm == 0.0:     # a simply supported span 2L with a central couple: θ = M·2L/(12EI)
        assert k_theta == pytest.approx(12.0 * FLAT_EI / (2 * FLAT_L), rel=1e-12)
    spring = LeafSpring(flat_design(clamp_mm))
    theta = 1e-3
    r = spring.quasi_static([0.0, 0.0], theta=[theta, -theta], theta_increment=theta)
    np.testing.assert_allclose(r.theta, [0.0, theta, 0.0, -theta], atol=1e-15)
    M = rig.windup_moment(r)                                 # ISO pitch sign
    assert M[1] == pytest.approx(k_theta * theta, rel=0.01), (M[1], k_theta * theta)
    assert M[3] == pytest.approx(-k_theta * theta, rel=0.01)
    # θ > 0 (front of the seat down) pulls the front eye down and lifts the rear one;
    # the seat carries no net vertical force
    assert r.front_eye_Fz[1] == pytest.approx(-eye * theta, rel=0.01)
    assert r.rear_eye_Fz[1] == pytest.approx(eye * theta, rel=0.01)
    assert abs(r.Fz[1]) < 1e-4 * eye * theta
    assert spring.theta == pytest.approx(-theta)


def test_windup_turns_the_clamp_rigidly_about_the_seat_point():
    """Clamp nodes' displacements are those of a rigid rotation about the seat point
    (finite θ: the exact rotation, not its linearisation)."""
    spring = LeafSpring(flat_design(100.0))
    theta = 0.05
    spring.quasi_static([0.0], theta=[theta], theta_increment=0.01)
    s = spring.structure
    X = s.mesh.X0[s.mesh.clamp_nodes]
    seat = np.array([spring.x, 0.0]) + np.array([0.0, spring.z])
    centre = np.array([0.0, X[0, 1] - 0.5 * FLAT_T])         # bottom of the leaf at x = 0
    c, sn = math.cos(-theta), math.sin(-theta)               # the model's counter-clockwise
    expected = centre + seat + (X - centre) @ np.array([[c, sn], [-sn, c]])
    moved = X + spring.nodal_displacements(spring.state.u)[s.mesh.clamp_nodes, :2]
    np.testing.assert_allclose(moved, expected, atol=1e-12)
    np.testing.assert_allclose(spring.nodal_displacements(spring.state.u)[s.mesh.clamp_nodes, 2], -theta)


@pytest.fixture(scope="module")
def taper_loops():
    """taper-4leaf at the paper's preload turned by ±1.5 deg, with and without friction."""
    out = {}
    for name, friction in (("friction", None), ("frictionless", FRICTIONLESS)):
        spring = LeafSpring("taper-4leaf")
        if friction:
            spring.set_parameters(**friction)
        out[name] = rig.windup_loop(spring, PRELOAD, math.radians(1.5), increment=1e-3,
                                    cycles=1)
    return out


def test_taper_windup_loop_energy_balance(taper_loops):
    result, m = taper_loops["friction"]
    cycle = rig.last_cycle(result.theta)
    dissipated = result.energy_dissipated[cycle.stop - 1] - result.energy_dissipated[cycle.start]
    assert m.loop_area > 0.0
    assert m.loop_area == pytest.approx(dissipated, rel=0.03), (m.loop_area, dissipated)
    np.testing.assert_allclose(result.z, PRELOAD, atol=1e-12)     # the deflection stays


def test_taper_windup_friction_widens_and_stiffens_the_loop(taper_loops):
    result, m = taper_loops["friction"]
    free, mf = taper_loops["frictionless"]
    assert abs(mf.loop_area) < 0.02 * m.loop_area
    assert m.dynamic_rate > mf.dynamic_rate
    # frictionless: the loop's diagonal is its tangent at θ = 0 (a linear spring to 1 %)
    assert mf.static_rate == pytest.approx(mf.dynamic_rate, rel=0.01)


def test_rig_command_writes_the_windup_loop(tmp_path, capsys):
    assert main(["rig", "taper-4leaf", "--windup-deg", "1", "--increment-mm", "1",
                 "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "wind-up ±1 deg" in text and "loop area" in text
    header = (tmp_path / "windup.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["theta_deg", "windup_moment_N_m", "deflection_mm", "force_N"]
    data = np.loadtxt(tmp_path / "windup.csv", delimiter=",", skiprows=1)
    assert data[:, 0].max() == pytest.approx(1.0) and data[:, 0].min() == pytest.approx(-1.0)
    assert (tmp_path / "windup.png").stat().st_size > 10_000
    assert main(["rig", "taper-4leaf", "--windup-deg", "7", "--out", str(tmp_path)]) == 2
    assert "--windup-deg 7: allowed range (0, 6]" in capsys.readouterr().err


# ---------------------------------------------------------------- bad input and defaults

def test_windup_limit_key_and_default():
    assert load_design("taper-4leaf").windup_limit == pytest.approx(math.radians(WINDUP_LIMIT_DEG))
    assert WINDUP_LIMIT_DEG == 6.0
    assert flat_design(0.0, {"windup_limit_deg": 2.5}).windup_limit == pytest.approx(math.radians(2.5))
    for bad in (0.0, -1.0, 46.0):
        with pytest.raises(DesignError, match=rf"travel.windup_limit_deg = {bad!r}: allowed range \(0, 45\]"):
            flat_design(0.0, {"windup_limit_deg": bad})


def test_theta_beyond_the_windup_limit_is_refused_and_the_state_kept():
    spring = LeafSpring(flat_design(0.0, {"windup_limit_deg": 2.0}))
    spring.quasi_static([1e-3], theta=[0.01], theta_increment=0.01)
    before = spring.get_state()
    for call in (lambda: spring.step(1e-3, 1e-3, theta_end=0.05),
                 lambda: spring.quasi_static([1e-3], theta=[-0.05]),
                 lambda: spring.dynamic([0.0, 1e-3], [1e-3, 1e-3], theta=[0.01, 0.05])):
        with pytest.raises(ValueError, match=r"seat rotation theta.* allowed range \[-0.0349066, "
                                             r"0.0349066\] rad \(±2 deg, design travel: windup_limit_deg\)"):
            call()
        np.testing.assert_array_equal(spring.state.u, before.u)
    with pytest.raises(ValueError, match=r"seat rotation theta\[1\] = nan rad: must be finite"):
        spring.dynamic([0.0, 1e-3], [1e-3, 1e-3], theta=[0.01, float("nan")])
    with pytest.raises(ValueError, match="one rotation for every deflection"):
        spring.quasi_static([1e-3, 2e-3], theta=[0.0])


# ---------------------------------------------------------------- the modal fidelity

def test_modal_fidelity_winds_up_like_the_beam(tmp_path_factory):
    """The Craig–Bampton leaves turned with the seat: frictionless, their wind-up rate at
    the paper's preload is the beam fidelity's within 5 % (the two differ by about 2 % in
    the vertical rate, docs/solid.md); with friction the loop's area is the friction work
    (energy balance)."""
    cache = tmp_path_factory.mktemp("reduced")
    loops = {}
    for fidelity in ("beam", "modal"):
        for friction in (True, False):
            spring = LeafSpring("taper-4leaf", fidelity=fidelity,
                                **({"cache_dir": cache} if fidelity == "modal" else {}))
            if not friction:
                spring.set_parameters(**FRICTIONLESS)
            loops[fidelity, friction] = rig.windup_loop(spring, PRELOAD, math.radians(1.0),
                                                        increment=2e-3)
    beam, modal = loops["beam", False][1], loops["modal", False][1]
    assert modal.dynamic_rate == pytest.approx(beam.dynamic_rate, rel=0.05), (modal, beam)
    result, m = loops["modal", True]
    cycle = rig.last_cycle(result.theta)
    dissipated = result.energy_dissipated[cycle.stop - 1] - result.energy_dissipated[cycle.start]
    assert m.loop_area == pytest.approx(dissipated, rel=0.03)
    assert abs(modal.loop_area) < 0.02 * m.loop_area
