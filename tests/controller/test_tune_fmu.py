"""The tune mode (mode = 3) of the controller FMU through fmpy, on the shipped plant FMUs and a
Python non-minimum-phase plant: the experiment's declared duration and deviation, the proposal
outputs, the return to manual, applying with mode = 0 or tune_apply, and a refusal."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from modelfree_build import EXAMPLES, package
from modelfree_py.closed_loop import FmuComponent, PlantFmu

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def plant_fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], check=True, capture_output=True)
    return ROOT / "target" / "fmus"


def linear_config(tmp_path: Path, alpha: float, extra: str = "") -> Path:
    """The shipped linear example with alpha = diag(alpha) and tune amplitudes 1 and 10."""
    text = (EXAMPLES / "linear2x2.toml").read_text()
    text = text.replace("alpha = [[10.0, 0.0], [0.0, 10.0]]", f"alpha = [[{alpha}, 0.0], [0.0, {alpha}]]")
    text = text.replace('name = "u1"', 'name = "u1"\ntune_amplitude = 1.0').replace('name = "u2"', 'name = "u2"\ntune_amplitude = 10.0')
    cfg = tmp_path / f"linear_{alpha}.toml"
    cfg.write_text(text + extra)
    out = tmp_path / f"linear_{alpha}.fmu"
    res = package(cfg, out)
    assert res.returncode == 0, res.stderr
    return out


class Loop:
    """Controller FMU + plant, one communication step h per sample."""

    def __init__(self, ctrl: FmuComponent, plant, h: float, m: int = 2):
        self.c, self.p, self.h, self.m, self.t = ctrl, plant, h, m, 0.0
        self.y_true = []

    def step(self, setpoints=(0.0, 0.0)):
        y, y_true = self.p.outputs()
        self.y_true.append(y_true[: self.m])
        self.c.set({**{f"y[{j + 1}]": y[j] for j in range(self.m)}, **{f"setpoint[{j + 1}]": setpoints[j] for j in range(self.m)}})
        u = self.c.get([f"u[{i + 1}]" for i in range(self.m)])
        self.p.set_inputs(u)
        self.c.do_step(self.t, self.h)
        self.p.step(self.t, self.h)
        self.t += self.h
        return u

    def status(self) -> int:
        return self.c.get(["tune_status"])[0]


def run_tune(loop: Loop, rest: int = 50, limit: int = 100_000):
    for _ in range(rest):
        loop.step()
    declared = loop.c.get(["tune_duration", "tune_deviation[1]", "tune_deviation[2]"])
    y0 = np.array(loop.y_true[-1])
    loop.c.set({"mode": 3})
    assert loop.c.get(["mode"])[0] == 3
    n = 0
    while loop.status() in (0, 1) and n < limit:
        loop.step()
        n += 1
    dev = np.max(np.abs(np.array(loop.y_true[-n:]) - y0), axis=0)
    return declared, n, dev


def test_linear_plant_tune_proposal_and_apply(tmp_path, plant_fmus):
    fmu = linear_config(tmp_path, 1.0)
    c = FmuComponent(fmu, "ctrl", {"mode": 1})
    p = PlantFmu(plant_fmus / "linear2x2.fmu", {"noise_std": 0.01, "noise_seed": 1})
    loop = Loop(c, p, 0.01)
    declared, n, dev = run_tune(loop)
    assert loop.status() == 2, loop.status()
    # The duration was declared before the start (one sample per step; the status read after
    # the last step already sees the sample at which the experiment concludes).
    assert n + 1 == round(declared[0] / 0.01), (n, declared)
    # Worst deviation: y2's is predicted from expected_plant_gain = 1 (measured well below);
    # y1's plant is unstable (pole at +1): its open-loop drift exceeds the prediction.
    print("declared", declared, "measured deviation", dev)
    assert dev[1] <= declared[2], (dev, declared)
    assert c.get(["mode"])[0] == 1
    assert c.get(["u[1]", "u[2]"]) == [0.0, 0.0]
    names = ["tune_alpha_measured[1,1]", "tune_alpha_measured[2,2]", "tune_alpha[1,1]", "tune_alpha[2,2]", "tune_Kp[1]", "tune_Kp[2]", "tune_Ki[1]", "tune_Ki[2]", "tune_Kd[2]", "tune_window[1]", "tune_noise[1]", "tune_noise[2]"]
    v = dict(zip(names, c.get(names)))
    assert all(math.isfinite(x) for x in v.values()), v
    assert c.get(["tune_order[1]", "tune_order[2]"]) == [1, 2]
    assert abs(v["tune_alpha_measured[1,1]"] - 1.0) < 0.2, v
    assert 0.4 < v["tune_alpha_measured[2,2]"] < 1.2, v
    assert 0.007 < v["tune_noise[1]"] < 0.013 and 0.007 < v["tune_noise[2]"] < 0.013, v
    # Nothing applied until mode = 0.
    assert c.get(["alpha[1,1]"])[0] == 1.0
    c.set({"mode": 0})
    assert c.get(["mode"])[0] == 0
    loop.step()
    assert loop.status() == 3
    # The pole placement has integral action: K_I > 0 on both channels, applied with the rest.
    assert v["tune_Ki[1]"] > 0 and v["tune_Ki[2]"] > 0, v
    got = c.get(["alpha[1,1]", "alpha[2,2]", "Kp[1]", "Kp[2]", "Ki[1]", "Ki[2]", "Kd[2]"])
    want = ["tune_alpha[1,1]", "tune_alpha[2,2]", "tune_Kp[1]", "tune_Kp[2]", "tune_Ki[1]", "tune_Ki[2]", "tune_Kd[2]"]
    assert got == [v[k] for k in want]
    c.close(), p.close()


def test_tune_apply_and_a_saved_state_mid_experiment(tmp_path, plant_fmus):
    fmu = linear_config(tmp_path, 100.0)
    c = FmuComponent(fmu, "ctrl", {"mode": 1, "tune_apply": True})
    p = PlantFmu(plant_fmus / "linear2x2.fmu", {"noise_std": 0.01, "noise_seed": 2})
    loop = Loop(c, p, 0.01)
    for _ in range(20):
        loop.step()
    c.set({"mode": 3})
    for _ in range(100):
        loop.step()
    assert loop.status() == 1
    saved = c.slave.getFMUstate()
    blob = c.slave.serializeFMUstate(saved)
    while loop.status() == 1:
        loop.step()
    # Done: automatic at once (tune_apply), applied by the next sample.
    assert loop.status() == 2 and c.get(["mode"])[0] == 0, loop.status()
    loop.step()
    assert loop.status() == 3
    first = c.get(["alpha[1,1]", "alpha[2,2]"])
    assert first != [100.0, 100.0]
    # Back to the saved state: the experiment is running again, and ends with the same α
    # (the plant is replayed from the same point by resetting its noise is not possible here,
    # so only the state's round trip is checked).
    c.slave.setFMUstate(c.slave.deSerializeFMUstate(blob))
    assert c.get(["tune_status", "mode"]) == [1, 3]
    c.close(), p.close()


class NonMinimumPhase:
    """(1 - s)/(s + 1)^2 with output noise std 0.01, exact enough (RK4, 10 substeps)."""

    def __init__(self, seed=5):
        self.x = np.zeros(2)
        self.u = 0.0
        self.rng = np.random.default_rng(seed)

    def _f(self, x):
        return np.array([x[1], -x[0] - 2 * x[1] + self.u])

    def outputs(self):
        y = self.x[0] - self.x[1]
        return [y + 0.01 * self.rng.standard_normal()], [y]

    def set_inputs(self, u):
        self.u = u[0]

    def step(self, t, h):
        h /= 10
        for _ in range(10):
            k1 = self._f(self.x)
            k2 = self._f(self.x + h / 2 * k1)
            k3 = self._f(self.x + h / 2 * k2)
            k4 = self._f(self.x + h * k3)
            self.x = self.x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def close(self):
        pass


def test_non_minimum_phase_plant_is_refused_and_nothing_changes(tmp_path):
    cfg = tmp_path / "nmp.toml"
    cfg.write_text(
        'name = "nmp"\nsample_period = 0.01\nalpha = [[1.0]]\nreference = "generator"\n'
        "[[channel]]\nKp = 2.0\ntune_time_constant = 2.0\n[channel.estimator]\nwindow = 0.1\n"
        "[[input]]\nu_min = -10.0\nu_max = 10.0\ntune_amplitude = 1.0\n"
    )
    fmu = tmp_path / "nmp.fmu"
    assert package(cfg, fmu).returncode == 0
    c = FmuComponent(fmu, "ctrl", {"mode": 1})
    loop = Loop(c, NonMinimumPhase(), 0.01, m=1)
    for _ in range(50):
        loop.step((0.0,))
    c.set({"mode": 3})
    n = 0
    while loop.status() in (0, 1):
        loop.step((0.0,))
        n += 1
    assert loop.status() == -4
    assert c.get(["mode"])[0] == 1
    c.set({"mode": 0})
    assert c.get(["alpha[1,1]", "Kp[1]"]) == [1.0, 2.0]
    assert c.get(["tune_alpha[1,1]"]) == [0.0]
    c.close()


def test_no_room_for_the_excitation_is_refused(tmp_path, plant_fmus):
    fmu = linear_config(tmp_path, 1.0)
    c = FmuComponent(fmu, "ctrl", {"mode": 1, "u_manual[1]": 0.0, "u_max[1]": 0.5})
    p = PlantFmu(plant_fmus / "linear2x2.fmu", {"noise_std": 0.01, "noise_seed": 1})
    loop = Loop(c, p, 0.01)
    loop.step()
    assert c.get(["tune_duration"]) == [0.0]  # no plan fits: nothing declared
    c.set({"mode": 3})
    loop.step()
    assert loop.status() == -1 and c.get(["mode"])[0] == 1
    c.close(), p.close()


def test_a_deviation_limit_stops_the_experiment_with_u_back_at_its_held_value(tmp_path, plant_fmus):
    """tune_deviation_limit[1] = 2 on the linear plant, whose unstable y1 drifts to about 9 in
    the experiment without it: it stops at the first sample past 2 (tune_status -11), back in
    manual with u at its held value, nothing proposed; the parameter reads back its start (0:
    no limit) before it is set."""
    fmu = linear_config(tmp_path, 1.0)
    c = FmuComponent(fmu, "ctrl", {"mode": 1})
    assert c.get(["tune_deviation_limit[1]", "tune_deviation_limit[2]"]) == [0.0, 0.0]
    c.set({"tune_deviation_limit[1]": 2.0})
    assert c.get(["tune_deviation_limit[1]"]) == [2.0]
    p = PlantFmu(plant_fmus / "linear2x2.fmu", {"noise_std": 0.01, "noise_seed": 1})
    loop = Loop(c, p, 0.01)
    declared, n, dev = run_tune(loop)
    assert loop.status() == -11, loop.status()
    assert n < 0.9 * declared[0] / 0.01, (n, declared)
    assert 2.0 < c.get(["tune_deviation_measured[1]"])[0] < 2.5
    loop.step()
    assert c.get(["mode"])[0] == 1 and c.get(["u[1]", "u[2]"]) == [0.0, 0.0]
    assert c.get(["tune_order[1]", "tune_order[2]"]) == [0, 0]
    c.close(), p.close()


def test_the_fmu_log_of_a_refusal_names_the_variable_to_set(tmp_path, plant_fmus):
    """The FMU refuses the linear example's default doublet (y2 does not answer it) and its log
    says which variable to set, to what; set so, the next experiment concludes. Its
    tune_rest_time reads back its start (0: as long as the experiment)."""
    fmu = tmp_path / "linear2x2.fmu"
    res = package(EXAMPLES / "linear2x2.toml", fmu)
    assert res.returncode == 0, res.stderr
    log: list = []
    c = FmuComponent(fmu, "ctrl_log", {"mode": 1}, log=log)
    assert c.get(["tune_rest_time"]) == [0.0]
    p = PlantFmu(plant_fmus / "linear2x2.fmu", {"noise_std": 0.01, "noise_seed": 1})
    loop = Loop(c, p, 0.01)
    run_tune(loop)
    assert loop.status() == -2, loop.status()
    loop.step()  # the outcome is logged at the step after it
    refusals = [text for _, _, text in log if "tune: refused" in text]
    assert len(refusals) == 1, log
    m = re.search(r"; set (tune_amplitude\[2\]) = ([0-9.e-]+) \(signal/noise [0-9.]+ at 1, needs 5\)", refusals[0])
    assert m, refusals[0]
    c.close(), p.close()
    # From rest again (the linear plant is open-loop unstable: it has drifted off by now).
    c = FmuComponent(fmu, "ctrl_log2", {"mode": 1, m.group(1): float(m.group(2))})
    p = PlantFmu(plant_fmus / "linear2x2.fmu", {"noise_std": 0.01, "noise_seed": 1})
    loop = Loop(c, p, 0.01)
    run_tune(loop)
    assert loop.status() == 2, loop.status()
    c.close(), p.close()


def test_a_refused_setting_is_named_by_its_variable_and_keeps_its_value(tmp_path):
    """Core's rule refuses the value (0 is inside the declared range [0, inf], which the generic
    layer checks first); the FMU's message names the variable the host set, not the
    configuration key core would use, and the variable keeps what it held."""
    fmu = tmp_path / "linear2x2.fmu"
    assert package(EXAMPLES / "linear2x2.toml", fmu).returncode == 0
    for name, why in [("tune_amplitude[2]", "must be a finite number > 0 (units of u)"),
                      ("tune_time_constant[1]", "must be a finite number > 0 s")]:
        log: list = []
        c = FmuComponent(fmu, f"ctrl_{name[:-3]}", {"mode": 1}, log=log)
        before = c.get([name])
        with pytest.raises(Exception):
            c.set({name: 0.0})
        assert any(f"{name} = 0: {why}" in text for _, _, text in log), log
        assert not any("input[" in text or "channel[" in text for _, _, text in log), log
        assert c.get([name]) == before
        c.close()
