"""Checks of the Python plant models on their own (the physics is tested in Rust; these make
sure the Python twins are right independently of the comparison)."""

import math

import numpy as np
import pytest
import scipy.signal

from modelfree_py import plants as P


def g_paper(s):
    g11 = s**3 / ((s + 0.01) * (s + 0.1) * (s - 1) * s)
    g21 = (s + 1) / ((s + 0.003) * (s - 0.03) * (s + 0.3) * (s + 3))
    g22 = s**2 / ((s + 0.004) * (s + 0.04) * (s - 0.4) * (s + 4))
    return np.array([[g11, 0.0], [g21, g22]])


def test_realisation_is_the_papers_transfer_matrix():
    A, B, C = P.linear2x2_realisation()
    assert A.shape == (11, 11)
    for w in [1e-3, 0.05, 1.0, 20.0]:
        s = 1j * w
        g = C @ np.linalg.solve(s * np.eye(11) - A, B)
        assert np.allclose(g, g_paper(s), rtol=1e-9, atol=1e-12)
    assert sorted(np.linalg.eigvals(A).real) == pytest.approx(
        sorted([-0.01, -0.1, 1.0, -0.003, 0.03, -0.3, -3.0, -0.004, -0.04, 0.4, -4.0]), rel=1e-9
    )


def test_zoh_halving_and_scipy_cont2discrete():
    A, B, C = P.linear2x2_realisation()
    ad, bd = P.zoh(A, B, 0.1)
    ad2, bd2 = P.zoh(A, B, 0.05)
    assert np.allclose(ad, ad2 @ ad2, rtol=0, atol=1e-12)
    assert np.allclose(bd, ad2 @ bd2 + bd2, rtol=0, atol=1e-12)
    sysd = scipy.signal.cont2discrete((A, B, C, np.zeros((2, 2))), 0.1, method="zoh")
    assert np.allclose(ad, sysd[0], atol=1e-12)
    assert np.allclose(bd, sysd[1], atol=1e-12)


def test_linear_step_cache_and_reset():
    p = P.Linear2x2()
    p.step([1.0, 1.0], 0.1)
    p.step([1.0, 1.0], 0.2)
    q = P.Linear2x2()
    q.step([1.0, 1.0], 0.3)
    assert np.allclose(p.state, q.state, atol=1e-12)
    assert p.outputs != [0.0, 0.0]
    p.reset()
    assert p.outputs == [0.0, 0.0] and p.time == 0.0
    with pytest.raises(ValueError):
        p.step([1.0], 0.1)
    with pytest.raises(ValueError):
        P.Linear2x2(x0=[0.0] * 3)


def test_xoshiro_first_output_and_uniform_range():
    x = P.Xoshiro256pp(s=[1, 2, 3, 4])
    assert x.next_u64() == 5 * (1 << 23) + 1
    g = P.Xoshiro256pp(7)
    vals = [g.next_f64() for _ in range(2000)]
    assert min(vals) >= 0.0 and max(vals) < 1.0
    assert np.mean(vals) == pytest.approx(0.5, abs=0.03)


def test_gaussian_moments():
    g = P.Gaussian(42)
    z = np.array([g.next_standard() for _ in range(40000)])
    assert abs(z.mean()) < 0.02
    assert z.std() == pytest.approx(1.0, abs=0.02)


def test_three_tanks_steady_state_and_volume_with_closed_outlet():
    q = [3e-5, 3e-5]
    p = P.ThreeTanks()
    c1, c2, c3 = p.params.coefficients()
    s = 0.0154
    x2 = ((q[0] + q[1]) / (s * c2)) ** 2
    x3 = x2 + (q[0] / (s * c3)) ** 2
    x1 = x3 + (q[0] / (s * c1)) ** 2
    for _ in range(1000):
        p.step(q, 10.0)
    assert p.outputs == pytest.approx([x1, x2, x3], abs=1e-6)

    closed = P.ThreeTanks(mu2=0.0, x0=[0.3, 0.05, 0.1])
    v0 = sum(closed.outputs)
    for _ in range(200):
        closed.step([4e-5, 1e-5], 0.5)
    assert sum(closed.outputs) - v0 == pytest.approx(5e-5 * 100 / s, abs=1e-9)


def test_three_tanks_limits():
    p = P.ThreeTanks(x0=[0.6, 0.1, 0.3])
    for _ in range(600):
        p.step([1.0, -1.0], 0.5)  # clamped to [q_max, 0]
        assert 0.0 <= min(p.outputs) and max(p.outputs) <= 0.62
    assert p.applied == [1e-4, 0.0]
    assert p.outputs[0] == 0.62
    with pytest.raises(ValueError):
        P.ThreeTanks(x0=[0.0, 1.0, 0.0])
    with pytest.raises(ValueError):
        P.ThreeTanks(nonsense=1.0)


def test_sg_law():
    assert P.sg(0.25, 0.0) == 0.5
    assert P.sg(-0.25, 0.0) == -0.5
    assert P.sg(0.0, 0.0) == 0.0
    assert P.sg(0.25, 1e-6) == pytest.approx(0.5, rel=1e-10)
    assert P.sg(1e-12, 1e-6) / 1e-12 == pytest.approx(1e3, rel=1e-9)


def test_make_plant_from_toml():
    p = P.make_plant('plant = "three_tanks"\n[noise]\nstd = 0.01\nseed = 5\n[three_tanks]\nx0 = [0.1, 0.2, 0.3]\n')
    assert isinstance(p.plant, P.ThreeTanks)
    assert p.true_outputs == [0.1, 0.2, 0.3]
    assert p.outputs != p.true_outputs
    first = p.outputs
    p.step([1e-5, 1e-5], 0.1)
    p.reset()
    assert p.outputs == first, "reset restarts the noise"
    with pytest.raises(ValueError):
        P.make_plant({"plant": "pendulum"})
    with pytest.raises(ValueError):
        P.make_plant({"plant": "linear2x2", "noise": {"sdt": 1.0}})
    assert math.isfinite(P.make_plant({"plant": "linear2x2"}).outputs[0])
