"""Rig tests: hysteresis metrics against hand-computed loops, the paper's trends from
the model, and ``leafspring paper`` end to end on a coarse setting."""
import json

import numpy as np
import pytest

from leafspring_fmu import durability, rig


def parallelogram(k_s, h, a, k_t, z0=0.0, F0=0.0, n=400):
    """A friction loop sampled around its four sides, starting at E.

    Loading branch F = k_s z + h, unloading F = k_s z − h (|z| ≤ a), joined at the
    reversals by steep sides of slope k_t (the transitional regions BC, EG of Fig. 2).
    """
    zG = -a + 2 * h / (k_t - k_s)          # E → G: up the steep side onto the loading branch
    zC = a - 2 * h / (k_t - k_s)           # B → C: down the steep side onto unloading
    corners = [(-a, -k_s * a - h), (zG, k_s * zG + h), (a, k_s * a + h), (zC, k_s * zC - h)]
    z, F = [], []
    for (z1, f1), (z2, f2) in zip(corners, corners[1:] + corners[:1]):
        s = np.linspace(0.0, 1.0, n, endpoint=False)
        z.append(z1 + s * (z2 - z1))
        F.append(f1 + s * (f2 - f1))
    return np.concatenate(z) + z0, np.concatenate(F) + F0


# Hand computation for k_s = 500 N/mm, h = 1 kN, a = 10 mm, k_t = 10 000 N/mm:
#   B = (a, k_s a + h), E = (−a, −k_s a − h)  →  k_dyn = k_s + h/a = 600 N/mm
#   the sides of slope k_s are 2h apart vertically and span 2a − 2h/(k_t − k_s) in z:
#   area = 2h (2a − 2h/(k_t − k_s)) = 2000 N · (0.02 − 2.10526e-4) m = 39.578947 J
#   ζ = area / (2π k_dyn a²) = 39.578947 / 376.99112 = 0.1049864
K_S, H, A, K_T = 5e5, 1e3, 10e-3, 1e7


def test_parallelogram_loop_metrics_match_hand_computation():
    z, F = parallelogram(K_S, H, A, K_T)
    m = rig.loop_metrics(z, F)
    assert m.dynamic_rate == pytest.approx(6.0e5, rel=1e-12)
    assert m.loop_area == pytest.approx(39.578947, rel=1e-7)
    assert m.damping_ratio == pytest.approx(0.1049864, rel=1e-6)
    assert m.static_rate == pytest.approx(K_S, rel=1e-9)
    assert m.amplitude == pytest.approx(A)
    assert (m.z_B, m.F_B, m.z_E, m.F_E) == pytest.approx((A, 6000.0, -A, -6000.0))


def test_metrics_do_not_depend_on_offset_start_point_or_units_of_time():
    # The paper's loaded state: offset by 50.03 mm / 29,233.6 N, start mid-branch.
    z, F = parallelogram(K_S, H, A, K_T, z0=50.03e-3, F0=29_233.6)
    z, F = np.roll(z, 517), np.roll(F, 517)
    m = rig.loop_metrics(z, F)
    assert m.dynamic_rate == pytest.approx(6.0e5, rel=1e-9)
    assert m.loop_area == pytest.approx(39.578947, rel=1e-7)
    assert m.static_rate == pytest.approx(K_S, rel=1e-9)
    assert m.mean_deflection == pytest.approx(50.03e-3)


def test_dynamic_rate_rises_as_amplitude_falls_for_a_friction_loop():
    # k_dyn = k_s + h/a: 3 mm -> 833.3, 30 mm -> 533.3 N/mm (the paper's Fig. 8 trend).
    rates = [rig.dynamic_rate(*parallelogram(K_S, H, a, K_T)) for a in (3e-3, 9e-3, 30e-3)]
    assert rates == pytest.approx([5e5 + 1e3 / 3e-3, 5e5 + 1e3 / 9e-3, 5e5 + 1e3 / 30e-3], rel=1e-12)


def test_reversed_traversal_gives_negative_area():
    z, F = parallelogram(K_S, H, A, K_T)
    assert rig.loop_area(z[::-1], F[::-1]) == pytest.approx(-39.578947, rel=1e-7)


def test_viscous_ellipse_damping_ratio_is_c_omega_over_2k():
    # F = k z + c ż on z = a sin ωt: area π c ω a², B–E on the spring line, ζ = cω/(2k).
    k, c, omega, a = 4e5, 2e3, 2 * np.pi * 3.0, 5e-3
    t = np.linspace(0.0, 2 * np.pi / omega, 4000, endpoint=False)
    z = a * np.sin(omega * t)
    F = k * z + c * a * omega * np.cos(omega * t)
    m = rig.loop_metrics(z, F)
    assert m.loop_area == pytest.approx(np.pi * c * omega * a * a, rel=1e-6)
    assert m.dynamic_rate == pytest.approx(k, rel=1e-6)
    assert m.damping_ratio == pytest.approx(c * omega / (2 * k), rel=1e-5)
    assert m.static_rate == pytest.approx(k, rel=1e-6)


def test_elastic_line_has_no_loop():
    z = np.concatenate([np.linspace(0, 0.132, 50), np.linspace(0.132, 0, 50)])
    F = 584.3e3 * z
    m = rig.loop_metrics(z, F)
    assert m.loop_area == pytest.approx(0.0, abs=1e-9)
    assert m.damping_ratio == pytest.approx(0.0, abs=1e-12)
    assert m.dynamic_rate == pytest.approx(584.3e3)


def test_last_cycle_of_a_loop_path_is_trough_crest_trough():
    path = rig.loop_path(0.05, 0.01, cycles=2)
    z = np.concatenate([np.linspace(p, q, 11)[:-1] for p, q in zip(path, path[1:])] + [[path[-1]]])
    s = rig.last_cycle(z)
    assert (z[s][0], z[s].max(), z[s][-1]) == pytest.approx((0.04, 0.06, 0.04))
    assert s.stop == z.size and s.stop - s.start == 21


def test_reversals_skip_dwells_at_the_turning_points():
    z = np.array([0, 1, 2, 2, 1, 0, 0, 1, 2], dtype=float)
    assert list(durability.reversals(z)) == [0, 3, 6, 8]
    assert list(z[rig.last_cycle(z)]) == [2, 1, 0, 0, 1, 2]


@pytest.mark.parametrize("z, F, message", [
    ([0, 1, 2], [0, 1, 2], "at least 4 samples"),
    ([0, 1, 2, 1], [0, 1, 2], "equal length"),
    ([0, 1, np.nan, 1], [0, 1, 2, 1], "z[2] = nan"),
    ([1, 1, 1, 1], [0, 1, 2, 1], "deflection range = 0.0 m"),
])
def test_bad_loops_are_rejected_with_the_value(z, F, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        rig.loop_metrics(z, F)


def test_sine_excitation_starts_at_rest_and_ends_at_the_crest():
    t, z = rig.sine_excitation(0.05003, 0.009, 3.0, cycles=2, steps_per_cycle=40)
    assert t[1] - t[0] == pytest.approx(1 / 120)
    assert t[-1] == pytest.approx(2.25 / 3.0)
    assert z[0] == 0.05003 and z[-1] == pytest.approx(0.05903)
    assert z[1] - z[0] == pytest.approx(0.0, abs=1e-5)         # no velocity jump
    with pytest.raises(ValueError, match="frequency = -1.0 Hz"):
        rig.sine_excitation(0.05, 0.009, -1.0, 2, 40)


def test_sine_excitation_velocity_is_the_rate_of_the_excitation():
    """The closed-form velocity the FMU's master gives (``cosimulated_stress``) against
    central differences of ``sine_excitation``'s deflection (error O(h²): 1e-5 of the peak
    velocity at 4000 steps per cycle), ramp-in cycle included."""
    t, z = rig.sine_excitation(0.05003, 0.003, 5.0, cycles=2, steps_per_cycle=4000)
    z_closed, v = rig.sine_excitation_velocity(0.05003, 0.003, 5.0, t)
    np.testing.assert_allclose(z_closed, z, rtol=0, atol=1e-15)
    central = (z[2:] - z[:-2]) / (t[2:] - t[:-2])
    peak = 2 * np.pi * 5.0 * 0.003
    assert np.abs(central - v[1:-1]).max() < 1e-5 * peak
    assert v[0] == 0.0 and v[-1] == pytest.approx(0.0, abs=1e-12)      # at rest, at the crest
    with pytest.raises(ValueError, match="cycles = 0: must be an integer >= 1"):
        rig.cosimulated_stress(None, 0.05, 5.0, 0.003, cycles=0)


# --------------------------------------------------------------------------- CLI input

@pytest.mark.parametrize("argv, message", [
    (["rig", "taper-4leaf", "--amplitudes-mm", "3,60"], "--amplitudes-mm 60: allowed range (0, 50.03]"),
    (["rig", "taper-4leaf", "--path-mm", "0,300,0"], "--path-mm 300: allowed range [-60, 180]"),
    (["stress", "taper-4leaf", "--frequencies-hz", "0,1"], "--frequencies-hz 0: must be > 0"),
])
def test_commands_reject_bad_options_naming_the_value(argv, message, capsys, tmp_path):
    from leafspring_fmu.cli import main
    assert main(argv + ["--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_designs_prints_the_leaf_table_in_mm(capsys):
    # The printed table (SI design -> mm) must reproduce the mm numbers of the TOML file.
    import tomllib

    from leafspring_fmu.cli import main
    from leafspring_fmu.design import design_path
    doc = tomllib.loads(design_path("taper-4leaf").read_text())
    assert main(["designs", "taper-4leaf"]) == 0
    text = capsys.readouterr().out
    assert f"camber = {doc['geometry']['camber_mm']:g} mm" in text
    rows = [line.split() for line in text.splitlines()]
    for i, lf in enumerate(doc["leaf"], start=1):
        keys = ["front_length_mm", "rear_length_mm", "thickness_centre_mm", "thickness_end_mm"]
        expected = [str(i)] + [f"{lf.get(k, lf[k.replace('rear', 'front')]):g}" for k in keys]
        assert expected + [lf["taper"]] in [r[:6] for r in rows], expected


# --------------------------------------------------------------------------- the model

PAPER_AMPLITUDES_MM = [3, 5, 9, 20, 30]


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    """``leafspring paper --coarse`` once, end to end, into a temporary directory."""
    from leafspring_fmu.cli import main
    out = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--out", str(out), "--coarse", "--no-progress"]) == 0
    return out, json.loads((out / "summary.json").read_text())


def read_csv(path):
    header = path.read_text().splitlines()[0].split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return header, {name: data[:, i] for i, name in enumerate(header)}


@pytest.mark.slow
def test_paper_writes_figures_beside_csv_and_both_summaries(paper_run):
    out, s = paper_run
    for name in ["stroke", "loop_metrics", "stress_cases", "friction_metrics"] + \
            [f"loop_{a}mm" for a in PAPER_AMPLITUDES_MM]:
        assert (out / f"{name}.csv").stat().st_size > 0, name
    for name in ["stroke", "loop_all", "stress_bars", "friction_9mm", "stress_field_5Hz_9mm"] + \
            [f"loop_{a}mm" for a in PAPER_AMPLITUDES_MM]:
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    header, _ = read_csv(out / "stroke.csv")
    assert header[:3] == ["deflection_mm", "force_N", "stress_max_MPa"]
    assert all(h.rsplit("_", 1)[-1] in ("mm", "N", "MPa", "J", "s", "leaf") for h in header), header
    assert "29,233.6" in (out / "summary.md").read_text()
    assert [r["amplitude_mm"] for r in s["loaded_loops"]] == PAPER_AMPLITUDES_MM
    assert set(s["loaded_loops"][0]) >= {"amplitude_mm", "dynamic_rate_N_per_mm", "loop_area_J",
                                         "static_rate_N_per_mm"}
    assert len(s["dynamic_stress"]) == 9
    assert set(s["dynamic_stress"][0]) >= {"frequency_Hz", "amplitude_mm", "max_von_mises_MPa",
                                           "leaf", "position_mm"}
    assert "force_at_50_03_mm_N" in s["unloaded_stroke"]


def test_summary_metrics_agree_with_the_written_loop_records(paper_run):
    # Recompute each loop's metrics from its CSV (mm, N) and compare with summary.json.
    out, s = paper_run
    for row in s["loaded_loops"]:
        _, c = read_csv(out / f"loop_{row['amplitude_mm']:g}mm.csv")
        cyc = rig.last_cycle(c["deflection_mm"])
        m = rig.loop_metrics(c["deflection_mm"][cyc] * 1e-3, c["force_N"][cyc])
        assert m.dynamic_rate * 1e-3 == pytest.approx(row["dynamic_rate_N_per_mm"], rel=1e-4)
        assert m.loop_area == pytest.approx(row["loop_area_J"], rel=1e-3, abs=1e-3)


def test_loop_area_equals_the_friction_work_the_model_dissipates(paper_run):
    # Energy balance over a closed quasi-static cycle: ∮F dz = friction work (the stored
    # elastic energy returns to its value). Independent of the rig's loop integral.
    out, s = paper_run
    for row in s["loaded_loops"]:
        _, c = read_csv(out / f"loop_{row['amplitude_mm']:g}mm.csv")
        cyc = rig.last_cycle(c["deflection_mm"])
        work = c["energy_dissipated_J"][cyc][-1] - c["energy_dissipated_J"][cyc][0]
        assert row["loop_area_J"] == pytest.approx(work, rel=5e-3), row["amplitude_mm"]


def test_unloaded_stroke_carries_the_paper_load_at_50_03_mm(paper_run):
    _, s = paper_run
    st = s["unloaded_stroke"]
    assert st["stroke_mm"] == pytest.approx(132.0)
    assert st["force_at_50_03_mm_N"] == pytest.approx(29_233.6, rel=0.05)
    assert st["unloading_force_at_50_03_mm_N"] < st["force_at_50_03_mm_N"]      # a loop
    assert st["loop_area_J"] > 0


def test_dynamic_rate_falls_as_amplitude_grows(paper_run):
    _, s = paper_run
    rates = [r["dynamic_rate_N_per_mm"] for r in s["loaded_loops"]]
    assert all(a > b for a, b in zip(rates, rates[1:])), rates
    statics = [r["static_rate_N_per_mm"] for r in s["loaded_loops"]]
    assert all(r > k for r, k in zip(rates, statics)), (rates, statics)
    assert all(r["loop_area_J"] > 0 for r in s["loaded_loops"])


def test_friction_off_leaves_no_loop(paper_run):
    _, s = paper_run
    off = s["friction_laws"]["friction off"]
    paper = s["friction_laws"]["elastic-slip (paper μ)"]
    for r_off, r in zip(off, paper):
        assert abs(r_off["loop_area_J"]) < 1e-3 * r["loop_area_J"]
        assert r_off["dynamic_rate_N_per_mm"] == pytest.approx(r_off["static_rate_N_per_mm"], rel=0.02)
        assert r_off["dynamic_rate_N_per_mm"] < r["dynamic_rate_N_per_mm"]


def test_max_dynamic_stress_grows_with_amplitude_more_than_with_frequency(paper_run):
    _, s = paper_run
    peak = {(r["frequency_Hz"], r["amplitude_mm"]): r["max_von_mises_MPa"] for r in s["dynamic_stress"]}
    for f in (1, 3, 5):
        assert peak[f, 3] < peak[f, 5] < peak[f, 9], f
    # The frequency effect is within the discretisation error of the peak (±1 %, the
    # leaves' stick-slip ringing: docs/time_step.md); its sign is not asserted here but
    # the convergence of the peak with the step is (the next test).
    t = s["trends"]
    assert t["stress_amplitude_effect_MPa"] > abs(t["stress_frequency_effect_MPa"])


@pytest.mark.slow
def test_peak_dynamic_stress_converges_with_the_time_step():
    # The case the step moved most: 5 Hz, ±3 mm about 50.03 mm (the stress
    # command's run). Uniform steps 16x and 32x finer than the default agree within 0.5 %
    # (the step-converged peak), and the default 400 steps per cycle with the sub-steps
    # of substeps.py is within 0.5 % of it (without them it is 1.5 % low, docs/time_step.md).
    from leafspring_fmu import LeafSpring
    from leafspring_fmu.substeps import StepControl
    preload, f, a = 50.03e-3, 5.0, 3e-3
    uniform = LeafSpring("taper-4leaf", step_control=StepControl.off())
    fine, finer = (rig.dynamic_stress(uniform, preload, f, a, 3, spc).max_von_mises
                   for spc in (6400, 12800))
    assert fine == pytest.approx(finer, rel=5e-3)
    default = rig.dynamic_stress(LeafSpring("taper-4leaf"), preload, f, a, 3, 400)
    assert default.max_von_mises == pytest.approx(finer, rel=5e-3)
    assert default.result.substeps.max() > 1
    # This peak is a chaotic function of the input: amplitudes 0.3 um apart (k * 1e-4 of
    # 3 mm) move the converged peak by more than 0.5 % (measured 1.27 %). The FMU at a 1 ms
    # communication step with its default step control (steps in parts of at most 0.5 ms),
    # driven by a master that gives z and vz at every communication point
    # (``rig.cosimulated_stress``, the FMU's own numbers: test_fmu.py), is compared over
    # the same five inputs: the means agree within 0.5 % (measured -0.07 %, standard error
    # 0.29 %; the single input k = 0 -0.15 %; docs/time_step.md).
    amplitudes = [a * (1.0 + k * 1e-4) for k in (-2, -1, 1, 2)]
    converged = [finer] + [rig.dynamic_stress(uniform, preload, f, ak, 3, 12800).max_von_mises
                           for ak in amplitudes]
    assert max(converged) - min(converged) > 5e-3 * finer
    master = LeafSpring("taper-4leaf", step_control=StepControl.fmu())
    at_1ms = [rig.cosimulated_stress(master, preload, f, ak) for ak in [a] + amplitudes]
    assert np.mean(at_1ms) == pytest.approx(np.mean(converged), rel=5e-3)


def test_max_stress_sits_beside_the_clamp_not_at_the_eyes(paper_run):
    from leafspring_fmu import load_design
    _, s = paper_run
    d = load_design("taper-4leaf")
    half_clamp_mm = d.geometry.clamp_length / 2e-3
    for r in s["dynamic_stress"]:
        assert rig.beside_clamp(d, r["leaf"], r["position_mm"] * 1e-3), r
        assert abs(r["position_mm"]) < half_clamp_mm + 0.25 * (800 - half_clamp_mm)


def test_velocity_regularised_loop_depends_on_rig_speed_elastic_slip_does_not(paper_run):
    # Why the paper needed trial and error: the ADAMS law's loop changes with the rig
    # speed; the elastic-slip law's does not (docs/specification.md §4.3).
    from leafspring_fmu import LeafSpring, load_design
    _, s = paper_run
    vr = {k: v[0]["loop_area_J"] for k, v in s["friction_laws"].items() if k.startswith("velocity")}
    assert max(vr.values()) > 1.5 * min(vr.values()), vr
    design = load_design("taper-4leaf").with_mesh(6)
    areas = [rig.loaded_loop(LeafSpring(design, rig_rate=rate), 0.05003, 9e-3, 3e-3)[1].loop_area
             for rate in (0.15e-3, 15e-3)]
    assert areas[0] == pytest.approx(areas[1], rel=1e-6)


def test_stress_field_at_the_crest_agrees_with_the_recorded_hot_spot(paper_run):
    out, _ = paper_run
    _, field = read_csv(out / "stress_field_5Hz_9mm.csv")
    _, record = read_csv(out / "stress_5Hz_9mm.csv")
    assert set(field["leaf"].astype(int)) == {1, 2, 3, 4}
    i = np.argmax(field["von_mises_MPa"])
    assert field["von_mises_MPa"][i] == pytest.approx(record["stress_max_MPa"][-1], rel=1e-6)
    assert int(field["leaf"][i]) == int(record["stress_max_leaf"][-1])
    assert field["x0_mm"][i] == pytest.approx(record["stress_max_position_mm"][-1], abs=1e-3)
    # the fibre von Mises is |σ| of the fibre; the section value is their maximum (τ is
    # small at a fibre-stress maximum)
    fibre = np.maximum(np.abs(field["sigma_top_MPa"]), np.abs(field["sigma_bottom_MPa"]))
    assert field["von_mises_MPa"][i] == pytest.approx(fibre[i], rel=1e-3)


def test_rig_command_path_reaches_the_paper_anchor(tmp_path, capsys):
    from leafspring_fmu.cli import main
    assert main(["rig", "taper-4leaf", "--path-mm", "0,50.03", "--increment-mm", "5.003",
                 "--out", str(tmp_path)]) == 0
    assert "loading_force_N" in capsys.readouterr().out
    header, c = read_csv(tmp_path / "path.csv")
    assert header[:3] == ["deflection_mm", "force_N", "stress_max_MPa"]
    assert c["deflection_mm"][-1] == pytest.approx(50.03)
    assert c["force_N"][-1] == pytest.approx(29_233.6, rel=0.02)
    assert (tmp_path / "path.png").stat().st_size > 0


def test_rig_command_loops_about_the_preload(tmp_path, capsys):
    """`leafspring rig --preload-mm 50.03 --amplitudes-mm 3,20`: one metrics row per
    amplitude; the diagonal (B–E) rate is above the static rate and falls with amplitude."""
    from leafspring_fmu.cli import main
    assert main(["rig", "taper-4leaf", "--preload-mm", "50.03", "--amplitudes-mm", "3,20",
                 "--increment-mm", "1", "--out", str(tmp_path)]) == 0
    header, c = read_csv(tmp_path / "loop_metrics.csv")
    assert {"amplitude_mm", "dynamic_rate_N_per_mm", "static_rate_N_per_mm", "loop_area_J"} <= set(header)
    assert list(c["amplitude_mm"]) == [3, 20]
    assert np.all(c["dynamic_rate_N_per_mm"] > c["static_rate_N_per_mm"])
    assert c["dynamic_rate_N_per_mm"][0] > c["dynamic_rate_N_per_mm"][1]
    assert np.all(c["loop_area_J"] > 0)
    assert (tmp_path / "loop_all.png").stat().st_size > 0


def test_stress_command_writes_one_row_per_case(tmp_path):
    from leafspring_fmu.cli import main
    assert main(["stress", "taper-4leaf", "--frequencies-hz", "5", "--amplitudes-mm", "3,9",
                 "--steps-per-cycle", "40", "--out", str(tmp_path)]) == 0
    header, c = read_csv(tmp_path / "stress_cases.csv")
    assert header == ["frequency_Hz", "amplitude_mm", "max_von_mises_MPa", "leaf", "position_mm", "time_s"]
    assert list(c["amplitude_mm"]) == [3, 9]
    assert c["max_von_mises_MPa"][0] < c["max_von_mises_MPa"][1]
    assert (tmp_path / "stress_bars.png").stat().st_size > 0


def test_rig_and_stress_export_durability_channels(tmp_path):
    """`leafspring rig/stress --channels` write the same channels as a vehicle run: the
    CSV's hot-spot column is the run's stress_max in MPa, and the RPC III file holds
    every channel."""
    import csv
    from leafspring_fmu.cli import main
    assert main(["rig", "taper-4leaf", "--path-mm", "0,20,0", "--increment-mm", "2",
                 "--out", str(tmp_path), "--channels"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "path_channels.csv")))
    hot = [k for k in rows[0] if k.startswith("hot_spot")][0]
    path = np.genfromtxt(tmp_path / "path.csv", delimiter=",", names=True)
    np.testing.assert_allclose([float(r[hot]) for r in rows], path["stress_max_MPa"], rtol=1e-6)
    raw = (tmp_path / "path.rsp").read_bytes()
    n_channels = len([k for k in rows[0] if k != "time_s"])
    header = {raw[i:i + 32].rstrip(b"\0").decode("latin-1"): raw[i + 32:i + 128].rstrip(b"\0").decode("latin-1")
              for i in range(0, 128 * 64, 128) if raw[i:i + 32].strip(b"\0")}
    assert int(header["CHANNELS"]) == n_channels
    assert main(["stress", "taper-4leaf", "--frequencies-hz", "5", "--amplitudes-mm", "3",
                 "--cycles", "2", "--steps-per-cycle", "16", "--out", str(tmp_path),
                 "--channels"]) == 0
    assert (tmp_path / "stress_5Hz_3mm_channels.csv").stat().st_size > 0
    assert (tmp_path / "stress_5Hz_3mm.rsp").stat().st_size > 512
    assert durability.sample_interval(np.genfromtxt(tmp_path / "stress_5Hz_3mm_channels.csv",
                                                    delimiter=",", names=True)["time_s"]) > 0
