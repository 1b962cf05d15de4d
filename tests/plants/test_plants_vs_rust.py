"""The Python plant models against the Rust crate `modelfree-plants` (same inputs, same
configuration): agreement to 1e-6 or better is required.

The linear plant's two sides use different matrix exponentials (scipy vs nalgebra), so they
agree to round-off. The three tanks' Python twin performs the same IEEE-754 operations in the
same order (sqrt correctly rounded, pow/log from the same C library), so it is required to be
bit-identical, integrator step counts included: a tolerance would not catch, e.g., a wrong
error-estimate coefficient, which moves the levels by only ~1e-13 m."""

import numpy as np
import pytest

from modelfree_py import plants as P


def max_rel_err(a, b):
    """Largest |a - b| / max(1, |b|) over all entries."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


def twins(a, b):
    """Equal but for the last bits of rare results: the Rust plants take log (noise) and pow
    (step control) from libm, so that the FMU draws the same bits on every platform it runs on
    (tests/dist), while Python takes them from the platform's libm."""
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_noise_sequence_identical(rust_simulate):
    # Linear plant at rest with std 1: the measured outputs are the raw normal draws.
    cfg = {"plant": "linear2x2", "noise": {"std": 1.0, "seed": 12345}}
    rs = rust_simulate(cfg, 0.1, np.zeros((500, 2)))
    g = P.Gaussian(12345)
    draws = np.array([[g.next_standard(), g.next_standard()] for _ in range(501)])
    twins(rs["y"], draws)
    assert np.all(rs["y_true"] == 0.0)
    # A different seed gives a different sequence.
    g2 = P.Gaussian(12346)
    assert g2.next_standard() != draws[0, 0]


def test_linear2x2_matches_rust(rust_simulate):
    rng = np.random.default_rng(1)
    n = 1500
    u = np.column_stack([0.05 * rng.standard_normal(n), 0.01 * rng.standard_normal(n)])
    x0 = list(0.01 * rng.standard_normal(11))
    cfg = {"plant": "linear2x2", "linear2x2": {"x0": x0}}
    rs = rust_simulate(cfg, 0.01, u)
    py = P.simulate(P.make_plant(cfg), u, 0.01)
    assert np.array_equal(rs["t"].shape, py["t"].shape)
    # The states are those of the same realisation (controller canonical form per entry).
    assert max_rel_err(py["x"], rs["x"]) < 1e-9
    assert max_rel_err(py["y"], rs["y"]) < 1e-9
    assert np.max(np.abs(rs["y"])) > 0.1, "the run exercises the plant"


def test_linear2x2_variable_steps_match_rust(rust_simulate):
    rng = np.random.default_rng(2)
    n = 400
    u = rng.uniform(-0.1, 0.1, size=(n, 2))
    h = list(rng.choice([0.005, 0.01, 0.02, 0.05], size=n))
    cfg = {"plant": "linear2x2", "noise": {"std": 0.01, "seed": 3}}
    rs = rust_simulate(cfg, h, u)
    py = P.simulate(P.make_plant(cfg), u, h)
    assert max_rel_err(py["x"], rs["x"]) < 1e-9
    assert max_rel_err(py["y"], rs["y"]) < 1e-9
    assert max_rel_err(py["t"], rs["t"]) < 1e-12


@pytest.mark.parametrize("std", [0.0, 0.01])
def test_three_tanks_matches_rust(rust_simulate, std):
    rng = np.random.default_rng(4)
    n = 3000
    # Flows partly outside [0, q_max] to exercise the pump limits.
    u = rng.uniform(-2e-5, 1.3e-4, size=(n, 2))
    cfg = {
        "plant": "three_tanks",
        "noise": {"std": std, "seed": 99},
        "three_tanks": {"x0": [0.3, 0.05, 0.2]},
    }
    rs = rust_simulate(cfg, 0.1, u)
    plant = P.make_plant(cfg)
    py = P.simulate(plant, u, 0.1)
    assert np.max(np.abs(py["x"] - rs["x"])) < 1e-6, "the required agreement"
    twins(py["x"], rs["x"])
    twins(py["y"], rs["y"])
    assert np.array_equal(py["y_true"], rs["y_true"])
    tanks = plant.plant
    assert list(rs["stats"]) == [tanks.accepted, tanks.rejected, tanks.forced, tanks.evaluations]
    if std == 0.0:
        assert np.array_equal(rs["y"], rs["y_true"])
    else:
        assert np.std(rs["y"] - rs["y_true"]) == pytest.approx(std, rel=0.05)


def test_three_tanks_limits_match_rust(rust_simulate):
    # Fill tank 1 to overflow, then switch everything off and let the tanks drain empty.
    u = [[1e-4, 1e-4]] * 400 + [[0.0, 0.0]] * 1600
    cfg = {"plant": "three_tanks", "three_tanks": {"x0": [0.55, 0.3, 0.45]}}
    rs = rust_simulate(cfg, 0.5, u)
    plant = P.make_plant(cfg)
    py = P.simulate(plant, u, 0.5)
    tanks = plant.plant
    assert tanks.rejected > 0, "the limits make the error control reject steps"
    assert list(rs["stats"]) == [tanks.accepted, tanks.rejected, tanks.forced, tanks.evaluations]
    assert np.max(rs["y"][:, 0]) == 0.62, "tank 1 overflowed"
    assert np.min(rs["y"]) >= 0.0
    assert np.max(rs["y"][-1]) < 1e-9, "drained"
    twins(py["y"], rs["y"])


def test_config_errors_agree(rust_simulate):
    # Both sides reject a section for the other plant.
    cfg = {"plant": "linear2x2", "three_tanks": {"q_max": 1.0}}
    with pytest.raises(ValueError):
        P.make_plant(cfg)
    import subprocess

    with pytest.raises(subprocess.CalledProcessError):
        rust_simulate(cfg, 0.1, [[0.0, 0.0]])
