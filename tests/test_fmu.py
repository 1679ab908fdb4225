"""The FMU (issue 3, docs/specification.md §6) against independent references: the Python API it
wraps (LeafSpring.dynamic / quasi_static), fmpy's validator, the design file's numbers,
and an independent C++ co-simulation engine (libcosim)."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free)
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

import leafspring_fmu
from leafspring_fmu import LeafSpring, build_fmu
from leafspring_fmu.cli import main
from leafspring_fmu.design import design_path
from leafspring_fmu.fmu.build import FmuBuildError
from leafspring_fmu.fmu.bundle import bundle_name
from leafspring_fmu.substeps import StepControl

H = 1e-3                  # communication step (s)
FMU_STEP_CONTROL = StepControl.fmu()   # the FMU's default sub-stepping
DISCARD = 2               # fmi2Discard
FMI2_ERROR = 3
OUTPUTS = ["Fz", "Fx", "My", "front_eye.Fx", "front_eye.Fz", "rear_eye.Fx", "rear_eye.Fz",
           "shackle.travel", "stress.max", "stress.max_position", "stress.leaf[1]",
           "stress.leaf[4]", "gauge[1]", "gauge[3]", "energy.dissipated", "stiffness"]
BUNDLE = bundle_name(Path(leafspring_fmu.__file__).parent)   # the FMUs' copy of the package
REF_KEYS = {"front_eye.Fx": "front_eye_Fx", "front_eye.Fz": "front_eye_Fz",
            "rear_eye.Fx": "rear_eye_Fx", "rear_eye.Fz": "rear_eye_Fz",
            "shackle.travel": "shackle_travel", "stress.max": "stress_max",
            "stress.max_position": "stress_max_position", "energy.dissipated": "energy_dissipated"}


def reference(result, name):
    """Column ``name`` (FMU variable name) of a LeafSpring Result."""
    if name.startswith(("stress.leaf[", "gauge[")):
        key, i = name[:-1].split("[")
        return getattr(result, key.replace(".", "_"))[:, int(i) - 1]
    return getattr(result, REF_KEYS.get(name, name))


def assert_close(actual, expected):
    """Relative 1e-6 of the signal's own scale (issue 3)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    np.testing.assert_allclose(actual, expected, rtol=1e-6, atol=1e-6 * np.max(np.abs(expected)))


def thicker_design(tmp_path: Path) -> Path:
    """taper-4leaf with every leaf 2 mm thicker at the centre: a second, stiffer design."""
    text = design_path("taper-4leaf").read_text()
    text = text.replace('name = "taper-4leaf"', 'name = "taper-4leaf-26mm"')
    text = text.replace("thickness_centre_mm = 24.0", "thickness_centre_mm = 26.0")
    path = tmp_path / "taper-4leaf-26mm.toml"
    path.write_text(text)
    return path


class Instance:
    """An fmpy FMU2Slave instance that keeps the FMU's log messages in ``messages``."""

    def __init__(self, built, name):
        path, md, unzipdir = built
        self.messages = []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.messages.append((status, msg.decode())))
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, instanceName=name,
                             modelIdentifier=md.coSimulation.modelIdentifier)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.t = 0.0

    def set(self, values: dict):
        for name, value in values.items():
            if self.types[name] == "Boolean":
                self.fmu.setBoolean([self.vr[name]], [value])
            else:
                self.fmu.setReal([self.vr[name]], [value])

    def initialize(self, values: dict):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(values)
        self.fmu.exitInitializationMode()

    def get(self, names=OUTPUTS):
        return self.fmu.getReal([self.vr[n] for n in names])

    def step(self, values: dict, h=H) -> int:
        """Set ``values``, doStep from the current time; returns the FMI status."""
        self.set(values)
        try:
            self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        except Exception as exc:           # fmpy raises FMICallException for a non-OK status
            return exc.status
        self.t += h
        return 0

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def fmu_module(name: str):
    """Module ``name`` of the FMUs' own copy of the package, as the FMU imported it into
    this interpreter (what a test patches to reach the code the FMU runs)."""
    return sys.modules[f"{BUNDLE}.{name}"]


def sine_path(z0=0.02, amplitude=3e-3, frequency=8.0, n=25):
    t = np.arange(n + 1) * H
    return t, z0 + amplitude * np.sin(2 * np.pi * frequency * t)


def dynamic_reference(design, t, z, **options):
    """``LeafSpring.dynamic`` of z(t) from the quasi-static preload to z[0], stepped as the
    FMU steps it (its default sub-stepping, ``FMU_STEP_CONTROL``)."""
    spring = LeafSpring(design, **{"step_control": FMU_STEP_CONTROL, **options})
    spring.quasi_static([0.0, z[0]])
    return spring.dynamic(t, z)


# ---------------------------------------------------------------- build and compliance

def test_build_is_valid_and_declares_the_contract_variables(fmu):
    path, md, _ = fmu
    assert validate_fmu(str(path)) == []
    cs = md.coSimulation
    assert (cs.canGetAndSetFMUstate, cs.canSerializeFMUstate, cs.needsExecutionTool) == (True, True, True)
    v = {x.name: x for x in md.modelVariables}
    expected = {"z", "vz", "x", "Fz", "Fx", "My", "front_eye.Fx", "front_eye.Fz", "rear_eye.Fx",
                "rear_eye.Fz", "shackle.travel", "stress.max", "stress.max_leaf",
                "stress.max_position", "energy.dissipated", "stiffness",
                "friction.interleaf.static", "friction.interleaf.dynamic",
                "friction.shackle.static", "friction.shackle.dynamic", "contact.stiffness",
                "contact.exponent", "quasi_static", "seat_x_prescribed", "vx", "theta", "vtheta"}
    expected |= {f"stress.leaf[{i}]" for i in range(1, 5)} | {f"gauge[{i}]" for i in range(1, 4)}
    expected |= {"energy.input", "energy.kinetic", "energy.strain", "energy.damping",
                 "energy.numerical", "substeps", "substeps.tolerance",
                 "substeps.max", "substeps.longest_trial"}    # the energy balance and the sub-steps (issue 14)
    assert set(v) == expected
    units = {"z": "m", "vz": "m/s", "x": "m", "Fz": "N", "My": "N.m", "rear_eye.Fz": "N",
             "shackle.travel": "m", "stress.max": "Pa", "stress.leaf[2]": "Pa", "gauge[3]": "Pa",
             "stress.max_position": "m", "energy.dissipated": "J", "stiffness": "N/m",
             "vx": "m/s", "theta": "rad", "vtheta": "rad/s"}
    assert {n: v[n].unit for n in units} == units
    # taper-4leaf.toml: rebound_limit_mm = 60, jounce_limit_mm = 180; 4 leaves
    assert (float(v["z"].min), float(v["z"].max)) == (-0.060, 0.180)
    # no windup_limit_deg in taper-4leaf.toml: the documented default, 6 deg
    assert float(v["theta"].max) == -float(v["theta"].min) == pytest.approx(np.radians(6.0), rel=1e-15)
    # the variables added after the first release come last: the older value references stay
    added = ["vx", "theta", "vtheta", "energy.input", "energy.kinetic", "energy.strain",
             "energy.damping", "energy.numerical", "substeps", "substeps.tolerance", "substeps.max",
             "substeps.longest_trial"]
    assert [x.name for x in md.modelVariables][-len(added):] == added
    assert (int(v["stress.max_leaf"].min), int(v["stress.max_leaf"].max)) == (1, 4)
    # design file: interleaf 0.25 / 0.15, shackle 0.4 / 0.3, contact 1.0e5 N/mm^2 -> 1e11 N/m^2
    starts = {n: float(v[n].start) for n in ("friction.interleaf.static", "friction.interleaf.dynamic",
                                             "friction.shackle.static", "friction.shackle.dynamic",
                                             "contact.stiffness", "contact.exponent")}
    assert starts == {"friction.interleaf.static": 0.25, "friction.interleaf.dynamic": 0.15,
                      "friction.shackle.static": 0.4, "friction.shackle.dynamic": 0.3,
                      "contact.stiffness": 1e11, "contact.exponent": 2.0}
    assert all(x.description for x in md.modelVariables)
    outputs = {x.name for x in md.modelVariables if x.causality == "output"}
    assert {u.variable.name for u in md.initialUnknowns} == outputs
    assert all(u.dependencies == [] for u in md.outputs)       # no direct feedthrough
    assert {d.name for d in md.initialUnknowns[0].dependencies} >= {"z", "theta", "contact.stiffness"}


def test_resources_carry_design_package_and_requirements(fmu):
    path, md, _ = fmu
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        module = z.read("resources/slavemodule.txt").decode().strip()
        assert z.read("resources/design.toml") == design_path("taper-4leaf").read_bytes()
        requirements = z.read("resources/requirements.txt").decode().split()
    assert module == md.coSimulation.modelIdentifier
    assert {f"resources/{module}.py", f"resources/{BUNDLE}/model.py",
            f"resources/{BUNDLE}/fmu/slave.py", "resources/pythonfmu/fmi2slave.py"} <= names
    assert not any(n.startswith("resources/leafspring_fmu/") for n in names)
    # only what the slave imports: no CLI, plots or build (those need fmpy, matplotlib)
    assert not {f"resources/{BUNDLE}/cli.py", f"resources/{BUNDLE}/plots.py",
                f"resources/{BUNDLE}/fmu/build.py"} & names
    assert {r.split(">=")[0] for r in requirements} >= {"numpy", "scipy"}
    assert not {r.split(">=")[0] for r in requirements} & {"fmpy", "matplotlib", "pythonfmu"}


def test_each_build_has_its_own_module_name(fmu, tmp_path):
    other = read_model_description(str(build_fmu("taper-4leaf", tmp_path / "again.fmu")))
    assert other.coSimulation.modelIdentifier != fmu[1].coSimulation.modelIdentifier


def test_cli_builds_and_reports_failures(tmp_path, capsys):
    out = tmp_path / "cli.fmu"
    assert main(["build", str(thicker_design(tmp_path)), "-o", str(out)]) == 0
    assert validate_fmu(str(out)) == []
    assert main(["build", "no-such-design", "-o", str(tmp_path / "x.fmu")]) == 1
    assert "no-such-design" in capsys.readouterr().err
    assert main(["build", "taper-4leaf", "-o", str(tmp_path / "x.txt")]) == 1
    assert "must end in .fmu" in capsys.readouterr().err
    assert main(["build", "taper-4leaf", "-o", str(tmp_path / "x.fmu"), "--resolution", "medium"]) == 1
    assert "resolution = 'medium': applies to fidelity 'modal' only" in capsys.readouterr().err
    assert not (tmp_path / "x.fmu").exists() and not (tmp_path / "x.txt").exists()


# ---------------------------------------------------------------- same numbers as the API

def test_simulate_fmu_with_input_table_reproduces_dynamic(fmu):
    t, z = sine_path()
    vz = np.append(np.diff(z) / H, 0.0)          # the seat ramps to z + vz*h within a step
    ref = dynamic_reference("taper-4leaf", t, np.append(z[0], z[:-1] + vz[:-1] * H))
    signals = np.array(list(zip(t, z, vz)), dtype=[("time", float), ("z", float), ("vz", float)])
    res = simulate_fmu(str(fmu[0]), stop_time=t[-1], output_interval=H, input=signals,
                       output=OUTPUTS + ["stress.max_leaf"])
    assert np.allclose(res["time"], t)
    for name in OUTPUTS:
        assert_close(res[name], reference(ref, name))
    np.testing.assert_array_equal(res["stress.max_leaf"], ref.stress_max_leaf)   # Integer output


def test_fmu2slave_loop_reproduces_dynamic(fmu):
    t, z = sine_path(z0=0.035, amplitude=5e-3, frequency=12.0)
    ref = dynamic_reference("taper-4leaf", t, z)
    inst = Instance(fmu, "loop")
    inst.initialize({"z": z[0]})
    rows = [inst.get()]
    for k in range(1, len(t)):
        assert inst.step({"z": z[k], "vz": 0.0}, t[k] - t[k - 1]) == 0     # vz = 0: the step ends at z
        rows.append(inst.get())
    inst.free()
    rows = np.array(rows)
    for j, name in enumerate(OUTPUTS):
        assert_close(rows[:, j], reference(ref, name))


def test_fmu_at_1ms_with_z_and_vz_from_the_master_is_rig_cosimulated_stress(fmu):
    """A master that gives the seat's deflection and velocity at every communication point
    (its states at that instant) drives the FMU to the numbers of
    ``rig.cosimulated_stress``, the emulation docs/time_step.md measures the FMU's
    convergence with: the peak stress after the first cycle, to round-off."""
    from leafspring_fmu import rig
    preload, f, a, cycles = 50.03e-3, 5.0, 3e-3, 1
    ref = rig.cosimulated_stress(LeafSpring("taper-4leaf", step_control=FMU_STEP_CONTROL),
                                 preload, f, a, cycles, H)
    n = round((cycles + 0.25) / (f * H))
    t = np.arange(n + 1) * H
    z, vz = rig.sine_excitation_velocity(preload, a, f, t)
    inst = Instance(fmu, "master")
    inst.initialize({"z": z[0]})
    peak = 0.0
    for k in range(n):
        assert inst.step({"z": z[k], "vz": vz[k]}) == 0
        if t[k + 1] >= 1.0 / f:
            peak = max(peak, inst.get(["stress.max"])[0])
    inst.free()
    assert peak == pytest.approx(ref, rel=1e-12)


def test_every_way_of_reading_the_outputs_gives_the_same_values(fmu):
    """fmi2GetReal answers a list of outputs from the model's outputs vector in one
    gather; one output at a time, a list mixed with inputs (read variable by variable)
    and fmi2GetInteger for stress.max_leaf give the same numbers, and all are the
    model's own step outputs."""
    _, md, _ = fmu
    reals = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    inst = Instance(fmu, "reads")
    inst.initialize({"z": 0.03})
    assert inst.step({"z": 0.031}) == 0
    together = inst.get(reals)
    assert [inst.get([name])[0] for name in reals] == together
    mixed = inst.get(["z"] + reals[::-1] + ["vz"])
    assert mixed[1:-1] == together[::-1] and mixed[0] == 0.031 and mixed[-1] == 0.0
    ref = LeafSpring("taper-4leaf", step_control=FMU_STEP_CONTROL)
    ref.quasi_static([0.0, 0.03])
    out = ref.step(H, 0.031)
    named = dict(zip(reals, together))
    assert named["Fz"] == out["Fz"] and named["stiffness"] == out["stiffness"]
    assert named["stress.leaf[4]"] == out["stress_leaf"][3] and named["gauge[3]"] == out["gauge"][2]
    assert inst.fmu.getInteger([inst.vr["stress.max_leaf"]]) == [int(out["stress_max_leaf"])]
    inst.free()


def test_initialization_is_the_quasi_static_path_to_input_z(fmu):
    ref = LeafSpring("taper-4leaf").quasi_static([0.0, 0.04])
    inst = Instance(fmu, "init")
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.set({"z": 0.04})
    during = inst.get(["Fz", "stress.max"])          # InitialUnknowns follow z in init mode
    inst.fmu.exitInitializationMode()
    after = inst.get(["Fz", "stress.max"])
    inst.free()
    assert_close(during, [ref.Fz[-1], ref.stress_max[-1]])
    assert after == during
    assert ref.Fz[-1] > 2e4              # installed load of the order of the paper's 29 kN at 50 mm


def test_quasi_static_mode_with_large_steps_reproduces_quasi_static(fmu):
    spring = LeafSpring("taper-4leaf")
    ref = spring.quasi_static([0.03, 0.01], increment=2e-3)        # load, then unload: hysteresis
    inst = Instance(fmu, "qs")
    inst.initialize({"quasi_static": True})
    rows = [inst.get()]
    for zk in ref.z[1:]:
        assert inst.step({"z": zk, "vz": 0.0}, 0.5) == 0                   # 0.5 s per step, no inertia
        rows.append(inst.get())
    inst.free()
    rows = np.array(rows)
    for j, name in enumerate(OUTPUTS):
        assert_close(rows[:, j], reference(ref, name))


def test_prescribed_seat_x_follows_input_x(fmu):
    t, z = sine_path(z0=0.02, n=10)
    x = 1e-3 * t / t[-1]                               # 1 mm forward over the run
    spring = LeafSpring("taper-4leaf", seat_x_prescribed=True, step_control=FMU_STEP_CONTROL)
    spring.quasi_static([0.0, z[0]])
    ref = spring.dynamic(t, z, x)
    inst = Instance(fmu, "x")
    inst.initialize({"z": z[0], "seat_x_prescribed": True})
    rows = [inst.get(["Fx", "Fz"])]
    for k in range(1, len(t)):
        assert inst.step({"z": z[k], "x": x[k]}, t[k] - t[k - 1]) == 0
        rows.append(inst.get(["Fx", "Fz"]))
    inst.free()
    rows = np.array(rows)
    assert_close(rows[:, 0], ref.Fx)
    assert_close(rows[:, 1], ref.Fz)
    assert abs(ref.Fx[-1]) > 100.0                     # pushing the seat takes a force


def test_theta_and_vx_inputs_reproduce_dynamic(fmu):
    """Wind-up through the FMU: theta and vtheta (ISO pitch) ramp the seat rotation within a
    step as z and vz ramp the deflection, x and vx the fore-aft position; the outputs are
    those of LeafSpring.dynamic with the same motion."""
    t, z = sine_path(z0=0.02, n=12)
    theta = np.radians(1.0) * np.sin(2 * np.pi * 20.0 * t)
    x = 0.5e-3 * t / t[-1]
    spring = LeafSpring("taper-4leaf", seat_x_prescribed=True, step_control=FMU_STEP_CONTROL)
    spring.quasi_static([0.0, z[0]])
    ref = spring.dynamic(t, z, x, theta=theta)
    inst = Instance(fmu, "theta")
    inst.initialize({"z": z[0], "seat_x_prescribed": True})
    rows = [inst.get(["My", "Fz", "Fx"])]
    for k in range(1, len(t)):
        h = t[k] - t[k - 1]
        rate = lambda a: (a[k] - a[k - 1]) / h
        assert inst.step({"z": z[k - 1], "vz": rate(z), "x": x[k - 1], "vx": rate(x),
                          "theta": theta[k - 1], "vtheta": rate(theta)}, h) == 0
        rows.append(inst.get(["My", "Fz", "Fx"]))
    inst.free()
    rows = np.array(rows)
    assert_close(rows[:, 0], ref.My)
    assert_close(rows[:, 1], ref.Fz)
    assert_close(rows[:, 2], ref.Fx)
    assert np.ptp(ref.My) > 5e3                        # 1 deg of wind-up: kN·m


def test_two_designs_and_two_instances_in_one_process_stay_independent(fmu, tmp_path):
    thick = thicker_design(tmp_path)
    built = build_fmu(thick, tmp_path / "thick.fmu")
    other = (built, read_model_description(str(built)), extract(str(built), unzipdir=str(tmp_path / "x")))
    assert other[1].coSimulation.modelIdentifier != fmu[1].coSimulation.modelIdentifier
    t, z = sine_path(z0=0.02, n=8)
    refs = {"a": dynamic_reference("taper-4leaf", t, z), "b": dynamic_reference(thick, t, z)}
    insts = {"a": Instance(fmu, "a"), "a2": Instance(fmu, "a2"), "b": Instance(other, "b")}
    for name, inst in insts.items():
        inst.initialize({"z": z[0]})
    rows = {name: [inst.get(["Fz", "stress.max"])] for name, inst in insts.items()}
    for k in range(1, len(t)):                        # interleaved steps
        for name, inst in insts.items():
            assert inst.step({"z": z[k]}, t[k] - t[k - 1]) == 0
            rows[name].append(inst.get(["Fz", "stress.max"]))
    for inst in insts.values():
        inst.free()
    for name, ref in (("a", refs["a"]), ("a2", refs["a"]), ("b", refs["b"])):
        r = np.array(rows[name])
        assert_close(r[:, 0], ref.Fz)
        assert_close(r[:, 1], ref.stress_max)
    assert refs["b"].Fz[0] > 1.1 * refs["a"].Fz[0]      # the thicker spring is stiffer


def u_bolt_design(tmp_path: Path) -> Path:
    """taper-4leaf with the U-bolt clamp (100 kN preload) instead of the rigid clamp."""
    text = design_path("taper-4leaf").read_text()
    text = text.replace('name = "taper-4leaf"', 'name = "taper-4leaf-u-bolt"')
    text = text.replace('rear = "slider"', 'rear = "slider"\nclamp = "u_bolt"\n'
                        'u_bolt_preload_N = 1.0e5')
    path = tmp_path / "taper-4leaf-u-bolt.toml"
    path.write_text(text)
    return path


def test_u_bolt_clamp_fmu_reproduces_dynamic_and_restores_its_state(tmp_path):
    """A U-bolt design's FMU: initialization from the preloaded clamp's equilibrium, a
    dynamic run and its stiffness equal the API's (1e-6), and a saved state, also
    serialized into a fresh instance, restores the plate and the preload exactly (the
    next steps bit-identical)."""
    design = u_bolt_design(tmp_path)
    built = build_fmu(design, tmp_path / "u-bolt.fmu")
    md = read_model_description(str(built))
    assert any(v.name == "Fz" for v in md.modelVariables)
    t, z = sine_path(z0=0.03, amplitude=3e-3, frequency=5.0, n=12)
    ref = dynamic_reference(design, t, z)
    rigid = LeafSpring("taper-4leaf").quasi_static([0.0, z[0]]).Fz[-1]
    assert ref.Fz[0] < 0.95 * rigid                  # the clamp's compliance is there
    def steps(instance, ks):
        """Step ``instance`` to z[k] for k in ``ks``; the outputs after each step."""
        rows = []
        for k in ks:
            assert instance.step({"z": z[k], "vz": 0.0}, t[k] - t[k - 1]) == 0
            rows.append(instance.get())
        return rows

    inst = Instance((built, md, extract(str(built), unzipdir=str(tmp_path / "x"))), "u")
    inst.initialize({"z": z[0]})
    rows = [inst.get()] + steps(inst, range(1, 7))
    saved = inst.fmu.getFMUstate()
    rows = np.array(rows + steps(inst, range(7, len(t))))
    for j, name in enumerate(OUTPUTS):
        assert_close(rows[:, j], reference(ref, name))
    inst.fmu.setFMUstate(saved)
    inst.t = t[6]
    assert np.array_equal(np.array(steps(inst, range(7, len(t)))), rows[7:])
    fresh = Instance((built, md, extract(str(built), unzipdir=str(tmp_path / "y"))), "fresh")
    fresh.initialize({"z": 0.0})
    fresh.fmu.setFMUstate(fresh.fmu.deSerializeFMUstate(inst.fmu.serializeFMUstate(saved)))
    fresh.t = t[6]
    assert np.array_equal(np.array(steps(fresh, range(7, len(t)))), rows[7:])
    inst.fmu.freeFMUstate(saved)
    inst.free()
    fresh.free()


FIRST_STEP = textwrap.dedent("""
    import sys
    from fmpy import read_model_description
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free)
    unzipdir = sys.argv[1]
    md = read_model_description(unzipdir)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda e, i, s, c, m: print("LOG", m.decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, instanceName="first",
                    modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate(callbacks=callbacks, loggingOn=True)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["z"]], [0.02])
    fmu.exitInitializationMode()
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
    print("FZ", repr(fmu.getReal([vr["Fz"]])[0]))
    fmu.terminate()
    fmu.freeInstance()
""")


def first_step(unzipdir: Path, cache: Path, extra_env: dict | None = None) -> tuple:
    """A fresh Python with the kernel cache in ``cache`` runs the unpacked FMU to its
    first step: (numba kernels loaded, compiled, the warm-up's log message, Fz (N))."""
    env = {**os.environ, "LEAFSPRING_FMU_CACHE_DIR": str(cache), **(extra_env or {})}
    out = subprocess.run([sys.executable, "-c", FIRST_STEP, str(unzipdir)], env=env, check=True,
                         capture_output=True, text=True).stdout
    message = next(line for line in out.splitlines() if "numba kernels:" in line)
    loaded, compiled = re.search(r"(\d+) loaded from the cache, (\d+) compiled", message).groups()
    fz = float(next(line for line in out.splitlines() if line.startswith("FZ")).split()[1])
    return int(loaded), int(compiled), message, fz


# a CPU name other than numba's "generic" whose code runs here (numba keeps this machine's
# CPU features with it): the cache keys of a machine with another CPU
OTHER_CPU = "x86-64"


def test_the_fmu_carries_portable_kernels_and_starts_from_them_in_an_empty_cache(fmu, tmp_path):
    """The FMU carries its kernels compiled for any CPU of the architecture
    (resources/kernels): a fresh process with an empty kernel cache, with this machine's
    cache keys and with another CPU's, loads them all and compiles nothing, with the
    API's force; a truncated carried entry is logged and compiled, and the step is the
    same."""
    path, md, unzipdir = fmu
    carried = Path(unzipdir) / "resources" / "kernels"
    files = sorted(carried.rglob("*.nbc"))
    assert files and sorted(carried.rglob("*.nbi"))
    loaded, compiled, message, fz = first_step(Path(unzipdir), tmp_path / "empty")
    assert compiled == 0 and loaded > 0, message
    assert f"{loaded} of them the FMU's portable kernels" in message
    spring = LeafSpring("taper-4leaf")
    spring.preload(0.02)
    assert fz == pytest.approx(spring.step(H, 0.02)["Fz"], rel=1e-9)
    elsewhere = first_step(Path(unzipdir), tmp_path / "empty_other_cpu", {"NUMBA_CPU_NAME": OTHER_CPU})
    assert elsewhere[:2] == (loaded, 0) and elsewhere[3] == fz, elsewhere[2]
    broken = tmp_path / "broken"        # a copy with a kernel the FMU loads cut short
    extract(str(path), unzipdir=str(broken))
    for entry in (broken / "resources" / "kernels").glob("step_kernel.balance_outputs-*.nbc"):
        entry.write_bytes(entry.read_bytes()[:40])
    loaded2, compiled2, message2, fz2 = first_step(broken, tmp_path / "empty2")
    assert compiled2 >= 1 and "unreadable" in message2, message2
    assert fz2 == fz


def test_warmup_of_an_fmu_in_an_empty_cache_loads_its_portable_kernels(fmu, tmp_path, monkeypatch,
                                                                         capsys):
    """``leafspring warmup FMU`` in a cache that has never seen its code: every kernel
    from the FMU's portable ones, nothing compiled; a path that is no FMU is refused."""
    path, _, _ = fmu
    monkeypatch.setenv("LEAFSPRING_FMU_CACHE_DIR", str(tmp_path / "empty"))
    assert main(["warmup", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["compiled"] == 0 and report["carried"] == report["loaded"] > 0, report
    assert main(["warmup", str(tmp_path / "missing.fmu")]) == 1
    assert "missing.fmu: not a readable FMU" in capsys.readouterr().err


# ---------------------------------------------------------------- FMU state

def test_state_round_trip_and_serialization_are_exact(fmu):
    t, z = sine_path(z0=0.03, amplitude=4e-3, n=10)
    a = Instance(fmu, "a")
    a.initialize({"z": z[0]})
    for k in range(1, 6):
        a.step({"z": z[k]})
    saved = a.fmu.getFMUstate()
    first = []
    for k in range(6, 11):
        a.step({"z": z[k]})
        first.append(a.get())
    for _ in range(2):                                # restoring twice gives the same again
        a.fmu.setFMUstate(saved)
        a.t = t[5]
        again = []
        for k in range(6, 11):
            a.step({"z": z[k]})
            again.append(a.get())
        assert again == first                         # bit-identical
    blob = a.fmu.serializeFMUstate(saved)
    b = Instance(fmu, "b")                            # a fresh instance, in its free shape
    b.initialize({"z": 0.0})
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    b.t = t[5]
    other = []
    for k in range(6, 11):
        b.step({"z": z[k]})
        other.append(b.get())
    assert other == first
    a.fmu.freeFMUstate(saved)
    a.free()
    b.free()


def test_state_of_another_design_is_refused(fmu, tmp_path):
    thick = build_fmu(thicker_design(tmp_path), tmp_path / "thick.fmu")
    other = (thick, read_model_description(str(thick)), extract(str(thick), unzipdir=str(tmp_path / "x")))
    a, b = Instance(fmu, "a"), Instance(other, "b")
    a.initialize({"z": 0.02})
    b.initialize({"z": 0.03})
    before = a.get()
    with pytest.raises(FMICallException) as refused:
        a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(b.fmu.serializeFMUstate(b.fmu.getFMUstate())))
    assert refused.value.status == FMI2_ERROR
    assert a.get() == before
    assert any("not a state of this FMU" in m for _, m in a.messages)
    a.free()
    b.free()


# ---------------------------------------------------------------- fidelity modal

@pytest.fixture(scope="module")
def modal_cache(tmp_path_factory):
    """XDG_CACHE_HOME of the modal build: the reduction is done once, into this folder."""
    return tmp_path_factory.mktemp("xdg_cache")


@pytest.fixture(scope="module")
def modal_fmu(tmp_path_factory, modal_cache):
    """The taper-4leaf FMU with the Craig-Bampton leaves (coarse), built once."""
    tmp = tmp_path_factory.mktemp("modal")
    path = build_fmu("taper-4leaf", tmp / "taper-4leaf-modal.fmu", fidelity="modal",
                     cache_dir=default_cache_dir_of(modal_cache))
    return path, read_model_description(str(path)), extract(str(path), unzipdir=str(tmp / "x"))


def default_cache_dir_of(xdg_cache_home: Path) -> Path:
    return xdg_cache_home / "leafspring_fmu" / "solid"


def test_modal_build_is_valid_and_ships_the_reduced_body(modal_fmu, modal_cache):
    from leafspring_fmu.design import load_design
    from leafspring_fmu.solid.body import design_hash, load
    from leafspring_fmu.solid.mesh import resolution
    from leafspring_fmu.solid.reduction import DEFAULT_CUTOFF_HZ
    path, md, unzipdir = modal_fmu
    assert validate_fmu(str(path)) == []
    assert "modal fidelity" in md.description
    shipped = Path(unzipdir) / "resources" / "reduced_body.npz"
    cached = list(default_cache_dir_of(modal_cache).glob("taper-4leaf-*.npz"))
    assert len(cached) == 1 and shipped.read_bytes() == cached[0].read_bytes()
    body = load(shipped)
    assert body.design_hash == design_hash(load_design("taper-4leaf"), resolution("coarse"),
                                           DEFAULT_CUTOFF_HZ)
    assert 1e6 < shipped.stat().st_size < 1e7          # coarse: 3.8 MB (FMU ~2.2 MB zipped)


def test_modal_fmu_with_contact_stations_runs_the_stations_it_carries(tmp_path, monkeypatch):
    """``leafspring build multileaf-8 --fidelity modal --station-spacing-mm 100``: the FMU
    carries the reduced body with its stations and steps as ``LeafSpring(...,
    station_spacing=0.1)`` does, about 45 mm where 13 stations next to the clamp are closed
    (docs/solid.md); not as the pads-only spring. A station spacing for the beam
    fidelity is refused."""
    from leafspring_fmu.solid.body import load
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    out = tmp_path / "stations.fmu"
    assert main(["build", "multileaf-8", "-o", str(out), "--fidelity", "modal",
                 "--station-spacing-mm", "100"]) == 0
    built = (out, read_model_description(str(out)), extract(str(out), unzipdir=str(tmp_path / "x")))
    body = Path(built[2]) / "resources" / "reduced_body.npz"
    assert load(body).station_spacing == pytest.approx(0.1)
    t = np.arange(11) * H
    z = 0.045 + 2e-3 * np.sin(2 * np.pi * 10 * t)
    inst = Instance(built, "stations")
    inst.initialize({"z": z[0]})
    rows = [inst.get()]
    for k in range(1, len(t)):
        assert inst.step({"z": z[k], "vz": 0.0}) == 0, inst.messages
        rows.append(inst.get())
    inst.free()
    rows = np.array(rows)
    ref = dynamic_reference("multileaf-8", t, z, fidelity="modal", reduced_body=body)
    for j, name in enumerate(OUTPUTS):
        assert_close(rows[:, j], reference(ref, name))
    pads = dynamic_reference("multileaf-8", t, z, fidelity="modal", cache_dir=tmp_path / "pads")
    assert not np.allclose(ref.Fz, pads.Fz, rtol=1e-3)
    with pytest.raises(FmuBuildError, match=r"station_spacing = 0.1 m: applies to fidelity 'modal' only"):
        build_fmu("multileaf-8", tmp_path / "beam.fmu", station_spacing=0.1)


@pytest.fixture
def no_reduction_at_run_time(modal_fmu, tmp_path, monkeypatch):
    """Any reduction or cache use while the FMU runs (its own copy of the package) fails
    the test."""
    import importlib
    monkeypatch.syspath_prepend(str(Path(modal_fmu[2]) / "resources"))
    body = importlib.import_module(f"{BUNDLE}.solid.body")
    modal_spring = importlib.import_module(f"{BUNDLE}.solid.modal_spring")

    def forbidden(*args, **kwargs):
        raise AssertionError("the FMU reduced or used the cache at run time")

    empty = tmp_path / "empty_cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(empty))
    monkeypatch.setattr(body, "reduce_spring", forbidden)
    monkeypatch.setattr(modal_spring, "cached_reduced_spring", forbidden)
    yield
    assert not empty.exists()


def test_modal_fmu2slave_loop_reproduces_modal_dynamic(modal_fmu, modal_cache, no_reduction_at_run_time):
    t = np.arange(51) * H                                 # 50 steps of 1 ms about a 50 mm preload
    z = 0.05 + 4e-3 * np.sin(2 * np.pi * 10 * t)
    inst = Instance(modal_fmu, "modal")
    inst.initialize({"z": z[0]})
    rows = [inst.get()]
    for k in range(1, len(t)):
        assert inst.step({"z": z[k], "vz": 0.0}, t[k] - t[k - 1]) == 0, inst.messages
        rows.append(inst.get())
    inst.free()
    assert not [m for status, m in inst.messages if status != 0]
    rows = np.array(rows)
    ref = dynamic_reference("taper-4leaf", t, z, fidelity="modal",
                            reduced_body=next(default_cache_dir_of(modal_cache).glob("*.npz")))
    for j, name in enumerate(OUTPUTS):
        assert_close(rows[:, j], reference(ref, name))
    beam = dynamic_reference("taper-4leaf", t, z)
    assert not np.allclose(ref.Fz, beam.Fz, rtol=1e-3)    # it is the modal spring, not the beam
    assert abs(ref.Fz[0] / beam.Fz[0] - 1) < 0.03         # docs/solid.md: +1.6 % at 50 mm


def test_modal_state_round_trip_and_beam_state_refused(modal_fmu, fmu, no_reduction_at_run_time):
    t, z = sine_path(z0=0.03, amplitude=4e-3, n=8)
    a = Instance(modal_fmu, "a")
    a.initialize({"z": z[0]})
    for k in range(1, 4):
        assert a.step({"z": z[k]}) == 0
    blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
    first = []
    for k in range(4, 9):
        a.step({"z": z[k]})
        first.append(a.get())
    b = Instance(modal_fmu, "b")
    b.initialize({"z": 0.0})
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    b.t = a.t - 5 * H
    other = []
    for k in range(4, 9):
        b.step({"z": z[k]})
        other.append(b.get())
    assert other == first                               # bit-identical
    beam = Instance(fmu, "beam")                        # same design, other fidelity
    beam.initialize({"z": 0.03})
    before = a.get()
    with pytest.raises(FMICallException) as refused:
        a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(beam.fmu.serializeFMUstate(beam.fmu.getFMUstate())))
    assert refused.value.status == FMI2_ERROR
    assert a.get() == before
    assert any("not a state of this FMU" in m for _, m in a.messages)
    for inst in (a, b, beam):
        inst.free()


def test_cli_builds_modal_fmu(modal_fmu, modal_cache, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CACHE_HOME", str(modal_cache))       # the reduction is cached
    out = tmp_path / "modal.fmu"
    assert main(["build", "taper-4leaf", "--fidelity", "modal", "-o", str(out)]) == 0
    assert validate_fmu(str(out)) == []
    with zipfile.ZipFile(out) as z:
        assert "resources/reduced_body.npz" in z.namelist()
    with pytest.raises(SystemExit):                      # argparse: invalid choice
        main(["build", "taper-4leaf", "--fidelity", "modal", "--resolution", "bogus",
              "-o", str(tmp_path / "x.fmu")])
    assert "invalid choice: 'bogus'" in capsys.readouterr().err
    bushed = tmp_path / "bushed.toml"            # same leaves: the reduction is cached
    bushed.write_text(design_path("taper-4leaf").read_text().replace(
        'rear = "slider"', 'rear = "slider"\nbushing_radial_N_per_mm = 5000.0'))
    assert main(["build", str(bushed), "--fidelity", "modal", "-o", str(tmp_path / "x.fmu")]) == 1
    assert "front_bushing: the modal fidelity has rigid eye pins" in capsys.readouterr().err
    assert not (tmp_path / "x.fmu").exists()


# ---------------------------------------------------------------- bad input never crashes

BAD = [  # (inputs of the bad step, step size, words the logged message must contain)
    ({"z": float("nan")}, H, ["z = nan", "finite"]),
    ({"z": float("inf")}, H, ["z = inf", "finite"]),
    ({"vz": float("nan")}, H, ["vz = nan"]),
    ({"x": float("-inf")}, H, ["x = -inf"]),
    ({"z": 0.25}, H, ["z = 0.25", "[-0.06, 0.18]"]),
    ({"z": -0.07}, H, ["z = -0.07", "[-0.06, 0.18]"]),
    ({"z": 0.17, "vz": 20.0}, H, ["z + vz*h", "[-0.06, 0.18]"]),
    ({"theta": 0.2}, H, ["theta = 0.2 rad", "[-0.10472, 0.10472] rad", "windup_limit_deg"]),
    ({"theta": float("nan")}, H, ["theta = nan", "finite"]),
    ({"theta": 0.1, "vtheta": 10.0}, H, ["theta + vtheta*h = 0.11", "[-0.10472, 0.10472] rad"]),
    ({"vtheta": float("inf")}, H, ["vtheta = inf"]),
    ({"vx": float("nan")}, H, ["vx = nan"]),
    ({}, 0.0, ["step size = 0.0", "(0, inf)"]),
    ({}, -1e-3, ["step size = -0.001"]),
    ({"friction.interleaf.dynamic": 0.3}, H, ["interleaf_dynamic = 0.3", "[0, 0.25]"]),
    ({"friction.shackle.static": 2.5}, H, ["friction.shackle.static = 2.5", "[0, 2]"]),
    ({"contact.exponent": 5.0}, H, ["contact.exponent = 5.0", "[1, 4]"]),
    ({"contact.stiffness": -1.0}, H, ["contact.stiffness = -1.0"]),
    ({"friction.interleaf.static": float("nan")}, H, ["friction.interleaf.static = nan"]),
]
GOOD = {"z": 0.021, "vz": 0.0, "x": 0.0, "vx": 0.0, "theta": 0.0, "vtheta": 0.0,
        "friction.interleaf.static": 0.25,
        "friction.interleaf.dynamic": 0.15, "friction.shackle.static": 0.4,
        "contact.exponent": 2.0, "contact.stiffness": 1e11}


@pytest.fixture(scope="module")
def good_path(fmu):
    """Outputs of two good steps from z = 0.02: what a bad step in between must not change."""
    inst = Instance(fmu, "good")
    inst.initialize({"z": 0.02})
    inst.step({"z": 0.021})
    first = inst.get()
    inst.step({"z": 0.022})
    second = inst.get()
    inst.free()
    return first, second


@pytest.mark.parametrize("inputs, h, words", BAD, ids=[" ".join(b[2][:1]) for b in BAD])
def test_bad_input_is_discarded_logged_and_state_kept(fmu, good_path, inputs, h, words):
    inst = Instance(fmu, "bad")
    inst.initialize({"z": 0.02})
    assert inst.step({"z": 0.021}) == 0
    assert inst.get() == good_path[0]
    assert inst.step({**GOOD, **inputs}, h) == DISCARD
    assert inst.get() == good_path[0]                            # outputs unchanged
    log = [m for status, m in inst.messages if status == DISCARD]
    assert len(log) == 1 and all(w in log[0] for w in words), inst.messages
    assert inst.step({**GOOD, "z": 0.022}) == 0                  # the master retries
    assert inst.get() == good_path[1]                            # as if nothing had happened
    inst.free()


def test_convergence_failure_is_discarded(fmu, good_path, monkeypatch):
    inst = Instance(fmu, "conv")
    inst.initialize({"z": 0.02})
    inst.step({"z": 0.021})

    def fail(self, h, z_end, x_end=None, quasi_static=None, stiffness=False, theta_end=None):
        raise fmu_module("errors").ConvergenceError(f"step not converged at t = {self.t:g} s, z -> {z_end:g} m")

    with monkeypatch.context() as m:      # the FMU's own copy of the model
        m.setattr(fmu_module("model").LeafSpring, "advance", fail)
        assert inst.step({"z": 0.022}) == DISCARD
    assert inst.get() == good_path[0]
    assert "not converged" in inst.messages[-1][1] and "z -> 0.022 m" in inst.messages[-1][1]
    assert inst.step({"z": 0.022}) == 0
    assert inst.get() == good_path[1]
    inst.free()


def test_unexpected_errors_are_logged_not_raised(fmu, good_path, monkeypatch):
    inst = Instance(fmu, "bug")
    inst.initialize({"z": 0.02})
    inst.step({"z": 0.021})
    inst.fmu.setReal([inst.vr["Fz"]], [1.0])                   # an output: pythonfmu raises
    assert "set_real failed and was ignored" in inst.messages[-1][1]

    def bug(self, *args, **kwargs):
        raise KeyError("a bug in the model")

    with monkeypatch.context() as m:
        m.setattr(fmu_module("model").LeafSpring, "advance", bug)
        assert inst.step({"z": 0.022}) == DISCARD
    assert inst.messages[-1][0] == 3 and "a bug in the model" in inst.messages[-1][1]
    assert inst.get() == good_path[0]
    assert inst.step({"z": 0.022}) == 0                         # the host lives on
    assert inst.get() == good_path[1]
    inst.free()


def test_bad_installed_deflection_is_retried_by_do_step(fmu):
    inst = Instance(fmu, "init-bad")
    inst.initialize({"z": 0.5})                                      # beyond the jounce limit
    assert any("z = 0.5" in m and "[-0.06, 0.18]" in m for _, m in inst.messages)
    assert inst.step({"z": 0.5}) == DISCARD
    assert inst.step({"z": 0.02}) == 0                               # initializes to 0.02, then steps
    ref = LeafSpring("taper-4leaf")
    ref.quasi_static([0.0, 0.02])
    assert_close(inst.get(["Fz"]), [ref.step(H, 0.02)["Fz"]])
    inst.free()


# ---------------------------------------------------------------- outside this interpreter

def test_fmu_runs_from_its_own_resources_in_a_fresh_python(fmu, tmp_path):
    # the unpacked FMU of the fixture: numba's cache there serves the C host and exit
    # tests too; the first run compiles every kernel (about two minutes on a slow machine)
    script = textwrap.dedent(f"""
        import sys
        from fmpy import simulate_fmu
        r = simulate_fmu({str(fmu[2])!r}, stop_time=0.002, output_interval=0.001,
                         start_values={{"z": 0.02}}, output=["Fz"])
        print(sys.modules[{BUNDLE!r}].__file__)
        print(repr(float(r["Fz"][-1])), flush=True)
    """)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    run = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    package_file, fz = run.stdout.split()[-2:]
    assert package_file.endswith(os.path.join("resources", BUNDLE, "__init__.py"))
    ref = LeafSpring("taper-4leaf")
    ref.quasi_static([0.0, 0.02])
    ref.step(H, 0.02)
    assert_close([float(fz)], [ref.step(H, 0.02)["Fz"]])


SOURCE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class ZRamp(Fmi2Slave):
    """Seat motion source: z = 50 mm/s * t until 20 ms, then held; vz its rate."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.z, self.vz = 0.0, 0.05
        self.register_variable(Real("z", causality=Fmi2Causality.output))
        self.register_variable(Real("vz", causality=Fmi2Causality.output))

    def do_step(self, t, h):
        end = round((t + h) / h) * h
        self.z = 0.05 * min(end, 0.02)
        self.vz = 0.05 if end < 0.02 - 1e-12 else 0.0
        return True
'''


def test_libcosim_drives_the_fmu(fmu, tmp_path):
    import libcosimpy.CosimExecution as libcosim       # the test extra
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from bare_fmu import build_bare_fmu

    log_output_level(CosimLogLevel.WARNING)
    source = build_bare_fmu(SOURCE, tmp_path, "zramp")
    n = 30
    ex = libcosim.CosimExecution.from_step_size(int(H * 1e9))       # ns
    src = ex.add_local_slave(CosimLocalSlave(fmu_path=str(source), instance_name="source"))
    spr = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu[0]), instance_name="spring"))
    vr = {v.name: v.valueReference for v in fmu[1].modelVariables}
    for i, name in enumerate(("z", "vz")):
        assert ex.connect_real_variables(src, i, spr, vr[name]) == 0
    observer = CosimObserver.create_time_series()
    ex.add_observer(observer)
    observer.start_time_series(spr, vr["Fz"], CosimVariableType.REAL)
    assert ex.simulate_until(int(n * H * 1e9))
    times, steps, fz = observer.time_series_real_samples(spr, vr["Fz"], 0, n + 1)
    assert len(steps) >= n - 1 and steps == list(range(len(steps)))
    # reference: the same seat motion as libcosim hands it over, with libcosim's time
    # points (ns -> s: step sizes differ from 1e-3 in the last bits) and the source's
    # outputs for them; the spring reaches z + vz*h at the end of each step
    t = np.array(times) / 1e9
    h = np.diff(t)
    spring = LeafSpring("taper-4leaf", step_control=FMU_STEP_CONTROL)
    ref_fz = [spring.outputs()["Fz"]]
    z_src, vz_src = 0.0, 0.05
    for k in range(len(h)):
        ref_fz.append(spring.step(h[k], z_src + vz_src * h[k])["Fz"])
        end = round((t[k] + h[k]) / h[k]) * h[k]
        z_src, vz_src = 0.05 * min(end, 0.02), (0.05 if end < 0.02 - 1e-12 else 0.0)
    assert_close(fz, ref_fz)
    assert abs(spring.z - 0.001) < 1e-15          # the source really moved the seat (1 mm)


# ---------------------------------------------------------------- docs/fmu.md examples

DOCS = Path(__file__).resolve().parents[1] / "docs" / "fmu.md"


def docs_block(language):
    """The first fenced ``language`` block of docs/fmu.md."""
    text = DOCS.read_text()
    start = text.index(f"```{language}\n") + len(language) + 4
    return text[start:text.index("```", start)]


def test_docs_python_example(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["build", "-o", "taper-4leaf.fmu"]) == 0
    capsys.readouterr()
    exec(compile(docs_block("python"), str(DOCS), "exec"), {})
    printed = capsys.readouterr().out.splitlines()[-1]     # after fmpy's note on input x
    t = np.arange(0, 0.101, 1e-3)
    z = 0.05 + 0.005 * np.sin(2 * np.pi * 5 * t)
    ends = np.append(z[0], z[:-1] + np.gradient(z, t)[:-1] * 1e-3)    # z + vz*h of each step
    ref = dynamic_reference("taper-4leaf", t, ends)
    assert printed == (f"Fz = {ref.Fz.min():.0f} .. {ref.Fz.max():.0f} N, "
                               f"max stress {ref.stress_max.max() / 1e6:.0f} MPa")


def test_docs_c_host_without_python_of_its_own(fmu, tmp_path):
    import shutil
    if shutil.which("gcc") is None:
        pytest.skip("needs gcc")
    (tmp_path / "host.c").write_text(docs_block("c"))
    subprocess.run(["gcc", "-o", str(tmp_path / "host"), str(tmp_path / "host.c"), "-ldl"], check=True)
    path, md, unzipdir = fmu
    vr = {v.name: v.valueReference for v in md.modelVariables}
    binary = Path(unzipdir) / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    kernel_cache = {k: os.environ[k] for k in ("XDG_CACHE_HOME", "LEAFSPRING_FMU_CACHE_DIR")
                    if k in os.environ}                                 # the run's, as its build's
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/"), **kernel_cache}   # no Python variables
    run = subprocess.run([str(tmp_path / "host"), str(binary), Path(unzipdir, "resources").as_uri(),
                          md.guid, str(vr["z"]), str(vr["Fz"]), "0.02", "3"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    lines = run.stdout.split()
    assert lines[-1:] == ["done"], run.stderr         # every FMI call returned fmi2OK
    assert run.returncode == 0, run.stderr
    ref = LeafSpring("taper-4leaf")
    ref.quasi_static([0.0, 0.02])
    for _ in range(3):
        fz = ref.step(H, 0.02)["Fz"]
    assert_close([float(lines[-2])], [fz])


# ---------------------------------------------------------------- energy balance, sub-steps

ENERGY = ["energy.input", "energy.kinetic", "energy.strain", "energy.dissipated",
          "energy.damping", "energy.numerical"]


def test_fmu_reports_the_energy_balance_and_its_substeps_as_the_api(fmu):
    # 12 Hz ±5 mm at 1 ms about 35 mm: the same terms and sub-step counts as
    # LeafSpring.dynamic, a balance that closes, and substeps.max = 1 takes every step whole
    t, z = sine_path(z0=0.035, amplitude=5e-3, frequency=12.0, n=60)
    ref = dynamic_reference("taper-4leaf", t, z)
    rows, substeps = {}, {}
    for most in (64, 1):
        inst = Instance(fmu, f"energy{most}")
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        inst.fmu.setInteger([inst.vr["substeps.max"]], [most])
        inst.set({"z": z[0]})
        inst.fmu.exitInitializationMode()
        rows[most], substeps[most] = [inst.get(ENERGY)], [inst.fmu.getInteger([inst.vr["substeps"]])[0]]
        for k in range(1, len(t)):
            assert inst.step({"z": z[k], "vz": 0.0}) == 0
            rows[most].append(inst.get(ENERGY))
            substeps[most].append(inst.fmu.getInteger([inst.vr["substeps"]])[0])
        inst.free()
    got = np.array(rows[64])
    for j, name in enumerate(ENERGY):
        assert_close(got[:, j], reference(ref, name.replace(".", "_")))
    np.testing.assert_array_equal(substeps[64], ref.substeps)
    assert max(substeps[64]) > 1 and set(substeps[1]) == {1}
    W = got[-1, 0] - got[0, 0]
    assert abs(W - np.sum(got[-1, 1:] - got[0, 1:])) < 0.01 * abs(W)
