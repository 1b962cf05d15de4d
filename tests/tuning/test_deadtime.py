"""Plants with dead time through `modelfree tune --plant` (issue 31; reports/tuning/deadtime.md):
on a first-order plant K e^(-theta s)/(tau s + 1) with theta/tau = 0 ... 0.5 and on an integrating
plant with 0.2 s of dead time, from the same plausible start, the tuner either writes a
configuration whose closed loop (`modelfree simulate`, a setpoint step) is stable and tracks, or
refuses, writing nothing, with a message that names the dead time. Never a written configuration
that does not track. And the plant model itself: its dead time is whole steps of held input."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))
from modelfree_py import tuning as T  # noqa: E402


@pytest.fixture(scope="session")
def modelfree() -> Path:
    """target/release/modelfree, built (or the executable $MODELFREE_EXE names, as it is)."""
    if not os.environ.get("MODELFREE_EXE"):
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "modelfree-cli"], cwd=ROOT, check=True,
                       capture_output=True)
    return T.modelfree_exe()


@pytest.fixture(scope="session")
def cases(tmp_path_factory) -> dict:
    return {dc.case.key: dc for dc in T.dead_time_cases(tmp_path_factory.mktemp("plants"))}


# integrating_a1: the integrating plant with tune_amplitude 1 (0.5 in the others).
@pytest.mark.parametrize("key", [f"fopdt_{r:g}" for r in T.FOPDT_RATIOS] + ["integrating", "integrating_a1"])
def test_a_plant_with_dead_time_gets_a_loop_that_tracks_or_a_refusal_that_names_the_dead_time(modelfree, cases, tmp_path, key):
    case = cases[key].case
    tuned = T.tune(case, tmp_path)
    written = tmp_path / f"{key}_tuned.toml"
    if not tuned.ok:
        # (b) refused: a non-zero exit, nothing written, and the reason is the dead time.
        assert not written.exists()
        assert "dead time" in tuned.message.lower(), tuned.message
        return
    # (a) a tuned configuration: its closed loop on the plant is stable and tracks a setpoint step.
    ok, summary = T.tracks_step(case, written.read_text(), tmp_path, ref_at=1.0, step=1.0)
    assert ok, summary


@pytest.mark.parametrize("seed", range(1, 7))
def test_on_a_second_order_plant_with_dead_time_no_seed_writes_a_loop_that_does_not_track(modelfree, cases, tmp_path, seed):
    # (s + 1)(0.3 s + 1) with 0.2 s of dead time: a lag as fast as the dead time, which the
    # ultra-local model does not have. Refusals are fine; a written loop must track.
    case = cases["second_order"].case
    tuned = T.tune(case, tmp_path, seed=seed)
    written = tmp_path / f"{case.key}_tuned.toml"
    if not tuned.ok:
        assert not written.exists()
        return
    ok, summary = T.tracks_step(case, written.read_text(), tmp_path, ref_at=1.0, step=1.0)
    assert ok, summary


def test_a_check_that_settles_and_then_oscillates_is_refused(modelfree, cases, tmp_path):
    # Seed 2: the loop settles within its check segment (|e| under a quarter of the step over
    # its last fifth) and then oscillates into u's limits while the reference holds.
    tuned = T.tune(cases["second_order"].case, tmp_path, seed=2)
    assert not tuned.ok
    assert "did not stay settled while the references held" in tuned.message, tuned.message
    t, y, ref = tuned.check["time"], tuned.check["plant.y_true[1]"], tuned.check["controller.y_ref[1]"]
    last = t >= t[-1] - 10.0
    assert np.max(np.abs(y[last] - ref[last])) > 0.5, "the recorded check does oscillate at its end"


def test_the_plant_delays_its_input_by_its_dead_time_exactly(cases):
    """The first-order plant's y_true against the exact response to a step of u at 0.5 s, delayed
    by theta (whole steps of 0.01 s), and with a load step of 0.5 added to u at 0.7 s."""
    from fmpy import simulate_fmu

    inp = np.array([(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 1.0, 0.0), (0.7, 1.0, 0.0), (0.7, 1.0, 0.5), (3.0, 1.0, 0.5)],
                   dtype=[("time", float), ("u[1]", float), ("load[1]", float)])
    for theta in (0.0, 0.05, 0.3):
        r = simulate_fmu(str(cases["fopdt_0"].case.plant), stop_time=3.0, output_interval=0.01, input=inp,
                         start_values={"dead_time": theta}, output=["y_true[1]"])
        t, y = r["time"], r["y_true[1]"]
        exact = (2.0 * (1.0 - np.exp(-np.clip(t - 0.5 - theta, 0.0, None)))
                 + 1.0 * (1.0 - np.exp(-np.clip(t - 0.7 - theta, 0.0, None))))
        assert np.max(np.abs(y - exact)) < 1e-9, theta
        assert np.all(y[t <= 0.5 + theta + 1e-9] == 0.0), theta


def test_a_dead_time_that_is_not_whole_steps_stops_the_run_with_the_reason(modelfree, cases, tmp_path):
    case = cases["fopdt_0"].case
    cfg = tmp_path / "simc.toml"
    cfg.write_text(case.baseline)
    res = T._run(["simulate", cfg, "--plant", case.plant, "--stop-time", 1.0, "--start-value", "plant.dead_time", "0.015",
                  "--output-file", tmp_path / "out.csv", "-q"], tmp_path)
    assert res.returncode == 8, res.stderr
    assert "dead_time = 0.015 s is not a whole number of communication steps (step 0.01 s)" in res.stderr, res.stderr


def test_the_simc_baseline_is_the_textbook_pi(modelfree, cases, tmp_path):
    """The report's SIMC PI runs as the controller FMU's classical mode (alpha = 1, Kp = Kc, Ki =
    Kc/tau_I): it is u = Kc e + (Kc/tau_I) int e (e = y_ref_used - y, the integral summed before
    u, clamped to +-10), bit for bit, as a Python loop on the same plant FMU and noise shows."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    dc = cases["fopdt_0.2"]
    run = T.step_scenario(dc.case, dc.case.baseline, "simc", tmp_path, 24.0, 2.0, 1.0, 12.0, 0.5)
    md = read_model_description(str(dc.case.plant))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    plant = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(dc.case.plant)), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="plant")
    plant.instantiate()
    plant.setupExperiment(startTime=0.0)
    plant.enterInitializationMode()
    plant.setReal([vr["noise_std"], vr["dead_time"]], [T.NOISE_STD, dc.theta])
    plant.setInteger([vr["noise_seed"]], [1])
    plant.exitInitializationMode()
    h, ki, integ, y_true = 0.01, dc.kc / dc.tau_i, 0.0, []
    for k, t in enumerate(run["t"]):
        y = plant.getReal([vr["y[1]"]])[0]
        y_true.append(plant.getReal([vr["y_true[1]"]])[0])
        e = run["y_ref"][k] - y
        integ += ki * e * h
        plant.setReal([vr["u[1]"], vr["load[1]"]], [min(10.0, max(-10.0, dc.kc * e + integ)), 0.5 if t >= 12.0 else 0.0])
        if k < len(run["t"]) - 1:
            plant.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    plant.terminate()
    plant.freeInstance()
    assert np.array_equal(np.array(y_true), run["y"])
