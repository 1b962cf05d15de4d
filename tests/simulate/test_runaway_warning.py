"""``modelfree simulate`` says, in one warning line on standard error, when the controller's
runaway diagnostic flags an input: on the paper's linear example u[2] (the issue's run), and
nothing on the three tanks over 1000 s."""

from __future__ import annotations

import csv
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LINE = re.compile(r"^warning: controller: u\[2\] grows without bound while the references are steady "
                  r"\((-?[\d.]+) at ([\d.]+) s, settled at \S+, (-?[\d.]+) per s, doubling every ([\d.]+) s\): "
                  r".*u_min/u_max")


def simulate(modelfree: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(modelfree), "simulate", *args], cwd=cwd, capture_output=True, text=True)


def test_the_linear_example_warns_once_on_u2(built, tmp_path):
    fmus, modelfree = built
    (tmp_path / "ref.csv").write_text("time,setpoint[1],setpoint[2]\n0,0,0\n1,1,0\n5,1,0.5\n")
    res = simulate(modelfree, tmp_path, str(ROOT / "examples" / "linear2x2.toml"), "--plant", str(fmus / "linear2x2.fmu"),
                   "--stop-time", "30", "--input-file", "ref.csv", "--start-value", "plant.noise_std", "0.01",
                   "--output-file", "out.csv")
    assert res.returncode == 0, res.stderr
    warnings = [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warnings) == 1, res.stderr
    m = LINE.match(warnings[0])
    assert m, warnings[0]
    u, t, rate, doubling = map(float, m.groups())
    assert 12.9 <= t <= 16.0 and u < -20.0 and rate < 0.0 and 0.5 < doubling < 4.0, m.groups()
    # The CSV's u_runaway[2] turns 1 at the sample the line names.
    with open(tmp_path / "out.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    first = next(float(r["time"]) for r in rows if float(r["controller.u_runaway[2]"]) == 1.0)
    assert abs(first - t) < 0.011, (first, t)
    assert all(float(r["controller.u_runaway[1]"]) == 0.0 for r in rows)


def test_the_three_tanks_over_1000_s_say_nothing(built, tmp_path):
    fmus, modelfree = built
    (tmp_path / "ref.csv").write_text("time,setpoint[1],setpoint[2]\n0,0.2,0.1\n100,0.45,0.1\n400,0.45,0.3\n")
    res = simulate(modelfree, tmp_path, str(ROOT / "examples" / "three_tanks.toml"), "--plant", str(fmus / "three_tanks.fmu"),
                   "--stop-time", "1000", "--input-file", "ref.csv", "--start-value", "plant.noise_std", "0.01",
                   "--start-value", "plant.x0[1]", "0.2", "--start-value", "plant.x0[2]", "0.1",
                   "--start-value", "plant.x0[3]", "0.15", "--output-file", "out.csv")
    assert res.returncode == 0, res.stderr
    assert "warning" not in res.stderr, res.stderr
