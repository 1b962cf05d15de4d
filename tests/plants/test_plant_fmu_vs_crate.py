"""The plant FMUs against the plant crate they wrap (`modelfree-plant-models`, through its
`simulate` example): the same configuration and inputs give the same bits, measured and
noise-free outputs, noise included. The plants themselves are tested in Rust
(fmu/plant-models: realisation, poles, ZOH, flow law, limits, convergence, noise moments)."""

import numpy as np
import pytest

from plant_cases import CASES, run_plant_fmu


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_fmu_gives_the_crates_bits(plant_fmus, rust_simulate, name):
    cfg, h, u = CASES[name]
    rs = rust_simulate(cfg, h, u)
    fmu = run_plant_fmu(plant_fmus[cfg["plant"]], cfg, h, u)
    assert np.array_equal(fmu["y"], rs["y"])
    assert np.array_equal(fmu["y_true"], rs["y_true"])
    assert np.max(np.abs(rs["y_true"])) > 0.0 or (cfg.get("noise") or {}).get("std", 0.0) > 0.0, "the run moves"


def test_the_noise_is_standard_normal_and_seeded(rust_simulate):
    # The linear plant at rest with std 1: the measured outputs are the raw normal draws.
    cfg = {"plant": "linear2x2", "noise": {"std": 1.0, "seed": 12345}}
    rs = rust_simulate(cfg, 0.1, np.zeros((5000, 2)))
    assert np.all(rs["y_true"] == 0.0)
    z = rs["y"].ravel()
    assert abs(z.mean()) < 0.03 and z.std() == pytest.approx(1.0, abs=0.03)
    other = rust_simulate(dict(cfg, noise={"std": 1.0, "seed": 12346}), 0.1, np.zeros((5, 2)))
    assert not np.array_equal(other["y"], rs["y"][:6])
    again = rust_simulate(cfg, 0.1, np.zeros((5, 2)))
    assert np.array_equal(again["y"], rs["y"][:6])


def test_three_tanks_limits_and_integrator_statistics(rust_simulate):
    # Fill tank 1 to overflow, then switch everything off and let the tanks drain empty.
    cfg, h, u = CASES["tanks_limits"]
    rs = rust_simulate(cfg, h, u)
    accepted, rejected, forced, evaluations = rs["stats"]
    assert rejected > 0, "the limits make the error control reject steps"
    assert evaluations > 6 * accepted, "six evaluations per step (FSAL)"
    assert np.max(rs["y"][:, 0]) == 0.62, "tank 1 overflowed"
    assert np.min(rs["y"]) >= 0.0
    assert np.max(rs["y"][-1]) < 1e-9, "drained"


def test_a_section_for_the_other_plant_is_refused(rust_simulate):
    import subprocess

    with pytest.raises(subprocess.CalledProcessError):
        rust_simulate({"plant": "linear2x2", "three_tanks": {"q_max": 1.0}}, 0.1, [[0.0, 0.0]])
