"""A linear plant of any size (`plant = "lti"`) packaged as an FMU from its plant.toml by
`package-plant-fmus --config`, in fmpy: it validates, reads back its start values, responds
exactly (zero-order hold) with its input delayed by its dead time, and takes a load on its input
before the dead time."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmubuild import values_differing_from_declared_starts
from modelfree_py.tuning import DEAD_TIME_START

FIRST_ORDER = '''plant = "lti"
[lti]
name = "FirstOrderDeadTime"
description = "K e^(-theta s)/(tau s + 1), K = 2, tau = 1 s"
a = [[-1.0]]
b = [[2.0]]
c = [[1.0]]
'''

COUPLED = '''plant = "lti"
[noise]
std = 0.01
seed = 3
[lti]
name = "Coupled"
a = [[-0.5, 0.3], [0.2, -0.8]]
b = [[1.0, 0.4], [0.5, 2.0]]
c = [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]
x0 = [0.1, -0.2]
dead_time = 0.05
'''


@pytest.fixture(scope="module")
def package(plant_packager, tmp_path_factory):
    exe = plant_packager
    d = tmp_path_factory.mktemp("lti")

    def build(text: str, stem: str):
        cfg = d / f"{stem}.toml"
        cfg.write_text(text)
        out = d / f"{stem}.fmu"
        subprocess.run([str(exe), "--config", str(cfg), "--output", str(out)], check=True, capture_output=True)
        return out

    return build


def test_it_validates_and_reads_back_its_start_values(package):
    for text, stem in ((FIRST_ORDER, "first"), (COUPLED, "coupled")):
        fmu = package(text, stem)
        assert validate_fmu(str(fmu)) == []
        assert values_differing_from_declared_starts(fmu) == []
    md = read_model_description(str(package(COUPLED, "coupled")))
    assert md.coSimulation.modelIdentifier == "Coupled"
    declared = {v.name: v.causality for v in md.modelVariables}
    for name, causality in [("u[2]", "input"), ("load[2]", "input"), ("y[3]", "output"), ("y_true[3]", "output"),
                            ("x0[2]", "parameter"), ("dead_time", "parameter")]:
        assert declared.get(name) == causality, name
    assert "u[3]" not in declared and "x0[3]" not in declared


def test_the_response_is_exact_and_delayed_by_its_dead_time_and_the_load_adds_before_it(package):
    fmu = package(FIRST_ORDER, "first")
    inp = np.array([(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 1.0, 0.0), (0.7, 1.0, 0.0), (0.7, 1.0, 0.5), (3.0, 1.0, 0.5)],
                   dtype=[("time", float), ("u[1]", float), ("load[1]", float)])
    for theta in (0.0, 0.05, 0.3):
        r = simulate_fmu(str(fmu), stop_time=3.0, output_interval=0.01, input=inp, start_values={"dead_time": theta},
                         output=["y_true[1]"])
        t, y = r["time"], r["y_true[1]"]
        exact = (2.0 * (1.0 - np.exp(-np.clip(t - 0.5 - theta, 0.0, None)))
                 + 1.0 * (1.0 - np.exp(-np.clip(t - 0.7 - theta, 0.0, None))))
        assert np.max(np.abs(y - exact)) < 1e-9, theta
        assert np.all(y[t <= 0.5 + theta + 1e-9] == 0.0), theta


def test_a_dead_time_of_no_whole_steps_fails_the_step_with_the_reason(package, built, tmp_path):
    """In a closed loop of `modelfree simulate`: the step is refused (exit 8) and the reason is
    the plant's."""
    _, modelfree = built
    cfg = tmp_path / "siso.toml"
    cfg.write_text(DEAD_TIME_START)
    res = subprocess.run([str(modelfree), "simulate", str(cfg), "--plant", str(package(FIRST_ORDER, "first")), "--stop-time", "1",
                          "--start-value", "plant.dead_time", "0.015", "--output-file", str(tmp_path / "out.csv"), "-q"],
                         capture_output=True, text=True)
    assert res.returncode == 8, res.stderr
    assert "dead_time = 0.015 s is not a whole number of communication steps (step 0.01 s)" in res.stderr, res.stderr
