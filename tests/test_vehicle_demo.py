"""vehicle_demo: ISO 2631-1 weightings and metrics, ISO 8608 roads, the truck models and the
co-simulation with the real leaf-spring FMUs (built once per session)."""
from __future__ import annotations

import argparse
import csv
import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import eigh

from vehicle_demo import comfort, cosim, roads, vehicles
from vehicle_demo.cli import main

# ISO 2631-1:1997 Table 3, weighting factors x 1000 at the one-third-octave centre frequencies
ISO2631_TABLE3 = [  # f (Hz), Wk, Wd
    (0.1, 31.2, 62.4), (0.125, 48.6, 97.3), (0.16, 79.0, 158), (0.2, 121, 243), (0.25, 182, 365),
    (0.315, 263, 530), (0.4, 352, 713), (0.5, 418, 853), (0.63, 459, 944), (0.8, 477, 992),
    (1.0, 482, 1011), (1.25, 484, 1008), (1.6, 494, 968), (2.0, 531, 890), (2.5, 631, 776),
    (3.15, 804, 642), (4.0, 967, 512), (5.0, 1039, 409), (6.3, 1054, 323), (8.0, 1036, 253),
    (10.0, 988, 202), (12.5, 902, 161), (16.0, 768, 125), (20.0, 636, 100), (25.0, 513, 80.0),
    (31.5, 405, 63.2), (40.0, 314, 49.4), (50.0, 246, 38.8), (63.0, 186, 29.5), (80.0, 132, 21.1),
]
FRICTIONLESS = {f"friction.{a}.{b}": 0.0 for a in ("interleaf", "shackle") for b in ("static", "dynamic")}


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs of the default truck's springs, built once."""
    return cosim.build_fmus(["taper-4leaf", "taper-rear"], tmp_path_factory.mktemp("fmu"))


# ------------------------------------------------------------------ ISO 2631-1

@pytest.mark.parametrize("f, wk, wd", ISO2631_TABLE3)
def test_weighting_gains_match_iso2631_table3(f, wk, wd):
    assert abs(comfort.weighting_response(f, "Wk")) == pytest.approx(wk / 1000, rel=0.01)
    assert abs(comfort.weighting_response(f, "Wd")) == pytest.approx(wd / 1000, rel=0.01)


def test_weighted_metrics_of_a_sine_match_closed_forms():
    fs, f, amp, duration, run_in = 1000.0, 6.3, 2.0, 45.0, 5.0   # 252 whole cycles after the run-in
    t = np.arange(int(duration * fs)) / fs
    m = comfort.metrics(amp * np.sin(2 * np.pi * f * t), fs, "Wk", discard_s=run_in)
    a_peak = amp * abs(comfort.weighting_response(f, "Wk"))  # 1.054 * amp
    assert abs(comfort.weighting_response(f, "Wk")) == pytest.approx(1.054, rel=1e-3)
    assert m.a_w == pytest.approx(a_peak / np.sqrt(2), rel=2e-3)
    assert m.vdv == pytest.approx(a_peak * (3 * (duration - run_in) / 8) ** 0.25, rel=2e-3)   # ∫sin⁴ = 3T/8
    # 1 s running r.m.s. of a sine: mean square 1/2 ± sin(ωτ)/(2ωτ) (6.3 cycles per window)
    wt = 2 * np.pi * f * comfort.MTVV_WINDOW_S
    assert m.mtvv == pytest.approx(a_peak * np.sqrt(0.5 + abs(np.sin(wt)) / (2 * wt)), rel=2e-3)
    assert m.crest_factor == pytest.approx(np.sqrt(2), rel=1e-2)


def test_comfort_scale_follows_annex_c():
    assert comfort.comfort_label(0.2) == "not uncomfortable"
    assert comfort.comfort_label(0.55) == "a little uncomfortable / fairly uncomfortable"
    assert comfort.comfort_label(3.0) == "extremely uncomfortable"


def test_comfort_command_prints_json_of_a_measured_signal(tmp_path, capsys):
    fs, f = 500.0, 1.0
    t = np.arange(int(20 * fs)) / fs
    path = tmp_path / "seat.csv"
    np.savetxt(path, np.column_stack([t, np.sin(2 * np.pi * f * t)]), delimiter=",",
               header="time_s,a_seat_m_s2", comments="")
    assert main(["comfort", str(path), "--column", "a_seat_m_s2", "--weighting", "Wk", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["a_w"] == pytest.approx(0.482 / np.sqrt(2), rel=0.01)            # Wk(1 Hz) = 0.482
    assert set(out) >= {"a_w", "vdv", "mtvv", "crest_factor"}
    assert main(["comfort", str(path), "--column", "a_z"]) == 2                 # names the column


# ------------------------------------------------------------------ ISO 8608

@pytest.mark.parametrize("road_class", ["A", "C", "E"])
def test_road_psd_matches_class_at_n0_with_slope_minus_two(road_class):
    road = roads.iso8608_profile(road_class, 4000.0, 0.05, seed=3)
    n, g = roads.estimate_psd(road, segment_m=200.0)
    gd0 = roads.class_gd_n0(road_class)
    near = (n > 0.07) & (n < 0.14)               # a band around n0 = 0.1 cycle/m
    ratio = g[near] / roads.iso8608_psd(n[near], road_class)
    assert np.mean(ratio) == pytest.approx(1.0, abs=0.10)
    assert float(np.exp(np.interp(np.log(0.1), np.log(n[near]), np.log(g[near])))) == pytest.approx(gd0, rel=0.10)
    fit = (n > 0.03) & (n < 2.0)
    slope = np.polyfit(np.log(n[fit]), np.log(g[fit]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)
    # r.m.s. elevation: σ² = Gd(n0) n0² (1/n_min − 1/n_max)
    sigma = np.sqrt(gd0 * 0.01 * (1 / roads.N_MIN - 1 / roads.N_MAX))
    assert np.std(road.z) == pytest.approx(sigma, rel=0.08)


def test_iso8608_class_values_and_bad_class():
    assert roads.class_gd_n0("A") == pytest.approx(16e-6)
    assert roads.class_gd_n0("C") == pytest.approx(256e-6)
    assert roads.class_gd_n0("H") == pytest.approx(262144e-6)
    with pytest.raises(ValueError, match="'Q'.*A, B, C"):
        roads.class_gd_n0("Q")


def test_rear_axle_sees_the_front_profile_one_wheelbase_later():
    road = roads.iso8608_profile("D", 200.0, 0.05, seed=2)
    v, wb = 15.0, 4.8
    t = np.linspace(1.0, 10.0, 901)
    zr, _ = roads.axle_inputs(road, v, t, [0.0, wb], x_start_m=wb)
    front_later, _ = roads.axle_inputs(road, v, t - wb / v, [0.0], x_start_m=wb)
    np.testing.assert_allclose(zr[1], front_later[0], atol=1e-12)


def test_discrete_events_have_their_heights():
    flat = roads.flat(20.0, 0.01)
    r = roads.with_events(flat, [roads.bump(5.0, 0.5, 0.05), roads.pothole(10.0, 0.6, 0.04),
                                 roads.cleat(15.0, 0.1, 0.02)])
    assert r.elevation(5.25) == pytest.approx(0.05, rel=1e-3)
    assert r.elevation(10.3) == pytest.approx(-0.04, rel=1e-3)
    assert r.elevation(15.05) == pytest.approx(0.02)
    assert r.elevation(2.0) == 0.0


def test_road_command_writes_profile_with_units(tmp_path):
    path = tmp_path / "road.csv"
    assert main(["road", "--road-class", "B", "--length-m", "500", "--dx-m", "0.1", "--seed", "4",
                 "--csv", str(path), "--no-plot"]) == 0
    with path.open() as fh:
        assert next(csv.reader(fh)) == ["x_m", "z_m"]
    back = roads.read_csv(path)
    assert back.x.size == 5000
    sigma = np.sqrt(64e-6 * 0.01 * (1 / roads.N_MIN - 1 / roads.N_MAX))
    assert np.std(back.z) == pytest.approx(sigma, rel=0.15)


# ------------------------------------------------------------------ vehicle models

def test_default_truck_loads_the_front_spring_at_the_paper_point():
    truck = vehicles.half_truck()
    per_spring = truck.static_loads() / 2
    assert per_spring[0] == pytest.approx(29233.6, rel=0.005)     # paper: 29,233.6 N at 50.03 mm
    g = vehicles.GRAVITY
    assert truck.static_tyre_loads().sum() == pytest.approx((14000 + 90 + 800 + 1300) * g)


def test_spring_mass_is_counted_once_total_mass_and_static_loads_are_the_data():
    """The FMU moves the leaves outside the clamp: the rigid axle lacks them, the body's
    inertia carries their motion with the frame, and the total mass and the static axle
    (tyre) loads are the vehicle's data: 14 t sprung, 90 kg seat, axles 0.8 t and 1.3 t
    (each with half its springs)."""
    from leafspring_fmu import LeafSpring
    truck = vehicles.half_truck()
    g = vehicles.GRAVITY
    for axle, design in zip(truck.axles, ("taper-4leaf", "taper-rear")):
        assert axle.leaf_mass == pytest.approx(LeafSpring(design).mass, rel=1e-12)
        assert 50.0 < axle.leaf_mass < axle.mass / 4
    m = truck.mass_vector()
    assert m[2:4].tolist() == pytest.approx([800.0 - 2 * truck.axles[0].leaf_mass,
                                             1300.0 - 2 * truck.axles[1].leaf_mass], rel=1e-12)
    assert truck.total_mass() == pytest.approx(14000.0 + 90.0 + 800.0 + 1300.0, rel=1e-12)
    assert m[1] == pytest.approx(60000.0 + sum(2 * a.leaf_mass * a.x ** 2 for a in truck.axles))
    tyre = truck.static_tyre_loads()
    assert tyre.sum() == pytest.approx((14000 + 90 + 800 + 1300) * g, rel=1e-12)
    # the model in static equilibrium gives those loads: no acceleration at q = v = 0
    acc, tyre_model, _ = truck.accelerations(np.zeros(truck.n_dof), np.zeros(truck.n_dof),
                                             truck.static_loads(), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(acc, 0.0, atol=1e-9)
    np.testing.assert_allclose(tyre_model, tyre, rtol=1e-12)
    # the data's axle loads: body weight at the CG (x = 0) and the seat at seat.x, moments
    # about each axle
    x1, x2, xs = truck.axles[0].x, truck.axles[1].x, truck.seat.x
    front = (14000 * g * (0.0 - x2) + 90 * g * (xs - x2)) / (x1 - x2)
    rear = (14000 * g * (x1 - 0.0) + 90 * g * (x1 - xs)) / (x1 - x2)
    np.testing.assert_allclose(tyre, [front + 800 * g, rear + 1300 * g], rtol=1e-12)


def test_linearised_quarter_truck_matches_two_mass_closed_form():
    q = vehicles.quarter_truck(seat=vehicles.Seat(mass=1e-6, stiffness=1e-6, damping=0.0))
    k_s, k_t = 1.2e6, q.axles[0].tyre.stiffness
    m_b, m_a = q.mass_vector()[0], q.mass_vector()[1]    # rigid body (with the FMU leaves), rigid axle
    undamped = replace(q, axles=(replace(q.axles[0], damper=vehicles.Damper(0.0, 0.0),
                                         tyre=vehicles.Tyre(k_t, 0.0)),))
    f = sorted(m["f_Hz"] for m in undamped.modes([k_s], damped=False))[-2:]
    # two-mass oscillator: ω⁴ − (k_s/m_b + (k_s+k_t)/m_a) ω² + k_s k_t/(m_b m_a) = 0
    b = k_s / m_b + (k_s + k_t) / m_a
    c = k_s * k_t / (m_b * m_a)
    w2 = np.array([(b - np.sqrt(b * b - 4 * c)) / 2, (b + np.sqrt(b * b - 4 * c)) / 2])
    np.testing.assert_allclose(f, np.sqrt(w2) / (2 * np.pi), rtol=1e-9)


def test_degressive_damper_and_tyre_lift_off():
    d = vehicles.Damper(compression=10e3, rebound=30e3, knee=0.1, high_speed_ratio=0.3)
    assert d.force(0.05) == pytest.approx(500.0)
    assert d.force(-0.05) == pytest.approx(-1500.0)
    assert d.force(0.3) == pytest.approx(10e3 * (0.1 + 0.3 * 0.2))
    truck = vehicles.half_truck()
    static = truck.static_tyre_loads()
    q = np.zeros(truck.n_dof)
    q[2] = 0.9 * static[0] / truck.axles[0].tyre.stiffness      # front axle up, 90 % of tyre compression
    _, tyre, _ = truck.accelerations(q, np.zeros(truck.n_dof), truck.static_loads(), np.zeros(2), np.zeros(2))
    assert tyre[0] == pytest.approx(0.1 * static[0]) and tyre[1] == pytest.approx(static[1])
    q[2] = 1.1 * static[0] / truck.axles[0].tyre.stiffness      # beyond: lift-off, no tension
    _, tyre, _ = truck.accelerations(q, np.zeros(truck.n_dof), truck.static_loads(), np.zeros(2), np.zeros(2))
    assert tyre[0] == 0.0


def test_dynamic_rate_of_a_frictional_loop_with_settling_drift():
    from vehicle_demo.campaign import dynamic_rate
    t = np.arange(0.0, 6.0, 1e-3)
    drift = 0.002 * t                                            # slow settling (m)
    z = 0.05 + 0.01 * np.sin(2 * np.pi * 2.0 * t) + drift
    fz = 5e5 * (z - drift) + 300.0 * np.sign(np.cos(2 * np.pi * 2.0 * t))   # rate + Coulomb band
    assert dynamic_rate(z, fz, 1000.0) == pytest.approx(5e5, rel=1e-3)


# ------------------------------------------------------------------ co-simulation with the FMU

def _rate(fmu_path, z, parameters, dz=0.5e-3):
    """Secant rate (N/m) of one spring from two static FMU initialisations at z ± dz."""
    f = []
    for zz in (z - dz, z + dz):
        inst = cosim.SpringFMU(fmu_path, "rate", parameters)
        inst.initialize(zz)
        f.append(inst.outputs()[inst.i_fz])
        inst.close()
    return (f[1] - f[0]) / (2 * dz)


def test_free_response_frequencies_match_linearised_eigenvalues(fmus):
    """Frictionless quasi-static FMU springs, dampers off: co-simulated modal coordinates
    oscillate at the eigenfrequencies of the linearised model within 2 %."""
    truck = vehicles.half_truck()
    axles = tuple(replace(a, damper=vehicles.Damper(0.0, 0.0), tyre=vehicles.Tyre(a.tyre.stiffness, 0.0))
                  for a in truck.axles)
    truck = replace(truck, axles=axles, seat=replace(truck.seat, damping=0.0))
    params = dict(FRICTIONLESS, quasi_static=True)
    paths = {"front": fmus["taper-4leaf"], "rear": fmus["taper-rear"]}
    loads = truck.static_loads() / 2
    z0 = {n: cosim.static_deflection(paths[n], f, params)[0] for n, f in zip(("front", "rear"), loads)}
    k = [2 * _rate(paths[n], z0[n], params) for n in ("front", "rear")]
    m, _, kk = truck.linear_matrices(k)
    w2, phi = eigh(kk, m)                                        # mass-orthonormal modes
    f_lin = np.sqrt(w2) / (2 * np.pi)
    np.testing.assert_allclose(f_lin, [md["f_Hz"] for md in truck.modes(k, damped=False)], rtol=1e-9)
    q0 = phi @ (1.5e-3 / np.abs(phi).max(axis=0))              # every mode, 1.5 mm (mrad) peak
    res = cosim.simulate(truck, roads.flat(200.0), 10.0, 3.0, paths, parameters={"front": params, "rear": params},
                         q0=q0, static_z=z0, progress=False)
    q = np.column_stack([res.vehicle[f"{n}_{'rad' if n == 'pitch' else 'm'}"] for n in truck.dof_names])
    eta = q @ m @ phi                                           # (n_t, n_modes)
    t = res.vehicle["time_s"]
    for i, f_expected in enumerate(f_lin):
        s = eta[:, i]
        idx = np.nonzero(np.sign(s[:-1]) != np.sign(s[1:]))[0]
        tc = t[idx] - s[idx] * (t[idx + 1] - t[idx]) / (s[idx + 1] - s[idx])
        f_measured = (tc.size - 1) / (2 * (tc[-1] - tc[0]))
        assert f_measured == pytest.approx(f_expected, rel=0.02), truck.dof_names[int(np.argmax(np.abs(phi[:, i])))]


@pytest.mark.parametrize("save_state", [False, True])
def test_discarded_step_is_retried_then_reported_and_the_fmu_stays_usable(fmus, save_state):
    inst = cosim.SpringFMU(fmus["taper-4leaf"], "discard")
    try:
        inst.initialize(0.05)
        f0 = inst.outputs()[inst.i_fz]
        with pytest.raises(cosim.CosimError, match="discarded even in 16 sub-steps.*design travel"):
            inst.step(0.0, 1e-3, 0.5, save_state=save_state)    # beyond the 180 mm jounce limit
        assert inst.retries == 5                                # 1, 2, 4, 8, 16 sub-steps
        assert inst.z == 0.05 and inst.outputs()[inst.i_fz] == f0
        inst.step(0.0, 1e-3, 0.0501)
        assert inst.outputs()[inst.i_fz] > f0
    finally:
        inst.close()


def test_halving_the_communication_step_changes_a_w_by_less_than_one_percent(fmus):
    truck = vehicles.quarter_truck()
    speed = 60 / 3.6
    road = cosim.standard_road("C", speed, 2.5, seed=1, wheelbase_m=0.0)   # faded in over 10 m
    a_w = []
    z0 = None
    for dt in (1e-3, 0.5e-3):
        res = cosim.simulate(truck, road, speed, 2.5, {"front": fmus["taper-4leaf"]}, dt=dt,
                             static_z=z0, progress=False)
        z0 = res.static_deflection_m
        a_w.append(comfort.metrics(res.vehicle["a_seat_m_s2"], res.fs, "Wk", discard_s=0.5).a_w)
    assert a_w[1] == pytest.approx(a_w[0], rel=0.01)


def test_main_job_runs_end_to_end(fmus, tmp_path, capsys):
    out = tmp_path / "out"
    fmu_dir = fmus["taper-4leaf"].parent
    assert main(["--duration-s", "3.2", "--out", str(out), "--no-progress", "--fmu-dir", str(fmu_dir)]) == 0
    printed = capsys.readouterr().out
    assert "seat_vertical" in printed and "a_w" in printed
    summary = json.loads((out / "ride_comfort.json").read_text())
    data = np.genfromtxt(out / "ride_vehicle.csv", delimiter=",", names=True)
    fs = 1.0 / (data["time_s"][1] - data["time_s"][0])
    assert fs == pytest.approx(1000.0)
    again = comfort.metrics(data["a_seat_m_s2"], fs, "Wk", discard_s=2.0)
    assert summary["seat_vertical"]["a_w"] == pytest.approx(again.a_w, rel=1e-5)
    # the vehicle starts in static equilibrium: front springs carry their share of the weight
    assert data["spring_front_N"][0] == pytest.approx(vehicles.half_truck().static_loads()[0], rel=2e-3)
    assert 45.0 < summary["run"]["static_deflection_mm"]["front"] < 55.0
    with (out / "ride_spring_front.csv").open() as fh:
        header = next(csv.reader(fh))
    assert {"time_s", "z_m", "Fz_N", "stress.max_Pa", "stress.leaf[1]_Pa", "gauge[1]_Pa"} <= set(header)
    for png in ("ride_time.png", "ride_spectra.png", "ride_spring_loops.png"):
        assert (out / png).stat().st_size > 10_000


@pytest.mark.slow
def test_compare_command_shows_what_friction_does_in_the_vehicle(fmus, tmp_path, capsys):
    """`compare` on one smooth-road case: the frictionless spring dissipates nothing and
    shows its static rate in the vehicle; the paper's taper spring dissipates; the
    multi-leaf spring (more leaves, more friction) dissipates more than the taper spring."""
    from vehicle_demo.commands import compare
    out = tmp_path / "cmp"
    parser = argparse.ArgumentParser()
    compare.configure_parser(parser)
    args = parser.parse_args(["--road-classes", "B", "--speeds-kmh", "60", "--ref-class", "B",
                              "--duration-s", "4.5", "--out", str(out), "--no-progress",
                              "--fmu-dir", str(fmus["taper-4leaf"].parent)])
    assert compare.execute(args) == 0
    rows = list(csv.DictReader((out / "compare.csv").open()))
    by = {}
    for r in rows:
        by.setdefault(r["spring"], r)
    assert len(by) == 3
    friction_free = next(r for k, r in by.items() if "frictionless" in k)
    taper = next(r for k, r in by.items() if "taper" in k and "frictionless" not in k)
    multi = next(r for k, r in by.items() if "multi" in k)
    assert abs(float(friction_free["energy_dissipated_front_J"])) < 1e-6
    assert float(friction_free["k_dyn_front_N_per_mm"]) == pytest.approx(
        float(friction_free["k_static_front_N_per_mm"]), rel=0.05)
    assert float(taper["energy_dissipated_front_J"]) > 0.0
    assert float(multi["energy_dissipated_front_J"]) > float(taper["energy_dissipated_front_J"])
    for r in rows:
        assert float(r["k_diagonal_front_N_per_mm"]) > 0.0
    assert (out / "compare.png").stat().st_size > 10_000


# ------------------------------------------------------------------ braking and traction

@pytest.fixture(scope="module", params=[("brake", 5.0), ("drive", 2.0)], ids=["brake", "drive"])
def longitudinal(request, fmus):
    from vehicle_demo import braking
    mode, rate = request.param
    paths = {"front": fmus["taper-4leaf"], "rear": fmus["taper-rear"]}
    return braking.simulate_longitudinal(paths, rate, mode, duration_s=1.8, dt=2.5e-4)


@pytest.mark.slow
def test_axle_moment_and_force_balance_close_at_steady_deceleration(longitudinal):
    """Braking at 5 m/s² (drive: 2 m/s² on the rear axle): held for 1.1 s, over the last
    0.8 s every axle's ground moment R·F (F = share·M·a, M the vehicle's total mass) is
    balanced within 2 % by what its springs put on it — the FMUs' wind-up moments My and
    the seat forces' moments about the axle centre — and its fore-aft ground force and
    inertia by the springs' seat forces Fx."""
    from vehicle_demo import braking
    r = longitudinal
    window = r.vehicle["time_s"] >= r.vehicle["time_s"][-1] - 0.8
    total = r.model.vehicle.total_mass()
    assert total == pytest.approx(16190.0)
    sign = 1.0 if r.mode == "brake" else -1.0
    balance = braking.axle_balance(r, window_s=0.8)
    for j, axle in enumerate(r.model.vehicle.axles):
        share = r.shares[axle.name]
        ground = -sign * share * total * r.a_target
        b = balance[axle.name]
        assert b["brake_moment_Nm"] == pytest.approx(braking.WHEEL_RADIUS * ground, rel=1e-9, abs=1e-9)
        s = r.springs[axle.name]
        if share == 0.0:                            # the front axle does not drive
            assert abs(b["spring_moment_Nm"]) < 0.02 * abs(balance["rear"]["brake_moment_Nm"])
            continue
        assert abs(b["closure"]) < 0.02, b
        # fore-aft: n·ΔFx = F + m_a·a (the axle decelerates with the vehicle)
        m_a = r.model.mass_vector()[2 + j]
        fx = axle.springs * (s["Fx"][window].mean() - s["Fx"][0])
        assert fx == pytest.approx(ground + sign * m_a * r.a_target, rel=0.02)
        # braking winds the seat front-down (θ > 0), traction the other way; My is the
        # moment the seat applies (counter-clockwise), so it has the opposite sign
        theta = r.vehicle[f"windup_{axle.name}_deg"][window].mean()
        assert np.sign(theta) == sign and np.sign(s["My"][window].mean()) == -sign
        assert 0.2 < abs(theta) < 6.0


@pytest.mark.slow
def test_brake_command_writes_windup_histories(fmus, tmp_path, capsys):
    out = tmp_path / "brake"
    assert main(["brake", "--speed-kmh", "60", "--decel-ms2", "5", "--duration-s", "1.8",
                 "--out", str(out), "--no-progress",
                 "--fmu-dir", str(fmus["taper-4leaf"].parent)]) == 0
    text = capsys.readouterr().out
    assert "wind-up deg" in text and "tramp Hz" in text
    summary = json.loads((out / "brake_summary.json").read_text())
    assert set(summary["axles"]) == {"front", "rear"}
    header = (out / "brake_vehicle.csv").read_text().splitlines()[0].split(",")
    assert {"time_s", "windup_front_deg", "windup_rear_deg", "balance_front_Nm"} <= set(header)
    header = (out / "brake_spring_front.csv").read_text().splitlines()[0].split(",")
    assert {"theta_rad", "x_m", "My_Nm", "Fx_N", "stress.max_Pa"} <= set(header)
    assert (out / "brake_windup.png").stat().st_size > 10_000
    assert main(["brake", "--decel-ms2", "12", "--dt-ms", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--decel-ms2 12: allowed (0, 10]" in err and "--dt-ms 1: allowed [0.05, 0.25]" in err
