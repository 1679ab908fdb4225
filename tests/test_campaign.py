"""Campaigns on engines: the payload's axle loads by hand; a Dask LocalCluster of two
worker processes gives bit for bit the numbers of the serial run and names its workers;
a failing case is retried once and reported while the others complete; Ctrl-C cancels
the rest and keeps the summary of what finished."""
from __future__ import annotations

import json
import time
from pathlib import Path

import distributed                 # the test extra
import numpy as np
import pytest

from vehicle_demo import vehicles
from vehicle_demo.campaign import Case, run_cases

G = vehicles.GRAVITY


# --------------------------------------------------------------------------- payload

def test_payload_moves_the_axle_loads_by_the_lever_rule():
    # 8 t nominal -> 2 t: 6 t come off at 3.6 m behind the front axle (1.2 m ahead of the
    # rear one on the 4.8 m wheelbase): the front loses 6 t * 1.2 / 4.8, the rear the rest.
    laden, light = vehicles.payload_truck(), vehicles.payload_truck(2000.0)
    assert laden == vehicles.half_truck()                    # nominal: the default truck itself
    drop = laden.static_loads() - light.static_loads()
    np.testing.assert_allclose(drop, [6000 * G * 1.2 / 4.8, 6000 * G * 3.6 / 4.8], rtol=1e-12)
    assert light.axles[0].x - light.axles[1].x == pytest.approx(4.8, rel=1e-12)
    # the pitch inertia about the new CG, summed by hand over the two bodies: the 14 t
    # truck (60 t.m2 about its CG) minus the 6 t block (its own 6 t * 6 m**2 / 12)
    x_block = 2.788 - 3.6                                    # block centroid from the old CG (m)
    cg = (14000 * 0.0 - 6000 * x_block) / 8000               # new CG from the old one (m)
    inertia = 60000 + 14000 * cg ** 2 - 6000 * ((x_block - cg) ** 2 + 36 / 12)
    assert light.pitch_inertia == pytest.approx(inertia, rel=1e-12)
    assert light.body_mass == 8000.0
    assert Case(payload_kg=2000).name == "classC_60kmh_60s_seed1_payload2000kg"
    assert Case().name == "classC_60kmh_60s_seed1"          # nominal: the name as before
    with pytest.raises(ValueError, match="payload_kg = -1"):
        Case(payload_kg=-1)


# --------------------------------------------------------------------------- the cluster

@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    from vehicle_demo.workers import SpringFmus
    return SpringFmus.build(["taper-4leaf", "taper-rear"], tmp_path_factory.mktemp("fmu"))


@pytest.fixture(scope="module")
def client():
    """A LocalCluster of two single-threaded worker processes, as the issue asks."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


def _small(**kw):
    return dict(speed_kmh=50.0, duration_s=0.5, segment_length_m=2.0, **kw)


@pytest.mark.slow
def test_cluster_campaign_gives_the_serial_numbers_names_its_workers_and_reports_a_failure(
        tmp_path, client, fmus, capsys):
    from vehicle_demo.cli import main
    good = [Case(road_class="B", **_small()), Case(road_class="C", payload_kg=2000.0, **_small())]
    serial = run_cases(good, tmp_path / "serial", workers=0, fmus=fmus, progress=False)
    # the command line, on the cluster by its address; a 60 t payload needs more than the
    # springs' travel: that case fails, is retried once, and is reported
    cases = tmp_path / "cases.json"
    cases.write_text(json.dumps([{"road_class": c, "payload_kg": p, "speed_kmh": 50.0}
                                 for c, p in (("B", 8000.0), ("C", 2000.0), ("C", 60000.0))]))
    rc = main(["durability", "--cases", str(cases), "--duration-s", "0.5",
               "--segment-length-m", "2", "--out", str(tmp_path / "dask"),
               "--fmu-dir", fmus.source_dir, "--scheduler", client.scheduler.address])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "classC_50kmh_0.5s_seed1_payload60000kg FAILED after 2 attempt(s)" in err
    doc = json.loads((tmp_path / "dask" / "campaign_summary.json").read_text())
    by = {d["case"]["name"]: d for d in doc["cases"]}
    workers = set(client.scheduler_info()["workers"])
    bad = by.pop("classC_50kmh_0.5s_seed1_payload60000kg")
    assert bad["status"] == "failed" and len(bad["attempts"]) == 2
    assert all("design travel" in a["error"] and a["worker"] in workers for a in bad["attempts"])
    assert set(by) == {c.name for c in good}
    for case in good:
        one = serial[case.name]
        d = by[case.name]
        assert one.status == "ok" and one.worker.startswith("local-pid-")
        assert d["status"] == "ok" and d["worker"] in workers and len(d["attempts"]) == 1
        # bit-identical: every channel's damage, amplitudes and counts, compared as floats
        assert d["channels"] == one.summary["channels"]
        for ch in ("front_hot_spot_stress", "rear_hot_spot_stress"):
            assert d["channels"][ch]["damage"].hex() == one.summary["channels"][ch]["damage"].hex()
            assert d["channels"][ch]["damage"] > 0
        # the files came back as bytes: the same set, the channels byte for byte
        local, remote = tmp_path / "serial" / case.name, tmp_path / "dask" / case.name
        names = sorted(p.relative_to(local).as_posix() for p in local.rglob("*") if p.is_file())
        assert names == sorted(p.relative_to(remote).as_posix() for p in remote.rglob("*") if p.is_file())
        assert (local / "channels.csv").read_bytes() == (remote / "channels.csv").read_bytes()
    # the payload reached the run: the front springs start at the light truck's static load
    row = np.loadtxt(tmp_path / "dask" / good[1].name / "channels.csv", delimiter=",", skiprows=1,
                     max_rows=1)
    header = (tmp_path / "dask" / good[1].name / "channels.csv").read_text().splitlines()[0].split(",")
    front = vehicles.payload_truck(2000.0).static_loads()[0] / 2
    assert row[header.index("front_seat_Fz_N")] == pytest.approx(front, rel=2e-3)
    # each worker warmed its FMUs once, before its cases: one prepared set per process
    assert set(doc["workers"]) <= workers and all("numba kernels" in w for w in doc["workers"].values())
    counts = client.run(_prepared_sets)
    assert set(counts.values()) == {1}


def _prepared_sets():
    from vehicle_demo import workers
    return len(workers._PREPARED)


# --------------------------------------------------------------------------- failures, Ctrl-C

def flaky_runner(case, out_root):
    """A stand-in runner: the case named "bad" always raises, "flaky" raises on its
    first attempt only (a marker file in the test's folder remembers it), the others
    write a small folder."""
    marker = Path(case.fmu_dir or ".") / f"{case.name}.tried"
    if case.name == "bad" or (case.name == "flaky" and not marker.exists()):
        marker.touch()
        raise RuntimeError(f"case {case.name} broke")
    folder = Path(out_root) / case.name
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps({"case": case.name, "channels": {}}))
    return folder


def slow_runner(case, out_root):
    if case.name != "fast":
        time.sleep(float(case.seed))
    return flaky_runner(case, out_root)


def _cases(tmp_path, names, seed=1):
    # fmu_dir carries the marker folder: the stand-in runners need no FMUs
    return [Case(name=n, seed=seed, fmu_dir=str(tmp_path), **_small()) for n in names]


def test_a_failing_case_is_retried_once_then_reported_while_the_others_complete(tmp_path, client):
    cases = _cases(tmp_path, ["ok1", "bad", "flaky", "ok2"])
    got = run_cases(cases, tmp_path / "out", flaky_runner, client=client, progress=False)
    assert [got[c.name].status for c in cases] == ["ok", "failed", "ok", "ok"]
    assert got["bad"].errors == ["RuntimeError: case bad broke"] * 2       # tried twice
    assert got["flaky"].errors == ["RuntimeError: case flaky broke"] and got["flaky"].folder.is_dir()
    doc = json.loads((tmp_path / "out" / "campaign_summary.json").read_text())
    bad = next(d for d in doc["cases"] if d["case"]["name"] == "bad")
    assert bad["error"] == "RuntimeError: case bad broke" and len(bad["attempts"]) == 2
    assert all(d["worker"] in client.scheduler_info()["workers"] for d in doc["cases"])


@pytest.mark.parametrize("engine", ["dask", "local pool"])
def test_interrupt_cancels_the_unfinished_cases_and_writes_what_finished(tmp_path, client, engine):
    # Ctrl-C arrives in the client's wait loop (here: raised by the first case's callback)
    cases = _cases(tmp_path, ["fast", "slow1", "slow2", "slow3"], seed=8)    # the slow ones sleep 8 s

    def interrupt(outcome):
        raise KeyboardInterrupt

    where = dict(client=client) if engine == "dask" else dict(workers=2)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_cases(cases, tmp_path / "out", slow_runner, on_done=interrupt, progress=False, **where)
    assert time.perf_counter() - start < 8                    # nobody waited for a slow case
    doc = json.loads((tmp_path / "out" / "campaign_summary.json").read_text())
    assert [d["status"] for d in doc["cases"]] == ["ok", "cancelled", "cancelled", "cancelled"]
    assert (tmp_path / "out" / "fast" / "summary.json").is_file()
    assert not (tmp_path / "out" / "slow1").exists()
    if engine == "dask":      # the scheduler forgets the cancelled tasks
        deadline = time.monotonic() + 10
        while client.run_on_scheduler(_n_tasks) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert client.run_on_scheduler(_n_tasks) == 0


def _n_tasks(dask_scheduler):
    return len(dask_scheduler.tasks)


def dying_runner(case, out_root):
    """The case named "dies" ends its process on its first attempt (no exception: the
    process is gone, as after a crash in compiled code)."""
    import os
    marker = Path(case.fmu_dir) / f"{case.name}.died"
    if case.name == "dies" and not marker.exists():
        marker.touch()
        os._exit(3)
    return flaky_runner(case, out_root)


def test_a_pool_process_that_dies_costs_an_attempt_and_the_pool_is_replaced(tmp_path):
    cases = _cases(tmp_path, ["dies", "ok1"])
    got = run_cases(cases, tmp_path / "out", dying_runner, workers=1, progress=False)
    assert [got[c.name].status for c in cases] == ["ok", "ok"]
    assert got["dies"].errors[0].startswith("BrokenProcessPool") and len(got["dies"].workers) == 2
    assert got["dies"].workers[1].startswith("local-pid-")
