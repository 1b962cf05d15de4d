"""The runaway diagnostic as a host sees it, through fmpy: the controller FMU's Boolean outputs
u_runaway[i] and its single logRunaway warning, on the paper's linear example (u[2] grows
without bound while y tracks; core/tests/runaway.rs has the silent cases)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from modelfree_build import controller_fmu
from modelfree_py.closed_loop import FmuComponent, PlantFmu

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def plant_fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], check=True, capture_output=True)
    return ROOT / "target" / "fmus"


def setpoints(t: float) -> tuple[float, float]:
    """The issue's run: y1* = 1 from 1 s, y2* = 0.5 from 5 s; y2* = 0.3 from 25 s."""
    return (1.0 if t >= 1.0 else 0.0, (0.3 if t >= 25.0 else 0.5) if t >= 5.0 else 0.0)


def test_u2_runs_away_on_the_linear_example_once_logged(plant_fmus):
    log: list = []
    c = FmuComponent(controller_fmu("linear2x2"), "ctrl_runaway", log=log)
    p = PlantFmu(plant_fmus / "linear2x2.fmu", {"noise_std": 0.01})
    h, t = 0.01, 0.0
    flags, u2, y2 = [], [], []
    try:
        for k in range(3000):
            t = k * h
            y, y_true = p.outputs()
            sp = setpoints(t)
            c.set({"y[1]": y[0], "y[2]": y[1], "setpoint[1]": sp[0], "setpoint[2]": sp[1]})
            u = c.get(["u[1]", "u[2]"])
            flags.append(c.get(["u_runaway[1]", "u_runaway[2]"]))
            if k % 7 == 0:
                # A host that sets an input again at the same instant redoes the sample: the
                # finding must not be logged twice.
                c.set({"y[1]": y[0]})
                c.get(["u[1]"])
            u2.append(u[1])
            y2.append(y_true[1])
            p.set_inputs(u)
            c.do_step(t, h)
            p.step(t, h)
    finally:
        c.close()
        p.close()
    first = next(k for k, f in enumerate(flags) if f[1])
    # References steady from 7 s, blocks of 1.5 s: seen at the fourth block's end (13 s) or
    # the fifth's.
    assert 12.9 <= first * h <= 16.0, first * h
    assert u2[first] < -20.0
    # Latched until the reference moves at 25 s, then clear.
    assert all(f[1] for f in flags[first : int(25.0 / h)])
    assert not flags[int(25.0 / h) + 1][1]
    # u[1] ramps, it does not run away; y2 tracks while u2 runs away.
    assert not any(f[0] for f in flags)
    assert max(abs(y - 0.5) for y in y2[int(8.0 / h) : int(25.0 / h)]) < 0.1
    warnings = [(s, cat, m) for s, cat, m in log if cat == "logRunaway"]
    assert len(warnings) == 1, warnings
    status, _, text = warnings[0]
    assert status == 1  # fmi2Warning
    assert text.startswith("u[2] grows without bound while the references are steady (")
    assert "doubling every" in text and "u_min/u_max" in text
