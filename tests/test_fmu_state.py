"""A serialized FMU state is data, never code (issue 19): what fmi2DeSerializeFMUstate
reads is checked field by field, and whatever is not a state of this FMU is refused —
logged as fmi2Error, the instance stepping on from its last good state — without a byte
of it ever being run. Through fmpy and pythonfmu's C++ layer, and (the fuzz, for speed)
through the slave's own callbacks in this process."""
from __future__ import annotations

import hashlib
import json
import pickle
import re
import struct
import subprocess
import sys
import textwrap
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from leafspring_fmu import LeafSpring, __version__, build_fmu
from leafspring_fmu.fmu import state_codec
from leafspring_fmu.fmu.slave import LeafSpringSlave
from leafspring_fmu.fmu.state_codec import FmuState, UnreadableState, decode, encode

from test_fmu import BUNDLE, H, Instance, sine_path

FMI2_ERROR = 3
PROJECT = Path(__file__).parents[1]
HEADER = struct.Struct("<8sIQ32s32sI")    # the codec's header layout (module docstring)
ENTRY = struct.Struct("<64sBBxxII")
T, Z = sine_path(z0=0.03, amplitude=4e-3, n=40)


def reseal(blob: bytes) -> bytes:
    """``blob`` with its total-length field and CRC-32 made to fit again: a mutation that
    gets past the framing checks to the table and values."""
    body = bytearray(blob[:-4])
    struct.pack_into("<Q", body, 12, len(body) + 4)
    return bytes(body) + struct.pack("<I", zlib.crc32(body))


def started(built, name, n_steps=5) -> Instance:
    """An instance initialized at Z[0] and stepped along Z[1..n_steps]."""
    inst = Instance(built, name)
    inst.initialize({"z": Z[0]})
    for k in range(1, n_steps + 1):
        assert inst.step({"z": Z[k]}) == 0, inst.messages
    return inst


def set_bytes(inst: Instance, blob: bytes) -> list[str]:
    """deSerialize ``blob`` (fmi2OK: what it gives is refused when set) and setFMUstate it
    into ``inst``: fmi2Error with the reason logged, or fmi2OK and nothing logged; the
    fmi2Error messages."""
    before = len(inst.messages)
    state = inst.fmu.deSerializeFMUstate(blob)
    try:
        inst.fmu.setFMUstate(state)
        status = 0
    except FMICallException as exc:
        status = exc.status
    inst.fmu.freeFMUstate(state)
    new = inst.messages[before:]
    assert all(s == FMI2_ERROR for s, _ in new), new
    assert status == (FMI2_ERROR if new else 0), (status, new)
    return [m for _, m in new]


@pytest.fixture(scope="module")
def good(fmu):
    """(instance 'a' after 5 steps, its state serialized, instance 'ref' on the same path:
    the reference that no bad state ever reaches)."""
    a, ref = started(fmu, "a"), started(fmu, "ref")
    blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    yield a, blob, ref
    a.free()
    ref.free()


def assert_steps_on_as_reference(a: Instance, ref: Instance):
    """``a``'s outputs equal ``ref``'s, and so after one more step of both (bit-identical)."""
    assert a.get() == ref.get()
    k = int(round(a.t / H)) + 1
    assert a.step({"z": Z[k]}) == 0 and ref.step({"z": Z[k]}) == 0
    assert a.get() == ref.get()


# ---------------------------------------------------------------- what is refused, and how

def test_crafted_pickle_runs_nothing_and_is_refused(good, tmp_path):
    class CreatesAFile:
        def __init__(self, path):
            self.path = str(path)

        def __reduce__(self):
            return open, (self.path, "w")

    target = tmp_path / "owned.txt"
    payload = pickle.dumps(CreatesAFile(target))
    a, _, ref = good
    messages = set_bytes(a, payload)
    assert not target.exists()
    assert len(messages) == 1
    assert "setFMUstate refused, the instance keeps its state" in messages[0]
    assert "not a leafspring FMU state (bad magic 80 0" in messages[0]
    assert "a Python pickle: never loaded" in messages[0]
    assert_steps_on_as_reference(a, ref)
    control = tmp_path / "control.txt"          # the payload is live: unpickled, it does write
    pickle.loads(pickle.dumps(CreatesAFile(control))).close()
    assert control.exists() and len(payload) < 120


def test_truncated_extended_random_and_oversized_bytes_are_refused(good):
    a, blob, ref = good
    rng = np.random.default_rng(19)
    header_and_table = HEADER.size + ENTRY.size * struct.unpack_from("<I", blob, 84)[0]
    other_version = bytearray(blob)
    struct.pack_into("<I", other_version, 8, 2)
    cases = {
        b"": "bad magic none",
        blob[:7]: "bad magic 4c 53 46 4d 55 53 54",
        blob[:60]: "truncated: 60 bytes, a state has at least 92",
        blob[:header_and_table]: f"the header says {len(blob)} bytes, got {header_and_table}",
        blob[:-1]: f"the header says {len(blob)} bytes, got {len(blob) - 1}",
        blob + b"\0" * 8: f"the header says {len(blob)} bytes, got {len(blob) + 8}",
        reseal(blob + b"\0" * 8): "8 bytes after the last array's values",
        reseal(bytes(other_version)): f"state format version 2 (leafspring_fmu {__version__}), "
                                      "this FMU reads version 3",
        rng.bytes(len(blob)): "bad magic",
        rng.bytes(100): "bad magic",
        blob[:8] + rng.bytes(len(blob) - 8): "state format version",
        blob[:-4] + b"\0\0\0\0": "corrupted: CRC-32",
        blob + bytes(state_codec.MAX_STATE_BYTES): f"{len(blob) + state_codec.MAX_STATE_BYTES} bytes: "
                                                   "more than any state of this format",
    }
    for data, words in cases.items():
        messages = set_bytes(a, data)
        assert len(messages) == 1 and words in messages[0], (len(data), words, messages)
    assert_steps_on_as_reference(a, ref)


def test_state_of_another_design_is_refused_by_its_digest(good, tmp_path):
    path = build_fmu("taper-rear", tmp_path / "taper-rear.fmu")
    rear = (path, read_model_description(str(path)), extract(str(path), unzipdir=str(tmp_path / "x")))
    other = started(rear, "rear", n_steps=2)
    foreign = other.fmu.serializeFMUstate(other.fmu.getFMUstate())
    other.free()
    digest = hashlib.sha256(Path(rear[2], "resources", "design.toml").read_bytes() + b"beam").hexdigest()
    assert decode(foreign).design_digest == digest         # a well-formed state, of taper-rear
    a, blob, ref = good
    mine = decode(blob).design_digest
    messages = set_bytes(a, foreign)
    assert messages == [f"setFMUstate refused, the instance keeps its state: not a state of this FMU: "
                        f"state of design digest {digest[:16]}, this FMU is {mine[:16]} (another "
                        f"design, fidelity or reduced body; written by leafspring_fmu {__version__})"]
    assert_steps_on_as_reference(a, ref)


def _drop(arrays, name):
    return {k: v for k, v in arrays.items() if k != name}


LAYOUT_CASES = {   # change to a well-formed state's arrays → what the refusal says
    "u short": (lambda s: {**s, "model.u": s["model.u"][:212]},
                "model state: array 'u' has 212 values, expected 337"),
    "u non-finite": (lambda s: {**s, "model.u": np.where(np.arange(337) == 7, np.inf, s["model.u"])},
                     "model state: array 'u': value inf at flat index 7, must be finite"),
    "lu shape": (lambda s: {**s, "model.jacobian.lu": s["model.jacobian.lu"][:, :47]},
                 "array 'jacobian.lu' has shape (317, 47), expected (317, 73)"),
    "contact segment": (lambda s: {**s, "model.contact_elem": s["model.contact_elem"] + 40},
                        "array 'contact_elem'[0] = 52: allowed range [12, 12]"),
    "pivot": (lambda s: {**s, "model.has_jacobian": np.array(True),
                         "model.jacobian.piv": np.full(317, 10**6, dtype=np.int32)},
              "array 'jacobian.piv'[0] = 1000000: allowed range [1, 25]"),
    "missing": (lambda s: _drop(s, "model.dudz"), "model state: array 'dudz' missing"),
    "extra": (lambda s: {**s, "model.extra": np.zeros(3)}, "array 'extra': not part of a state of this spring"),
    "value dtype": (lambda s: {**s, "value.z": np.array(3, dtype=np.int64)},
                    "array 'value.z' is int64 of shape (), expected one float64"),
    "flag shape": (lambda s: {**s, "fmu.stale": np.zeros(2, dtype=bool)},
                   "array 'fmu.stale' is bool of shape (2,), expected one bool"),
    "model without flag": (lambda s: {**s, "fmu.has_model": np.array(False)},
                           "array 'model.u': not part of a state of this FMU"),
}


@pytest.mark.parametrize("case", LAYOUT_CASES)
def test_well_formed_bytes_of_a_wrong_state_are_refused_saying_what_is_wrong(good, case):
    change, words = LAYOUT_CASES[case]
    a, blob, ref = good
    state = decode(blob)
    messages = set_bytes(a, encode(FmuState(state.design_digest, change(state.arrays))))
    assert len(messages) == 1 and words in messages[0], messages
    assert_steps_on_as_reference(a, ref)


# ---------------------------------------------------------------- what is taken

def test_state_restores_bit_identically_in_another_process(fmu, tmp_path):
    a = started(fmu, "a")
    blob = tmp_path / "state.bin"
    blob.write_bytes(a.fmu.serializeFMUstate(a.fmu.getFMUstate()))
    expected = []
    for k in range(6, 13):
        assert a.step({"z": Z[k]}) == 0
        expected.append(a.get(["Fz", "stress.max", "rear_eye.Fx", "energy.dissipated"]))
    a.free()
    # the FMU's kernels come from the kernel cache its build filled
    script = textwrap.dedent(f"""
        import json, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_fmu import Instance
        from fmpy import read_model_description
        inst = Instance(({str(fmu[0])!r}, read_model_description({str(fmu[0])!r}), {str(fmu[2])!r}), "b")
        inst.initialize({{"z": 0.0}})
        state = inst.fmu.deSerializeFMUstate(open({str(blob)!r}, "rb").read())
        inst.fmu.setFMUstate(state)
        for z in {Z[6:13].tolist()!r}:
            assert inst.step({{"z": z}}, {H!r}) == 0, inst.messages
            print(json.dumps(inst.get(["Fz", "stress.max", "rear_eye.Fx", "energy.dissipated"])))
        print("problems", [m for m in inst.messages if m[0] != 0], flush=True)   # 0: fmi2OK
    """)
    assert Path(fmu[2], "resources", BUNDLE, "fmu", "state_codec.py").is_file()   # bundled
    run = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.strip().splitlines()
    assert lines[-1] == "problems []"
    assert [json.loads(line) for line in lines[:-1]] == expected     # JSON floats are exact
    assert expected[-1][0] > 1e4                                # loaded: kN of seat force


def test_in_memory_state_of_an_uninitialized_instance_round_trips(fmu, good):
    fresh = Instance(fmu, "fresh")                    # no model yet: flags and values only
    fresh.set({"z": 0.025, "friction.interleaf.static": 0.3})
    blob = fresh.fmu.serializeFMUstate(fresh.fmu.getFMUstate())
    fresh.free()
    state = decode(blob)
    assert not state.arrays["fmu.has_model"] and not any(n.startswith("model.") for n in state.arrays)
    assert state.arrays["value.z"] == 0.025 and state.arrays["value.friction.interleaf.static"] == 0.3
    b = started(fmu, "b")
    assert set_bytes(b, blob) == []
    c = Instance(fmu, "c")
    c.initialize({"z": 0.025, "friction.interleaf.static": 0.3})
    assert b.step({}) == 0 and c.step({}) == 0        # b initializes first, to the state's z
    assert b.get() == c.get() and b.get(["Fz"])[0] > 1e4
    b.free()
    c.free()


def test_model_state_arrays_round_trip_with_either_factor_storage():
    """Beam Jacobian factors without pivoting ((n, kl+ku+1), piv 0: what the steps keep
    here) and LAPACK's pivoted ones ((n, 2kl+ku+1), 1-based pivots: here of the static
    tangent, the Jacobian of quasi-static steps) both step on bit-identically after
    ``state_arrays`` → ``set_state_arrays``, as after ``get_state`` → ``set_state``."""
    from leafspring_fmu.solver import pivoted_factor
    spring = LeafSpring("taper-4leaf")
    spring.quasi_static([0.0, 0.03])
    for k in range(1, 4):
        spring.step(H, Z[k], quasi_static=True)
    lu, piv = spring.state.jacobian
    assert spring.state.jacobian_key == (True, 0.0)
    n, kl, ku = spring.dofs.n_unknown, spring.structure.asm.kl, spring.structure.asm.ku
    assert lu.shape == (n, kl + ku + 1) and not piv.any()
    band = spring.structure.evaluate(spring.state.u, spring.state.v, spring.state, H)["band"].T
    lapack_lu, lapack_piv, ok = pivoted_factor(np.ascontiguousarray(band), 1.0, np.zeros(n), kl, ku)
    assert ok and lapack_lu.shape == (n, 2 * kl + ku + 1) and lapack_piv.min() >= 1
    steps = {}
    for storage, jacobian in (("profile", (lu, piv)), ("lapack", (lapack_lu, lapack_piv))):
        spring.state.jacobian = jacobian
        saved, arrays = spring.get_state(), spring.state_arrays()
        runs = []
        for restore in (lambda: spring.set_state(saved), lambda: spring.set_state_arrays(arrays)):
            restore()
            assert [a.shape for a in spring.state.jacobian] == [a.shape for a in jacobian]
            runs.append([spring.step(H, z, quasi_static=True)["Fz"] for z in Z[4:9]])
        assert runs[0] == runs[1]                         # bit-identical after the round trip
        steps[storage] = runs[0]
    # the kept factors were used: another Newton path, which with sticking contacts may end
    # on another equilibrium of the same friction history (within the hysteresis band)
    assert steps["lapack"] != steps["profile"]
    np.testing.assert_allclose(steps["lapack"], steps["profile"], rtol=0.15)


# ---------------------------------------------------------------- fuzz

def mutations(blob: bytes, n: int, rng) -> list[tuple[str, bytes]]:
    """``n`` mutated copies of ``blob`` by kind: raw bit flips and truncations (refused by
    the framing), and resealed (``reseal``) ones that reach the table and the values."""
    n_arrays = struct.unpack_from("<I", blob, 84)[0]
    table_end = HEADER.size + n_arrays * ENTRY.size

    def flip(data, lo, hi, bits):
        data = bytearray(data)
        for _ in range(bits):
            i = int(rng.integers(lo, hi))
            data[i] ^= 1 << int(rng.integers(8))
        return bytes(data)

    def entry_field(data):
        data = bytearray(data)
        k = int(rng.integers(n_arrays))
        at = HEADER.size + k * ENTRY.size
        field = int(rng.integers(4))                 # dtype code, ndim, dim 0, dim 1
        offset, fmt = [(64, "<B"), (65, "<B"), (68, "<I"), (72, "<I")][field]
        old = struct.unpack_from(fmt, data, at + offset)[0]
        new = old
        while new == old:
            new = int(rng.choice([0, 1, 2, 3, 4, 5, 255, 2**24, 2**31, 2**32 - 1])) if fmt == "<I" \
                else int(rng.integers(256))
        struct.pack_into(fmt, data, at + offset, new)
        return reseal(bytes(data))

    kinds = {
        "bit flips": lambda: flip(blob, 0, len(blob), int(rng.integers(1, 3))),
        "truncation": lambda: blob[:int(rng.integers(len(blob)))],
        "length field": lambda: blob[:12] + struct.pack("<Q", int(rng.integers(2**63))) + blob[20:],
        "array count": lambda: reseal(blob[:84] + struct.pack("<I", int(rng.choice(
            [0, n_arrays - 1, n_arrays + 1, 2**32 - 1]))) + blob[88:]),
        "table entry": lambda: entry_field(blob),
        "resealed truncation": lambda: reseal(blob[:int(rng.integers(HEADER.size, len(blob) - 4))] + b"\0" * 4),
        "resealed header/table flips": lambda: reseal(flip(blob, 0, table_end, int(rng.integers(1, 4)))),
        "resealed value flips": lambda: reseal(flip(blob, table_end, len(blob) - 4, int(rng.integers(1, 4)))),
        "random bytes": lambda: rng.bytes(int(rng.integers(0, 2 * len(blob)))),
    }
    names = list(kinds)
    return [(kind, kinds[kind]()) for kind in (names[i % len(names)] for i in range(n))]


@pytest.fixture(scope="module")
def slave(fmu, good):
    """The FMU's slave class in this process (what pythonfmu calls), initialized and
    stepped as instance 'a'; its good FMU state."""
    s = LeafSpringSlave(instance_name="fuzz", resources=str(Path(fmu[2], "resources")))
    vr = {v.name: k for k, v in s.vars.items()}
    s.set_real([vr["z"]], [Z[0]])
    s.exit_initialization_mode()
    for k in range(1, 6):
        s.set_real([vr["z"]], [Z[k]])
        assert s.do_step(T[k - 1], H)
    return s, vr, s._get_fmu_state()


def test_fuzzed_states_are_refused_cleanly_or_taken_as_states(slave, good, monkeypatch):
    s, vr, good_state = slave
    _, blob, _ = good
    assert encode(good_state) == blob                  # the slave's state is instance a's
    unsafe = []
    for module, name in ((pickle, "loads"), (pickle, "load"), (pickle, "Unpickler"), (np, "load")):
        monkeypatch.setattr(module, name, lambda *args, _name=name, **kw: unsafe.append(_name))
    rng = np.random.default_rng(1919)
    outcomes, slowest, taken = {}, 0.0, []
    t0 = time.perf_counter()
    for kind, data in mutations(blob, 3600, rng):
        del s.log_queue[:]
        start = time.perf_counter()
        state = LeafSpringSlave._fmu_state_from_bytes(data)
        s._set_fmu_state(state)
        slowest = max(slowest, time.perf_counter() - start)
        log = [m.msg for m in s.log_queue]
        assert isinstance(state, (FmuState, UnreadableState))
        assert len(log) <= 1 and all("setFMUstate refused, the instance keeps its state: " in m
                                     for m in log), (kind, log)
        outcome = "refused" if log else "taken"
        outcomes.setdefault(kind, {}).setdefault(outcome, 0)
        outcomes[kind][outcome] += 1
        if outcome == "taken":
            taken.append(state)
            s._set_fmu_state(good_state)
    fuzz_seconds = time.perf_counter() - t0
    monkeypatch.undo()
    assert unsafe == []
    for kind in ("bit flips", "truncation", "length field", "array count", "table entry",
                 "resealed truncation", "random bytes"):
        assert outcomes[kind] == {"refused": 400}, (kind, outcomes[kind])   # never a state
    assert outcomes["resealed value flips"]["taken"] > 50        # most value flips: numbers
    assert outcomes["resealed value flips"].get("refused", 0) > 0   # some: NaN, bools, indices
    print(f"fuzz: {sum(sum(o.values()) for o in outcomes.values())} mutations in {fuzz_seconds:.1f} s "
          f"(slowest {1e3 * slowest:.1f} ms): {outcomes}")
    assert slowest < 1.0 and fuzz_seconds < 300, (slowest, fuzz_seconds)
    # states that were taken step (or discard the step) like any state: no crash, no hang
    for state in taken[:100]:
        del s.log_queue[:]
        s._set_fmu_state(state)
        s.set_real([vr["z"]], [Z[6]])
        start = time.perf_counter()
        s.do_step(T[5], H)
        assert time.perf_counter() - start < 5.0
        assert not [m.msg for m in s.log_queue if "failed and was ignored" in m.msg]
    s._set_fmu_state(good_state)


def test_fuzzed_bytes_through_the_fmu_are_refused_and_the_instance_steps_on(good):
    a, blob, ref = good
    rng = np.random.default_rng(2019)
    refused_kinds = ("bit flips", "truncation", "length field", "array count", "table entry",
                     "resealed truncation", "random bytes")
    cases = [(k, d) for k, d in mutations(blob, 400, rng) if k in refused_kinds][:300]
    before = a.get()
    for kind, data in cases:
        messages = set_bytes(a, data)
        assert len(messages) == 1 and messages[0].startswith("setFMUstate refused"), (kind, messages)
    assert len(cases) == 300
    assert a.get() == before
    assert_steps_on_as_reference(a, ref)


# ---------------------------------------------------------------- the rule everywhere

FORBIDDEN_READERS = {
    "an unpickler": re.compile(r"^\s*(import|from)\s+(pickle|cPickle|dill|joblib|shelve|marshal)\b"
                               r"|\b(pickle|dill|joblib|marshal)\.loads?\(", re.M),
    "eval/exec": re.compile(r"(?<![\w.])(eval|exec)\("),
    "np.load without allow_pickle=False": re.compile(r"\bnp\.load\((?![^)]*allow_pickle=False)"),
    "yaml.load": re.compile(r"\byaml\.(unsafe_)?load\("),
}


def test_the_project_reads_no_file_with_a_reader_that_can_run_code():
    hits = []
    for folder in ("leafspring_fmu", "vehicle_demo"):
        for path in sorted((PROJECT / folder).rglob("*.py")):
            text = path.read_text()
            hits += [f"{path.relative_to(PROJECT)}: {what}" for what, pattern in FORBIDDEN_READERS.items()
                     if pattern.search(text)]
    assert hits == []
    assert FORBIDDEN_READERS["np.load without allow_pickle=False"].search("np.load(path)")
    assert not FORBIDDEN_READERS["np.load without allow_pickle=False"].search(
        "np.load(path, allow_pickle=False)")
    assert FORBIDDEN_READERS["an unpickler"].search("x = pickle.loads(data)")
