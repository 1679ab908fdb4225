"""``python -m vehicle_demo durability``: half-truck runs -> load histories, rainflow,
damage, RPC III export, for one case or a campaign of cases.

One case (one road class, speed, seed) writes its files straight into ``--out``; a list
of cases (several values of ``--road-class`` / ``--speed-kmh`` / ``--seed``, or
``--cases FILE.json``) writes one folder per case plus ``campaign_summary.csv/.json``,
running the cases in a process pool on the local cores. :func:`run_case` is a pure
function of a :class:`Case` and an output root (picklable in, folder out), so any
``concurrent.futures``-style executor (e.g. a distributed cluster's) can run it:
``run_campaign(cases, out, executor=...)``.

Exit codes: 0 done, 1 a case failed, 2 bad input.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

MPA = 1e6
N_BINS = 32              # rainflow matrix bins per axis
N_LEVELS = 64            # level-crossing levels


@dataclass(frozen=True)
class Case:
    """One durability run and how to evaluate it (everything a remote worker needs)."""
    road_class: str = "C"
    speed_kmh: float = 60.0
    duration_s: float = 60.0
    seed: int = 1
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
        if self.mean_correction not in MEAN_CORRECTIONS:
            problems.append(f"mean_correction = {self.mean_correction!r}: allowed "
                            f"{', '.join(MEAN_CORRECTIONS)}")
        if self.rpc_data_type not in RPC_DATA_TYPES:
            problems.append(f"rpc_data_type = {self.rpc_data_type!r}: allowed {', '.join(RPC_DATA_TYPES)}")
        if problems:
            raise ValueError("invalid durability case: " + "; ".join(problems))
        if not self.name:
            object.__setattr__(self, "name", f"class{self.road_class}_{self.speed_kmh:g}kmh_"
                                             f"{self.duration_s:g}s_seed{self.seed}")

    @property
    def speed(self) -> float:
        """Vehicle speed (m/s)."""
        return self.speed_kmh / 3.6


@dataclass(frozen=True)
class AxleRun:
    """Outputs of one axle's spring FMU: ``outputs`` (structured array or mapping of
    (n,) arrays, FMU names), the spring design (for its S-N curve), and the axle's
    distance behind the front axle (m)."""
    name: str
    outputs: object
    design: str
    offset: float


# --------------------------------------------------------------------------- one case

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
    """Half-truck run of ``case`` (``cosim.run_half_truck``) on ``road`` (default: the
    case's seeded ISO 8608 road). Returns (time (n,), [AxleRun], road, x_start_m)."""
    from vehicle_demo import cosim
    if road is None:
        road = cosim.standard_road(case.road_class, case.speed, case.duration_s, case.seed)
    result = cosim.run_half_truck(road, case.speed, case.duration_s, front_design=case.front_design,
                                  rear_design=case.rear_design, dt=case.step_s,
                                  fmu_dir=case.fmu_dir or None, progress=progress)
    model = result.model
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


def run_campaign(cases: Sequence[Case], out: str | Path, workers: Optional[int] = None,
                 executor: Optional[Executor] = None,
                 runner: Callable[[Case, Path], Path] = run_case) -> dict:
    """Run ``cases`` (names unique) with ``runner(case, out)`` in ``executor`` (default:
    a process pool of ``workers`` local processes) and write the combined summary.
    Returns {case name: folder or the error message}."""
    from tqdm import tqdm
    names = [c.name for c in cases]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"case names must be unique, repeated: {', '.join(dup)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    own = executor is None
    if own:
        import multiprocessing
        executor = ProcessPoolExecutor(max_workers=min(workers or os.cpu_count() or 1, len(cases)),
                                       mp_context=multiprocessing.get_context("spawn"))
    outcome = {}
    try:
        futures = {executor.submit(runner, case, out): case for case in cases}
        for fut in tqdm(as_completed(futures), total=len(futures), desc="durability cases",
                        unit="case", file=sys.stderr):
            case = futures[fut]
            try:
                outcome[case.name] = Path(fut.result())
            except Exception as exc:              # a failed case must not lose the others
                outcome[case.name] = f"{type(exc).__name__}: {exc}"
    finally:
        if own:
            executor.shutdown()
    write_campaign_summary(out, cases, outcome)
    return outcome


def write_campaign_summary(out: Path, cases: Sequence[Case], outcome: Mapping[str, object]) -> None:
    """``campaign_summary.json`` (every case's summary or error) and ``.csv`` (one row
    per case: its parameters, hot-spot damage and equivalent amplitude per axle)."""
    from leafspring_fmu import export as E
    rows, docs = [], []
    for case in cases:
        result = outcome.get(case.name)
        doc = {"case": asdict(case)}
        if isinstance(result, Path):
            summary = json.loads((result / "summary.json").read_text())
            doc.update(folder=str(result), channels=summary["channels"])
        else:
            doc["error"] = str(result)
        docs.append(doc)
        row = {k: getattr(case, k) for k in ("name", "road_class", "speed_kmh", "duration_s", "seed")}
        row["status"] = "ok" if isinstance(result, Path) else "failed"
        for ch, s in doc.get("channels", {}).items():
            if ch.endswith("hot_spot_stress"):
                row[f"{ch}_damage"] = s["damage"]
                row[f"{ch}_equivalent_amplitude_MPa"] = s["equivalent_amplitude_MPa"]
        rows.append(row)
    keys = list(dict.fromkeys(k for row in rows for k in row))
    E.write_table(out / "campaign_summary.csv",
                  {k: [row.get(k, float("nan")) for row in rows] for k in keys})
    E.write_json(out / "campaign_summary.json", {"cases": docs})


# --------------------------------------------------------------------------- CLI

def configure_parser(parser: argparse.ArgumentParser) -> None:
    d = Case()
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--duration-s", type=float, default=d.duration_s, help="run length (s) (default: %(default)g)")
    parser.add_argument("--road-class", nargs="+", default=[d.road_class],
                        help="ISO 8608 class(es) A-H; several values make a campaign (default: C)")
    parser.add_argument("--speed-kmh", type=float, nargs="+", default=[d.speed_kmh],
                        help="speed(s) in km/h (default: 60)")
    parser.add_argument("--seed", type=int, nargs="+", default=[d.seed], help="road seed(s) (default: 1)")
    parser.add_argument("--cases", type=Path,
                        help="JSON list of cases (objects with Case fields) instead of the grid")
    parser.add_argument("--segment-length-m", type=float, default=d.segment_length_m,
                        help="road segment length for damage per segment (m) (default: %(default)g)")
    parser.add_argument("--mean-correction", choices=("none", "goodman", "gerber"),
                        default=d.mean_correction, help="mean-stress correction (default: %(default)s)")
    parser.add_argument("--reference-cycles", type=float, default=d.reference_cycles,
                        help="cycle count of the damage-equivalent amplitudes (default: %(default)g)")
    parser.add_argument("--rpc-data-type", choices=("SHORT_INTEGER", "FLOATING_POINT"),
                        default=d.rpc_data_type, help="RPC III data type (default: %(default)s)")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="folder of built spring FMUs to reuse (built there if missing; "
                             "default: a temporary folder, or DIR/fmu for a campaign)")
    parser.add_argument("--workers", type=int, default=None,
                        help="parallel processes for a campaign (default: all local cores)")


def cases_from_args(args: argparse.Namespace) -> list[Case]:
    """The cases of a command line: the grid of its values or the ``--cases`` file."""
    common = dict(duration_s=args.duration_s, segment_length_m=args.segment_length_m,
                  fmu_dir=str(args.fmu_dir or ""),
                  mean_correction=args.mean_correction, reference_cycles=args.reference_cycles,
                  rpc_data_type=args.rpc_data_type)
    if args.cases is None:
        return [Case(road_class=r, speed_kmh=v, seed=s, **common)
                for r, v, s in itertools.product(args.road_class, args.speed_kmh, args.seed)]
    items = json.loads(Path(args.cases).read_text())
    if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
        raise ValueError(f"{args.cases}: expected a JSON list of objects")
    allowed = {f.name for f in fields(Case)}
    cases = []
    for k, item in enumerate(items):
        unknown = sorted(set(item) - allowed)
        if unknown:
            raise ValueError(f"{args.cases}: case {k}: unknown keys {', '.join(unknown)} "
                             f"(allowed: {', '.join(sorted(allowed))})")
        cases.append(Case(**{**common, **item}))
    return cases


def execute(args: argparse.Namespace) -> int:
    try:
        cases = cases_from_args(args)
    except (OSError, ValueError, TypeError) as exc:
        print(f"durability: {exc}", file=sys.stderr)
        return 2
    if len(cases) == 1:
        try:
            folder = run_case(cases[0], args.out, single=True)
        except Exception as exc:
            print(f"durability: case {cases[0].name} failed: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
            return 1
        print_summary(json.loads((folder / "summary.json").read_text()), folder)
        return 0
    # build each design's FMU once, before the workers start
    from dataclasses import replace
    from vehicle_demo.cosim import build_fmus
    fmu_dir = Path(args.fmu_dir or Path(args.out) / "fmu")
    try:
        build_fmus([d for c in cases for d in (c.front_design, c.rear_design)], fmu_dir)
    except Exception as exc:
        print(f"durability: building the spring FMUs into {fmu_dir} failed: "
              f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    cases = [replace(c, fmu_dir=str(fmu_dir)) for c in cases]
    outcome = run_campaign(cases, args.out, workers=args.workers)
    failed = {k: v for k, v in outcome.items() if not isinstance(v, Path)}
    for name, folder in outcome.items():
        if isinstance(folder, Path):
            print_summary(json.loads((folder / "summary.json").read_text()), folder)
    for name, err in failed.items():
        print(f"case {name} FAILED: {err}", file=sys.stderr)
    print(f"{len(cases) - len(failed)}/{len(cases)} cases done; summary in "
          f"{Path(args.out) / 'campaign_summary.csv'}")
    return 1 if failed else 0


def print_summary(summary: dict, folder: Path) -> None:
    """A few lines per case: hot-spot damage, equivalent amplitude, largest range."""
    case = summary["case"]
    print(f"{case['name']}: {summary['distance_m']:.0f} m at {case['speed_kmh']:g} km/h, "
          f"ISO 8608 class {case['road_class']} -> {folder}")
    for name, s in summary["channels"].items():
        if "damage" in s and name.endswith("hot_spot_stress"):
            worst = int(np.argmax(s["segment_damage"]))
            print(f"  {name}: damage {s['damage']:.3g} ({case['mean_correction']}), "
                  f"equivalent amplitude {s['equivalent_amplitude_MPa']:.1f} MPa at "
                  f"{case['reference_cycles']:g} cycles, largest range {s['max_range_MPa']:.1f} MPa, "
                  f"worst segment {worst} ({summary['segments']['x_start_m'][worst]:.0f} m)")
