"""The pass-through FMU in real importers: fmpy (simulate_fmu and a hand-written
FMU2Slave master loop with FMU-state round trips) and libcosimpy."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from fmi2_ctypes import value_references
from fmubuild import values_differing_from_declared_starts


def test_every_start_value_reads_back_right_after_instantiation(passthrough_fmu):
    assert values_differing_from_declared_starts(passthrough_fmu) == []


def test_simulate_fmu_with_start_values(passthrough_fmu):
    res = simulate_fmu(
        str(passthrough_fmu),
        start_values={"y": 2.0, "gain": 3.0, "bias": 0.5},
        output=["u", "steps"],
        stop_time=1.0,
        output_interval=0.01,
    )
    assert len(res) == 101
    assert np.all(res["u"] == 6.5)
    assert res["steps"][-1] == 100


def test_simulate_fmu_with_input_signal(passthrough_fmu):
    t = np.linspace(0.0, 2.0, 201)
    signal = np.array(list(zip(t, np.sin(t))), dtype=[("time", float), ("y", float)])
    res = simulate_fmu(
        str(passthrough_fmu),
        input=signal,
        output=["u"],
        stop_time=2.0,
        output_interval=0.01,
        start_values={"gain": -2.0},
    )
    # fmpy applies the input at t_k before fmi2DoStep(t_k) and records after the
    # step, so the recorded u at t_{k+1} is the feedthrough of y(t_k).
    np.testing.assert_allclose(res["u"][1:], -2.0 * np.sin(res["time"][:-1]), atol=1e-12)


def test_simulate_fmu_with_stop_time_set(passthrough_fmu):
    # fmpy passes stopTimeDefined = true; the last step must land on stopTime
    res = simulate_fmu(str(passthrough_fmu), stop_time=0.3, output_interval=0.1, set_stop_time=True)
    assert res["time"][-1] == pytest.approx(0.3)


def test_simulate_fmu_stops_cleanly_after_discard_with_terminate(passthrough_fmu):
    # fmpy asks fmi2GetBooleanStatus(fmi2Terminated) after fmi2Discard.
    res = simulate_fmu(
        str(passthrough_fmu),
        start_values={"discard_at_step": 5},
        output=["steps"],
        stop_time=1.0,
        output_interval=0.1,
    )
    assert res["steps"][-1] == 4
    assert res["time"][-1] == pytest.approx(0.4)


def test_fmu2slave_master_loop_with_state_round_trip(passthrough_fmu, tmp_path):
    md = read_model_description(str(passthrough_fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(passthrough_fmu), str(tmp_path / "x"))
    messages = []

    def logger(env, name, status, category, message):
        messages.append((status, category, message))

    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="pt",
    )
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vrs["gain"]], [0.5])
    fmu.exitInitializationMode()

    def run(t0, n, h=0.05):
        out, t = [], t0
        for k in range(n):
            fmu.setReal([vrs["y"]], [math.cos(3 * t) + k])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t += h
            out.append((fmu.getReal([vrs["u"]])[0], fmu.getInteger([vrs["steps"]])[0]))
        return out, t

    _, t = run(0.0, 10)
    state = fmu.getFMUState()
    blob = fmu.serializeFMUState(state)
    first, _ = run(t, 20)
    fmu.setFMUState(state)
    second, _ = run(t, 20)
    assert first == second
    fmu.freeFMUState(state)
    state2 = fmu.deserializeFMUState(blob)
    fmu.setFMUState(state2)
    third, _ = run(t, 20)
    assert third == first
    fmu.freeFMUState(state2)

    # A bad call surfaces as an exception with fmi2Error, the instance lives on.
    with pytest.raises(FMICallException) as e:
        fmu.setReal([vrs["u"]], [1.0])
    assert e.value.status == 3
    fmu.terminate()
    fmu.freeInstance()


def test_two_instances_are_independent(passthrough_fmu, tmp_path):
    md = read_model_description(str(passthrough_fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(passthrough_fmu), str(tmp_path / "x"))
    fmus = []
    for i in range(2):
        f = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier="passthrough",
            instanceName=f"pt{i}",
        )
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append(f)
    fmus[0].setReal([vrs["y"]], [1.0])
    fmus[1].setReal([vrs["y"]], [2.0])
    assert fmus[0].getReal([vrs["u"]]) == [1.0]
    assert fmus[1].getReal([vrs["u"]]) == [2.0]
    for f in fmus:
        f.terminate()
        f.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)


def test_libcosimpy_runs_the_fmu(passthrough_fmu):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    vrs = value_references(passthrough_fmu)
    execution = CosimExecution.from_step_size(step_size=int(1e7))  # 10 ms in ns
    slave = CosimLocalSlave(fmu_path=str(passthrough_fmu), instance_name="pt")
    index = execution.add_local_slave(local_slave=slave)
    assert index == 0
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    assert execution.real_initial_value(index, vrs["gain"][1], 2.0)
    assert execution.real_initial_value(index, vrs["y"][1], 1.25)
    assert execution.simulate_until(target_time=int(1e9))
    assert observer.last_real_values(index, [vrs["u"][1]]) == [2.5]
    assert observer.last_integer_values(index, [vrs["steps"][1]]) == [100]
    status = execution.status()
    assert status.error_code == 0
