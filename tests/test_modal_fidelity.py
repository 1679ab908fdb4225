"""LeafSpring(design, fidelity="modal"): Craig–Bampton leaves in co-rotated half-leaf frames,
against the beam fidelity and the solid pipeline's own linear spring (coarse mesh).

Numbers measured on taper-4leaf, coarse (docs/solid.md, "Modal fidelity in the spring model").
"""
from __future__ import annotations

import numpy as np
import pytest

from leafspring_fmu import LeafSpring, load_design
from leafspring_fmu.solid.corotated import corotated_halves
from leafspring_fmu.solid.modal_spring import ModalLeafSpring

PRELOAD = 0.05003


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("reduced")


@pytest.fixture(scope="module")
def design():
    return load_design("taper-4leaf")


@pytest.fixture(scope="module")
def modal(design, cache):
    return LeafSpring(design, fidelity="modal", cache_dir=cache)


@pytest.fixture(scope="module")
def beam(design):
    return LeafSpring(design)


def test_factory(design, modal, beam):
    assert type(beam) is LeafSpring and beam.fidelity == "beam"
    assert isinstance(modal, ModalLeafSpring) and modal.fidelity == "modal"
    with pytest.raises(ValueError, match="fidelity"):
        LeafSpring(design, fidelity="solid")


@pytest.mark.parametrize("station_spacing", [None, 0.1])
def test_half_body_tangent_and_rigid_motion(modal, design, cache, station_spacing):
    """The half-bodies' tangent (analytic in the local coordinates, the frame's part by
    complex steps) against central differences of their force, with the tip pads' interface
    nodes and with the contact stations' (30 coordinates per half instead of 13)."""
    spring = modal if station_spacing is None else LeafSpring(
        design, fidelity="modal", cache_dir=cache, station_spacing=station_spacing)
    hb = spring.structure.halves
    rng = np.random.default_rng(1)
    U = rng.normal(size=(len(hb.leaf), hb.K.shape[1])) * 2e-3
    U[:, 2::3] *= 50.0
    Z = np.zeros_like(U)
    f, K, _, _ = corotated_halves(hb.X0, hb.n_node, hb.n_q, U, hb.K, hb.H, hb.offset, True, Z, 0.0, 0.0)
    eps, worst = 1e-7, 0.0
    for k in range(hb.K.shape[1]):
        up, um = U.copy(), U.copy()
        up[:, k] += eps
        um[:, k] -= eps
        fd = (corotated_halves(hb.X0, hb.n_node, hb.n_q, up, hb.K, hb.H, hb.offset, True, Z, 0.0, 0.0)[0]
              - corotated_halves(hb.X0, hb.n_node, hb.n_q, um, hb.K, hb.H, hb.offset, True, Z, 0.0, 0.0)[0]) / (2 * eps)
        worst = max(worst, np.abs(fd - K[:, :, k]).max())
    assert worst < 1e-6 * np.abs(K).max()
    assert np.abs(K - K.transpose(0, 2, 1)).max() < 1e-12 * np.abs(K).max()   # conservative
    # a rigid rotation of 0.3 rad (and a translation) of every half-body: no force
    th = 0.3
    Ur = np.zeros_like(U)
    for h in range(len(hb.leaf)):
        r = hb.X0[h, :hb.n_node[h]] - hb.X0[h, 0]
        Ur[h, 0:3 * hb.n_node[h]:3] = np.cos(th) * r[:, 0] - np.sin(th) * r[:, 1] - r[:, 0] + 0.01
        Ur[h, 1:3 * hb.n_node[h]:3] = np.sin(th) * r[:, 0] + np.cos(th) * r[:, 1] - r[:, 1] - 0.02
        Ur[h, 2:3 * hb.n_node[h]:3] = th
    fr = corotated_halves(hb.X0, hb.n_node, hb.n_q, Ur, hb.K, hb.H, hb.offset, True, Z, 0.0, 0.0)[0]
    assert np.abs(fr).max() < 1e-4                       # N (K ~ 1e9: round-off)


def test_modes_split_into_halves(modal):
    assert modal.structure.halves.leak < 1e-8


def test_free_spring_frequencies(design, modal, beam):
    """About the free shape the modal LeafSpring is the solid pipeline's reduced spring
    (same tangent: contacts with zero slope), and within 5 % of the beam (measured +1.1 %)."""
    from leafspring_fmu.solid.spring import free_spring_modes, reduced_structure
    modal.reset()
    f_modal, _ = modal.modes(6)
    f_cb = free_spring_modes(reduced_structure(modal.structure.reduced), design, 6).frequencies
    np.testing.assert_allclose(f_modal, f_cb, rtol=1e-6)
    f_beam, _ = beam.modes(6)
    np.testing.assert_allclose(f_modal, f_beam, rtol=0.05)
    assert np.all(f_modal > f_beam)                      # the rigid clamp's Poisson stiffening
    np.testing.assert_allclose(f_modal[::2], [39.20, 44.34, 50.68], atol=0.02)


def test_stroke_from_free_state(modal, beam):
    """132 mm from the free state: force within 2.5 % of the beam along the path (measured
    +1.0 % at 10 mm, +1.6 % at 50 mm, +2.2 % at 110 mm, +0.7 % at 132 mm; with ν = 0 it is
    +0.1 %, +0.6 %, +1.2 %, −0.3 %: the rest is the rigid clamp's Poisson stiffening of the
    3D leaves). Shackle travel −3.9 mm in both at 10 mm, −26.9 / −23.7 mm at 132 mm."""
    modal.reset()
    beam.reset()
    rm = modal.quasi_static([0.132], increment=2e-3)
    rb = beam.quasi_static([0.132], increment=2e-3)
    np.testing.assert_allclose(rm.z, rb.z)
    sel = rm.z > 0.005
    err = rm.Fz[sel] / rb.Fz[sel] - 1.0
    assert 0.0 < err.min() and err.max() < 0.025
    i = np.argmin(abs(rm.z - PRELOAD))
    assert rm.Fz[i] / rb.Fz[i] - 1 == pytest.approx(0.016, abs=0.003)
    assert abs(rm.stress_max[i] / rb.stress_max[i] - 1) < 0.02
    j = np.argmin(abs(rm.z - 0.01))
    assert abs(rm.shackle_travel[j] / rb.shackle_travel[j] - 1) < 0.02
    assert abs(rm.shackle_travel[-1] - rb.shackle_travel[-1]) < 0.004
    # the force is the reaction of the structure: the eyes carry it
    assert abs(rm.Fz[-1] - rm.front_eye_Fz[-1] - rm.rear_eye_Fz[-1]) < 1e-6 * rm.Fz[-1]


def test_stroke_first_order_error(design, cache, beam):
    """Without the second-order path terms each half-body is linear in its chord frame: the
    camber's flattening lengthens the chords twice as fast as it should (a shallow arc's
    arc − chord is quadratic in its sagitta), so the shackle travels 33.6 mm instead of 23.7
    and the force error grows to +4.0 % near 110 mm."""
    lin = LeafSpring(design, fidelity="modal", cache_dir=cache, second_order=False)
    beam.reset()
    rl = lin.quasi_static([0.11], increment=5e-3)
    rb = beam.quasi_static([0.11], increment=5e-3)
    assert rl.Fz[-1] / rb.Fz[-1] - 1 == pytest.approx(0.040, abs=0.003)
    assert rl.shackle_travel[-1] - rb.shackle_travel[-1] < -0.006


@pytest.mark.parametrize("amplitude", [0.003, 0.01, 0.03])
def test_loops_about_preload(modal, beam, amplitude):
    """Loops about the 50.03 mm preload, ±3, ±10, ±30 mm: turning-point forces within 3 %
    (measured +1.1 … +2.0 %), peak stress within 5 % (−0.5 … +0.1 %); loop area within 10 %
    (+5.6 … +6.7 %: the slider's share is +8 %, as the shackle travels 7 % more per mm
    about the preload; the interleaf share is −2 %)."""
    out = []
    for s in (modal, beam):
        s.reset()
        s.quasi_static([PRELOAD], increment=2e-3)
        inc = amplitude / 6
        r = s.quasi_static([PRELOAD + amplitude, PRELOAD - amplitude, PRELOAD + amplitude],
                           increment=inc)
        cyc = slice(6, None)
        out.append((r.Fz[cyc].max(), r.Fz[cyc].min(), r.stress_max[cyc].max(),
                    np.trapezoid(r.Fz[cyc], r.z[cyc])))
    (fm, gm, sm, am), (fb, gb, sb, ab) = out
    assert 0.0 < fm / fb - 1 < 0.03
    assert 0.0 < gm / gb - 1 < 0.03
    assert abs(sm / sb - 1) < 0.05
    assert am > 0 and ab > 0 and abs(am / ab - 1) < 0.10


def test_stress_field_and_hot_spot(modal):
    modal.reset()
    modal.quasi_static([PRELOAD], increment=5e-3)
    out = modal.outputs()
    field = modal.stress_field()
    assert field.von_mises_nodal.max() == pytest.approx(out["stress_max"], rel=1e-12)
    assert 0.070 <= abs(out["stress_max_position"]) <= 0.110      # beside the clamp edge (75 mm)
    v = field.leaf_view(0)
    assert np.all(np.diff(v["x0"]) >= 0)
    # the camber flattens: top fibre in tension, bottom in compression; nearly uniform (taper)
    mid = (abs(v["x0"]) > 0.2) & (abs(v["x0"]) < 0.6)
    assert np.all(v["sigma_bottom"][mid] < 0) and np.all(v["sigma_top"][mid] > 0)
    assert np.ptp(v["von_mises"][mid]) < 0.25 * v["von_mises"][mid].max()
    # gauges: bottom fibre at ±100 mm on the main leaf, symmetric design
    assert out["gauge"][0] == pytest.approx(out["gauge"][1], rel=1e-3)   # (slider friction)
    assert abs(out["gauge"][0]) > 0.8 * out["stress_max"]


def test_dynamic_slow_motion_follows_quasi_static(design, cache):
    """A slow dynamic ramp (consistent Craig–Bampton mass) agrees with the static path."""
    s = LeafSpring(design, fidelity="modal", cache_dir=cache)
    s.quasi_static([0.02], increment=5e-3)
    t = np.arange(0, 41) * 1e-3
    z = 0.02 + 0.005 * np.sin(2 * np.pi * 2.0 * t)
    r = s.dynamic(t, z)
    q = LeafSpring(design, fidelity="modal", cache_dir=cache)
    q.quasi_static([0.02], increment=5e-3)
    rq = q.quasi_static([z[-1]], increment=1e-3)
    assert r.Fz[-1] == pytest.approx(rq.Fz[-1], rel=0.03)
    assert np.all(np.isfinite(r.Fz))


def test_reduced_body_file_option(design, modal):
    """The FMU can ship the reduced-body file: ``reduced_body=path`` loads it as is."""
    s = LeafSpring(design, fidelity="modal", reduced_body=modal.structure.reduced_body_path)
    modal.reset()
    assert s.structure.reduced.design_hash == modal.structure.reduced.design_hash
    np.testing.assert_allclose(s.modes(2)[0], modal.modes(2)[0])


def test_state_round_trip(modal):
    """get_state/set_state: the same steps from a snapshot give the same outputs."""
    modal.reset()
    modal.quasi_static([0.02], increment=5e-3)
    snap = modal.get_state()
    a = [modal.step(1e-3, 0.02 + 1e-3 * k)["Fz"] for k in range(1, 4)]
    modal.set_state(snap)
    b = [modal.step(1e-3, 0.02 + 1e-3 * k)["Fz"] for k in range(1, 4)]
    assert a == b and np.all(np.isfinite(a))


def test_fore_aft_seat_motion_needs_the_second_order_terms(design, cache):
    """1 mm of prescribed seat x from the free state: the front half carries ~50 kN of
    compression; Fx within 4 % of the beam (measured −2 %), 29 % high without the
    second-order terms (their P-δ stiffness)."""
    fx = []
    for kw in (dict(fidelity="modal", cache_dir=cache), dict(fidelity="modal", cache_dir=cache,
                                                             second_order=False), {}):
        s = LeafSpring(design, seat_x_prescribed=True, quasi_static=True, **kw)
        s.step(1.0, 0.0, x_end=0.0005)
        fx.append(s.step(1.0, 0.0, x_end=0.001)["Fx"])
    modal, first, beam = fx
    assert beam > 4e4
    assert abs(modal / beam - 1) < 0.04
    assert first / beam - 1 > 0.2


def test_reduced_body_of_another_design_is_refused(design, modal):
    from dataclasses import replace
    from leafspring_fmu import DesignError
    other = replace(design, material=replace(design.material, youngs_modulus=0.9 * design.material.youngs_modulus))
    with pytest.raises(DesignError, match="another design"):
        LeafSpring(other, fidelity="modal", reduced_body=modal.structure.reduced_body_path)
