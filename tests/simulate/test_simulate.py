"""``modelfree simulate`` (the Rust co-simulation master) on the shipped plant FMUs: it
reproduces the demo's table, the fmpy master's results to the last bit, and stops cleanly at
a step the plant refuses."""

from __future__ import annotations

import csv
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from modelfree_py import names
from modelfree_py.closed_loop import Result
from modelfree_py.demo import COLUMNS, fmt, run_example
from modelfree_py.examples import LINEAR, NOISE_STD, TANKS, Example

ROOT = Path(__file__).resolve().parents[2]


def write_inputs(path: Path, columns: dict[str, list[float]]) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(columns))
        w.writerows(zip(*columns.values()))
    return path


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def simulate(modelfree: Path, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(modelfree), "simulate", *args], cwd=cwd, capture_output=True, text=True)


def demo_run_through_simulate(built, tmp: Path, ex: Example, mode: int, name: str, seed: int = 1) -> Result:
    """The demo's closed loop of the controller FMU (``mode``) on the example, run by
    ``modelfree simulate`` from the example's configuration (packaged on the fly), and the
    demo's metrics computed from the CSV by the demo's own code (``Result.compute_metrics``)."""
    fmus, modelfree = built
    config = ROOT / "examples" / (ex.controller.removeprefix("controller_").removesuffix(".fmu") + ".toml")
    setpoints = names.elements(names.of_fmu(fmus / ex.controller), "setpoint", "input")
    ref = write_inputs(tmp / f"{ex.key}_ref.csv", ex.setpoint_columns(setpoints))
    out = tmp / f"{ex.key}_{mode}.csv"
    start = names.expand(names.of_fmu(fmus / ex.plant), dict(ex.plant_start, noise_std=NOISE_STD, noise_seed=seed))
    args = [str(config), "--plant", str(fmus / ex.plant), "--stop-time", repr(ex.t_end), "--step", repr(ex.h),
            "--input-file", str(ref), "--output-file", str(out), "--start-value", "controller.mode", str(mode)]
    for k, v in start.items():
        args += ["--start-value", f"plant.{k}", repr(v)]
    res = simulate(modelfree, args, tmp)
    assert res.returncode == 0, res.stderr
    head, data = read_csv(out)
    col = {n: data[:, i] for i, n in enumerate(head)}
    # The demo records the points at which a step starts (not the stop time), and stops a run
    # at the first point whose noise-free output leaves |y| <= limit (or any value is not
    # finite), without recording it.
    n = len(data) - 1
    assert col["time"][-1] == ex.t_end and n == round(ex.t_end / ex.h)
    y_true = np.column_stack([col["plant.y_true[1]"], col["plant.y_true[2]"]])[:n]
    u = np.column_stack([col["controller.u[1]"], col["controller.u[2]"]])[:n]
    bad = ~np.isfinite(y_true).all(axis=1) | (np.abs(y_true).max(axis=1) > ex.limit) | ~np.isfinite(u).all(axis=1)
    stop = int(np.argmax(bad)) if bad.any() else n
    y = np.column_stack([col["plant.y[1]"], col["plant.y[2]"]])[:stop]
    extra = {f"y_ref_used[{j}]": col[f"controller.y_ref_used[{j}]"][:stop] for j in (1, 2)}
    r = Result(name, col["time"][:stop], y, y_true[:stop], u[:stop], extra, bool(bad.any()))
    r.compute_metrics(2)
    return r


def committed_rows() -> dict[tuple[str, str], list[str]]:
    """The committed demo table (reports/demo/results.md): (example, controller) -> cells."""
    rows = {}
    for line in (ROOT / "reports" / "demo" / "results.md").read_text().splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[(cells[0], cells[1])] = cells[2:]
    return rows


def same(a: float, b: float, rel: float = 1e-12) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if math.isinf(a) or math.isinf(b) or math.isnan(a) or math.isnan(b):
        return a == b or (math.isnan(a) and math.isnan(b))
    return abs(a - b) <= rel * max(abs(a), abs(b))


@pytest.mark.parametrize("ex", [LINEAR, TANKS], ids=["linear", "tanks"])
def test_simulate_reproduces_the_demo_table(built, tmp_path, ex):
    fmus, _ = built
    demo = run_example(ex, fmus)[:2]  # the rows of the controller FMU (iPID / classical PID)
    committed = committed_rows()
    for mode, d in zip((0, 2), demo):
        r = demo_run_through_simulate(built, tmp_path, ex, mode, d.name)
        for c in COLUMNS:
            # The same FMUs in both masters: the same numbers, to the last bit.
            assert same(r.metrics[c], d.metrics[c], rel=0.0), (ex.key, d.name, c, r.metrics[c], d.metrics[c])
        assert r.diverged == d.diverged and len(r.t) == len(d.t)
        # And the table the demo printed and committed.
        assert [fmt(r.metrics[c]) for c in COLUMNS] == committed[(ex.key, d.name)], (ex.key, d.name)


def test_a_step_the_plant_refuses_ends_the_csv_at_the_last_good_point(built, passthrough_fmu, tmp_path):
    _, modelfree = built
    out = tmp_path / "out.csv"
    args = [str(ROOT / "examples" / "linear2x2.toml"), "--plant", str(passthrough_fmu), "--stop-time", "1",
            "--connect", "controller.u[1]=plant.y", "--connect", "plant.u=controller.y[1]",
            "--start-value", "plant.discard_at_step", "5", "--output-file", str(out)]
    res = simulate(modelfree, args, tmp_path)
    assert res.returncode == 8, res.stderr
    assert "note: controller.y[2] is not connected: the plant has no Real output y[2]" in res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("error: the plant refused the step from t = 0.04 s (h = 0.01 s): fmi2Discard: "
                           "fmi2DoStep: discard_at_step = 5 reached at t = 0.04"), res.stderr
    assert f"{out}: ends at the last good point (5 points)" in res.stderr
    head, data = read_csv(out)
    assert head[0] == "time" and "plant.u" in head
    assert list(data[:, 0]) == [0.0, 0.01, 0.02, 0.03, 0.04]


FIRST_ORDER = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class FirstOrder(Fmi2Slave):
    """dy/dt = (K u - y) / tau, explicit Euler over each communication step."""

    author = "modelfree tests"
    description = "first-order lag"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.K, self.tau, self.u, self.y = 2.0, 0.5, 0.0, 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("K", causality=Fmi2Causality.parameter))
        self.register_variable(Real("tau", causality=Fmi2Causality.parameter))

    def do_step(self, current_time, step_size):
        self.y += step_size * (self.K * self.u - self.y) / self.tau
        return True
'''

SISO = '''
name = "siso_loop"
sample_period = 0.01
alpha = [[5.0]]
reference = "generator"
[[channel]]
order = 1
Kp = 2.0
transition_time = 1.0
[channel.estimator]
window = 0.1
[[input]]
u_min = -10.0
u_max = 10.0
'''


def first_order_fmu(tmp_path: Path) -> Path:
    """FIRST_ORDER exported with pythonfmu into ``tmp_path``, beside the SISO configuration."""
    import sys

    (tmp_path / "firstorder.py").write_text(FIRST_ORDER)
    res = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", "firstorder.py", "-d", str(tmp_path)],
                         cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    (tmp_path / "siso.toml").write_text(SISO)
    return tmp_path / "FirstOrder.fmu"


def test_a_pythonfmu_plant_without_libpython_names_the_cure(built, tmp_path):
    """Run without libpython preloaded, the pythonfmu plant's binary does not load: the error
    is one line that says so and gives the command that preloads it, and that command works."""
    import os
    import sysconfig

    _, modelfree = built
    fmu = first_order_fmu(tmp_path)
    args = [str(modelfree), "simulate", "siso.toml", "--plant", str(fmu), "--stop-time", "1", "--connect",
            "plant.y=controller.y[1]", "--connect", "controller.u[1]=plant.u", "--output-file", "out.csv"]
    env = {k: v for k, v in os.environ.items() if k != "LD_PRELOAD"}
    res = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, env=env)
    assert res.returncode == 1, res.stderr
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith(f"error: {fmu}: ") and "binaries/linux64/FirstOrder.so: undefined symbol: " in line, line
    assert "the binary needs libpython" in line, line
    cure = line.split("run the command again with libpython preloaded, ", 1)[1]
    assert cure.startswith("LD_PRELOAD=$(python3 -c 'import sysconfig") and cure.endswith(" <command>"), line
    # The cure as the user types it, with the python3 this test runs under first on the PATH.
    python_dir = str(Path(sysconfig.get_paths()["scripts"]))
    env = dict(env, PATH=python_dir + os.pathsep + env.get("PATH", ""),
               PYTHONPATH=str(Path(sysconfig.get_paths()["purelib"])))
    command = cure.replace("<command>", " ".join(f"'{a}'" for a in args))
    res = subprocess.run(["bash", "-c", command], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert len((tmp_path / "out.csv").read_text().splitlines()) == 102


def test_a_plant_exported_by_pythonfmu(built, tmp_path):
    """A plant the project's exporter did not make: written in Python, exported in the test
    with PyPI's pythonfmu. Its binary does not link libpython (fmpy, a Python host, has it
    loaded already), so a native host preloads it."""
    import sysconfig

    _, modelfree = built
    fmu = first_order_fmu(tmp_path)
    write_inputs(tmp_path / "ref.csv", {"time": [0.0, 0.5], "setpoint[1]": [0.0, 1.0]})
    libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    env = dict(__import__("os").environ, LD_PRELOAD=str(libpython), PYTHONPATH=str(Path(sysconfig.get_paths()["purelib"])))
    out = tmp_path / "out.csv"
    res = subprocess.run([str(modelfree), "simulate", "siso.toml", "--plant", str(fmu), "--stop-time", "5",
                          "--input-file", "ref.csv", "--connect", "plant.y=controller.y[1]",
                          "--connect", "controller.u[1]=plant.u", "--start-value", "plant.tau", "0.4",
                          "--output-file", str(out)], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    assert "connected: plant.y -> controller.y[1] (given), controller.u[1] -> plant.u (given)" in res.stderr
    assert "note: controller.u[1]" not in res.stderr
    head, data = read_csv(out)
    col = {n: data[:, i] for i, n in enumerate(head)}
    assert len(data) == 501 and col["time"][-1] == 5.0
    # The plant integrated the u the master applied over each step (tau set to 0.4, K = 2):
    # y(t_k+1) = y(t_k) + h (K u(t_k) - y(t_k)) / tau.
    y, u, h = col["plant.y"], col["controller.u[1]"], 0.01
    assert np.max(np.abs(y[1:] - (y[:-1] + h * (2.0 * u[:-1] - y[:-1]) / 0.4))) < 1e-12
    # The loop moved the plant (the SISO settings are not tuned for this plant: the test is of
    # the master, not of the control).
    assert np.max(np.abs(u)) > 0.1 and np.max(np.abs(y)) > 0.1
