"""Durability: counting against ASTM E1049-85, damage against hand calculations, RPC III
against the format read by an independent reader in this file, atomic export."""
from __future__ import annotations

import json
from pathlib import Path
import struct
import subprocess
import sys
from datetime import datetime

import numpy as np
import pytest

from leafspring_fmu import durability as D
from leafspring_fmu import export as E

MPA = 1e6
ASTM = [-2, 1, -3, 5, -1, 3, -4, 4, -2]          # ASTM E1049-85 Fig. 6 history
SN = D.SNCurve(2000 * MPA, -0.09, 1600 * MPA)


def n_fail(s_mpa):
    """Basquin by hand: N = 0.5 * (s / 2000 MPa)**(1 / -0.09)."""
    return 0.5 * (s_mpa / 2000.0) ** (-1 / 0.09)


# --------------------------------------------------------------------------- counting

def test_astm_e1049_rainflow_example_counts():
    # ASTM E1049-85 §5.4.4, Fig. 6 / Table: range 3: 0.5, 4: 1.5, 6: 0.5, 8: 1.0, 9: 0.5.
    cycles = D.count_cycles(ASTM)
    assert D.range_counts(cycles) == [(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]
    full = cycles[cycles["count"] == 1.0]
    assert full["range"].tolist() == [4.0] and full["mean"].tolist() == [1.0]   # -1 -> 3
    # residue and first-point ranges are half cycles: 6 halves + 1 full = 4 cycles
    assert np.sum(cycles["count"] == 0.5) == 6 and cycles["count"].sum() == 4.0


def test_reversal_prefilter_keeps_counts_of_a_densely_sampled_history():
    # The ASTM history sampled 50 times per segment, with plateaus: same cycles.
    dense = np.concatenate([np.linspace(a, b, 50, endpoint=False) for a, b in zip(ASTM, ASTM[1:])]
                           + [np.full(7, ASTM[-1])])
    dense = np.repeat(dense, 2)
    idx = D.reversals(dense)
    assert dense[idx].tolist() == ASTM
    assert D.range_counts(D.count_cycles(dense), 9) == [(3.0, 0.5), (4.0, 1.5), (6.0, 0.5),
                                                       (8.0, 1.0), (9.0, 0.5)]


def test_range_mean_and_from_to_matrices_of_astm_example():
    c = D.count_cycles(ASTM)
    rm = D.range_mean_matrix(c, np.arange(0.5, 10.5, 1.0), [-1.5, -0.75, -0.25, 0.25, 0.75, 1.5])
    # by hand from the cycle list: (3,-0.5) .5, (4,-1) .5, (4,1) 1, (8,1) .5, (9,.5) .5, (8,0) .5, (6,1) .5
    assert rm.sum() == 4.0
    assert rm[3 - 1, 1] == 0.5 and rm[4 - 1, 0] == 0.5 and rm[4 - 1, 4] == 1.0
    assert rm[8 - 1, 4] == 0.5 and rm[8 - 1, 2] == 0.5 and rm[9 - 1, 3] == 0.5 and rm[6 - 1, 4] == 0.5
    ft = D.from_to_matrix(c, np.arange(-4.5, 5.6, 1.0))   # bins centred on -4 ... 5
    at = lambda a, b: ft[a + 4, b + 4]                   # noqa: E731
    assert at(-2, 1) == 0.5 and at(1, -3) == 0.5 and at(-1, 3) == 1.0 and at(-3, 5) == 0.5
    assert at(5, -4) == 0.5 and at(-4, 4) == 0.5 and at(4, -2) == 0.5 and ft.sum() == 4.0


def test_level_crossings_of_astm_example_by_hand():
    # rises -2->1, -3->5, -1->3, -4->4; level L counted when a < L <= b
    got = D.level_crossings(ASTM, [5, -4, -3, -2, -1, 0, 1, 2, 3, 4])
    assert got.tolist() == [1, 0, 1, 2, 3, 4, 4, 3, 3, 2]


def test_level_crossings_of_a_sine():
    t = np.arange(10_000) * 1e-3
    x = -3.0 * np.cos(2 * np.pi * 2.0 * t)            # 20 periods, each rising -3 -> 3
    assert D.level_crossings(x, [-2.9, 0.0, 2.9, 3.1]).tolist() == [20, 20, 20, 0]


# --------------------------------------------------------------------------- damage

def test_mean_stress_corrections_against_formulas():
    sa, su = 100.0, 1600.0
    for sm, goodman, gerber in [(400.0, sa / (1 - 400 / su), sa / (1 - (400 / su) ** 2)),
                                (-400.0, sa, sa), (0.0, sa, sa)]:
        assert D.corrected_amplitude(sa * MPA, sm * MPA, SN, "none") == pytest.approx(sa * MPA)
        assert D.corrected_amplitude(sa * MPA, sm * MPA, SN, "goodman") == pytest.approx(goodman * MPA)
        assert D.corrected_amplitude(sa * MPA, sm * MPA, SN, "gerber") == pytest.approx(gerber * MPA)
    assert D.corrected_amplitude(100 * MPA, 400 * MPA, SN, "goodman") == pytest.approx(133.3333333 * MPA)
    with pytest.raises(ValueError, match="1600.0 MPa >= tensile strength 1600.0 MPa"):
        D.corrected_amplitude(1.0, 1600 * MPA, SN, "gerber")
    with pytest.raises(ValueError, match="'walker'.*none, goodman, gerber"):
        D.corrected_amplitude(1.0, 0.0, SN, "walker")


def test_basquin_curve_matches_its_definition():
    assert SN.amplitude(1e6) == pytest.approx(2000 * MPA * (2e6) ** -0.09)
    assert SN.cycles_to_failure(SN.amplitude(12345.0)) == pytest.approx(12345.0)
    with pytest.raises(ValueError, match="S-N exponent = 0.1"):
        D.SNCurve(2000 * MPA, 0.1, 1600 * MPA)


def test_miner_damage_of_a_short_history_by_hand():
    # -300, 300, 100, 200, -300 MPa: ASTM counting by hand gives one full cycle 100 <-> 200
    # (range 100, mean 150) and two half cycles of range 600, mean 0 (one 300 MPa cycle).
    x = np.array([-300, 300, 100, 200, -300]) * MPA
    c = D.count_cycles(x)
    assert sorted(zip(c["range"] / MPA, c["mean"] / MPA, c["count"])) == \
        [(100.0, 150.0, 1.0), (600.0, 0.0, 0.5), (600.0, 0.0, 0.5)]
    d_none = 1 / n_fail(50.0) + 1 / n_fail(300.0)
    d_goodman = 1 / n_fail(50.0 / (1 - 150 / 1600)) + 1 / n_fail(300.0)
    d_gerber = 1 / n_fail(50.0 / (1 - (150 / 1600) ** 2)) + 1 / n_fail(300.0)
    assert D.cycle_damage(c, SN, "none").sum() == pytest.approx(d_none, rel=1e-12)
    assert D.cycle_damage(c, SN, "goodman").sum() == pytest.approx(d_goodman, rel=1e-12)
    assert D.cycle_damage(c, SN, "gerber").sum() == pytest.approx(d_gerber, rel=1e-12)
    # N(50 MPa) = 3.1596e17, N(300 MPa) = 7.1369e8 cycles: D = 1.4012e-9
    assert d_none == pytest.approx(1 / 3.1596e17 + 1 / 7.1369e8, rel=1e-4)


def test_equivalent_amplitude_and_load_by_hand():
    # 1000 cycles of 250 MPa: equivalent at 1000 cycles is 250 MPa, at 1e6 it is
    # 250 * (1e3 / 1e6)**0.09 = 134.26 MPa.
    x = np.tile([250.0, -250.0], 1000) * MPA
    ch = D.Channel("s", "Pa", 1e-3, np.r_[0.0, x, 0.0], "stress")
    r = D.analyse_channel(ch, SN, "none", reference_cycles=1000)
    assert r.damage == pytest.approx(1000.5 / n_fail(250.0), rel=1e-3)
    assert D.equivalent_amplitude(1000 / n_fail(250.0), SN, 1000) == pytest.approx(250 * MPA)
    assert D.equivalent_amplitude(1000 / n_fail(250.0), SN, 1e6) == pytest.approx(134.26 * MPA, rel=1e-4)
    c = np.zeros(2, D.CYCLE_DTYPE)
    c["range"], c["count"] = [2.0, 4.0], [1.0, 1.0]
    assert D.equivalent_load(c, 3.0, 2.0) == pytest.approx(4.5 ** (1 / 3))


def test_damage_per_segment_adds_up_and_lands_where_the_cycles_are():
    # segment 0: small cycles, segment 1: large ones; each cycle goes to its peak's segment
    x = np.r_[np.tile([0.0, 100.0], 50), np.tile([0.0, 400.0], 50), 0.0] * MPA
    ch = D.Channel("s", "Pa", 1e-3, x, "stress")
    r = D.analyse_channel(ch, SN, "goodman", 1e6, segment_bounds=[100])
    assert r.segment_damage.sum() == pytest.approx(r.damage, rel=1e-12)
    small = 49 / n_fail(50 / (1 - 50 / 1600))
    assert r.segment_damage[0] == pytest.approx(small, rel=0.05)
    assert r.segment_damage[1] / r.segment_damage[0] > 1e6


def test_channels_from_fmu_outputs_names_units_and_leaves():
    t = np.arange(5) * 1e-3
    rec = np.zeros(5, dtype=[("time", "f8"), ("stress.max", "f8"), ("stress.leaf[2]", "f8"),
                             ("gauge[1]", "f8"), ("Fz", "f8"), ("My", "f8"), ("z", "f8")])
    chans = {c.name: c for c in D.channels_from_outputs(t, rec, prefix="rear_")}
    assert set(chans) == {"rear_hot_spot_stress", "rear_leaf2_stress", "rear_gauge1_stress",
                          "rear_seat_Fz", "rear_seat_My", "rear_seat_deflection"}
    assert chans["rear_seat_My"].unit == "N.m" and chans["rear_hot_spot_stress"].kind == "stress"
    assert chans["rear_seat_Fz"].dt == pytest.approx(1e-3)
    model = D.channels_from_outputs(t, {"stress_leaf": np.ones((5, 4)), "Fx": np.ones(5)})
    assert [c.name for c in model] == ["leaf1_stress", "leaf2_stress", "leaf3_stress",
                                       "leaf4_stress", "seat_Fx"]
    with pytest.raises(ValueError, match="not uniformly sampled"):
        D.channels_from_outputs([0, 1e-3, 3e-3], {"Fz": np.ones(3)})


def test_channels_from_a_model_run_match_its_arrays():
    from leafspring_fmu import LeafSpring
    spring = LeafSpring("taper-4leaf")
    spring.quasi_static([0.0, 0.05])
    t = spring.t + np.arange(21) * 1e-3
    res = spring.dynamic(t, 0.05 + 0.002 * np.sin(2 * np.pi * 10 * (t - t[0])))
    chans = {c.name: c for c in D.channels_from_result(res)}
    assert chans["hot_spot_stress"].values.tolist() == res.stress_max.tolist()
    assert chans["leaf4_stress"].values.tolist() == res.stress_leaf[:, 3].tolist()
    assert chans["gauge3_stress"].values.tolist() == res.gauge[:, 2].tolist()
    assert chans["seat_deflection"].values.tolist() == res.z.tolist()
    assert chans["rear_eye_Fz"].unit == "N" and chans["seat_Fz"].dt == pytest.approx(1e-3)
    assert len(chans) == 1 + 4 + 3 + 3 + 4 + 1


# --------------------------------------------------------------------------- RPC III

def read_rpc3(path):
    """Independent minimal RPC III reader: header records by struct, data demultiplexed
    point by point from the group layout (channel-major within each group)."""
    raw = open(path, "rb").read()
    header = {}
    def record(i):
        k, v = struct.unpack_from("32s96s", raw, 128 * i)
        return k.split(b"\0")[0].decode(), v.split(b"\0")[0].decode()
    for i in range(3):
        k, v = record(i)
        header[k] = v
    for i in range(3, int(header["NUM_PARAMS"])):
        k, v = record(i)
        header[k] = v
    offset = 512 * int(header["NUM_HEADER_BLOCKS"])
    n_ch, ppg = int(header["CHANNELS"]), int(header["PTS_PER_GROUP"])
    n_groups = int(header["FRAMES"]) * int(header["PTS_PER_FRAME"]) // ppg
    fmt, size = ("<h", 2) if header["DATA_TYPE"] == "SHORT_INTEGER" else ("<f", 4)
    data = [[] for _ in range(n_ch)]
    pos = offset
    for _ in range(n_groups):
        for c in range(n_ch):
            for _ in range(ppg):
                data[c].append(struct.unpack_from(fmt, raw, pos)[0])
                pos += size
    assert pos == len(raw), "file longer than the header says"
    scales = [float(header[f"SCALE.CHAN_{c + 1}"]) for c in range(n_ch)]
    return header, [np.array(d) * s for d, s in zip(data, scales)], raw


def _channels(n=3000):
    t = np.arange(n) * 2e-3
    return [D.Channel("hot_spot_stress", "Pa", 2e-3, 400 * MPA + 300 * MPA * np.sin(7 * t), "stress"),
            D.Channel("seat_Fz", "N", 2e-3, 30e3 + 8e3 * np.cos(3 * t)),
            D.Channel("x" * 120, "N.m", 2e-3, -50.0 * t)]


@pytest.mark.parametrize("data_type", ["SHORT_INTEGER", "FLOATING_POINT"])
def test_rpc3_round_trip_with_independent_reader(tmp_path, data_type):
    chans = _channels()
    path = E.write_rpc3(tmp_path / "run.rsp", chans, data_type=data_type, pts_per_frame=512,
                        frames_per_group=2)
    header, data, raw = read_rpc3(path)
    assert header["FORMAT"] == "BINARY_IEEE_LITTLE_END" and header["DATA_TYPE"] == data_type
    assert header["FILE_TYPE"] == "TIME_HISTORY" and header["TIME_TYPE"] == "RESPONSE"
    assert header["CHANNELS"] == "3" and float(header["DELTA_T"]) == 2e-3
    assert header["PTS_PER_FRAME"] == "512" and header["PTS_PER_GROUP"] == "1024"
    assert header["FRAMES"] == "6"                          # 3000 points -> 3 groups of 2 frames
    assert header["UNITS.CHAN_1"] == "MPa" and header["UNITS.CHAN_3"] == "N.m"
    assert header["DESC.CHAN_3"] == "x" * 95                # cut to the 96-byte field with its NUL
    for ch, got in zip(chans, data):
        unit, want = E.report_values(ch)
        if data_type == "SHORT_INTEGER":
            lsb = np.max(np.abs(want)) / 32752
            assert np.max(np.abs(got[:3000] - want)) <= 0.5 * lsb * (1 + 1e-6)
            assert np.max(np.abs(got[:3000])) == pytest.approx(32752 * float(header[f"SCALE.CHAN_{chans.index(ch) + 1}"]))
        else:
            np.testing.assert_allclose(got[:3000], want, rtol=1e-7, atol=0)
        assert np.all(got[3000:] == got[2999])              # padding repeats the last value
        assert float(header[f"LOWER_LIMIT.CHAN_{chans.index(ch) + 1}"]) == pytest.approx(want.min(), rel=1e-6)
        assert float(header[f"UPPER_LIMIT.CHAN_{chans.index(ch) + 1}"]) == pytest.approx(want.max(), rel=1e-6)


@pytest.mark.parametrize("data_type", ["SHORT_INTEGER", "FLOATING_POINT"])
def test_rpc3_read_by_the_rpc3_file_package(tmp_path, data_type):
    # a second, third-party reader (PyPI rpc3-file, in the test extra)
    import rpc3
    rpc3.progressbar = False
    chans = _channels()
    E.write_rpc3(tmp_path / "run.rsp", chans, data_type=data_type)
    got, params = rpc3.read(str(tmp_path / "run.rsp"))
    assert [c.name for c in got] == ["hot_spot_stress", "seat_Fz", "x" * 95]
    assert [c.unit for c in got] == ["MPa", "N", "N.m"] and params["DELTA_T"] == 2e-3
    for ch, c in zip(chans, got):
        _, want = E.report_values(ch)
        tol = np.max(np.abs(want)) * (0.5 / 32752 if data_type == "SHORT_INTEGER" else 1e-7)
        assert np.max(np.abs(c.data[:3000] - want)) <= tol * 1.01      # float32 output


def test_rpc3_header_bytes_as_the_format_defines_them():
    ch = [D.Channel("seat_Fz", "N", 1e-3, np.array([0.0, 32752.0, -16376.0, 1.0]))]
    raw = E.rpc3_bytes(ch, pts_per_frame=256, date=datetime(2026, 2, 22, 10, 20, 11))
    # records: 32-byte key + 96-byte value, NUL padded; first three are position-fixed
    assert raw[0:128] == b"FORMAT".ljust(32, b"\0") + b"BINARY_IEEE_LITTLE_END".ljust(96, b"\0")
    assert raw[128:160] == b"NUM_HEADER_BLOCKS".ljust(32, b"\0")
    assert raw[256:288] == b"NUM_PARAMS".ljust(32, b"\0")
    n_params = int(raw[288:384].rstrip(b"\0"))
    n_blocks = int(raw[160:256].rstrip(b"\0"))
    assert n_blocks == -(-n_params // 4) and n_params == 3 + 17 + 6   # fixed + general + 1 channel
    assert raw[128 * n_params:512 * n_blocks] == b"\0" * (512 * n_blocks - 128 * n_params)
    keys = [raw[128 * i:128 * i + 32].rstrip(b"\0") for i in range(n_params)]
    assert b"DATE" in keys and b"INT_FULL_SCALE" in keys
    date = raw[128 * keys.index(b"DATE") + 32:128 * (keys.index(b"DATE") + 1)].rstrip(b"\0")
    assert date == b"22-Feb-2026 10:20:11"
    # data: one group of 256 int16 little endian; scale = 32752 / 32752 = 1
    data = raw[512 * n_blocks:]
    assert len(data) == 256 * 2
    assert data[:8] == struct.pack("<4h", 0, 32752, -16376, 1)
    assert data[8:] == struct.pack("<h", 1) * 252            # padded with the last value


# --------------------------------------------------------------------------- atomic export

class _Boom:
    def __float__(self):
        raise KeyboardInterrupt("interrupted mid-export")


def test_interrupted_export_leaves_no_partial_file(tmp_path):
    target = tmp_path / "channels.csv"
    column = np.array([float(i) for i in range(5000)] + [_Boom()], dtype=object)
    with pytest.raises(KeyboardInterrupt):
        E.write_table(target, {"time_s": np.arange(5001) * 1e-3, "x_N": column})
    assert list(tmp_path.iterdir()) == []                   # neither the file nor a temp file
    target.write_text("old,complete\n")
    with pytest.raises(KeyboardInterrupt):
        E.write_table(target, {"x_N": column})
    assert target.read_text() == "old,complete\n"           # the old file is untouched
    assert [p.name for p in tmp_path.iterdir()] == ["channels.csv"]


def test_killed_export_never_shows_a_partial_file_under_its_name(tmp_path):
    # A process killed (SIGKILL) while writing cannot clean up: only a hidden .part file
    # may remain, never the target name.
    code = ("import sys, os, signal; from leafspring_fmu import export as E\n"
            "with E.atomic_open(sys.argv[1]) as f:\n"
            "    f.write('half a file'); f.flush(); os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "summary.json")])
    assert proc.returncode != 0
    names = [p.name for p in tmp_path.iterdir()]
    assert "summary.json" not in names and all(n.endswith(".part") for n in names)


def test_json_refuses_non_finite_numbers(tmp_path):
    with pytest.raises(ValueError):
        E.write_json(tmp_path / "s.json", {"damage": float("inf")})
    assert not (tmp_path / "s.json").exists()
    E.write_json(tmp_path / "s.json", {"damage": np.float64(0.5), "n": np.arange(2)})
    assert json.loads((tmp_path / "s.json").read_text()) == {"damage": 0.5, "n": [0, 1]}


# --------------------------------------------------------------------------- fatigue CLI

def test_fatigue_command_json_matches_hand_damage(tmp_path, capsys):
    from vehicle_demo.cli import main
    x = np.array([-300, 300, 100, 200, -300]) * MPA
    path = tmp_path / "s.csv"
    E.write_table(path, {"time_s": np.arange(5) * 0.01, "stress_Pa": x})
    rc = main(["fatigue", str(path), "--column", "stress_Pa", "--mean-correction", "goodman",
               "--sn-coefficient-MPa", "2000", "--sn-exponent", "-0.09",
               "--tensile-strength-MPa", "1600", "--reference-cycles", "1000", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    d = 1 / n_fail(50.0 / (1 - 150 / 1600)) + 1 / n_fail(300.0)
    assert out["cycles"] == 2.0 and out["damage"] == pytest.approx(d, rel=1e-12)
    assert out["equivalent_amplitude_MPa"] == pytest.approx(2000 * (2 * 1000 / d) ** -0.09)
    # the design's material is the default S-N curve: taper-4leaf has 2000 MPa, -0.09, 1600 MPa
    assert main(["fatigue", str(path), "--column", "stress_Pa", "--json",
                 "--mean-correction", "goodman"]) == 0
    assert json.loads(capsys.readouterr().out)["damage"] == pytest.approx(d, rel=1e-12)
    assert main(["fatigue", str(path), "--column", "nope", "--json"]) == 2
    assert "no column 'nope'; columns are time_s, stress_Pa" in capsys.readouterr().err


# --------------------------------------------------------------------------- one case, campaign

def synthetic_run(case, dt=2e-3, seed=0):
    """Histories shaped like a half-truck run: static stress plus a response whose size
    follows the road roughness, which is 6x larger on the second half of the road."""
    from vehicle_demo.campaign import AxleRun
    from vehicle_demo.roads import RoadProfile
    rng = np.random.default_rng(seed)
    n = int(round(case.duration_s / dt)) + 1
    t = np.arange(n) * dt
    x = np.arange(0.0, case.speed * case.duration_s + 10.0, 0.05)
    rough = np.where(x > 0.5 * x[-1], 6.0, 1.0)
    road = RoadProfile(x, 1e-3 * rough * np.convolve(rng.standard_normal(x.size), np.ones(20) / 20, "same"))
    axles = []
    for name, design, offset in (("front", "taper-4leaf", 0.0), ("rear", "taper-rear", 4.8)):
        pos = case.speed * t - offset
        size = np.interp(pos, x, rough, left=1.0)
        noise = np.convolve(rng.standard_normal(n), np.ones(25) / 25, "same")
        rec = np.zeros(n, dtype=[("stress.max", "f8"), ("stress.leaf[1]", "f8"), ("Fz", "f8"),
                                 ("Fx", "f8")])              # Fx stays 0: a channel without cycles
        rec["stress.max"] = 500 * MPA + 60 * MPA * size * noise
        rec["stress.leaf[1]"] = 0.8 * rec["stress.max"]
        rec["Fz"] = 29e3 + 3e3 * size * noise
        axles.append(AxleRun(name, rec, design, offset))
    return t, axles, road


def synthetic_runner(case, out_root):
    """Picklable case runner on synthetic histories (stands in for the half-truck run)."""
    from vehicle_demo.campaign import analyse_case
    t, axles, road = synthetic_run(case, seed=case.seed)
    folder = Path(out_root) / case.name
    analyse_case(case, t, axles, folder, road)
    return folder


def test_case_analysis_files_and_numbers(tmp_path):
    import csv as _csv
    import rainflow
    from vehicle_demo.campaign import Case, analyse_case
    case = Case(duration_s=20.0, speed_kmh=36.0, segment_length_m=50.0)       # 200 m, 4 segments
    t, axles, road = synthetic_run(case)
    summary = analyse_case(case, t, axles, tmp_path, road)
    for name in ("channels.csv", "channels.rsp", "damage.csv", "equivalent_loads.csv",
                 "segments.csv", "summary.json", "front_hot_spot_stress_rainflow.png",
                 "front_hot_spot_stress_range_mean.png", "front_hot_spot_stress_damage.png",
                 "rainflow/rear_seat_Fz_from_to.csv", "rainflow/front_leaf1_stress_cycles.csv",
                 "rainflow/front_hot_spot_stress_range_mean.csv",
                 "rainflow/front_hot_spot_stress_level_crossings.csv"):
        assert (tmp_path / name).is_file(), name
    # damage recomputed independently: rainflow package on the raw series, Goodman by hand
    s = axles[0].outputs["stress.max"] / MPA
    d = sum(n / n_fail(0.5 * r / (1 - max(m, 0) / 1600)) for r, m, n, *_ in rainflow.extract_cycles(s))
    hot = summary["channels"]["front_hot_spot_stress"]
    assert hot["damage"] == pytest.approx(d, rel=1e-9)
    assert sum(hot["segment_damage"]) == pytest.approx(d, rel=1e-9)
    assert max(hot["segment_max_range_MPa"]) == pytest.approx(np.ptp(s), rel=1e-12)   # largest = overall
    assert hot["equivalent_amplitude_MPa"] == pytest.approx(2000 * (2e6 / d) ** -0.09, rel=1e-9)
    # rough second half (segments 2, 3) does most of the damage, on both axles
    for axle in ("front", "rear"):
        seg = summary["channels"][f"{axle}_hot_spot_stress"]["segment_damage"]
        assert min(seg[2:]) > 100 * max(seg[:2])
    rows = list(_csv.DictReader(open(tmp_path / "damage.csv")))
    assert [r["channel"] for r in rows] == ["front_hot_spot_stress", "front_leaf1_stress",
                                            "rear_hot_spot_stress", "rear_leaf1_stress"]
    assert float(rows[0]["damage"]) == pytest.approx(d, rel=1e-9)
    header = open(tmp_path / "channels.csv").readline().strip().split(",")
    assert header == ["time_s", "front_hot_spot_stress_MPa", "front_leaf1_stress_MPa",
                      "front_seat_Fz_N", "front_seat_Fx_N", "rear_hot_spot_stress_MPa",
                      "rear_leaf1_stress_MPa", "rear_seat_Fz_N", "rear_seat_Fx_N"]
    assert summary["channels"]["rear_seat_Fx"]["cycles"] == 0.0
    seg_rows = list(_csv.DictReader(open(tmp_path / "segments.csv")))
    assert [float(r["x_start_m"]) for r in seg_rows] == [0.0, 50.0, 100.0, 150.0]
    assert float(seg_rows[3]["road_rms_mm"]) > 4 * float(seg_rows[0]["road_rms_mm"])


def test_segment_starts_cover_the_distance_without_slivers():
    from vehicle_demo.campaign import segment_starts
    assert segment_starts(60 / 3.6 * 60, 100.0).tolist() == [0, 100, 200, 300, 400, 500, 600,
                                                              700, 800, 900]   # 1000.0000000000001 m
    assert segment_starts(250.0, 100.0).tolist() == [0, 100, 200]
    assert segment_starts(30.0, 100.0).tolist() == [0]


def test_campaign_takes_any_executor_and_writes_the_combined_summary(tmp_path):
    # a thread pool stands in for a distributed engine's executor (the process pool is
    # exercised by the CLI campaign test below)
    import csv as _csv
    from concurrent.futures import ThreadPoolExecutor
    from vehicle_demo.campaign import Case, run_campaign
    cases = [Case(road_class=c, duration_s=4.0, speed_kmh=36.0, segment_length_m=20.0, seed=s)
             for c, s in (("B", 1), ("D", 2))]
    with ThreadPoolExecutor(2) as pool:
        outcome = run_campaign(cases, tmp_path, executor=pool, runner=synthetic_runner)
    assert set(outcome) == {"classB_36kmh_4s_seed1", "classD_36kmh_4s_seed2"}
    assert all((p / "summary.json").is_file() for p in outcome.values())
    rows = list(_csv.DictReader(open(tmp_path / "campaign_summary.csv")))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for r, case in zip(rows, cases):
        one = json.loads((tmp_path / case.name / "summary.json").read_text())
        assert float(r["front_hot_spot_stress_damage"]) == pytest.approx(
            one["channels"]["front_hot_spot_stress"]["damage"], rel=1e-12)
    with pytest.raises(ValueError, match="repeated: classB_36kmh_4s_seed1"):
        run_campaign([cases[0], cases[0]], tmp_path, runner=synthetic_runner)


def test_case_rejects_bad_values():
    from vehicle_demo.campaign import Case
    with pytest.raises(ValueError, match="road_class = 'Z': allowed A ... H.*speed_kmh = -5"):
        Case(road_class="Z", speed_kmh=-5)


# --------------------------------------------------------------------------- half truck

def two_class_road(length_m, split_m, smooth_class="A", rough_class="C", seed=3):
    """ISO 8608 ``smooth_class`` up to ``split_m``, ``rough_class`` after it (blended
    over 5 m), with the fade-in and tyre enveloping of ``cosim.standard_road``."""
    from vehicle_demo import roads
    smooth = roads.iso8608_profile(smooth_class, length_m, 0.05, seed)
    rough = roads.iso8608_profile(rough_class, length_m, 0.05, seed + 1)
    w = np.clip((smooth.x - split_m + 2.5) / 5.0, 0.0, 1.0)
    road = roads.RoadProfile(smooth.x, (1 - w) * smooth.z + w * rough.z, "A then D")
    return roads.envelope(roads.fade_in(road, 4.8 + 10.0), 0.25)


@pytest.mark.slow
def test_half_truck_hot_spot_has_its_largest_cycles_where_the_road_is_roughest(tmp_path):
    # 30 s at 60 km/h (500 m: 250 m of class A, then class C, whose PSD is 16x larger),
    # five 50 m segments of each, about 1 min here. (A 2 ms step makes the coupling
    # diverge; on class D at 72 km/h the front spring tops out in rebound and the FMU
    # discards.)
    from vehicle_demo.campaign import Case, analyse_case, simulate
    case = Case(duration_s=30.0, speed_kmh=60.0, segment_length_m=50.0,
                fmu_dir=str(tmp_path / "fmu"))
    x0 = 4.8                                      # cosim default: front axle starts at the wheelbase
    split = x0 + 250.0
    road = two_class_road(x0 + case.speed * case.duration_s + 20.0, split)
    t, axles, road, x_start = simulate(case, road)
    assert x_start == pytest.approx(x0)
    summary = analyse_case(case, t, axles, tmp_path / "out", road, x_start)
    segs = summary["segments"]
    rough = np.array(segs["x_start_m"]) >= split
    assert np.mean(np.array(segs["road_rms_mm"])[rough]) > 2.5 * np.mean(np.array(segs["road_rms_mm"])[~rough])
    for axle in axles:
        s = axle.outputs["stress.max"]
        cycles = D.count_cycles(s)
        big = cycles[np.argsort(cycles["range"])[-5:]]            # the 5 largest cycles
        peak = np.where(s[big["i_from"]] >= s[big["i_to"]], big["i_from"], big["i_to"])
        road_x = x_start + case.speed * t[peak] - axle.offset     # where the axle was
        assert np.all(road_x > split - 5.0), (axle.name, road_x)
        hot = summary["channels"][f"{axle.name}_hot_spot_stress"]
        largest = np.array(hot["segment_max_range_MPa"])          # per segment, by cycle peak
        assert largest[rough].min() > 2 * largest[~rough].max(), (axle.name, largest)
        dmg = np.array(hot["segment_damage"])
        assert dmg[rough].sum() > 20 * dmg[~rough].sum()


def test_durability_cli_cases_grid_and_file(tmp_path, capsys):
    import argparse
    from vehicle_demo.cli import main
    from vehicle_demo.commands import durability as C
    parser = argparse.ArgumentParser()
    C.configure_parser(parser)
    args = parser.parse_args(["--out", str(tmp_path), "--road-class", "B", "D",
                              "--speed-kmh", "40", "80", "--duration-s", "30"])
    cases = C.cases_from_args(args)
    assert [(c.road_class, c.speed_kmh, c.duration_s) for c in cases] == \
        [("B", 40, 30), ("B", 80, 30), ("D", 40, 30), ("D", 80, 30)]
    assert cases[0].name == "classB_40kmh_30s_seed1" and cases[0].mean_correction == "goodman"
    (tmp_path / "cases.json").write_text(json.dumps([{"road_class": "E", "speed_kmh": 30},
                                                     {"road_class": "C", "seed": 7}]))
    args = parser.parse_args(["--out", str(tmp_path), "--cases", str(tmp_path / "cases.json")])
    assert [(c.road_class, c.speed_kmh, c.seed) for c in C.cases_from_args(args)] == \
        [("E", 30, 1), ("C", 60, 7)]
    (tmp_path / "bad.json").write_text(json.dumps([{"road_class": "C", "sped_kmh": 30}]))
    assert main(["durability", "--out", str(tmp_path), "--cases", str(tmp_path / "bad.json")]) == 2
    assert "case 0: unknown keys sped_kmh" in capsys.readouterr().err
    assert main(["durability", "--out", str(tmp_path), "--road-class", "K"]) == 2
    assert "road_class = 'K': allowed A ... H" in capsys.readouterr().err


@pytest.mark.slow
def test_durability_cli_campaign_of_two_short_half_truck_runs(tmp_path, capsys):
    # the real path: FMUs built once, two cases in a local process pool, combined summary.
    # One worker process: each new process pays the model's start-up (JIT) again, and
    # concurrent cases are covered by the executor test above.
    import csv as _csv
    from vehicle_demo.cli import main
    rc = main(["durability", "--duration-s", "0.3", "--road-class", "B", "C", "--speed-kmh", "50",
               "--segment-length-m", "2", "--out", str(tmp_path), "--workers", "1"])
    assert rc == 0, capsys.readouterr().err
    rows = list(_csv.DictReader(open(tmp_path / "campaign_summary.csv")))
    assert [(r["name"], r["status"]) for r in rows] == [("classB_50kmh_0.3s_seed1", "ok"),
                                                        ("classC_50kmh_0.3s_seed1", "ok")]
    for r in rows:
        one = json.loads((tmp_path / r["name"] / "summary.json").read_text())
        assert one["samples"] == 301 and one["sample_interval_s"] == pytest.approx(1e-3)
        assert float(r["front_hot_spot_stress_damage"]) == pytest.approx(
            one["channels"]["front_hot_spot_stress"]["damage"], rel=1e-9)          # CSV: 10 digits
        _, data, _ = read_rpc3(tmp_path / r["name"] / "channels.rsp")
        csv_cols = np.loadtxt(tmp_path / r["name"] / "channels.csv", delimiter=",", skiprows=1)
        assert len(data) == csv_cols.shape[1] - 1                  # every channel in both files
    assert (tmp_path / "fmu" / "taper-4leaf.fmu").is_file() and (tmp_path / "fmu" / "taper-rear.fmu").is_file()
