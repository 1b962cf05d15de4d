"""Dead time and the FMU's own experiment (mode = 3 with tune_apply = true, through fmpy): on a
first-order plant 2/(s + 1) with a transport delay of 0 to 0.5 s, an integrating plant and a
second-order one, the experiment either applies a loop that is stable and tracks a reference
step and a load step, or refuses and its log names the dead time. Never an unstable loop. On
the plain plant nothing warns, and each outcome is logged once."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from modelfree_build import package
from modelfree_py.closed_loop import FmuComponent

H = 0.01


class DelayedLag:
    """K e^{-θs}/(τ1 s + 1)(τ2 s + 1), or K e^{-θs}/(s (τ2 s + 1)) with τ1 = None: each stage
    exact over a sample (u held), the input delayed by whole samples, output noise std 0.01."""

    def __init__(self, k, tau1, tau2, dead, seed=3):
        self.k, self.tau1, self.tau2 = k, tau1, tau2
        self.fifo = [0.0] * round(dead / H)
        self.x = [0.0, 0.0]
        self.u, self.load = 0.0, 0.0
        self.rng = np.random.default_rng(seed)

    def truth(self):
        return self.x[1] if self.tau2 else self.x[0]

    def outputs(self):
        y = self.truth()
        return [y + 0.01 * self.rng.standard_normal()], [y]

    def set_inputs(self, u):
        self.u = u[0]

    def step(self, t, h):
        self.fifo.append(self.u + self.load)
        v = self.fifo.pop(0)
        x0 = self.x[0]
        if self.tau1:
            a = math.exp(-h / self.tau1)
            self.x[0] = a * x0 + (1 - a) * self.k * v
        else:
            self.x[0] = x0 + h * self.k * v
        if self.tau2:
            # Second stage driven by the first's mean over the step (fine for h << τ).
            b = math.exp(-h / self.tau2)
            self.x[1] = b * self.x[1] + (1 - b) * 0.5 * (x0 + self.x[0])


def controller(tmp_path: Path, order: int = 1) -> Path:
    cfg = tmp_path / f"dt{order}.toml"
    cfg.write_text(
        f'name = "dt{order}"\nsample_period = {H}\nalpha = [[1.0]]\nreference = "external"\n'
        f"[[channel]]\norder = {order}\nKp = 2.0\ntune_time_constant = 1.0\n[channel.estimator]\nwindow = 0.1\n"
        "[[input]]\nu_min = -10.0\nu_max = 10.0\ntune_amplitude = 1.0\n"
    )
    fmu = tmp_path / f"dt{order}.fmu"
    res = package(cfg, fmu)
    assert res.returncode == 0, res.stderr
    return fmu


def run(fmu: Path, plant: DelayedLag):
    """The experiment with tune_apply, then a unit reference step and a load step: (status,
    log, errors after the step, errors after the load, the proposal's dead time and tau)."""
    log: list = []
    c = FmuComponent(fmu, "ctrl", {"mode": 1, "tune_apply": True}, log=log)
    t = 0.0

    def sample(r):
        nonlocal t
        y, _ = plant.outputs()
        c.set({"y[1]": y[0], "y_ref[1]": r})
        plant.set_inputs(c.get(["u[1]"]))
        c.do_step(t, H)
        plant.step(t, H)
        t += H

    for _ in range(50):
        sample(0.0)
    c.set({"mode": 3})
    n = 0
    while c.get(["tune_status"])[0] in (0, 1) and n < 100_000:
        sample(0.0)
        n += 1
    sample(plant.truth())
    status = c.get(["tune_status"])[0]
    out = dict(zip(["dead_time", "tau"], c.get(["tune_dead_time[1]", "tune_tau[1]"])))
    ref, load = [], []
    if status == 3:
        r0 = plant.truth()
        phase = int(12 * out["tau"] / H) + 1000
        for _ in range(phase // 2):
            sample(r0)
        for _ in range(phase):
            sample(r0 + 1.0)
            ref.append(abs(r0 + 1.0 - plant.truth()))
        plant.load = 0.2
        for _ in range(phase):
            sample(r0 + 1.0)
            load.append(abs(r0 + 1.0 - plant.truth()))
    c.close()
    return status, log, np.array(ref), np.array(load), out


def assert_stable_or_refused(status, log, ref, load, what):
    """A loop that tracks (the error after each step settles within 5 % of the step and does not
    grow), or a refusal (tune_status < 0) whose log names the dead time."""
    text = "\n".join(m for _, _, m in log)
    if status == 3:
        for e, name in ((ref, "reference"), (load, "load")):
            q = len(e) // 4
            assert np.all(np.isfinite(e)), (what, name)
            assert e[3 * q:].max() < 0.05, (what, name, e[3 * q:].max(), text)
            assert e[3 * q:].max() <= e[q:2 * q].max() + 0.02, (what, name)
    else:
        assert status < 0, (what, status, text)
        assert "dead time" in text, (what, text)


@pytest.mark.parametrize("theta", [0.0, 0.05, 0.1, 0.2, 0.3, 0.5])
def test_first_order_plus_dead_time(tmp_path, theta):
    status, log, ref, load, out = run(controller(tmp_path), DelayedLag(2.0, 1.0, None, theta))
    assert_stable_or_refused(status, log, ref, load, f"theta {theta}")
    if status == 3:
        assert abs(out["dead_time"] - theta) <= 0.02 + 0.1 * theta, out
        assert out["tau"] >= 1.0 and out["tau"] >= theta / 0.266, out
        assert any("dead time" in m for _, _, m in log)


def test_integrating_plant_with_dead_time(tmp_path):
    status, log, ref, load, out = run(controller(tmp_path), DelayedLag(0.5, None, None, 0.2))
    assert_stable_or_refused(status, log, ref, load, "integrating")


def test_second_order_plant_with_dead_time_configured_at_its_measured_order(tmp_path):
    status, log, _, _, _ = run(controller(tmp_path), DelayedLag(2.0, 1.0, 0.3, 0.2))
    if status == 2:
        # A proposal of order 2, which the order-1 controller cannot apply: configure order 2.
        assert any("order 2" in m for _, _, m in log), log
        status, log, ref, load, _ = run(controller(tmp_path, 2), DelayedLag(2.0, 1.0, 0.3, 0.2))
        assert_stable_or_refused(status, log, ref, load, "second order, order 2")
    else:
        assert_stable_or_refused(status, log, np.zeros(8), np.zeros(8), "second order")


def test_the_plain_plant_warns_of_nothing_and_each_outcome_is_logged_once(tmp_path):
    # The case: alpha = 1 configured, the plant's gain 2/s is twice that; stable and at
    # rest, so the experiment's deviation is no reason to warn.
    status, log, *_ = run(controller(tmp_path), DelayedLag(2.0, 1.0, None, 0.0))
    assert status == 3
    warnings = [m for s, _, m in log if s == 1]
    assert warnings == [], warnings
    blocks = [m for _, _, m in log if "alpha_measured" in m]
    assert len(blocks) == 1, blocks
    assert sum("applied" in m and m.startswith("tune: the proposal") for _, _, m in log) == 1, log
