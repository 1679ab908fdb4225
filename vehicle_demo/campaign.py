"""Campaigns: many independent half-truck runs and what each one writes.

A durability :class:`Case` (road class, speed, payload, road seed, ...) is a pure input:
:func:`run_case` turns it into a folder of files (counts, damage, CSV and RPC III
channels, figures) with no other input or state. A comparison :class:`CompareRun` (one
front spring on one road) gives one row of the ``compare`` table (:func:`compare_row`).

:func:`run_campaign` runs a list of either on an engine (``workers``: in this process, a
local process pool, or a Dask cluster) and brings every result back to this process as
bytes — no shared file system is assumed — where the files are written. A failed run is
retried once, then reported with its error; the others complete. ``campaign_summary.json``
records for every case the worker that ran it.
"""
from __future__ import annotations

import concurrent.futures as cf
import json
import os
import sys
import tempfile
import time
import traceback
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from . import vehicles

MPA = 1e6
N_BINS = 32              # rainflow matrix bins per axis
N_LEVELS = 64            # level-crossing levels


# --------------------------------------------------------------------------- a case

@dataclass(frozen=True)
class Case:
    """One durability run and how to evaluate it (everything a remote worker needs)."""
    road_class: str = "C"
    speed_kmh: float = 60.0
    duration_s: float = 60.0
    seed: int = 1
    payload_kg: float = vehicles.NOMINAL_PAYLOAD_KG
    segment_length_m: float = 100.0
    mean_correction: str = "goodman"
    reference_cycles: float = 1e6
    rpc_data_type: str = "SHORT_INTEGER"
    front_design: str = "taper-4leaf"
    rear_design: str = "taper-rear"
    step_s: float = 1e-3
    fmu_dir: str = ""            # built FMUs to reuse (built there if missing); "" = temporary
    name: str = ""

    def __post_init__(self):
        from leafspring_fmu.durability import MEAN_CORRECTIONS
        from leafspring_fmu.export import RPC_DATA_TYPES
        problems = []
        if self.road_class not in "ABCDEFGH" or len(self.road_class) != 1:
            problems.append(f"road_class = {self.road_class!r}: allowed A ... H")
        for key in ("speed_kmh", "duration_s", "segment_length_m", "reference_cycles", "step_s"):
            if not getattr(self, key) > 0:
                problems.append(f"{key} = {getattr(self, key)!r}: must be > 0")
        if not self.payload_kg >= 0:
            problems.append(f"payload_kg = {self.payload_kg!r}: must be >= 0 (nominal "
                            f"{vehicles.NOMINAL_PAYLOAD_KG:g} kg)")
        if self.mean_correction not in MEAN_CORRECTIONS:
            problems.append(f"mean_correction = {self.mean_correction!r}: allowed "
                            f"{', '.join(MEAN_CORRECTIONS)}")
        if self.rpc_data_type not in RPC_DATA_TYPES:
            problems.append(f"rpc_data_type = {self.rpc_data_type!r}: allowed {', '.join(RPC_DATA_TYPES)}")
        if problems:
            raise ValueError("invalid durability case: " + "; ".join(problems))
        if not self.name:
            payload = ("" if self.payload_kg == vehicles.NOMINAL_PAYLOAD_KG
                       else f"_payload{self.payload_kg:g}kg")
            object.__setattr__(self, "name", f"class{self.road_class}_{self.speed_kmh:g}kmh_"
                                             f"{self.duration_s:g}s_seed{self.seed}{payload}")

    @property
    def speed(self) -> float:
        """Vehicle speed (m/s)."""
        return self.speed_kmh / 3.6

    @property
    def designs(self) -> tuple[str, ...]:
        """The spring designs whose FMUs the case runs."""
        return (self.front_design, self.rear_design)


@dataclass(frozen=True)
class AxleRun:
    """Outputs of one axle's spring FMU: ``outputs`` (structured array or mapping of
    (n,) arrays, FMU names), the spring design (for its S-N curve), and the axle's
    distance behind the front axle (m)."""
    name: str
    outputs: object
    design: str
    offset: float


def analyse_case(case: Case, time, axles: Sequence[AxleRun], out: Path,
                 road=None, x_start_m: float = 0.0, progress: bool = False) -> dict:
    """Counts, damage and export of one run into folder ``out``; returns the summary.

    ``time`` (s, shape (n,)); the front axle is at road position x_start_m + speed * t.
    Damage per road segment: each axle's cycles are put in the segment of the road it
    was on. ``road`` (a ``roads.RoadProfile``) adds each segment's r.m.s. elevation.
    """
    from tqdm import tqdm

    from leafspring_fmu import load_design
    from leafspring_fmu import durability as D
    from leafspring_fmu import export as E

    out = Path(out)
    (out / "rainflow").mkdir(parents=True, exist_ok=True)
    t = np.asarray(time, dtype=float)
    distance = case.speed * (t[-1] - t[0])
    seg_edges = segment_starts(distance, case.segment_length_m)   # (m from x_start)
    channels, results = [], []
    for axle in axles:
        sn = D.SNCurve.from_material(load_design(axle.design).material)
        chans = D.channels_from_outputs(t, axle.outputs, prefix=f"{axle.name}_")
        # sample index where this axle enters each segment after the first
        bounds = np.searchsorted(t - t[0], (seg_edges[1:] + axle.offset) / case.speed)
        for ch in tqdm(chans, desc=f"{axle.name} channels", unit="channel", disable=not progress,
                       file=sys.stderr):
            results.append(D.analyse_channel(ch, sn, case.mean_correction,
                                             case.reference_cycles, bounds))
        channels += chans
    E.write_channels_csv(out / "channels.csv", channels)
    E.write_rpc3(out / "channels.rsp", channels, data_type=case.rpc_data_type)
    for r in tqdm(results, desc="rainflow tables", unit="channel", disable=not progress,
                  file=sys.stderr):
        _write_rainflow_tables(out / "rainflow", r)
    stress = [r for r in results if r.channel.kind == "stress"]
    loads = [r for r in results if r.channel.kind != "stress"]
    E.write_table(out / "damage.csv", {
        "channel": [r.channel.name for r in stress],
        "cycles": [r.cycles["count"].sum() for r in stress],
        "max_range_MPa": [_max_range(r) / MPA for r in stress],
        "equivalent_amplitude_MPa": [r.equivalent_amplitude / MPA for r in stress],
        "damage": [r.damage for r in stress]})
    units = [E.report_unit(r.channel.unit) for r in loads]          # (unit, factor from SI)
    E.write_table(out / "equivalent_loads.csv", {
        "channel": [r.channel.name for r in loads], "unit": [u for u, _ in units],
        "cycles": [r.cycles["count"].sum() for r in loads],
        "max_range": [_max_range(r) * f for r, (_, f) in zip(loads, units)],
        "equivalent_amplitude": [r.equivalent_amplitude * f for r, (_, f) in zip(loads, units)]})
    segments = {"segment": np.arange(seg_edges.size), "x_start_m": x_start_m + seg_edges,
                "x_end_m": x_start_m + np.minimum(seg_edges + case.segment_length_m, distance)}
    if road is not None:
        segments["road_rms_mm"] = [1e3 * float(np.std(road.elevation(
            np.linspace(a, b, 200)))) for a, b in zip(segments["x_start_m"], segments["x_end_m"])]
    for r in stress:
        segments[f"{r.channel.name}_damage"] = r.segment_damage
        segments[f"{r.channel.name}_max_range_MPa"] = r.segment_max_range / MPA
    E.write_table(out / "segments.csv", segments)
    hot = [r for r in stress if r.channel.name.endswith("hot_spot_stress")]
    for r in hot:
        _write_figures(out, r, segments["x_start_m"])
    summary = {
        "case": asdict(case),
        "sample_interval_s": float(channels[0].dt) if channels else None,
        "samples": int(t.size),
        "distance_m": distance,
        "channels": {r.channel.name: _channel_summary(r) for r in results},
        "segments": {k: np.asarray(v).tolist() for k, v in segments.items()},
        "files": sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()
                        and not p.name.startswith(".")) + ["summary.json"],
    }
    E.write_json(out / "summary.json", summary)
    return summary


def segment_starts(distance: float, length: float) -> np.ndarray:
    """Starts (m) of the road segments of ``length`` covering ``distance`` (m); the last
    may be shorter, but not a rounding-error sliver."""
    n = max(1, int(np.ceil(distance / length - 1e-9)))
    return length * np.arange(n)


def _max_range(r) -> float:
    return float(r.cycles["range"].max()) if r.cycles.size else 0.0


def _channel_summary(r) -> dict:
    from leafspring_fmu.export import report_unit
    unit, f = report_unit(r.channel.unit)
    s = {"unit": unit, "cycles": float(r.cycles["count"].sum()),
         f"max_range_{unit}": _max_range(r) * f,
         f"equivalent_amplitude_{unit}": r.equivalent_amplitude * f,
         f"segment_equivalent_amplitude_{unit}": (r.segment_equivalent * f).tolist(),
         f"segment_max_range_{unit}": (r.segment_max_range * f).tolist()}
    if r.damage is not None:
        s["damage"] = r.damage
        s["segment_damage"] = r.segment_damage.tolist()
    return s


def _write_rainflow_tables(folder: Path, r) -> None:
    """Cycles, range-mean and from-to matrices (long form) and level crossings."""
    from leafspring_fmu import durability as D
    from leafspring_fmu import export as E
    unit, f = E.report_unit(r.channel.unit)
    x = r.channel.values * f
    c = r.cycles.copy()
    for key in ("range", "mean", "value_from", "value_to"):
        c[key] = c[key] * f
    name = r.channel.name
    cyc = {f"range_{unit}": c["range"], f"mean_{unit}": c["mean"], "count": c["count"],
           f"from_{unit}": c["value_from"], f"to_{unit}": c["value_to"],
           "from_time_s": c["i_from"] * r.channel.dt, "to_time_s": c["i_to"] * r.channel.dt}
    if r.cycle_damage is not None:
        cyc["damage"] = r.cycle_damage
    E.write_table(folder / f"{name}_cycles.csv", cyc)
    r_edges = _edges(0.0, c["range"].max() if c.size else 1.0)
    m_edges = _edges(*((c["mean"].min(), c["mean"].max()) if c.size else (0.0, 1.0)))
    v_edges = _edges(x.min(), x.max())
    for kind, matrix, rows, cols, rname, cname in (
            ("range_mean", D.range_mean_matrix(c, r_edges, m_edges), r_edges, m_edges, "range", "mean"),
            ("from_to", D.from_to_matrix(c, v_edges), v_edges, v_edges, "from", "to")):
        i, j = np.nonzero(matrix)
        E.write_table(folder / f"{name}_{kind}.csv", {
            f"{rname}_lo_{unit}": rows[i], f"{rname}_hi_{unit}": rows[i + 1],
            f"{cname}_lo_{unit}": cols[j], f"{cname}_hi_{unit}": cols[j + 1],
            "cycles": matrix[i, j]})
    levels = np.linspace(x.min(), x.max(), N_LEVELS)
    E.write_table(folder / f"{name}_level_crossings.csv",
                  {f"level_{unit}": levels, "upcrossings": D.level_crossings(x, levels)})


def _edges(lo: float, hi: float) -> np.ndarray:
    """N_BINS + 1 bin edges covering [lo, hi] (widened if lo == hi)."""
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    e = np.linspace(lo, hi, N_BINS + 1)
    e[-1] = np.nextafter(hi, np.inf)          # so the maximum falls inside the last bin
    return e


def _write_figures(out: Path, r, seg_edges) -> None:
    from leafspring_fmu import durability as D
    from leafspring_fmu import plots
    c = r.cycles
    name = r.channel.name
    r_edges = _edges(0.0, c["range"].max() / MPA if c.size else 1.0)
    counts = np.histogram(c["range"] / MPA, r_edges, weights=c["count"])[0]
    plots.plot_rainflow_histogram(out / f"{name}_rainflow.png", r_edges, counts, "MPa",
                                  f"{name}: rainflow ranges")
    m_edges = _edges(*((c["mean"].min() / MPA, c["mean"].max() / MPA) if c.size else (0.0, 1.0)))
    cm = c.copy()
    cm["range"], cm["mean"] = c["range"] / MPA, c["mean"] / MPA
    plots.plot_range_mean(out / f"{name}_range_mean.png", D.range_mean_matrix(cm, r_edges, m_edges),
                          r_edges, m_edges, "MPa", f"{name}: range-mean matrix")
    per_bin = np.histogram(c["range"] / MPA, r_edges, weights=r.cycle_damage)[0]
    plots.plot_damage(out / f"{name}_damage.png", r_edges, per_bin, seg_edges, r.segment_damage,
                      "MPa", f"{name}: damage contributions (total {r.damage:.3g})")


def simulate(case: Case, road=None, progress: bool = False):
    """Half-truck run of ``case`` (the truck with the case's payload, ``cosim.simulate``)
    on ``road`` (default: the case's seeded ISO 8608 road). Returns (time (n,),
    [AxleRun], road, x_start_m)."""
    from vehicle_demo import cosim
    if road is None:
        road = cosim.standard_road(case.road_class, case.speed, case.duration_s, case.seed)
    model = vehicles.payload_truck(case.payload_kg, case.front_design, case.rear_design)
    with tempfile.TemporaryDirectory(prefix="vehicle_demo_fmu_") as tmp:
        paths = cosim.build_fmus(case.designs, case.fmu_dir or tmp)
        result = cosim.simulate(model, road, case.speed, case.duration_s,
                                {"front": paths[case.front_design], "rear": paths[case.rear_design]},
                                dt=case.step_s, progress=progress)
    axles = [AxleRun(a.name, result.springs[a.name], a.spring_design, float(offset))
             for a, offset in zip(model.axles, model.axle_offsets)]
    return result.vehicle["time_s"], axles, road, float(result.vehicle["x_m"][0])


def run_case(case: Case, out_root: str | Path, single: bool = False) -> Path:
    """Run the half truck for ``case`` and write its results; returns the folder
    (``out_root/case.name``, or ``out_root`` itself when ``single``, with a progress bar)."""
    out = Path(out_root) if single else Path(out_root) / case.name
    t, axles, road, x0 = simulate(case, progress=single)
    analyse_case(case, t, axles, out, road, x0, progress=single)
    return out


# --------------------------------------------------------------------------- a comparison run

FRICTIONLESS = {f"friction.{a}.{b}": 0.0 for a in ("interleaf", "shackle") for b in ("static", "dynamic")}


@dataclass(frozen=True)
class CompareRun:
    """One front spring (``design`` with FMU ``parameters``, e.g. FRICTIONLESS) in the
    half truck on one road: a row of the ``compare`` table. ``ref_class`` and
    ``ref_speed_kmh`` are the comparison's reference values, carried into the row."""
    label: str
    design: str
    road_class: str
    speed_kmh: float
    duration_s: float
    ref_class: str
    ref_speed_kmh: float
    parameters: tuple = ()                  # ((name, value), ...): hashable, picklable
    rear_design: str = "taper-rear"
    seed: int = 1
    payload_kg: float = vehicles.NOMINAL_PAYLOAD_KG
    fmu_dir: str = ""

    @property
    def name(self) -> str:
        return f"{self.label}, class {self.road_class}, {self.speed_kmh:g} km/h"

    @property
    def designs(self) -> tuple[str, ...]:
        return (self.design, self.rear_design)


def compare_row(run: CompareRun, workdir=None, progress: bool = False) -> dict:
    """Co-simulate ``run`` and return its row: seat and floor comfort, the front spring's
    dynamic rates (least squares and the paper's diagonal) against its static rate, its
    travel, dissipated energy and largest stress. ``workdir`` is not used (a run writes
    no files)."""
    from leafspring_fmu import rig
    from . import comfort, cosim
    from .commands.ride import RUN_IN_S
    model = vehicles.payload_truck(run.payload_kg, run.design, run.rear_design)
    speed = run.speed_kmh / 3.6
    road = cosim.standard_road(run.road_class, speed, run.duration_s, run.seed)
    with tempfile.TemporaryDirectory(prefix="vehicle_demo_fmu_") as tmp:
        paths = cosim.build_fmus(run.designs, run.fmu_dir or tmp)
        res = cosim.simulate(model, road, speed, run.duration_s,
                             {"front": paths[run.design], "rear": paths[run.rear_design]},
                             parameters={"front": dict(run.parameters)} if run.parameters else None,
                             progress=progress, label=run.name)
    i0 = int(round(RUN_IN_S * res.fs))
    s = res.springs["front"]
    m_seat = comfort.metrics(res.vehicle["a_seat_m_s2"], res.fs, "Wk", RUN_IN_S)
    m_floor = comfort.metrics(res.vehicle["a_floor_m_s2"], res.fs, "Wk", RUN_IN_S)
    return dict(
        spring=run.label, road_class=run.road_class, speed_kmh=run.speed_kmh,
        ref_class=run.ref_class, ref_speed_kmh=run.ref_speed_kmh, payload_kg=run.payload_kg,
        a_w_seat_m_s2=m_seat.a_w, vdv_seat_m_s1_75=m_seat.vdv, a_w_floor_m_s2=m_floor.a_w,
        k_dyn_front_N_per_mm=dynamic_rate(s["z"][i0:], s["Fz"][i0:], res.fs) * 1e-3,
        k_diagonal_front_N_per_mm=rig.dynamic_rate(s["z"][i0:], s["Fz"][i0:]) * 1e-3,
        k_static_front_N_per_mm=s["stiffness"][0] * 1e-3,
        z_rms_front_mm=float(np.std(s["z"][i0:]) * 1e3),
        energy_dissipated_front_J=float(s["energy.dissipated"][-1] - s["energy.dissipated"][i0]),
        stress_max_front_MPa=float(np.max(s["stress.max"][i0:]) * 1e-6),
        static_deflection_front_mm=res.static_deflection_m["front"] * 1e3)


def dynamic_rate(z, fz, fs: float, window_s: float = 1.0) -> float:
    """Least-squares slope dFz/dz (N/m) of a force–deflection history sampled at ``fs``
    (Hz), after removing the ``window_s`` moving average from both: the rate of the
    vibration, not of the slow settling of a frictional spring into its hysteresis band."""
    n = max(1, int(round(window_s * fs)))
    kernel = np.ones(n) / n

    def fluctuation(x):
        x = np.asarray(x, float)
        return (x - np.convolve(x, kernel, mode="same"))[n:-n]

    dz, df = fluctuation(z), fluctuation(fz)
    if dz.size < 2:
        raise ValueError(f"history of {len(z) / fs:g} s is too short for a {window_s:g} s moving average")
    return float(np.dot(dz, df) / np.dot(dz, dz))


# --------------------------------------------------------------------------- one task

@dataclass(frozen=True)
class TaskResult:
    """What one attempt of one case sends back to the client: the runner's summary (a
    folder's ``summary.json``, or the row it returned), the folder's files as bytes
    (relative path -> content), or the error; the worker that ran it, how long it took,
    and the worker's warm-up report."""
    name: str
    worker: str
    seconds: float
    summary: Optional[dict] = None
    files: Mapping[str, bytes] = field(default_factory=dict)
    error: Optional[str] = None
    traceback: Optional[str] = None
    warm_up: Optional[str] = None

    @property
    def ok(self) -> bool:
        return self.error is None


def run_task(runner: Callable, item, fmus) -> TaskResult:
    """On a worker: get the campaign's spring FMUs (``workers.worker_fmus``: prepared once
    per worker process), run ``runner(item, workdir)`` in a temporary folder of this
    machine and return its result. A runner returns the folder it wrote (its files and
    ``summary.json`` come back) or a JSON-able dict (comes back as the summary). Never
    raises: an exception comes back as the result's error, with the traceback."""
    from . import workers
    start = time.perf_counter()
    worker = workers.worker_id()
    warm_up = None
    try:
        if fmus is not None:
            prepared = workers.worker_fmus(fmus)
            item = replace(item, fmu_dir=str(prepared.folder))
            warm_up = prepared.report
        with tempfile.TemporaryDirectory(prefix="vehicle_demo_case_") as tmp:
            got = runner(item, Path(tmp))
            if isinstance(got, (str, os.PathLike)):
                folder = Path(got)
                files = {p.relative_to(folder).as_posix(): p.read_bytes()
                         for p in sorted(folder.rglob("*")) if p.is_file()}
                summary = json.loads(files["summary.json"])
            else:
                files, summary = {}, got
        return TaskResult(item.name, worker, time.perf_counter() - start, summary, files,
                          warm_up=warm_up)
    except Exception as exc:
        return TaskResult(item.name, worker, time.perf_counter() - start,
                          error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(),
                          warm_up=warm_up)


# --------------------------------------------------------------------------- a campaign

@dataclass
class CaseOutcome:
    """A case of a finished (or interrupted) campaign: its folder on the client (None for
    a run without files, or on failure), the summary, every attempt's worker and error."""
    case: object
    folder: Optional[Path] = None
    summary: Optional[dict] = None
    workers: list = field(default_factory=list)
    errors: list = field(default_factory=list)
    seconds: float = 0.0
    status: str = "cancelled"               # ok | failed | cancelled

    @property
    def worker(self) -> Optional[str]:
        """The worker of the last attempt."""
        return self.workers[-1] if self.workers else None


def run_campaign(cases: Sequence, out: str | Path, workers: Optional[int] = None,
                 executor: Optional[cf.Executor] = None, runner: Callable = run_case,
                 **options) -> dict:
    """Run ``cases`` (names unique) with ``runner(case, out_root)`` and write each case's
    files into ``out/<case name>/`` plus ``campaign_summary.csv/.json``. Returns {case
    name: folder, or the error message}. Options and engines as :func:`run_cases`."""
    outcomes = run_cases(cases, out, runner, workers=workers, executor=executor, **options)
    return {name: (o.folder if o.status == "ok" else "; ".join(o.errors) or o.status)
            for name, o in outcomes.items()}


def run_cases(cases: Sequence, out: str | Path, runner: Callable = run_case, *,
              workers: Optional[int] = None, executor: Optional[cf.Executor] = None,
              scheduler: Optional[str] = None, client=None, fmus=None, retries: int = 1,
              progress: bool = True, on_done: Optional[Callable[[CaseOutcome], None]] = None,
              summary: bool = True) -> dict[str, CaseOutcome]:
    """Run ``cases`` (objects with a unique ``name``; a ``Case`` or ``CompareRun``) with
    ``runner(case, workdir)`` as tasks; a runner's folder comes back as bytes and is
    written into ``out/<case name>/``; with ``summary``, ``campaign_summary.csv/.json``
    too. Returns {case name: :class:`CaseOutcome`}, in the order of ``cases``.

    Where (``workers.open_engine``): ``client`` (a ``distributed.Client``) or
    ``scheduler`` (a Dask scheduler address, or "local" for a Dask LocalCluster of
    ``workers`` processes): Dask tasks; else ``executor`` (any concurrent.futures
    executor); else ``workers`` = 0: in this process, one after another; else a local
    process pool of ``workers`` processes (default: one per core). ``fmus`` (a
    ``workers.SpringFmus``): the built FMUs, brought to every worker and warmed there once.

    A case whose run fails is run again up to ``retries`` times, then reported with its
    error; the others complete. On KeyboardInterrupt the tasks not finished are cancelled,
    the summary of what finished is written and the interrupt is raised again.
    ``on_done(outcome)`` is called on the client as each case finishes.
    """
    from tqdm import tqdm

    from . import workers as W
    names = [c.name for c in cases]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"case names must be unique, repeated: {', '.join(dup)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    outcomes = {c.name: CaseOutcome(c) for c in cases}
    warm_ups: dict[str, str] = {}
    engine = W.open_engine(workers=workers, executor=executor, scheduler=scheduler, client=client,
                           fmus=fmus, n_tasks=len(cases))
    queue = list(cases)
    running: dict[cf.Future, object] = {}
    bar = tqdm(total=len(cases), desc=f"cases ({engine.description})", unit="case",
               file=sys.stderr, disable=not progress)
    try:
        while queue or running:
            while queue and len(running) < engine.capacity:
                case = queue.pop(0)
                running[engine.submit(run_task, runner, case, engine.fmu_ref)] = case
            done, _ = cf.wait(running, timeout=1.0, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                case = running.pop(fut)
                o = outcomes[case.name]
                result = _result_of(fut, case.name)
                o.workers.append(result.worker)
                o.seconds += result.seconds
                if result.warm_up:
                    warm_ups.setdefault(result.worker, result.warm_up)
                if result.ok:
                    o.folder = _write_files(out / case.name, result.files) if result.files else None
                    o.summary, o.status = result.summary, "ok"
                else:
                    o.errors.append(result.error)
                    if len(o.errors) <= retries:
                        queue.insert(0, case)      # again, before the cases not yet started
                        continue
                    o.status = "failed"
                bar.update()
                bar.set_postfix(failed=sum(x.status == "failed" for x in outcomes.values()),
                                refresh=False)
                if on_done is not None:
                    on_done(o)
    except KeyboardInterrupt:
        engine.abort()
        raise
    finally:
        bar.close()
        engine.close()
        if summary:
            write_campaign_summary(out, list(outcomes.values()), engine.description, warm_ups)
    return outcomes


def _result_of(fut: cf.Future, name: str) -> TaskResult:
    """The task's result, or its failure outside the runner (a worker that died, a
    result that could not be sent) as a failed result."""
    try:
        return fut.result()
    except BaseException as exc:            # asyncio.CancelledError (Dask) is a BaseException
        if isinstance(exc, KeyboardInterrupt):
            raise
        return TaskResult(name, "unknown", 0.0, error=f"{type(exc).__name__}: {exc}")


def _write_files(folder: Path, files: Mapping[str, bytes]) -> Path:
    """Write a case's files (relative path -> bytes) into ``folder``, each atomically."""
    from leafspring_fmu.export import atomic_open
    for rel, data in files.items():
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_open(path, "wb") as f:
            f.write(data)
    return folder


def write_campaign_summary(out: Path, outcomes: Sequence[CaseOutcome], engine: str = "",
                           warm_ups: Optional[Mapping[str, str]] = None) -> None:
    """``campaign_summary.json`` (per case: parameters, status, the worker that ran it,
    every attempt's worker and error, seconds, and the channel summary; the engine and
    each worker's warm-up report) and ``.csv`` (one row per case: its parameters, status,
    worker, hot-spot damage and equivalent amplitude per axle)."""
    from leafspring_fmu import export as E
    rows, docs = [], []
    for o in outcomes:
        case = o.case
        doc = {"case": asdict(case), "status": o.status, "worker": o.worker,
               "attempts": [{"worker": w, "error": e} for w, e in
                            zip(o.workers, o.errors + [None] * (len(o.workers) - len(o.errors)))],
               "seconds": o.seconds}
        if o.status == "ok":
            if o.folder is not None:
                doc["folder"] = str(o.folder)
            if "channels" in o.summary:
                doc["channels"] = o.summary["channels"]
            else:
                doc["result"] = o.summary
        elif o.errors:
            doc["error"] = o.errors[-1]
        docs.append(doc)
        row = {k: getattr(case, k) for k in ("name", "road_class", "speed_kmh", "duration_s",
                                             "seed", "payload_kg") if hasattr(case, k)}
        row["status"] = o.status
        row["worker"] = o.worker or ""
        for ch, s in doc.get("channels", {}).items():
            if ch.endswith("hot_spot_stress"):
                row[f"{ch}_damage"] = s["damage"]
                row[f"{ch}_equivalent_amplitude_MPa"] = s["equivalent_amplitude_MPa"]
        rows.append(row)
    keys = list(dict.fromkeys(k for row in rows for k in row))
    E.write_table(out / "campaign_summary.csv",
                  {k: [row.get(k, float("nan")) for row in rows] for k in keys})
    E.write_json(out / "campaign_summary.json",
                 {"engine": engine, "workers": dict(warm_ups or {}), "cases": docs})


def cases_from_items(items, common: Mapping, source: str = "cases") -> list[Case]:
    """Cases from a list of objects with :class:`Case` fields (``common`` fills the rest);
    unknown keys are an error naming the case and the allowed keys."""
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ValueError(f"{source}: expected a JSON list of objects")
    allowed = {f.name for f in fields(Case)}
    cases = []
    for k, item in enumerate(items):
        unknown = sorted(set(item) - allowed)
        if unknown:
            raise ValueError(f"{source}: case {k}: unknown keys {', '.join(unknown)} "
                             f"(allowed: {', '.join(sorted(allowed))})")
        cases.append(Case(**{**common, **item}))
    return cases
