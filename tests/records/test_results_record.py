"""Results unchanged (issue #26): u and y of the shipped examples and of the plant cases that the
tests record, against the record committed before the plants were moved into product and the
Python twins (python/modelfree_py/plants.py) removed.

The record (tests/records/results.json, written at commit 36e5c47) holds, per run, the SHA-256
of every array (float64, little-endian, C order) and its shape. The Rust results are compared
bit for bit: the plant FMUs in closed loop with the controller FMU (fmpy's master and
``modelfree simulate``), the plant FMUs alone, and the plant crate's own ``simulate`` example
(against the FMU's recorded outputs). The Python twins' results (tests/records/python_twins.npz,
every 10th row and the last, written at the same commit, the last that had the twins) are
compared with what replaced them, the plant FMU, at the twins' tolerance: rtol 1e-9, atol 1e-12
(the Rust plants take log and pow from libm, Python took them from the platform's C library).
Measured when the record was written: the linear plant's outputs differ by at most 1e-11
relative (2.3e-9 absolute on linear_x0, whose outputs grow to ~230), the tanks' by at most
3.5e-13 relative (2 of the 5 tank runs are the same bits), the raw noise by 4.4e-16.

``MODELFREE_WRITE_RECORD=1 pytest tests/records`` rewrites results.json from the current code
(the twins' file cannot be rewritten: the twins are gone).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
RECORD = HERE / "results.json"
TWINS = HERE / "python_twins.npz"
WRITE = os.environ.get("MODELFREE_WRITE_RECORD") == "1"

sys.path.insert(0, str(ROOT / "tests"))
from fmubuild import cargo_build  # noqa: E402
from modelfree_build import cli, controller_fmu  # noqa: E402
from plant_cases import CASES, run_plant_fmu, run_rust_example  # noqa: E402

from modelfree_py import names  # noqa: E402
from modelfree_py.closed_loop import ControllerFmu, PlantFmu, run  # noqa: E402
from modelfree_py.examples import LINEAR, NOISE_STD, TANKS  # noqa: E402


def digest(a) -> dict:
    a = np.ascontiguousarray(np.asarray(a, dtype="<f8"))
    return {"shape": list(a.shape), "sha256": hashlib.sha256(a.tobytes()).hexdigest()}


def _executable(messages, name):
    for m in messages:
        if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == name:
            return Path(m["executable"])
    raise RuntimeError(f"cargo built no {name}")


@pytest.fixture(scope="module")
def plant_fmus() -> dict:
    """target/fmus/{linear2x2,three_tanks}.fmu (linux64: the record does not need the others)."""
    exe = _executable(cargo_build(["--release", "-p", "modelfree-plants", "--lib", "--bin", "package-plant-fmus"]),
                      "package-plant-fmus")
    out = subprocess.run([str(exe)], cwd=ROOT, check=True, capture_output=True, text=True)
    return {Path(p).stem: Path(p) for p in out.stdout.split()}


@pytest.fixture(scope="module")
def rust_example() -> Path:
    """The plant crate's `simulate` example (JSON in, trajectory out)."""
    return _executable(cargo_build(["--release", "-p", PLANT_CRATE, "--example", "simulate"]), "simulate")


#: The Rust crate that holds the plant models.
PLANT_CRATE = "modelfree-plant-models"


# ---------------------------------------------------------------------------------------------
# The shipped examples in closed loop
# ---------------------------------------------------------------------------------------------


def closed_loop_fmpy(ex, plant_fmus, seed=1, mode=0) -> dict:
    """The demo's loop (python/modelfree_py/closed_loop.run): controller FMU + plant FMU."""
    ctrl = controller_fmu(ex.controller.removeprefix("controller_").removesuffix(".fmu"))
    plant = PlantFmu(plant_fmus[ex.plant.removesuffix(".fmu")], dict(ex.plant_start, noise_std=NOISE_STD, noise_seed=seed))
    r = run(ex.key, ControllerFmu(ctrl, mode=mode), plant, ex.t_end, ex.h, ex.setpoints, limit=ex.limit)
    return {"u": r.u, "y": r.y, "y_true": r.y_true}


def closed_loop_simulate(ex, plant_fmus, tmp: Path, seed=1) -> dict:
    """`modelfree simulate` (the Rust master) of the example's configuration on its plant FMU."""
    ref = tmp / f"{ex.key}_ref.csv"
    config = ROOT / "examples" / (ex.controller.removeprefix("controller_").removesuffix(".fmu") + ".toml")
    setpoints = names.elements(names.of_config(cli(), config), "setpoint", "input")
    cols = ex.setpoint_columns(names.qualified("controller", setpoints))
    heads = [k for k in cols if k != "time"]
    ref.write_text("time," + ",".join(heads) + "\n" + "".join(
        f"{t!r}," + ",".join(repr(cols[n][i]) for n in heads) + "\n" for i, t in enumerate(cols["time"])))
    out = tmp / f"{ex.key}.csv"
    args = [str(cli()), "simulate", str(config), "--plant", str(plant_fmus[ex.plant.removesuffix(".fmu")]),
            "--stop-time", repr(ex.t_end), "--step", repr(ex.h), "--input-file", str(ref), "--output-file", str(out), "-q"]
    plant = plant_fmus[ex.plant.removesuffix(".fmu")]
    for k, v in names.expand(names.of_fmu(plant), dict(ex.plant_start, noise_std=NOISE_STD, noise_seed=seed)).items():
        args += ["--start-value", f"plant.{k}", repr(v)]
    subprocess.run(args, check=True, capture_output=True, text=True)
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    col = {n: np.array([float(r[i]) for r in rows[1:]]) for i, n in enumerate(rows[0])}
    pick = lambda fmt, n: np.column_stack([col[fmt.format(k + 1)] for k in range(n)])  # noqa: E731
    ny = 3 if ex.key == "tanks" else 2
    return {"u": pick("controller.u[{}]", 2), "y": pick("plant.y[{}]", ny), "y_true": pick("plant.y_true[{}]", ny)}


# ---------------------------------------------------------------------------------------------
# Computing everything, writing or comparing
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def current(plant_fmus, rust_example, tmp_path_factory) -> dict:
    """Every recorded run, computed by the current code: {run: {array: ndarray}}."""
    tmp = tmp_path_factory.mktemp("record")
    out = {}
    for ex in (LINEAR, TANKS):
        out[f"closed_loop_fmpy/{ex.key}"] = closed_loop_fmpy(ex, plant_fmus)
        out[f"closed_loop_simulate/{ex.key}"] = closed_loop_simulate(ex, plant_fmus, tmp)
    out["closed_loop_fmpy/linear_classical_pid"] = closed_loop_fmpy(LINEAR, plant_fmus, mode=2)
    out["closed_loop_fmpy/linear_seed3_5s"] = closed_loop_fmpy(
        type(LINEAR)(**{**LINEAR.__dict__, "t_end": 5.0}), plant_fmus, seed=3)
    for name, (cfg, h, u) in CASES.items():
        out[f"plant_fmu/{name}"] = run_plant_fmu(plant_fmus[cfg["plant"]], cfg, h, u)
        out[f"plant_crate/{name}"] = run_rust_example(rust_example, cfg, h, u)
    return out


def subsample(a: np.ndarray) -> np.ndarray:
    """Every 10th row and the last."""
    idx = sorted(set(range(0, len(a), 10)) | {len(a) - 1})
    return a[idx]


@pytest.mark.skipif(not WRITE, reason="MODELFREE_WRITE_RECORD=1 rewrites the record")
def test_write_the_record(current):
    RECORD.write_text(json.dumps({run: {k: digest(v) for k, v in arrays.items()} for run, arrays in current.items()},
                                 indent=1, sort_keys=True) + "\n")


@pytest.mark.skipif(WRITE, reason="writing the record")
def test_rust_results_are_bit_for_bit_the_record(current):
    """The closed loops and the plant FMUs: every array's bits as recorded."""
    record = json.loads(RECORD.read_text())
    assert sorted(current) == sorted(record)
    runs = [r for r in current if not r.startswith("plant_crate/")]
    differ = [f"{run}/{k}" for run in runs for k, v in current[run].items() if digest(v) != record[run][k]]
    assert differ == [], f"results moved: {differ}"


@pytest.mark.skipif(WRITE, reason="writing the record")
def test_the_plant_crate_gives_the_recorded_fmu_results(current):
    """The crate's `simulate` example gives the plant FMU's recorded y and y_true on every run.

    When the record was written the example read its JSON input with serde_json's default
    number parser, which missed the last bit of some 17-digit inputs: on 4 of the 9 runs
    (linear_default, linear_variable_steps, linear_x0, tanks_default) the recorded crate
    results are those of slightly other inputs. It now reads them exactly; on the other 5 runs,
    whose inputs were read exactly then too, every recorded array (t, x, the integrator
    counters) must still be the same bits."""
    record = json.loads(RECORD.read_text())
    for name in CASES:
        got, fmu, crate = current[f"plant_crate/{name}"], record[f"plant_fmu/{name}"], record[f"plant_crate/{name}"]
        for k in ("y", "y_true"):
            assert digest(got[k]) == fmu[k], f"plant_crate/{name}/{k}"
        if crate["y"] == fmu["y"] and crate["y_true"] == fmu["y_true"]:
            for k, v in got.items():
                assert digest(v) == crate[k], f"plant_crate/{name}/{k}"


@pytest.mark.skipif(WRITE, reason="writing the record")
def test_the_plant_fmu_gives_the_python_twins_results(current):
    """What the Python twins computed, now computed by the plant FMU: equal to rtol 1e-9."""
    twins = np.load(TWINS)
    for key in twins.files:
        case, array = key.rsplit("/", 1)
        run_key = f"closed_loop_fmpy/{case}" if case == "linear_seed3_5s" else f"plant_fmu/{case}"
        got = subsample(np.asarray(current[run_key][array], dtype=float))
        np.testing.assert_allclose(got, twins[key], rtol=1e-9, atol=1e-12, err_msg=key)
