"""A measured rig test: reading and checking the CSV, turning points, closed cycles.

The file has the columns ``deflection_mm`` and ``force_N`` and optionally ``time_s``
(other columns are ignored), one row per sample in test order. Every problem of the
file is collected and reported together, each with its row (1 = first data row), the
file line, the value and what is allowed, before any simulation runs.

Inside, everything is SI: z (m, + = compression), F (N), t (s), arrays of shape (n,).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..limits import seat_travel

MM = 1e-3
REQUIRED = ("deflection_mm", "force_N")
OPTIONAL = ("time_s",)
MIN_ROWS = 10              # fewer cannot carry a loop and the fitted parameters
SHOWN_PER_KIND = 5         # problems of one kind listed before "and N more"
REVERSAL_TOLERANCE = 0.05 * MM    # m: a back-off smaller than this is not a reversal


class RecordError(ValueError):
    """A rig test file that cannot be used; ``problems`` lists every problem found."""

    def __init__(self, source, problems):
        self.problems = list(problems)
        super().__init__(f"rig test {source}:\n  - " + "\n  - ".join(self.problems))


@dataclass(frozen=True)
class RigRecord:
    """A measured rig test (SI), rows in test order."""
    z: np.ndarray                 # (n,) deflection, m
    F: np.ndarray                 # (n,) force, N
    t: Optional[np.ndarray]       # (n,) time, s, or None
    source: str

    @property
    def n(self) -> int:
        return int(self.z.size)

    def rate(self) -> Optional[float]:
        """Median deflection rate |dz/dt| of the moving samples (m/s), None without time."""
        if self.t is None:
            return None
        v = np.abs(np.diff(self.z)) / np.diff(self.t)
        v = v[v > 0.0]
        return float(np.median(v)) if v.size else None


def _limited(kind_problems: list[str]) -> list[str]:
    if len(kind_problems) <= SHOWN_PER_KIND:
        return kind_problems
    return kind_problems[:SHOWN_PER_KIND] + [f"... and {len(kind_problems) - SHOWN_PER_KIND} "
                                            f"more like the above"]


def read_record(path, design=None, min_rows: int = MIN_ROWS) -> RigRecord:
    """Read and check the rig test at ``path``; with ``design``, every deflection must
    lie within its travel [−rebound_limit, jounce_limit]. Raises RecordError."""
    path = Path(path)
    if not path.is_file():
        raise RecordError(path, [f"file not found: {path}"])
    with open(path, newline="", encoding="utf-8-sig") as fh:
        lines = [(i, row) for i, row in enumerate(csv.reader(fh), start=1)
                 if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    if not lines:
        raise RecordError(path, ["no header and no data: expected the columns "
                                 + ", ".join(REQUIRED) + " (optional: " + ", ".join(OPTIONAL) + ")"])
    header_line, header = lines[0]
    names = [h.strip() for h in header]
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise RecordError(path, [f"line {header_line}: missing column(s) {', '.join(map(repr, missing))} "
                                 f"(required: {', '.join(REQUIRED)}; optional: {', '.join(OPTIONAL)}; "
                                 f"found: {', '.join(map(repr, names))})"])
    wanted = [c for c in REQUIRED + OPTIONAL if c in names]
    index = {c: names.index(c) for c in wanted}
    data = {c: [] for c in wanted}
    shape, text, finite = [], [], []
    for row_no, (line, row) in enumerate(lines[1:], start=1):
        where = f"row {row_no} (line {line})"
        if len(row) < len(names):
            shape.append(f"{where}: {len(row)} field(s), the header has {len(names)}")
            for c in wanted:
                data[c].append(math.nan)
            continue
        for c in wanted:
            raw = row[index[c]].strip()
            try:
                value = float(raw)
            except ValueError:
                text.append(f"{where}: {c} = {raw!r}: not a number")
                value = math.nan
            else:
                if not math.isfinite(value):
                    finite.append(f"{where}: {c} = {raw}: must be a finite number")
            data[c].append(value)
    problems = _limited(shape) + _limited(text) + _limited(finite)
    n = len(lines) - 1
    line_of = [line for line, _ in lines[1:]]
    if n < min_rows:
        problems.append(f"{n} data row(s): at least {min_rows} needed")
    z_mm = np.array(data["deflection_mm"], dtype=float)
    F = np.array(data["force_N"], dtype=float)
    t = np.array(data["time_s"], dtype=float) if "time_s" in data else None
    if design is not None:
        lo, hi = (z / MM for z in seat_travel(design))
        bad = np.flatnonzero(np.isfinite(z_mm) & ((z_mm < lo) | (z_mm > hi)))
        problems += _limited([f"row {i + 1} (line {line_of[i]}): deflection_mm = {z_mm[i]:g}: allowed range "
                              f"[{lo:g}, {hi:g}] (the design's rebound and jounce limits)" for i in bad])
    if t is not None and n >= 2:
        bad = np.flatnonzero(np.diff(t) <= 0.0) + 1
        problems += _limited([f"row {i + 1} (line {line_of[i]}): time_s = {t[i]:g} after {t[i - 1]:g} at "
                              f"row {i}: time must increase from row to row" for i in bad])
    finite_z = z_mm[np.isfinite(z_mm)]
    if n >= min_rows and finite_z.size and np.ptp(finite_z) == 0.0:
        problems.append(f"deflection_mm = {finite_z[0]:g} in every row: the test must move the spring")
    if problems:
        raise RecordError(path, problems)
    return RigRecord(z=z_mm * MM, F=F, t=t, source=str(path))


def write_record(path, z, F, t=None) -> Path:
    """Write a rig test file (z m, F N, t s; arrays (n,)) in the format ``read_record`` reads."""
    from ..rig import write_csv
    columns = {"deflection_mm": np.asarray(z) / MM, "force_N": np.asarray(F)}
    if t is not None:
        columns["time_s"] = np.asarray(t)
    write_csv(path, columns)
    return Path(path)


# --------------------------------------------------------------------------- turning points

def turning_points(z, tolerance: float = REVERSAL_TOLERANCE) -> np.ndarray:
    """Rows (indices into z (n,)) where the deflection turns by more than ``tolerance``
    (m): a peak counts once the deflection has come back from it by more than the
    tolerance (jitter smaller than that is not a reversal). The first and last row are
    included; the result is increasing, consecutive entries bound monotone legs."""
    z = np.asarray(z, dtype=float)
    turns = [0]
    direction = 0                    # +1 rising, -1 falling, 0 not yet known
    extreme = 0                      # row of the running extreme of the current leg
    for i in range(1, z.size):
        if direction == 0:
            if abs(z[i] - z[0]) > tolerance:
                direction = 1 if z[i] > z[0] else -1
                extreme = i
            continue
        if (z[i] - z[extreme]) * direction >= 0.0:
            extreme = i
        elif abs(z[i] - z[extreme]) > tolerance:
            turns.append(extreme)
            direction = -direction
            extreme = i
    if turns[-1] != z.size - 1:
        turns.append(z.size - 1)
    return np.array(turns, dtype=int)


@dataclass(frozen=True)
class Cycle:
    """One closed cycle of a record: rows start..stop (inclusive) between three turning
    points; amplitude and mean deflection in m."""
    start: int
    stop: int
    amplitude: float
    mean_deflection: float


def closed_cycles(z, tolerance: float = REVERSAL_TOLERANCE, closure: float = 0.1) -> list[Cycle]:
    """The last closed cycle of each amplitude in the record z (n,) (m): two
    consecutive half cycles of equal range (within ``closure``) that return to within
    ``closure`` × range of where they started. Cycles whose amplitude and mean agree
    within 5 % of the amplitude are one amplitude; the last one of each is kept, in the
    order of their amplitudes."""
    z = np.asarray(z, dtype=float)
    r = turning_points(z, tolerance)
    found: list[Cycle] = []
    for k in range(len(r) - 2):
        a, b, c = r[k], r[k + 1], r[k + 2]
        h1, h2 = abs(z[b] - z[a]), abs(z[c] - z[b])
        if h1 <= 0.0 or abs(h1 - h2) > closure * h1 or abs(z[c] - z[a]) > closure * h1:
            continue
        seg = z[a:c + 1]
        amp, mean = 0.5 * float(np.ptp(seg)), 0.5 * float(seg.max() + seg.min())
        if c - a + 1 < 4:
            continue
        cycle = Cycle(int(a), int(c), amp, mean)
        for j, other in enumerate(found):
            if abs(other.amplitude - amp) <= 0.05 * amp and abs(other.mean_deflection - mean) <= 0.05 * amp:
                found[j] = cycle
                break
        else:
            found.append(cycle)
    return sorted(found, key=lambda cy: cy.amplitude)
