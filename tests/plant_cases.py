"""The plant runs of the plant tests (tests/plants) and of the results record (tests/records):
configurations, step lengths and inputs, and how to run them on a plant FMU (fmpy) and on the
plant crate's `simulate` example."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from modelfree_py.closed_loop import PlantFmu


def _cases() -> dict:
    """name -> (plant configuration, h (one or per step), inputs): the runs of tests/plants."""
    c = {}
    c["noise_sequence"] = ({"plant": "linear2x2", "noise": {"std": 1.0, "seed": 12345}}, 0.1, np.zeros((500, 2)))
    rng = np.random.default_rng(1)
    u = np.column_stack([0.05 * rng.standard_normal(1500), 0.01 * rng.standard_normal(1500)])
    x0 = list(0.01 * rng.standard_normal(11))
    c["linear_x0"] = ({"plant": "linear2x2", "linear2x2": {"x0": x0}}, 0.01, u)
    rng = np.random.default_rng(2)
    u = rng.uniform(-0.1, 0.1, size=(400, 2))
    h = [float(v) for v in rng.choice([0.005, 0.01, 0.02, 0.05], size=400)]
    c["linear_variable_steps"] = ({"plant": "linear2x2", "noise": {"std": 0.01, "seed": 3}}, h, u)
    for std in (0.0, 0.01):
        rng = np.random.default_rng(4)
        u = rng.uniform(-2e-5, 1.3e-4, size=(3000, 2))
        c[f"tanks_std{std:g}"] = ({"plant": "three_tanks", "noise": {"std": std, "seed": 99},
                                   "three_tanks": {"x0": [0.3, 0.05, 0.2]}}, 0.1, u)
    u = np.array([[1e-4, 1e-4]] * 400 + [[0.0, 0.0]] * 1600)
    c["tanks_limits"] = ({"plant": "three_tanks", "three_tanks": {"x0": [0.55, 0.3, 0.45]}}, 0.5, u)
    rng = np.random.default_rng(7)
    u = np.column_stack([0.05 * rng.standard_normal(800), 0.01 * rng.standard_normal(800)])
    c["linear_default"] = ({"plant": "linear2x2"}, 0.01, u)
    rng = np.random.default_rng(8)
    c["tanks_default"] = ({"plant": "three_tanks"}, 0.1, rng.uniform(-2e-5, 1.3e-4, size=(2000, 2)))
    rng = np.random.default_rng(9)
    c["tanks_parameters"] = ({"plant": "three_tanks", "noise": {"std": 0.01, "seed": -17},
                              "three_tanks": {"mu2": 0.4, "q_max": 8e-5, "x0": [0.3, 0.0, 0.1]}},
                             0.2, rng.uniform(0.0, 1e-4, size=(500, 2)))
    return c


CASES = _cases()
#: the FMU's names of the configuration's three-tank parameters
FMU_NAME = {"s": "S", "sp": "Sp"}


def fmu_start_values(cfg: dict) -> dict:
    """The plant configuration as the plant FMU's start values."""
    start = {}
    for key, value in dict(cfg.get(cfg["plant"]) or {}).items():
        if key == "x0":
            start.update({f"x0[{i + 1}]": float(v) for i, v in enumerate(value)})
        else:
            start[FMU_NAME.get(key, key)] = value
    noise = cfg.get("noise") or {}
    if "std" in noise:
        start["noise_std"] = float(noise["std"])
    if "seed" in noise:
        start["noise_seed"] = int(noise["seed"])
    return start


def run_plant_fmu(path: Path, cfg: dict, h, u) -> dict:
    """The plant FMU on its own through fmpy: y and y_true at t = 0 and after every step."""
    plant = PlantFmu(path, fmu_start_values(cfg))
    hs = [h] * len(u) if np.isscalar(h) else h
    y, yt, t = [], [], 0.0
    try:
        for k in range(len(u) + 1):
            a, b = plant.outputs()
            y.append(a)
            yt.append(b)
            if k == len(u):
                break
            plant.set_inputs(list(map(float, u[k])))
            plant.step(t, hs[k])
            t += hs[k]
    finally:
        plant.close()
    return {"y": np.array(y), "y_true": np.array(yt)}


def _exact(v):
    """Every float as its repr string (JSON object keys and other values unchanged)."""
    if isinstance(v, dict):
        return {k: _exact(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_exact(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return v


def run_rust_example(exe: Path, cfg: dict, h, u) -> dict:
    """The crate's `simulate` example: t, y, y_true, x (rows at t = 0 and after every step) and
    the three tanks' integrator counters (stats). A negative seed is the FMU's Integer seed: the
    crate reads it as the 64-bit word of the same bits. Floats go as their repr strings, which
    the example reads exactly (serde_json's number parser may miss the last bit)."""
    if (cfg.get("noise") or {}).get("seed", 0) < 0:
        cfg = dict(cfg, noise=dict(cfg["noise"], seed=cfg["noise"]["seed"] % 2**64))
    req = _exact({"config": cfg, "h": h, "u": [list(map(float, r)) for r in u]})
    res = subprocess.run([str(exe)], input=json.dumps(req), capture_output=True, text=True, check=True)
    return {k: np.array(v, dtype=float) for k, v in json.loads(res.stdout).items()}
