"""Durability files: channels as CSV and MTS RPC III (.rsp), tables, JSON.

Every file is written atomically: into a temporary file beside the target, flushed and
fsync'ed, then renamed over it with ``os.replace``. An interrupted export leaves the old
file (or none), never a half-written one under the final name.

RPC III layout written here (MTS "RPC III file formats"): a header of 512-byte blocks,
each holding four 128-byte records of a NUL-padded key (32 bytes) and value (96 bytes);
the first three records are FORMAT, NUM_HEADER_BLOCKS, NUM_PARAMS; unused records are
zero bytes. Data follow in groups: per group, PTS_PER_GROUP points of channel 1, then of
channel 2, ...; the last group is padded with each channel's last value. SHORT_INTEGER
data are little-endian int16 with value = integer * SCALE.CHAN_n; FLOATING_POINT data
are little-endian IEEE float32 with SCALE 1.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import tempfile
from datetime import datetime
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np

from .durability import Channel

RPC_KEY_BYTES = 32
RPC_VALUE_BYTES = 96
RPC_BLOCK_BYTES = 512
RPC_INT_FULL_SCALE = 32752           # MTS default: 2**15 - 16
RPC_DATA_TYPES = ("SHORT_INTEGER", "FLOATING_POINT")
_MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")

#: Units written to reports: SI unit -> (report unit, factor applied to SI values).
REPORT_UNITS = {"Pa": ("MPa", 1e-6), "m": ("mm", 1e3), "N": ("N", 1.0), "N.m": ("N.m", 1.0)}


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w") -> Iterator[io.IOBase]:
    """Open a temporary file beside ``path`` for writing; on a clean exit it is synced
    and renamed to ``path``, on an exception it is removed and ``path`` is untouched."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"newline": "", "encoding": "utf-8"})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())          # mkstemp makes 0600; use the usual mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def report_unit(unit: str) -> tuple[str, float]:
    """(report unit, factor from SI) of an SI unit, e.g. Pa -> (MPa, 1e-6)."""
    return REPORT_UNITS.get(unit, (unit, 1.0))


def report_values(channel: Channel) -> tuple[str, np.ndarray]:
    """The channel in report units: (unit, values), e.g. Pa -> MPa."""
    unit, factor = report_unit(channel.unit)
    return unit, channel.values * factor


def write_table(path: str | Path, columns: Mapping[str, Sequence]) -> Path:
    """CSV with one column per item; names carry their unit (``range_MPa``). Numbers
    are written with 10 significant digits."""
    names = list(columns)
    data = [np.asarray(columns[n]) for n in names]
    lengths = {n: d.size for n, d in zip(names, data)}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"columns differ in length: {lengths}")
    with atomic_open(path) as f:
        if data and all(d.dtype.kind in "fiub" for d in data):      # fast path: all numeric
            np.savetxt(f, np.column_stack(data).astype(float) if data[0].size else
                       np.empty((0, len(data))), delimiter=",", fmt="%.10g",
                       header=",".join(names), comments="")
        else:
            w = csv.writer(f, lineterminator="\n")
            w.writerow(names)
            for row in zip(*data):
                w.writerow([_cell(v) for v in row])
    return Path(path)


def _cell(v) -> str:
    if isinstance(v, (str, np.str_)):
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v):.10g}"


def write_channels_csv(path: str | Path, channels: Sequence[Channel]) -> Path:
    """Channels as CSV: ``time_s`` and ``<name>_<unit>`` in report units (stress MPa)."""
    _check_same_sampling(channels)
    columns = {"time_s": channels[0].time}
    for ch in channels:
        unit, values = report_values(ch)
        columns[f"{ch.name}_{unit}"] = values
    return write_table(path, columns)


def write_json(path: str | Path, data) -> Path:
    """JSON, indented; numpy scalars and arrays converted; non-finite numbers refused."""
    with atomic_open(path) as f:
        json.dump(data, f, indent=2, allow_nan=False, default=_json_default)
        f.write("\n")
    return Path(path)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


# --------------------------------------------------------------------------- RPC III

def rpc3_bytes(channels: Sequence[Channel], data_type: str = "SHORT_INTEGER",
               pts_per_frame: int = 1024, frames_per_group: int = 1,
               date: datetime | None = None) -> bytes:
    """The complete RPC III time-history file (TIME_TYPE RESPONSE) of ``channels``, in
    report units (stress MPa). Names and units longer than 95 characters are cut."""
    if data_type not in RPC_DATA_TYPES:
        raise ValueError(f"RPC III data type {data_type!r}: allowed {', '.join(RPC_DATA_TYPES)}")
    if pts_per_frame not in (256, 512, 1024, 2048, 4096, 8192):
        raise ValueError(f"pts_per_frame = {pts_per_frame!r}: allowed 256, 512, ..., 8192 (powers of 2)")
    if frames_per_group < 1 or frames_per_group & (frames_per_group - 1):
        raise ValueError(f"frames_per_group = {frames_per_group!r}: must be a power of 2")
    _check_same_sampling(channels)
    n = channels[0].values.size
    pts_per_group = pts_per_frame * frames_per_group
    n_groups = max(1, -(-n // pts_per_group))
    padded = n_groups * pts_per_group
    data = np.empty((len(channels), padded))          # (n_channels, padded)
    date = date or datetime.now()
    params = [("FILE_TYPE", "TIME_HISTORY"), ("TIME_TYPE", "RESPONSE"),
              ("DELTA_T", f"{channels[0].dt:.6E}"), ("CHANNELS", str(len(channels))),
              ("DATE", f"{date.day:02d}-{_MONTHS[date.month - 1]}-{date.year} "
                       f"{date:%H:%M:%S}"),
              ("OPERATION", "leafspring_fmu.export"), ("DATA_TYPE", data_type),
              ("PTS_PER_FRAME", str(pts_per_frame)), ("PTS_PER_GROUP", str(pts_per_group)),
              ("FRAMES", str(n_groups * frames_per_group)), ("HALF_FRAMES", "0"),
              ("REPEATS", "1"), ("BYPASS_FILTER", "0"), ("PARTITIONS", "1"),
              ("PART.CHAN_1", "1"), ("PART.NCHAN_1", str(len(channels)))]
    if data_type == "SHORT_INTEGER":
        params.append(("INT_FULL_SCALE", str(RPC_INT_FULL_SCALE)))
    for k, ch in enumerate(channels, 1):
        unit, values = report_values(ch)
        data[k - 1, :n] = values
        data[k - 1, n:] = values[-1]
        peak = float(np.max(np.abs(values)))
        # Quantise with the scale as written, so a reader's value*scale is exact to 1/2 LSB.
        scale = f"{(peak / RPC_INT_FULL_SCALE if peak > 0 else 1.0):.9E}" \
            if data_type == "SHORT_INTEGER" else "1.0"
        params += [(f"DESC.CHAN_{k}", ch.name), (f"UNITS.CHAN_{k}", unit),
                   (f"SCALE.CHAN_{k}", scale),
                   (f"LOWER_LIMIT.CHAN_{k}", f"{float(values.min()):.6E}"),
                   (f"UPPER_LIMIT.CHAN_{k}", f"{float(values.max()):.6E}"),
                   (f"MAP.CHAN_{k}", str(k))]
        if data_type == "SHORT_INTEGER":
            data[k - 1] = np.round(data[k - 1] / float(scale))
    n_params = len(params) + 3
    n_blocks = -(-n_params // 4)
    params = [("FORMAT", "BINARY_IEEE_LITTLE_END"), ("NUM_HEADER_BLOCKS", str(n_blocks)),
              ("NUM_PARAMS", str(n_params))] + params
    header = b"".join(_record(k, v) for k, v in params)
    header = header.ljust(n_blocks * RPC_BLOCK_BYTES, b"\0")
    dtype = "<i2" if data_type == "SHORT_INTEGER" else "<f4"
    body = data.reshape(len(channels), n_groups, pts_per_group).transpose(1, 0, 2)
    return header + np.ascontiguousarray(body).astype(dtype).tobytes()


def _record(key: str, value: str) -> bytes:
    """One 128-byte header record: key and value ASCII, NUL-terminated and padded."""
    k = key.encode("ascii")
    if len(k) >= RPC_KEY_BYTES:
        raise ValueError(f"RPC III key {key!r} has {len(k)} characters: at most {RPC_KEY_BYTES - 1}")
    v = value.encode("ascii", errors="replace")[:RPC_VALUE_BYTES - 1]
    return k.ljust(RPC_KEY_BYTES, b"\0") + v.ljust(RPC_VALUE_BYTES, b"\0")


def write_rpc3(path: str | Path, channels: Sequence[Channel], **options) -> Path:
    """Write ``channels`` as an RPC III file (atomically); options as ``rpc3_bytes``."""
    content = rpc3_bytes(channels, **options)
    with atomic_open(path, "wb") as f:
        f.write(content)
    return Path(path)


def _check_same_sampling(channels: Sequence[Channel]) -> None:
    if not channels:
        raise ValueError("no channels to write")
    first = channels[0]
    for ch in channels[1:]:
        if ch.values.size != first.values.size or not np.isclose(ch.dt, first.dt, rtol=1e-9):
            raise ValueError(f"channel {ch.name!r} has {ch.values.size} samples at {ch.dt:g} s, "
                             f"{first.name!r} has {first.values.size} at {first.dt:g} s: "
                             "all channels of a file must share one sampling")
