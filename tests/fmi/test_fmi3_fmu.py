"""The FMI 3.0 FMUs (#27): what fmpy sees of them, what their libraries export, and that the
controller computes the same u, to the last bit, as its FMI 2.0 build.

scripts/build-fmus writes the 3.0 FMUs to target/fmus/fmi3/ beside the 2.0 ones (the controller
of each example with `modelfree package --fmi-version 3`, both plants with package-plant-fmus
--fmi-version 3)."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import zipfile
from pathlib import Path

import fmpy
import fmpy.fmi3
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from modelfree_py import names
from modelfree_py.closed_loop import ControllerFmu, PlantFmu, run
from modelfree_py.examples import LINEAR, NOISE_STD, TANKS

ROOT = Path(__file__).resolve().parents[2]
HEADER = Path(fmpy.__file__).parent / "c-code" / "fmi3FunctionTypes.h"
NAMES = ["controller_linear2x2", "controller_three_tanks", "linear2x2", "three_tanks"]


@pytest.fixture(scope="module")
def fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], check=True, capture_output=True)
    return ROOT / "target" / "fmus"


def header_functions() -> set[str]:
    """Every function of the FMI 3.0 headers (fmpy's copy): one `fmi3XXXTYPE` typedef each."""
    names = set(re.findall(r"typedef\s+[\w\s*]+?\b(fmi3\w+)TYPE\s*\(", HEADER.read_text()))
    assert len(names) == 75, sorted(names)
    return names


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validates_and_reads_it(fmus, name):
    fmu = fmus / "fmi3" / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu), validate=True)
    assert md.fmiVersion == "3.0" and md.coSimulation is not None and md.modelExchange is None
    assert md.instantiationToken


@pytest.mark.parametrize("name", NAMES)
def test_the_library_exports_exactly_the_header_functions(fmus, name, tmp_path):
    with zipfile.ZipFile(fmus / "fmi3" / f"{name}.fmu") as z:
        libs = [n for n in z.namelist() if n.startswith("binaries/x86_64-linux/") and n.endswith(".so")]
        assert len(libs) == 1, z.namelist()
        so = tmp_path / "lib.so"
        so.write_bytes(z.read(libs[0]))
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], check=True, capture_output=True, text=True).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.split()[-1].startswith("fmi")}
    assert exported == header_functions()


@pytest.mark.parametrize("name", NAMES)
def test_layout_platform_tuples_and_licences(fmus, name):
    with zipfile.ZipFile(fmus / "fmi3" / f"{name}.fmu") as z:
        entries = set(z.namelist())
    folders = {n.split("/")[1] for n in entries if n.startswith("binaries/") and n.count("/") == 2 and not n.endswith("/")}
    assert "x86_64-linux" in folders and folders <= {"x86_64-linux", "x86_64-windows", "aarch64-linux"}, folders
    with zipfile.ZipFile(fmus / f"{name}.fmu") as z:
        two = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") == 2 and not n.endswith("/")}
    # The same platforms as the 2.0 FMU, under their 3.0 names.
    tuples = {"linux64": "x86_64-linux", "win64": "x86_64-windows", "aarch64-linux": "aarch64-linux"}
    assert folders == {tuples[f] for f in two}
    for doc in ("documentation/index.html", "documentation/licenses/LICENSE-MIT",
                "documentation/licenses/LICENSE-APACHE", "documentation/licenses/THIRD-PARTY-NOTICES.md"):
        assert doc in entries, doc


@pytest.mark.parametrize("name", NAMES)
def test_every_start_value_reads_back_right_after_instantiation(fmus, name, tmp_path):
    """Instantiated, then initialization mode (the first state in which FMI 3.0 allows a get;
    nothing is set): every declared start, arrays whole, reads back exactly, and finite."""
    fmu = fmus / "fmi3" / f"{name}.fmu"
    md = read_model_description(str(fmu))
    d = fmpy.extract(str(fmu), unzipdir=str(tmp_path / "x"))
    s = fmpy.fmi3.FMU3Slave(guid=md.instantiationToken, unzipDirectory=d,
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="starts")
    s.instantiate()
    s.enterInitializationMode()
    problems, seen = [], 0
    for v in md.modelVariables:
        if v.start is None or v.type == "String":
            continue
        start = str(v.start).split()
        if v.type == "Float64":
            got, want = list(s.getFloat64([v.valueReference], nValues=len(start))), [float(x) for x in start]
            ok = got == want and np.all(np.isfinite(got))
        elif v.type == "Int32":
            got, want = list(s.getInt32([v.valueReference], nValues=len(start))), [int(x) for x in start]
            ok = got == want
        else:
            got = [bool(b) for b in s.getBoolean([v.valueReference], nValues=len(start))]
            want = [x in ("true", "1") for x in start]
            ok = got == want
        seen += 1
        if not ok:
            problems.append(f"{v.name}: declared {start}, read {got}")
    s.freeInstance()
    assert seen and not problems, problems


def coupled_variant(tmp_path) -> tuple[Path, Path]:
    """The linear example with a coupled alpha, packaged as 2.0 and 3.0."""
    text = (ROOT / "examples" / "linear2x2.toml").read_text()
    coupled = text.replace("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[10.0, 2.0], [1.0, 10.0]]")
    assert coupled != text
    cfg = tmp_path / "coupled.toml"
    cfg.write_text(coupled)
    exe = ROOT / "target" / "release" / "modelfree"
    out = []
    for v in ("2", "3"):
        fmu = tmp_path / f"coupled_fmi{v}.fmu"
        subprocess.run([exe, "package", cfg, "--fmi-version", v, "--platforms", "linux64", "-o", fmu], check=True, capture_output=True)
        out.append(fmu)
    return out[0], out[1]


@pytest.mark.parametrize("example", ["linear", "tanks", "coupled"])
def test_u_is_bit_for_bit_that_of_the_fmi2_build_in_any_mix(fmus, example, tmp_path):
    ex = TANKS if example == "tanks" else LINEAR
    if example == "coupled":
        c2, c3 = coupled_variant(tmp_path)
    else:
        c2, c3 = fmus / ex.controller, fmus / "fmi3" / ex.controller
    p2, p3 = fmus / ex.plant, fmus / "fmi3" / ex.plant
    runs = {}
    for key, (c, p) in {"2/2": (c2, p2), "3/3": (c3, p3), "3/2": (c3, p2), "2/3": (c2, p3)}.items():
        plant = PlantFmu(p, dict(ex.plant_start, noise_std=NOISE_STD, noise_seed=5))
        runs[key] = run(key, ControllerFmu(c), plant, ex.t_end, ex.h, ex.setpoints)
        assert not runs[key].diverged, (key, runs[key].error)
    ref = runs["2/2"]
    assert len(ref.t) == round(ex.t_end / ex.h)
    def bits(x):  # booleans (u_runaway) as 0.0/1.0: fmpy gives 2.0 ones as ints, 3.0 ones as bools
        return np.asarray(x, dtype=np.float64).view(np.uint64)

    for key, r in runs.items():
        assert np.array_equal(bits(r.u), bits(ref.u)), key
        assert np.array_equal(bits(r.y_true), bits(ref.y_true)), key
        assert r.extra.keys() == ref.extra.keys()
        for name, values in ref.extra.items():
            assert np.array_equal(bits(r.extra[name]), bits(values)), (key, name)


def test_simulate_fmu_runs_the_3_0_controller_with_array_inputs(fmus):
    fmu = fmus / "fmi3" / "controller_linear2x2.fmu"
    r = fmpy.simulate_fmu(str(fmu), stop_time=0.5, output_interval=0.01, start_values={"mode": 2}, output=["u", "y_f"])
    assert len(r) == 51 and np.all(np.isfinite(r["u"]))


MIXES = {"2/2": ("", ""), "3/3": ("fmi3", "fmi3"), "3/2": ("fmi3", ""), "2/3": ("", "fmi3")}


def simulate(args: list, cwd: Path) -> subprocess.CompletedProcess:
    exe = ROOT / "target" / "release" / "modelfree"
    return subprocess.run([exe, "simulate", *map(str, args)], cwd=cwd, capture_output=True, text=True)


def read_columns(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        head, *rows = list(csv.reader(f))  # names such as `alpha[1,2]` are quoted
    data = np.array(rows, dtype=np.float64)
    return {n: data[:, i] for i, n in enumerate(head)}


@pytest.mark.parametrize("example", ["linear", "tanks"])
def test_modelfree_simulate_runs_3_0_fmus_as_their_2_0_builds_in_any_mix(fmus, example, tmp_path):
    """`modelfree simulate` imports 3.0 FMUs: the arrays' elements go by their 2.0 names
    (`plant.y[1]`), an Int32 start value (`controller.mode`) and the setpoint table reach them,
    and every recorded column equals the 2.0 run's to the last bit (a 3.0 FMU declares its
    variables array by array, so only the column order differs)."""
    ex = TANKS if example == "tanks" else LINEAR
    table = tmp_path / "setpoints.csv"
    cols = ex.setpoint_columns(names.elements(names.of_fmu(fmus / ex.controller), "setpoint", "input"))
    table.write_text("\n".join(",".join(map(repr, r)) if i else ",".join(r) for i, r in enumerate([list(cols), *zip(*cols.values())])) + "\n")
    runs = {}
    for key, (c, p) in MIXES.items():
        out = tmp_path / f"{key.replace('/', '_')}.csv"
        args = [fmus / c / ex.controller, "--plant", fmus / p / ex.plant, "--stop-time", ex.t_end, "--step", ex.h,
                "--input-file", table, "--output-file", out, "--start-value", "controller.mode", 3,
                "--start-value", "plant.noise_std", NOISE_STD, "--start-value", "plant.noise_seed", 5, "-q"]
        for k, v in names.expand(names.of_fmu(fmus / p / ex.plant), ex.plant_start).items():
            args += ["--start-value", f"plant.{k}", v]
        r = simulate(args, tmp_path)
        assert r.returncode == 0, (key, r.stderr)
        runs[key] = read_columns(out)
    ref = runs["2/2"]
    assert len(ref["time"]) == round(ex.t_end / ex.h) + 1
    assert np.all(np.isfinite(ref["controller.u[1]"])) and np.ptp(ref["plant.y[1]"]) > 0
    for key, cols in runs.items():
        assert sorted(cols) == sorted(ref), key
        for name, values in ref.items():
            assert np.array_equal(cols[name].view(np.uint64), values.view(np.uint64)), (key, name)


def test_a_batch_on_3_0_fmus_restores_their_state_and_equals_the_2_0_batch(fmus, tmp_path):
    """`--batch` keeps each 3.0 instance and restores its state after instantiation
    (fmi3GetFMUState / fmi3SetFMUState) for the next run: the metrics equal fresh instances'
    and the 2.0 FMUs', run by run."""
    lines = [
        '{"id": 1, "stop_time": 5, "inputs": {"time": [0, 1], "controller.setpoint[1]": [0, 1]}}',
        '{"id": 2, "stop_time": 5, "start_values": {"controller.Kp[2]": 2, "plant.noise_std": 0.01},'
        ' "inputs": {"time": [0, 2], "controller.setpoint[2]": [0, -1]}}',
        '{"id": 3, "stop_time": 3, "inputs": {"time": [0, 1], "controller.setpoint[2]": [0, 0.5]}}',
    ]
    runs = tmp_path / "runs.jsonl"
    runs.write_text("\n".join(line[:-1] + ', "metrics": {"rms": {"rms": ["controller.u[1]", "controller.u[2]"]}, '
                              '"max": {"max_abs": ["plant.y[2]"]}}}' for line in lines) + "\n")
    results = {}
    for key, fresh in [("2/2", []), ("3/3", []), ("3/3 fresh", ["--fresh-instances"])]:
        c, p = MIXES[key.split()[0]]
        r = simulate([fmus / c / LINEAR.controller, "--plant", fmus / p / LINEAR.plant, "--batch", runs, "-q", *fresh], tmp_path)
        assert r.returncode == 0, (key, r.stderr)
        results[key] = [{k: v for k, v in json.loads(line).items() if k in ("id", "status", "metrics", "points")}
                        for line in r.stdout.splitlines()]
    assert [r["id"] for r in results["2/2"]] == [1, 2, 3]
    assert all(r["metrics"]["rms"] > 0 for r in results["2/2"]), results["2/2"]
    assert results["3/3"] == results["2/2"] and results["3/3 fresh"] == results["2/2"]
