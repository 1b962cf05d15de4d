"""The paper's two experiments through the FMUs (controller FMU + plant FMU, fmpy master loop):
the claims the project stands on."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

from modelfree_py.closed_loop import ControllerFmu, PlantFmu, run
from modelfree_py.examples import LINEAR, NOISE_STD, TANKS


@pytest.fixture(scope="session")
def fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], check=True, capture_output=True)
    return ROOT / "target" / "fmus"


def plant_fmu(fmus, ex, seed):
    return PlantFmu(fmus / ex.plant, dict(ex.plant_start, noise_std=NOISE_STD, noise_seed=seed))


@pytest.mark.parametrize("seed", [1, 2])
def test_linear_example_tracks_and_classical_pid_fails(fmus, seed):
    ipid = run("ipid", ControllerFmu(fmus / LINEAR.controller), plant_fmu(fmus, LINEAR, seed), LINEAR.t_end, LINEAR.h, LINEAR.setpoints)
    assert not ipid.diverged, ipid.error
    assert ipid.metrics["rms_e1"] <= 0.02 and ipid.metrics["rms_e2"] <= 0.02, ipid.metrics
    pid = run("pid", ControllerFmu(fmus / LINEAR.controller, mode=2), plant_fmu(fmus, LINEAR, seed), LINEAR.t_end, LINEAR.h, LINEAR.setpoints)
    for j in (1, 2):
        assert pid.diverged or pid.metrics[f"rms_e{j}"] >= 20 * ipid.metrics[f"rms_e{j}"], (pid.metrics, ipid.metrics)


def test_three_tanks_track_with_pump_limits(fmus):
    r = run("ipi", ControllerFmu(fmus / TANKS.controller), plant_fmu(fmus, TANKS, 7), TANKS.t_end, TANKS.h, TANKS.setpoints)
    assert not r.diverged, r.error
    assert r.metrics["rms_e1"] <= 0.005 and r.metrics["rms_e2"] <= 0.005, r.metrics
    assert np.all(r.u >= 0.0) and np.all(r.u <= 1e-4 + 1e-18)
    # No windup overshoot: once y* has settled, the level never exceeds it by more than 4 sigma.
    settled = r.t > 300.0
    assert np.max(r.y_true[settled, 0] - r.extra["y_ref_used[1]"][settled]) < 4 * NOISE_STD

