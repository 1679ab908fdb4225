"""Calibration to a measured rig test (issue 17): a round trip through the model, the
Fancher envelope fit against its own data, the statistics against linear regression,
the design file written back, and the checks of bad test files."""
import dataclasses
import json
import math
import tomllib

import numpy as np
import pytest

from leafspring_fmu import LeafSpring, builtin_designs, load_design, rig
from leafspring_fmu.calibration import calibrate, read_record
from leafspring_fmu.calibration import design_file, fancher, physical, statistics
from leafspring_fmu.calibration.record import (RecordError, RigRecord, closed_cycles, turning_points,
                                               write_record)
from leafspring_fmu.cli import main
from leafspring_fmu.design import design_from_dict

MM = 1e-3
PRELOAD = 50.03e-3
INCREMENT = 1e-3                  # coarse: the suite's time (the same in data, fit and prediction)
TRUE = dict(interleaf_static=0.32, interleaf_dynamic=0.20, shackle_static=0.30, shackle_dynamic=0.22)
NOISE = 30.0                      # N, force noise of the synthetic test
DESIGN = load_design("taper-4leaf")     # starts from the paper's 0.25/0.15, 0.4/0.3


def synthetic_test(amplitudes, params=TRUE, noise=NOISE, seed=1):
    """A rig test made with the model: loaded from the free shape to the preload, then
    per amplitude a settling half cycle and one full cycle. Returns (Result, RigRecord)."""
    spring = LeafSpring(DESIGN)
    spring.set_parameters(**params)
    spring.quasi_static([PRELOAD], increment=INCREMENT)
    path = []
    for a in amplitudes:
        path += [PRELOAD + a, PRELOAD - a, PRELOAD + a, PRELOAD - a]
    result = spring.quasi_static(path, increment=INCREMENT)
    F = result.Fz + np.random.default_rng(seed).normal(0.0, noise, result.Fz.size)
    return result, RigRecord(z=result.z.copy(), F=F, t=result.t.copy(), source="synthetic")


@pytest.fixture(scope="module")
def two_amplitudes():
    return synthetic_test((5e-3, 20e-3))


@pytest.fixture(scope="module")
def calibration(two_amplitudes):
    _, record = two_amplitudes
    return calibrate(DESIGN, record, increment=INCREMENT)


def loop(design, amplitude):
    return rig.loaded_loop(LeafSpring(design), PRELOAD, amplitude, INCREMENT)[1]


def test_round_trip_predicts_a_held_out_amplitude(calibration):
    fit = calibration.physical
    truth = loop(DESIGN.with_friction(**TRUE), 9e-3)
    predicted = loop(fit.design, 9e-3)
    start = loop(DESIGN, 9e-3)
    # the held-out ±9 mm loop: within 5 % (area) and 3 % (dynamic rate) of the truth
    assert predicted.loop_area == pytest.approx(truth.loop_area, rel=0.05)
    assert predicted.dynamic_rate == pytest.approx(truth.dynamic_rate, rel=0.03)
    # ... where the start values were 12 % off in area and 2 % in rate: the fit did the work
    assert abs(start.loop_area / truth.loop_area - 1.0) > 0.1
    assert abs(predicted.loop_area / truth.loop_area - 1.0) < 0.1 * abs(start.loop_area / truth.loop_area - 1.0)
    # the coefficients that act at this increment come back; the RMS is the noise
    assert fit.values["interleaf_dynamic"] == pytest.approx(TRUE["interleaf_dynamic"], abs=0.01)
    assert fit.values["shackle_dynamic"] == pytest.approx(TRUE["shackle_dynamic"], abs=0.01)
    assert fit.rms == pytest.approx(NOISE, rel=0.2)
    # at 1 mm increments a contact jumps from slip one way to slip the other way within
    # one step: the static coefficients never act, and the report says so
    assert set(fit.uncertainty.no_influence) == {"interleaf_static", "shackle_static"}
    assert (fit.values["interleaf_static"], fit.values["shackle_static"]) == (0.25, 0.4)   # kept
    sigma = dict(zip(fit.uncertainty.names, fit.uncertainty.sigma))
    assert 0.0 < sigma["interleaf_dynamic"] < 0.01 and math.isinf(sigma["interleaf_static"])
    # the loop metrics measured vs model, per amplitude
    assert [round(e["amplitude_mm"], 3) for e in calibration.loops] == [5.0, 20.0]
    for e in calibration.loops:
        assert abs(e["model"]["loop_area_error_percent"]) < 3.0
        assert abs(e["model"]["dynamic_rate_error_percent"]) < 1.0


def test_reseated_start_matches_a_run_from_the_free_shape(two_amplitudes):
    # every model run starts from one stored state, loaded with the *start* parameters,
    # and loads the last RESEAT with its own: the same force as loading from the free shape
    result, _ = two_amplitudes
    exact = RigRecord(z=result.z, F=result.Fz, t=None, source="exact")
    values = physical.start_values(DESIGN) | TRUE
    model = physical.PathModel(DESIGN, exact, increment=INCREMENT)
    assert np.max(np.abs(model.force(values) - result.Fz)) < 1.0       # N, of 15-40 kN
    assert model._reference is not None                                 # the stored state was used


def test_a_zero_offset_of_the_rig_is_fitted_when_asked(two_amplitudes):
    _, record = two_amplitudes
    shifted = dataclasses.replace(record, z=record.z - 0.7 * MM)         # the rig's zero 0.7 mm off
    fit = physical.fit_physical(DESIGN.with_friction(**TRUE), shifted,
                                ("interleaf_dynamic", "deflection_offset_mm"), increment=INCREMENT)
    assert fit.values["deflection_offset_mm"] == pytest.approx(0.7, abs=0.02)
    assert fit.values["interleaf_dynamic"] == pytest.approx(TRUE["interleaf_dynamic"], abs=0.005)


# --------------------------------------------------------------------------- Fancher

FANCHER = fancher.FancherParameters(reference_force=29_000.0, static_rate=550e3, friction_band=2_400.0,
                                    decay_length=1.5e-3, z_ref=PRELOAD)


def test_fancher_closed_form_by_hand():
    # loading from the envelope at 50.03 mm, reversal at +10 mm, unloading 10 mm:
    z = np.concatenate([np.linspace(PRELOAD, PRELOAD + 0.01, 11), PRELOAD + 0.01 - np.array([1.5e-3, 0.01])])
    F = fancher.fancher_force(z, FANCHER)
    up_top = 29_000.0 + 550e3 * 0.01 + 1_200.0                         # 35 700 N on the upper envelope
    assert F[10] == pytest.approx(up_top)
    # one decay length after the reversal the gap to the lower envelope is e^-1 of ΔF
    lower = 29_000.0 + 550e3 * (0.01 - 1.5e-3) - 1_200.0
    assert F[11] == pytest.approx(lower + 2_400.0 * math.exp(-1.0))
    lower = 29_000.0 - 1_200.0
    assert F[12] == pytest.approx(lower + 2_400.0 * math.exp(-0.01 / 1.5e-3))


def test_fancher_fit_recovers_its_own_parameters():
    a = np.array([3e-3, 9e-3, 20e-3])
    legs = [PRELOAD] + [PRELOAD + s * x for x in a for s in (1, -1, 1, -1)]
    z = np.concatenate([np.linspace(p, q, 40, endpoint=False) for p, q in zip(legs[:-1], legs[1:])])
    F = fancher.fancher_force(z, FANCHER) + np.random.default_rng(3).normal(0.0, 20.0, z.size)
    fit = fancher.fit_fancher(z, F)
    p = fit.parameters
    assert p.static_rate == pytest.approx(FANCHER.static_rate, rel=0.01)
    assert p.friction_band == pytest.approx(FANCHER.friction_band, rel=0.02)
    assert p.decay_length == pytest.approx(FANCHER.decay_length, rel=0.05)
    midline = FANCHER.reference_force + FANCHER.static_rate * (p.z_ref - FANCHER.z_ref)
    assert p.reference_force == pytest.approx(midline, abs=20.0)
    assert fit.rms == pytest.approx(20.0, rel=0.1)
    sigma = dict(zip(fit.uncertainty.names, fit.uncertainty.sigma))
    assert abs(p.friction_band - FANCHER.friction_band) < 4.0 * sigma["friction_band_N"]


# --------------------------------------------------------------------------- statistics

def test_uncertainty_is_that_of_linear_regression():
    rng = np.random.default_rng(0)
    X = np.column_stack([np.ones(200), rng.normal(size=200), rng.normal(size=200)])
    y = X @ [1.0, 2.0, -0.5] + rng.normal(0.0, 0.1, 200)
    b = np.linalg.lstsq(X, y, rcond=None)[0]
    r = X @ b - y
    cov = (r @ r / (200 - 3)) * np.linalg.inv(X.T @ X)                  # textbook OLS
    u = statistics.uncertainty(X, r, ("a", "b", "c"))
    assert u.sigma == pytest.approx(np.sqrt(np.diag(cov)), rel=1e-10)
    assert u.correlation[0, 1] == pytest.approx(cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1]), rel=1e-8)
    assert u.indistinguishable == () and u.no_influence == () and u.statements() == []


def test_identifiability_names_what_the_data_cannot_tell_apart():
    rng = np.random.default_rng(0)
    x = rng.normal(size=100)
    J = np.column_stack([x, x + 1e-4 * rng.normal(size=100), np.zeros(100), rng.normal(size=100)])
    u = statistics.uncertainty(J, rng.normal(size=100), ("a", "b", "c", "d"))
    assert u.no_influence == ("c",) and math.isinf(u.sigma[2])
    assert [(p, q) for p, q, _ in u.indistinguishable] == [("a", "b")]
    assert u.indistinguishable[0][2] < -0.95            # a up, b down: same force
    assert u.condition_number > 1e3
    assert abs(u.weakest["a"]) == pytest.approx(abs(u.weakest["b"]), rel=1e-3)
    text = " ".join(u.statements())
    assert "a and b cannot be told apart" in text and "c: no influence" in text


# --------------------------------------------------------------------------- records

def test_turning_points_ignore_jitter_and_cycles_group_by_amplitude():
    legs = [50.0, 55.0, 45.0, 55.0, 45.0, 70.0, 30.0, 70.0, 30.0]
    z = np.concatenate([np.linspace(p, q, 20, endpoint=False) for p, q in zip(legs[:-1], legs[1:])] + [[30.0]])
    jitter = 0.02 * np.sin(np.arange(z.size) * 2.1)                      # 0.02 mm < 0.05 mm
    z_m = (z + jitter) * MM
    turns = turning_points(z_m)
    assert np.allclose(z[turns], legs, atol=0.05)
    cycles = closed_cycles(z_m)
    assert [round(c.amplitude / MM) for c in cycles] == [5, 20]
    assert [round(c.mean_deflection / MM) for c in cycles] == [50, 50]
    assert cycles[1].stop == z.size - 1                                  # the last cycle of ±20


def test_design_file_round_trip():
    for name in builtin_designs():
        d = load_design(name).with_friction(interleaf_dynamic=0.1234567, stick_stiffness=1.5e8)
        text = design_file.design_to_toml(d, ["header"], {"friction.interleaf_dynamic": "fitted"})
        assert dataclasses.replace(design_from_dict(tomllib.loads(text)), source=d.source) == d


def _csv(tmp_path, text, name="t.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _rows(n=12, z0=50.0):
    return "".join(f"{z0 + (k % 4):g},{29000 + 500 * (k % 4)},{0.5 * k:g}\n" for k in range(n))


@pytest.mark.parametrize("text, expected", [
    ("deflection_mm,load_N\n" + "1,2\n" * 12, ["missing column(s) 'force_N'", "found: 'deflection_mm', 'load_N'"]),
    ("deflection_mm,force_N,time_s\n" + _rows(4) + "51,nan,2\n" + _rows(8),
     ["row 5 (line 6): force_N = nan: must be a finite number"]),
    ("deflection_mm,force_N,time_s\n" + _rows(3) + "51,12x,1.6\n" + _rows(8),
     ["row 4 (line 5): force_N = '12x': not a number"]),
    ("deflection_mm,force_N\n1,2\n2,3\n", ["2 data row(s): at least 10 needed"]),
    ("deflection_mm,force_N,time_s\n" + _rows(6) + "190,40000,3.1\n" + _rows(6),
     ["row 7 (line 8): deflection_mm = 190: allowed range [-60, 180]"]),
    ("deflection_mm,force_N,time_s\n50,29000,1\n51,29500,2\n52,30000,1.5\n" + _rows(9),
     ["row 3 (line 4): time_s = 1.5 after 2 at row 2: time must increase"]),
])
def test_bad_test_files_are_refused_with_row_and_value(tmp_path, text, expected):
    with pytest.raises(RecordError) as err:
        read_record(_csv(tmp_path, text), DESIGN)
    for part in expected:
        assert part in str(err.value)


def test_every_problem_is_reported_at_once(tmp_path):
    text = "deflection_mm,force_N,time_s\n" + _rows(5) + "inf,1,2.6\n190,1,2.7\n55,1,2.0\n" + _rows(5)
    with pytest.raises(RecordError) as err:
        read_record(_csv(tmp_path, text), DESIGN)
    assert len(err.value.problems) == 4          # inf, 190 out of travel, 2 time decreases


def test_cli_refuses_bad_input_before_any_simulation(tmp_path, monkeypatch, capsys):
    import leafspring_fmu.model as model

    def no_model(*args, **kwargs):
        raise AssertionError("a model was made for a bad test file")

    monkeypatch.setattr(model.LeafSpring, "__init__", no_model)
    path = _csv(tmp_path, "deflection_mm,force_N\n" + "50,nan\n" * 12)
    assert main(["calibrate", "taper-4leaf", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "row 1 (line 2): force_N = nan" in err and not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- CLI

@pytest.mark.slow
def test_calibrate_command_writes_design_plot_and_json(two_amplitudes, tmp_path, capsys):
    result, record = two_amplitudes
    csv = write_record(tmp_path / "test.csv", record.z + 0.5 * MM, record.F, record.t)
    out = tmp_path / "out"
    code = main(["calibrate", "taper-4leaf", str(csv), "--out", str(out), "--json", "--increment-mm", "1",
                 "--parameters", "interleaf_static,interleaf_dynamic,shackle_dynamic,deflection_offset_mm"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report == json.loads((out / "calibration.json").read_text())
    p = report["physical"]["parameters"]
    assert p["deflection_offset_mm"]["value"] == pytest.approx(-0.5, abs=0.03)
    assert p["interleaf_dynamic"]["value"] == pytest.approx(0.20, abs=0.01)
    assert p["shackle_static"]["fitted"] is False and p["shackle_static"]["value"] == 0.4
    assert p["interleaf_static"]["fitted"] is True           # so the fit had two stages: the
    # offset of the first must carry into the second
    assert report["physical"]["loading_history"] == physical.HISTORY
    assert set(report["fancher"]["parameters"]) >= set(fancher.NAMES)
    assert [round(e["amplitude_mm"]) for e in report["loops"]] == [5, 20]
    calibrated = load_design(out / "taper-4leaf-calibrated.toml")
    assert calibrated.friction.interleaf_dynamic == pytest.approx(p["interleaf_dynamic"]["value"])
    assert calibrated.friction.shackle_static == 0.4
    text = (out / "taper-4leaf-calibrated.toml").read_text()
    assert "from the rig test test.csv" in text and "interleaf_dynamic = " in text
    assert (out / "calibration_fit.png").stat().st_size > 10_000
    rows = np.genfromtxt(out / "calibration_fit.csv", delimiter=",", names=True)
    assert rows["model_force_N"] - rows["force_N"] == pytest.approx(rows["model_residual_N"], abs=1e-2)


def test_rig_draws_a_measured_test_over_the_model(two_amplitudes, tmp_path, capsys):
    _, record = two_amplitudes
    csv = write_record(tmp_path / "test.csv", record.z, record.F)
    assert main(["rig", "taper-4leaf", "--path-mm", "0,70,30", "--increment-mm", "5", "--out",
                 str(tmp_path), "--measured", str(csv)]) == 0
    assert (tmp_path / "path_measured.png").stat().st_size > 10_000
    assert "path_measured.png" in capsys.readouterr().out
