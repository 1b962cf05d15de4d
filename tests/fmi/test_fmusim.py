"""fmusim, the Reference FMUs' simulator (v0.0.39, built from its source by scripts/fmusim),
runs every FMU of both standards with every FMI call returning OK (#27), and records the same
values from a 3.0 FMU as from its 2.0 build."""

from __future__ import annotations

import csv
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[2]
NAMES = ["controller_linear2x2", "controller_three_tanks", "linear2x2", "three_tanks"]
STOP = {"controller_linear2x2": 2.0, "controller_three_tanks": 20.0, "linear2x2": 2.0, "three_tanks": 20.0}
# Array start values that make every run move: setpoints for the controllers, pump flows
# (m3/s) and inputs for the plants.
START = {"controller_linear2x2": {"setpoint": [1.0, 0.5]}, "controller_three_tanks": {"setpoint": [0.3, 0.2]},
         "linear2x2": {"u": [1.0, 0.5]}, "three_tanks": {"u": [5e-5, 2e-5]}}


@pytest.fixture(scope="module")
def fmusim() -> Path:
    r = subprocess.run([str(ROOT / "scripts" / "fmusim")], capture_output=True, text=True)
    if r.returncode == 3:
        pytest.skip(r.stderr.strip())
    assert r.returncode == 0, r.stderr
    return Path(r.stdout.strip())


@pytest.fixture(scope="module")
def fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], check=True, capture_output=True)
    return ROOT / "target" / "fmus"


def run(fmusim: Path, fmu: Path, version: str, tmp: Path) -> tuple[list[str], dict[str, np.ndarray]]:
    """fmusim on `fmu` (co-simulation) with the start values of START, its FMI call log and
    its CSV by element name: fmusim writes a 3.0 array as one column of space-separated values,
    split here into `u[1]`, `u[2]`, the names of the 2.0 FMU's scalars."""
    calls, out = tmp / f"{fmu.stem}.calls", tmp / f"{fmu.stem}.csv"
    stop = STOP[fmu.stem]
    args = [str(fmusim), "--interface-type", "cs", "--log-fmi-calls", "--fmi-log-file", str(calls),
            "--output-file", str(out), "--stop-time", repr(stop), "--output-interval", repr(stop / 100)]
    for name, values in START[fmu.stem].items():
        if version == "3":
            args += ["--start-value", name, " ".join(map(repr, values))]
        else:
            for k, v in enumerate(values):
                args += ["--start-value", f"{name}[{k + 1}]", repr(v)]
    r = subprocess.run([*args, str(fmu)], capture_output=True, text=True, cwd=tmp)
    assert r.returncode == 0, (fmu, r.stdout, r.stderr)
    with open(out, newline="") as f:
        head, *rows = list(csv.reader(f))
    dims = {v.name: [int(d.start) for d in v.dimensions] for v in read_model_description(str(fmu)).modelVariables}
    cols: dict[str, list[float]] = {}
    for i, name in enumerate(head):
        cells = [row[i].split() for row in rows]
        shape = dims.get(name) if version == "3" else None
        for k in range(len(cells[0])):
            key = name
            if shape:
                key = f"{name}[{','.join(str(j + 1) for j in np.unravel_index(k, shape))}]"
            cols[key] = [float(c[k]) for c in cells]
    return calls.read_text().splitlines(), {n: np.array(v) for n, v in cols.items()}


@pytest.mark.parametrize("version", ["2", "3"])
@pytest.mark.parametrize("name", NAMES)
def test_fmusim_runs_it_with_every_call_ok(fmusim, fmus, name, version, tmp_path):
    fmu = fmus / ("fmi3" if version == "3" else "") / f"{name}.fmu"
    calls, cols = run(fmusim, fmu, version, tmp_path)
    prefix = f"fmi{version}"
    assert any(c.startswith(f"{prefix}DoStep(") for c in calls), calls[:5]
    bad = [c for c in calls if not c.endswith("-> OK")]
    assert calls and not bad, bad[:5]
    assert all(c.startswith(prefix) for c in calls), [c for c in calls if not c.startswith(prefix)][:3]
    assert len(cols["time"]) == 101 and cols["time"][-1] == pytest.approx(STOP[name])
    assert all(np.all(np.isfinite(v)) for v in cols.values())


@pytest.mark.parametrize("name", NAMES)
def test_fmusim_records_the_same_values_from_both_builds(fmusim, fmus, name, tmp_path):
    (tmp_path / "2").mkdir()
    (tmp_path / "3").mkdir()
    _, two = run(fmusim, fmus / f"{name}.fmu", "2", tmp_path / "2")
    _, three = run(fmusim, fmus / "fmi3" / f"{name}.fmu", "3", tmp_path / "3")
    assert sorted(three) == sorted(two)
    moving = [n for n, v in two.items() if n != "time" and np.ptp(v) > 0]
    assert len(moving) >= 2, moving
    for n, v in two.items():
        assert np.array_equal(three[n], v), n
