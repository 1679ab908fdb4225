"""The project's FMI layer (leafspring_fmu/fmu/native/fmi2_python.c) with a small
pythonfmu slave of every variable type, in this process through fmpy: pythonfmu's
Python-side contract, errors as fmi2Error with the traceback logged, several instances."""
from __future__ import annotations


import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free)

from bare_fmu import build_bare_fmu

SOURCE = '''
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Integer, Real, String
from pythonfmu.enums import Fmi2Status, Fmi2Variability


class Probe(Fmi2Slave):
    """Counts its steps; ``fail`` makes do_step raise, ``discard`` return False."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.steps, self.fail, self.discard, self.label, self.t = 0, False, False, "x", 0.0
        self.register_variable(Integer("steps", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("fail", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Boolean("discard", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(String("label", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.tunable))
        self.register_variable(Real("t", causality=Fmi2Causality.output))
        self.log(f"made {kwargs['instance_name']} with 100% of its variables", Fmi2Status.warning)

    def do_step(self, t, h):
        if self.fail:
            raise RuntimeError(f"probe failed at t = {t}")
        if self.discard:
            return False
        self.steps += 1
        self.t = t + h
        return True
'''


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("probe")
    path = build_bare_fmu(SOURCE, tmp, "probe")
    md = read_model_description(str(path))
    return md, extract(str(path), unzipdir=str(tmp / "x"))


class Probe:
    def __init__(self, probe, name):
        md, unzipdir = probe
        self.messages = []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.messages.append((status, msg.decode())))
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = callbacks
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, instanceName=name,
                             modelIdentifier=md.coSimulation.modelIdentifier)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()


def test_every_type_and_several_instances(probe):
    a, b = Probe(probe, "a"), Probe(probe, "b")
    assert a.messages == [(1, "made a with 100%% of its variables")]     # FMI format: % doubled
    for _ in range(3):
        a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.5)
    b.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.25)
    assert a.fmu.getInteger([a.vr["steps"]]) == [3] and b.fmu.getInteger([b.vr["steps"]]) == [1]
    assert b.fmu.getReal([b.vr["t"]]) == [0.25]
    a.fmu.setString([a.vr["label"]], ["front"])
    a.fmu.setBoolean([a.vr["discard"]], [True])
    assert a.fmu.getString([a.vr["label"]]) == [b"front"] and b.fmu.getString([b.vr["label"]]) == [b"x"]
    assert a.fmu.getBoolean([a.vr["discard"]]) == [True]
    with pytest.raises(FMICallException) as discarded:
        a.fmu.doStep(currentCommunicationPoint=1.5, communicationStepSize=0.5)
    assert discarded.value.status == 2                                   # fmi2Discard
    a.fmu.reset()                                                        # a fresh slave object
    assert a.fmu.getInteger([a.vr["steps"]]) == [0]
    for p in (a, b):
        p.fmu.terminate()
        p.fmu.freeInstance()


def test_a_python_exception_is_fmi2error_with_its_traceback(probe):
    p = Probe(probe, "failing")
    p.fmu.setBoolean([p.vr["fail"]], [True])
    with pytest.raises(FMICallException) as failed:
        p.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.5)
    assert failed.value.status == 3                                      # fmi2Error
    status, text = p.messages[-1]
    assert status == 3 and "do_step failed" in text and "Traceback" in text
    assert "RuntimeError: probe failed at t = 0.0" in text
    with pytest.raises(FMICallException):                                # not a Real
        p.fmu.getReal([p.vr["label"]])
    assert "get_real failed" in p.messages[-1][1]
    p.fmu.setBoolean([p.vr["fail"]], [False])                            # the instance lives on
    p.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.5)
    assert p.fmu.getInteger([p.vr["steps"]]) == [1]
    p.fmu.terminate()
    p.fmu.freeInstance()


def test_state_get_set_and_serialization(probe):
    p = Probe(probe, "state")
    p.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.5)
    saved = p.fmu.getFMUstate()
    data = p.fmu.serializeFMUstate(saved)
    p.fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=0.5)
    assert p.fmu.getInteger([p.vr["steps"]]) == [2]
    p.fmu.setFMUstate(saved)
    assert p.fmu.getInteger([p.vr["steps"]]) == [1]
    p.fmu.doStep(currentCommunicationPoint=0.5, communicationStepSize=0.5)
    restored = p.fmu.deSerializeFMUstate(data)
    p.fmu.setFMUstate(restored)
    assert p.fmu.getInteger([p.vr["steps"]]) == [1] and p.fmu.getReal([p.vr["t"]]) == [0.5]
    p.fmu.freeFMUstate(saved)
    p.fmu.freeFMUstate(restored)
    p.fmu.terminate()
    p.fmu.freeInstance()
