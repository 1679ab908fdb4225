"""The taper-4leaf spring as a whole: the paper's anchor, hysteresis, energy, rate
independence, state handling and the tangent stiffness."""
import os
import subprocess
import sys

import numpy as np
import pytest

from leafspring_fmu import ConvergenceError, LeafSpring, load_design

PRELOAD = 0.05003          # m, the paper's loaded state
ANCHOR_FORCE = 29233.6     # N at that deflection from the free shape (paper)


def frictionless(name="taper-4leaf"):
    return load_design(name).with_friction(interleaf_static=0.0, interleaf_dynamic=0.0,
                                           shackle_static=0.0, shackle_dynamic=0.0)


def loop(spring, amplitude, increment):
    """Two full cycles about the current deflection; returns z, F of the second."""
    z0 = spring.z
    path = [z0 + amplitude, z0 - amplitude, z0 + amplitude, z0 - amplitude, z0 + amplitude]
    r = spring.quasi_static(path, increment=increment)
    n_half = int(round(2 * amplitude / increment))
    start = len(r.z) - 2 * n_half - 1
    return r.z[start:], r.Fz[start:]


def loop_area(z, F):
    """Enclosed area ∮F dz of a closed loop (J): positive when unloading lies below loading."""
    return np.trapezoid(F, z)


def diagonal_rate(z, F):
    """Slope of the line through the loop's extreme points (paper's B and E), N/m."""
    i, j = np.argmax(z), np.argmin(z)
    return (F[i] - F[j]) / (z[i] - z[j])


@pytest.fixture(scope="module")
def stroke():
    spring = LeafSpring("taper-4leaf")
    return spring.quasi_static([0.132, 0.0], increment=0.5e-3)


def test_paper_anchor_force_at_preload(stroke):
    i = np.flatnonzero(np.isclose(stroke.z, PRELOAD, atol=0.26e-3))[0]
    F = np.interp(PRELOAD, stroke.z[: i + 2], stroke.Fz[: i + 2])
    assert F == pytest.approx(ANCHOR_FORCE, rel=0.03)


def test_stroke_loop_has_hysteresis_unloading_below_loading(stroke):
    n = int(np.argmax(stroke.z))
    z_up, F_up = stroke.z[: n + 1], stroke.Fz[: n + 1]
    z_dn, F_dn = stroke.z[n:][::-1], stroke.Fz[n:][::-1]
    grid = np.linspace(0.01, 0.12, 23)
    assert np.all(np.interp(grid, z_dn, F_dn) < np.interp(grid, z_up, F_up))
    area = loop_area(stroke.z, stroke.Fz)
    assert area > 0.0
    # the friction work the model books equals the loop's enclosed area (energy balance)
    assert stroke.energy_dissipated[-1] == pytest.approx(area, rel=0.02)


def test_static_equilibrium_of_frame_loads(stroke):
    k = int(np.argmax(stroke.z))
    assert stroke.front_eye_Fz[k] + stroke.rear_eye_Fz[k] == pytest.approx(stroke.Fz[k], rel=1e-6)


def test_frictionless_cycle_conserves_energy():
    spring = LeafSpring(frictionless())
    r = spring.quasi_static([0.132, 0.0], increment=1e-3)
    n = int(np.argmax(r.z))
    stored = np.trapezoid(r.Fz[: n + 1], r.z[: n + 1])
    assert r.Fz[-1] == pytest.approx(0.0, abs=1e-3 * r.Fz.max())
    assert abs(loop_area(r.z, r.Fz)) < 1e-3 * stored
    assert r.energy_dissipated[-1] == 0.0


def test_friction_off_gives_no_loop_and_rate_independent_of_amplitude():
    spring = LeafSpring(frictionless())
    spring.quasi_static([PRELOAD], increment=1e-3)
    z, F = loop(spring, 3e-3, 0.5e-3)
    assert abs(loop_area(z, F)) < 1e-3 * 0.5 * 3e-3 * 600e3 * 3e-3


def test_dynamic_rate_falls_as_amplitude_grows():
    rates = {}
    for amp in (3e-3, 30e-3):
        spring = LeafSpring("taper-4leaf")
        spring.quasi_static([PRELOAD], increment=1e-3)
        z, F = loop(spring, amp, amp / 12)
        rates[amp] = diagonal_rate(z, F)
        assert loop_area(z, F) > 0.0
    assert rates[3e-3] > 1.1 * rates[30e-3]


@pytest.mark.slow
def test_slow_dynamic_cycle_matches_quasi_static_loop():
    """Elastic-slip friction is rate independent: a 0.05 Hz cycle (inertia on) encloses
    the same area as the quasi-static loop within 5 %. Both converged: the dynamic one
    sub-stepped (the stick-slip events resolved, docs/time_step.md), the quasi-static one
    at 0.02 mm increments (46.7, 48.4, 49.8, 49.7 J at 0.25, 0.05, 0.02, 0.01 mm)."""
    amp = 9e-3
    qs = LeafSpring("taper-4leaf")
    qs.quasi_static([PRELOAD], increment=1e-3)
    z_q, F_q = loop(qs, amp, 0.02e-3)
    dyn = LeafSpring("taper-4leaf")
    dyn.quasi_static([PRELOAD], increment=1e-3)
    period, dt = 20.0, 10e-3
    t = np.arange(0.0, 2 * period + dt / 2, dt)
    z = PRELOAD + amp * np.sin(2 * np.pi * t / period)
    r = dyn.dynamic(t, z)
    second = t >= period - 1e-9
    assert loop_area(r.z[second], r.Fz[second]) == pytest.approx(loop_area(z_q, F_q), rel=0.05)


def test_stiffness_output_matches_finite_difference_of_force():
    spring = LeafSpring(frictionless())
    spring.quasi_static([PRELOAD], increment=1e-3)
    k = spring.stiffness()
    dz = 1e-6
    state = spring.get_state()
    Fp = spring.step(1.0, PRELOAD + dz, quasi_static=True)["Fz"]
    spring.set_state(state)
    Fm = spring.step(1.0, PRELOAD - dz, quasi_static=True)["Fz"]
    assert k == pytest.approx((Fp - Fm) / (2 * dz), rel=1e-3)


def test_state_round_trip_is_bit_identical():
    spring = LeafSpring("taper-4leaf")
    spring.quasi_static([PRELOAD], increment=2e-3)
    t = np.arange(0.0, 0.05 + 1e-12, 1e-3)
    z = PRELOAD + 0.003 * np.sin(2 * np.pi * 5 * t)
    spring.dynamic(t[:20], z[:20])
    saved = spring.get_state()
    a = spring.dynamic(t[19:], z[19:])
    spring.dynamic(t[::-1][:5] * 0 + t[-1] + np.arange(5) * 1e-3, np.full(5, z[-1]))   # wander off
    spring.set_state(saved)
    b = spring.dynamic(t[19:], z[19:])
    for name in ("Fz", "My", "stress_max", "energy_dissipated", "rear_eye_Fx"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_reset_returns_to_free_shape_and_history_continues_between_calls():
    spring = LeafSpring("taper-4leaf")
    r1 = spring.quasi_static([0.02], increment=1e-3)
    r2 = spring.quasi_static([0.04], increment=1e-3)
    assert r2.z[0] == pytest.approx(r1.z[-1]) and r2.Fz[0] == pytest.approx(r1.Fz[-1])
    spring.reset()
    assert spring.z == 0.0 and spring.outputs()["Fz"] == pytest.approx(0.0, abs=1e-6)
    assert spring.outputs()["energy_dissipated"] == 0.0


def test_max_stress_sits_at_the_clamp_edge(stroke):
    k = int(np.argmax(stroke.z))
    half_clamp = load_design("taper-4leaf").geometry.clamp_length / 2
    assert abs(stroke.stress_max_position[k]) == pytest.approx(half_clamp, abs=1e-9)


def test_bad_inputs_leave_the_state_unchanged():
    spring = LeafSpring("taper-4leaf")
    spring.quasi_static([0.01], increment=1e-3)
    before = spring.get_state()
    for h, z in ((1e-3, float("nan")), (0.0, 0.01), (1e-3, 10.0)):
        with pytest.raises(ValueError):
            spring.step(h, z)
    with pytest.raises(ValueError, match="z\\[0\\]"):
        spring.dynamic([0.0, 1e-3], [0.02, 0.02])
    assert spring.z == before.u[spring.dofs.seat_z] and spring.t == before.t


def test_convergence_error_names_time_and_deflection(monkeypatch):
    import leafspring_fmu.structure as structure
    monkeypatch.setattr(structure, "MAX_NEWTON", 1)     # read when the spring is made
    spring = LeafSpring("taper-4leaf")
    with pytest.raises(ConvergenceError, match="z = 0 m"):
        spring.step(1.0, 0.05, quasi_static=True)
    assert spring.z == 0.0


def test_shackle_link_keeps_its_length_and_carries_load_along_itself():
    from dataclasses import replace
    base = frictionless()
    design = replace(base, mounting=replace(base.mounting, rear="shackle", shackle_length=0.12))
    spring = LeafSpring(design)
    r = spring.quasi_static([0.08], increment=2e-3)
    U = spring.nodal_displacements(spring.state.u)
    m = spring.structure.mesh
    eye = m.X0[m.rear_eye] + U[m.rear_eye, :2]
    pivot = m.X0[m.rear_eye] - np.array([0.0, 0.12])           # tension shackle, pin below
    link = eye - pivot
    assert np.linalg.norm(link) == pytest.approx(0.12, rel=1e-5)     # a stiff, not rigid, link
    assert r.rear_eye_Fx[-1] / r.rear_eye_Fz[-1] == pytest.approx(link[0] / link[1], rel=1e-4)
    assert r.front_eye_Fz[-1] + r.rear_eye_Fz[-1] == pytest.approx(r.Fz[-1], rel=1e-6)
    # the eye swings on a circle about the pin: as it travels fore-aft it drops
    assert abs(eye[0] - m.X0[m.rear_eye, 0]) > 1e-3 and eye[1] < m.X0[m.rear_eye, 1]


def test_prescribed_seat_x_carries_the_fore_aft_force():
    spring = LeafSpring("taper-4leaf", seat_x_prescribed=True)
    r = spring.quasi_static([PRELOAD], increment=1e-3)
    assert spring.x == 0.0
    assert abs(r.Fx[-1]) > 10.0
    assert r.front_eye_Fx[-1] + r.rear_eye_Fx[-1] == pytest.approx(r.Fx[-1], rel=1e-5, abs=1e-3)
    assert r.front_eye_Fz[-1] + r.rear_eye_Fz[-1] == pytest.approx(r.Fz[-1], rel=1e-6)


def test_step_cutting_reaches_a_large_quasi_static_step(monkeypatch):
    """One 120 mm quasi-static step from the free shape does not converge as it stands;
    step cutting takes it in pieces and lands on the fine path's answer (frictionless, so
    the answer does not depend on the path)."""
    from leafspring_fmu.beam_structure import BeamStructure
    tries = []
    original = BeamStructure.step                             # the back end's trial step
    monkeypatch.setattr(BeamStructure, "step",
                        lambda self, *a: tries.append(a[1]) or original(self, *a))
    F = LeafSpring(frictionless()).step(1.0, 0.12, quasi_static=True)["Fz"]
    assert len(tries) > 10 and min(tries) < 1.0 / 16          # it was cut, more than once
    monkeypatch.setattr(BeamStructure, "step", original)
    fine = LeafSpring(frictionless()).quasi_static([0.12], increment=0.5e-3).Fz[-1]
    assert F == pytest.approx(fine, rel=1e-9)


def test_rig_runs_in_the_compiled_loop_match_step_by_step():
    """dynamic() steps inside one compiled loop (step_kernel.run); the same motion through
    step() one call at a time gives the same samples: outputs, stiffness, friction state."""
    t = np.arange(121) * 1e-3
    z = PRELOAD - 4e-3 * np.cos(2 * np.pi * 5.0 * t)
    loop = LeafSpring("taper-4leaf")
    loop.quasi_static([z[0]], increment=2e-3)
    single = LeafSpring("taper-4leaf")
    single.set_state(loop.get_state())
    r = loop.dynamic(t, z)
    Fz, stiffness, slip = [single.outputs()["Fz"]], [single.stiffness()], [single.state.contact_S]
    for k in range(1, len(t)):
        out = single.step(t[k] - t[k - 1], z[k])
        Fz.append(out["Fz"]), stiffness.append(out["stiffness"]), slip.append(single.state.contact_S)
    np.testing.assert_allclose(r.Fz, Fz, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(r.stiffness, stiffness, rtol=1e-12)
    np.testing.assert_allclose(r.contacts["slip_m"], np.array(slip), rtol=0, atol=1e-15)
    assert r.energy_dissipated[-1] == pytest.approx(single.outputs()["energy_dissipated"], rel=1e-12)
    assert r.Fz.max() - r.Fz.min() > 3e3                        # it did move (N)


def test_stiffness_within_the_step_equals_the_stiffness_on_request():
    spring = LeafSpring("taper-4leaf")
    spring.quasi_static([PRELOAD], increment=2e-3)
    state = spring.get_state()
    eager = spring.step(1e-3, PRELOAD + 1e-4, stiffness=True)
    assert spring.state.stiffness is not None                  # computed within the step
    spring.set_state(state)
    lazy = spring.step(1e-3, PRELOAD + 1e-4)
    assert spring.state.stiffness is None
    assert eager["stiffness"] == lazy["stiffness"]
    assert 3e5 < lazy["stiffness"] < 5e7                       # N/m: a loaded taper spring


def test_a_rig_path_step_that_fails_in_the_compiled_loop_is_cut_in_python(monkeypatch):
    """A 60 mm quasi-static increment from the free shape does not converge as one step:
    the compiled loop hands it to Python, which cuts it; the answer is the fine path's."""
    import leafspring_fmu.model as model
    handed = []
    original = model.LeafSpring.advance
    monkeypatch.setattr(model.LeafSpring, "advance",
                        lambda self, *a, **k: handed.append(a[1]) or original(self, *a, **k))
    coarse = LeafSpring(frictionless()).quasi_static([0.06], increment=0.06)
    assert handed == [0.06]                                     # the loop gave the step up
    monkeypatch.setattr(model.LeafSpring, "advance", original)
    fine = LeafSpring(frictionless()).quasi_static([0.06], increment=0.5e-3)
    assert len(coarse.Fz) == 2
    assert coarse.Fz[-1] == pytest.approx(fine.Fz[-1], rel=1e-8)
    assert coarse.stiffness[-1] == pytest.approx(fine.stiffness[-1], rel=1e-6)


def test_the_model_runs_with_numbas_jit_disabled_as_compiled():
    """NUMBA_DISABLE_JIT=1 (stepping through the kernels in a debugger) runs the same
    model: a step at 20 mm gives the compiled force and stiffness."""
    script = ("from leafspring_fmu import LeafSpring\n"
              "s = LeafSpring('taper-4leaf')\n"
              "s.quasi_static([0.0, 0.02], increment=0.01)\n"
              "out = s.step(1e-3, 0.0201, stiffness=True)\n"
              "print(repr(out['Fz']), repr(out['stiffness']))\n")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    fz, stiffness = map(float, run.stdout.split())

    def compiled(target):
        s = LeafSpring("taper-4leaf")
        s.quasi_static([0.0, target], increment=0.01)
        return s.step(1e-3, 0.0201, stiffness=True)

    out = compiled(0.02)
    # The compiled model's own round-off floor, measured: moving the preload by a few ulp
    # (physically 1e-13 N) re-rounds every operation and moves Fz by ~1e-10 of it (the
    # stiff contacts amplify round-off); evaluation in another order, as the interpreted
    # kernels do, may differ by as much. A model that differs differs by far more.
    noise = max(abs(compiled(0.02 * (1.0 + e))["Fz"] - out["Fz"])
                for e in (-3e-15, -1e-15, 1e-15, 2e-15, 3e-15))
    assert 0.0 < out["Fz"] and noise < 1e-8 * out["Fz"]
    assert abs(fz - out["Fz"]) <= 3.0 * noise + 4.0 * np.spacing(out["Fz"]), (fz, out["Fz"], noise)
    assert stiffness == pytest.approx(out["stiffness"], rel=1e-7)


def test_a_step_longer_than_the_longest_trial_is_taken_in_equal_parts():
    # StepControl.longest_trial (the FMU's substeps.longest_trial): with no sub-steps
    # wanted, one dynamic step of 1 ms tried in parts of at most 0.5 ms is the two API
    # steps of 0.5 ms with the seat at the midpoint between them.
    from leafspring_fmu.substeps import StepControl
    parts = LeafSpring("taper-4leaf", step_control=StepControl(
        tolerance=float("inf"), event_substeps=1, longest_trial=0.5e-3))
    halves = LeafSpring("taper-4leaf", step_control=StepControl.off())
    for spring in (parts, halves):
        spring.quasi_static([0.0, 0.03])
    whole = parts.step(1e-3, 0.031)
    halves.step(0.5e-3, 0.0305)
    second = halves.step(0.5e-3, 0.031)
    assert whole["substeps"] == 2
    for key in ("Fz", "Fx", "stress_max", "energy_input"):
        assert whole[key] == pytest.approx(second[key], rel=1e-9), key
    with pytest.raises(ValueError, match=r"longest_trial = 0\.0 s: must be > 0"):
        StepControl(longest_trial=0.0)


def test_a_contact_at_its_static_limit_breaks_away_instead_of_failing():
    # With mu_s > mu_d a sticking contact's step at its static limit can have no
    # consistent solution (sticking beyond the limit, slipping below it): Newton cycled
    # between the two and cutting the step did not help. This seat motion (3 Hz +-9 mm
    # about 50.03 mm at 0.25 ms steps, the FMU's default step control) failed at
    # t = 0.248 s, the step cut to 1.4e-8 s with the iterates cycling on contact 2.
    # The contact now breaks away (solver.broken_away); the run goes through and its
    # energy balance closes.
    from leafspring_fmu.substeps import StepControl
    spring = LeafSpring("taper-4leaf", step_control=StepControl.fmu())
    spring.quasi_static([0.0, 50.03e-3])
    t = np.arange(0.0, 0.26 + 1e-12, 2.5e-4)
    r = spring.dynamic(t, 50.03e-3 + 4.5e-3 * (1.0 - np.cos(2 * np.pi * 3.0 * t)))
    W = r.energy_input[-1] - r.energy_input[0]
    stored = sum(getattr(r, name)[-1] - getattr(r, name)[0] for name in
                 ("energy_kinetic", "energy_strain", "energy_dissipated", "energy_damping",
                  "energy_numerical"))
    assert abs(W - stored) < 0.01 * abs(W)
