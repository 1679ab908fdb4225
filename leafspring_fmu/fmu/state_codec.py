"""The serialized FMU state: :class:`FmuState` ⇄ bytes, data only.

fmi2DeSerializeFMUstate hands the FMU bytes that a tool read from somewhere (a restart
file, a CI artifact, a colleague's state), so reading them interprets nothing: a fixed
little-endian header, a table of named arrays, their raw values and a CRC-32. Every
length, code and size is checked before a value is read; bytes that do not fit raise
:class:`StateError` naming each problem. Layout (offsets and sizes in bytes)::

    0    magic            8    MAGIC
    8    format version   4    uint32, FORMAT_VERSION
    12   total length     8    uint64, the whole blob (trailer included)
    20   package version  32   ASCII, NUL-padded: leafspring_fmu that wrote the state
    52   design digest    32   SHA-256 of the FMU's design file, fidelity [and reduced body]
    84   array count      4    uint32, at most MAX_ARRAYS
    88   array table      76 per array: name (64, ASCII, NUL-padded), dtype code (1:
                               DTYPE_CODES), ndim (1: 0, 1 or 2), 2 unused, shape (2 × uint32;
                               0 past ndim)
    ..   array values     the arrays in table order, C order, little-endian; bool 1 byte 0|1
    -4   CRC-32           4    uint32 (zlib.crc32) of every byte before it

Whether the arrays are a state *of this FMU* (names, shapes, values) is for the slave and
the model to check (``slave.py``, ``LeafSpring.set_state_arrays``).
"""
from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from .. import __version__

MAGIC = b"LSFMUSTA"
FORMAT_VERSION = 3      # 1, 2: pickles (never read); 3: this layout
MAX_ARRAYS = 1024
MAX_STATE_BYTES = 64 * 2**20    # a beam state of the built-in designs is ~0.2 MB
MAX_DIMENSION = 2**24           # values along one axis
_HEADER = struct.Struct("<8sIQ32s32sI")
_ENTRY = struct.Struct("<64sBBxxII")
_CRC = struct.Struct("<I")
DTYPE_CODES = {1: np.dtype("<f8"), 2: np.dtype("<i8"), 3: np.dtype("<i4"), 4: np.dtype("bool")}
_CODE_OF_DTYPE = {dtype: code for code, dtype in DTYPE_CODES.items()}
_NAME_CHARACTERS = frozenset(b"abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.[]")


class StateError(ValueError):
    """Bytes or an FMU state that this FMU does not take; ``problems`` says why."""

    def __init__(self, problems):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("; ".join(self.problems))


@dataclass
class FmuState:
    """An FMU state: the digest of the design it belongs to and named plain arrays
    (float64, int64, int32 or bool; 0 to 2 dimensions), as the slave lays them out."""
    design_digest: str              # SHA-256, 64 hex digits
    arrays: dict                    # name → np.ndarray
    package_version: str = __version__


@dataclass(frozen=True)
class UnreadableState:
    """What deserializing bytes that are no FMU state of this format gives the host:
    setFMUstate refuses it, logging ``reason``."""
    reason: str


def encode(state: FmuState) -> bytes:
    """The bytes of ``state`` (layout in the module docstring). ValueError if an array
    has a dtype, rank or name the format has no place for."""
    table, values = [], []
    for name, array in state.arrays.items():
        array = np.asarray(array)
        code = _CODE_OF_DTYPE.get(array.dtype.newbyteorder("<"))
        raw_name = name.encode("ascii")
        if code is None or array.ndim > 2 or not _valid_name(raw_name):
            raise ValueError(f"array {name!r} ({array.dtype}, shape {array.shape}): the state format "
                             "holds float64, int64, int32 or bool arrays of 0 to 2 dimensions named "
                             "with letters, digits and _.[]")
        shape = array.shape + (0,) * (2 - array.ndim)
        table.append(_ENTRY.pack(raw_name, code, array.ndim, *shape))
        values.append(np.ascontiguousarray(array, dtype=DTYPE_CODES[code]).tobytes())
    body = b"".join(table + values)
    total = _HEADER.size + len(body) + _CRC.size
    header = _HEADER.pack(MAGIC, FORMAT_VERSION, total, state.package_version.encode("ascii"),
                          bytes.fromhex(state.design_digest), len(table))
    blob = header + body
    return blob + _CRC.pack(zlib.crc32(blob))


def decode(data: bytes) -> FmuState:
    """The FMU state of ``data``; StateError if ``data`` is not one of this format (bad
    magic, another format version, truncated or extended, corrupted, a malformed table
    or values). The arrays are new, writable and in native byte order."""
    size = len(data)
    if size > MAX_STATE_BYTES:
        raise StateError(f"{size} bytes: more than any state of this format ({MAX_STATE_BYTES} at most)")
    if size < _HEADER.size + _CRC.size or data[:len(MAGIC)] != MAGIC:
        prefix = bytes(data[:len(MAGIC)])
        kind = " (a Python pickle: never loaded)" if prefix[:1] == b"\x80" else ""
        if prefix == MAGIC:
            raise StateError(f"truncated: {size} bytes, a state has at least {_HEADER.size + _CRC.size}")
        raise StateError(f"not a leafspring FMU state (bad magic {prefix.hex(' ') or 'none'}, "
                         f"expected {MAGIC.hex(' ')}){kind}")
    _, version, total, raw_version, digest, count = _HEADER.unpack_from(data, 0)
    package_version = _ascii(raw_version)
    if version != FORMAT_VERSION:
        raise StateError(f"state format version {version} (leafspring_fmu {package_version}), "
                         f"this FMU reads version {FORMAT_VERSION}")
    if total != size:
        raise StateError(f"the header says {total} bytes, got {size} (truncated or extended)")
    stored, = _CRC.unpack_from(data, size - _CRC.size)
    computed = zlib.crc32(memoryview(data)[:size - _CRC.size])
    if stored != computed:
        raise StateError(f"corrupted: CRC-32 {computed:#010x} of the content, {stored:#010x} stored")
    end = size - _CRC.size
    if count > MAX_ARRAYS or _HEADER.size + count * _ENTRY.size > end:
        raise StateError(f"array table of {count} entries does not fit: {end - _HEADER.size} bytes "
                         f"after the header, {_ENTRY.size} per entry, at most {MAX_ARRAYS} entries")
    entries, names, problems = [], set(), []
    offset = _HEADER.size + count * _ENTRY.size
    for k in range(count):
        raw_name, code, ndim, *shape = _ENTRY.unpack_from(data, _HEADER.size + k * _ENTRY.size)
        name = _ascii(raw_name)
        dtype = DTYPE_CODES.get(code)
        if not _valid_name(raw_name.rstrip(b"\0")):
            problems.append(f"array {k}: name {name!r} is not 1 to 64 letters, digits and _.[]")
        elif name in names:
            problems.append(f"array {name!r} twice")
        if dtype is None:
            problems.append(f"array {name!r}: dtype code {code}, allowed {sorted(DTYPE_CODES)}")
        if ndim > 2 or any(shape[ndim:]) or max(shape) > MAX_DIMENSION:
            problems.append(f"array {name!r}: ndim {ndim}, shape {tuple(shape)}: allowed ndim 0 to 2, "
                            f"unused dimensions 0, at most {MAX_DIMENSION} values per axis")
        if problems:
            raise StateError(problems)
        shape = tuple(shape[:ndim])
        count_values = math.prod(shape)
        nbytes = count_values * dtype.itemsize
        if offset + nbytes > end:
            raise StateError(f"array {name!r} of shape {shape} ({nbytes} bytes) runs past the end of "
                             f"the values ({end - offset} bytes left)")
        entries.append((name, dtype, shape, offset, count_values))
        names.add(name)
        offset += nbytes
    if offset != end:
        raise StateError(f"{end - offset} bytes after the last array's values")
    arrays = {}
    for name, dtype, shape, start, n in entries:
        if dtype.kind == "b":
            raw = np.frombuffer(data, dtype=np.uint8, count=n, offset=start)
            if raw.size and raw.max() > 1:
                problems.append(f"array {name!r}: boolean byte {int(raw.max())}, allowed 0 or 1")
            values = raw.astype(bool)
        else:
            values = np.frombuffer(data, dtype=dtype, count=n, offset=start).astype(dtype.newbyteorder("="))
        arrays[name] = values.reshape(shape)
    if problems:
        raise StateError(problems)
    return FmuState(digest.hex(), arrays, package_version)


def _valid_name(raw: bytes) -> bool:
    return 0 < len(raw) <= 64 and set(raw) <= _NAME_CHARACTERS


def _ascii(raw: bytes) -> str:
    """A NUL-padded ASCII field as text (anything else escaped)."""
    return raw.rstrip(b"\0").decode("ascii", "backslashreplace")
