"""The plant FMUs (target/fmus/linear2x2.fmu, three_tanks.fmu) against fmpy's checks; their
results against the plant crate's are in test_plant_fmu_vs_crate.py."""

import shutil

import fmpy
from fmpy.validation import validate_fmu
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from fmubuild import values_differing_from_declared_starts


class Fmu:
    """A co-simulation instance driven step by step through fmpy's FMU2Slave."""

    def __init__(self, path, unzip_dir=None, real_params=None, int_params=None):
        self.md = read_model_description(str(path))
        self.dir = unzip_dir or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="plant",
        )
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        for name, value in (real_params or {}).items():
            self.slave.setReal([self.vr[name]], [value])
        for name, value in (int_params or {}).items():
            self.slave.setInteger([self.vr[name]], [value])
        self.slave.exitInitializationMode()
        self.t = 0.0
        self.n_out = sum(1 for v in self.md.modelVariables if v.name.startswith("y["))

    def get(self, prefix):
        return self.slave.getReal([self.vr[f"{prefix}[{i + 1}]"] for i in range(self.n_out)])

    def run(self, u_seq, h):
        """Returns the measured outputs (first row before any step) and the true outputs."""
        y, yt = [self.get("y")], [self.get("y_true")]
        for u in u_seq:
            self.slave.setReal([self.vr["u[1]"], self.vr["u[2]"]], list(map(float, u)))
            self.slave.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
            self.t += h
            y.append(self.get("y"))
            yt.append(self.get("y_true"))
        return np.array(y), np.array(yt)

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.mark.parametrize("name", ["linear2x2", "three_tanks"])
def test_validate_fmu_reports_nothing(plant_fmus, name):
    assert validate_fmu(str(plant_fmus[name])) == []


@pytest.mark.parametrize("name", ["linear2x2", "three_tanks"])
def test_every_start_value_reads_back_right_after_instantiation(plant_fmus, name):
    assert values_differing_from_declared_starts(plant_fmus[name]) == []


@pytest.mark.parametrize("name", ["linear2x2", "three_tanks"])
def test_model_description_variables(plant_fmus, name):
    md = read_model_description(str(plant_fmus[name]))
    names = {v.name for v in md.modelVariables}
    n = 3 if name == "three_tanks" else 2
    assert {"u[1]", "u[2]", "noise_std", "noise_seed"} <= names
    assert {f"y[{i + 1}]" for i in range(n)} <= names
    assert (f"y[{n + 1}]" in names) is False
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    assert all(v.variability == "fixed" for v in params)
    if name == "three_tanks":
        assert {"S", "Sp", "g", "mu1", "mu2", "mu3", "height", "q_max", "x0[3]"} <= names
        start = {v.name: v.start for v in md.modelVariables}
        assert float(start["mu2"]) == 0.675 and float(start["S"]) == 0.0154
    else:
        assert "x0[11]" in names


def test_linear_fmu_moves_without_noise_by_default(plant_fmus):
    rng = np.random.default_rng(7)
    u = np.column_stack([0.05 * rng.standard_normal(800), 0.01 * rng.standard_normal(800)])
    fmu = Fmu(plant_fmus["linear2x2"])
    try:
        y, yt = fmu.run(u, 0.01)
    finally:
        fmu.close()
    assert np.array_equal(y, yt), "noise std 0"
    assert np.max(np.abs(y)) > 0.1


def test_three_tanks_fmu_fills_and_applies_the_clamped_flows(plant_fmus):
    rng = np.random.default_rng(8)
    u = rng.uniform(-2e-5, 1.3e-4, size=(2000, 2))
    fmu = Fmu(plant_fmus["three_tanks"])
    try:
        y, _ = fmu.run(u, 0.1)
        applied = fmu.slave.getReal([fmu.vr["u_applied[1]"], fmu.vr["u_applied[2]"]])
    finally:
        fmu.close()
    assert np.max(y[:, 0]) > 0.05, "the tanks fill"
    assert applied == [min(max(v, 0.0), 1e-4) for v in u[-1]]


def test_parameters_and_noise_are_applied(plant_fmus):
    rng = np.random.default_rng(9)
    u = rng.uniform(0.0, 1e-4, size=(500, 2))
    real = {"mu2": 0.4, "q_max": 8e-5, "x0[1]": 0.3, "x0[3]": 0.1, "noise_std": 0.01}
    fmu = Fmu(plant_fmus["three_tanks"], real_params=real, int_params={"noise_seed": -17})
    try:
        y, yt = fmu.run(u, 0.2)
        applied = fmu.slave.getReal([fmu.vr["u_applied[1]"], fmu.vr["u_applied[2]"]])
    finally:
        fmu.close()
    assert list(yt[0]) == [0.3, 0.0, 0.1]
    assert applied == [min(v, 8e-5) for v in u[-1]], "q_max = 8e-5"
    assert np.std(y - yt) == pytest.approx(0.01, rel=0.1)


@pytest.mark.parametrize("name", ["linear2x2", "three_tanks"])
@pytest.mark.parametrize("serialize", [False, True])
def test_state_save_restore_bit_identical(plant_fmus, name, serialize):
    scale = 1e-4 if name == "three_tanks" else 0.1
    rng = np.random.default_rng(10)
    u = scale * rng.uniform(0.0, 1.0, size=(60, 2))
    fmu = Fmu(plant_fmus[name], real_params={"noise_std": 0.01})
    try:
        fmu.run(u[:20], 0.05)
        state = fmu.slave.getFMUstate()
        if serialize:
            blob = fmu.slave.serializeFMUstate(state)
            fmu.slave.freeFMUstate(state)
            state = fmu.slave.deSerializeFMUstate(blob)
        t_saved = fmu.t
        first, _ = fmu.run(u[20:], 0.05)
        fmu.slave.setFMUstate(state)
        fmu.t = t_saved
        second, _ = fmu.run(u[20:], 0.05)
        fmu.slave.freeFMUstate(state)
    finally:
        fmu.close()
    assert np.array_equal(first, second)
    assert not np.array_equal(first[1], first[2]), "the run moves"


def test_missing_config_falls_back_to_guid_and_mismatch_refused(plant_fmus, tmp_path):
    # Without resources/plant.toml the default FMU still finds its plant from the GUID.
    d = extract(str(plant_fmus["three_tanks"]), unzipdir=str(tmp_path / "a"))
    (tmp_path / "a" / "resources" / "plant.toml").unlink()
    fmu = Fmu(plant_fmus["three_tanks"], unzip_dir=d)
    try:
        y, _ = fmu.run([[1e-4, 0.0]] * 10, 1.0)
    finally:
        fmu.close()
    assert y[-1][0] > 0.0
    # A plant.toml that does not match the modelDescription's GUID is refused.
    d = extract(str(plant_fmus["three_tanks"]), unzipdir=str(tmp_path / "b"))
    cfg = tmp_path / "b" / "resources" / "plant.toml"
    cfg.write_text('plant = "three_tanks"\n[noise]\nstd = 0.5\n')
    md = read_model_description(str(plant_fmus["three_tanks"]))
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=d, modelIdentifier="three_tanks", instanceName="x"
    )
    with pytest.raises(Exception):
        slave.instantiate()


def test_default_experiment_runs_with_fmpy_simulate(plant_fmus):
    res = fmpy.simulate_fmu(
        str(plant_fmus["three_tanks"]),
        stop_time=50.0,
        start_values={"x0[1]": 0.2},
        output=["y[1]", "y[2]", "y[3]"],
    )
    assert res["y[1]"][0] == 0.2
    assert np.all(np.diff(res["y[1]"]) <= 0.0), "tank 1 only drains with the pumps off"
    assert res["y[3]"][-1] > 0.0
