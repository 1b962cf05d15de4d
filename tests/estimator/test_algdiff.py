"""Cross-check of the Rust estimators against AlgDiff, the reference implementation.

Compared on a grid of (kappa, mu, N, theta, T, Ts, rule, derivative order): the discrete taps
(AlgDiff's DC-gain correction, our `dc_gain`), the discrete delay and the cutoff frequency, to
1e-9 relative (relative to the largest tap for taps).

Left out, and why:
- AlgDiff's "simpson rule" samples the kernel on linspace(0, T, L) with L rounded up to a
  multiple of 3, not on the sampling grid the taps are applied on. Our Simpson taps are checked
  instead against scipy's composite Simpson weights times AlgDiff's own kernel values
  (`evalKernelDer`) on the sampling grid, for even interval counts (where scipy's rule is the
  textbook one).
- `get_discretizationError`, `reduceFilterLength` and `discretize(..., redFilLength=True)` fail
  under numpy 2 (`np.trapz` was removed), so filter-length reduction is not compared.
- The cutoff where AlgDiff returns NaN: for some theta (e.g. N = 2, theta = 0.25) both asymptote
  coefficients r and s are negative and AlgDiff raises max(r, s) < 0 to a fractional power; we use
  max(|r|, |s|), as AlgDiff itself does when deriving T from a cutoff.
- Trapezoidal/Simpson with min(kappa, mu) < n: AlgDiff silently zeroes the infinite end value; we
  refuse that setting (tested in Rust).
"""
import math
import subprocess
import warnings

import numpy as np
import pytest
from scipy.integrate import simpson

from AlgDiff.algebraicDifferentiator import AlgebraicDifferentiator

from rustbin import cargo_example

CASES = []
for kappa, mu in [(1.0, 1.0), (2.0, 2.0), (2.5, 1.5), (3.0, 5.0), (4.0, 4.0)]:
    for N in [0, 1, 2]:
        for theta in (["min"] if N == 0 else ["min", "free", "0.25"]):
            for ts, L in [(0.01, 50), (0.001, 100), (0.002, 37)]:
                for der in [0, 1, 2]:
                    if min(kappa, mu) <= der - 1:
                        continue
                    for rule in ["mid_point", "trapezoidal", "analytic"]:
                        if rule == "trapezoidal" and min(kappa, mu) < der:
                            continue
                        CASES.append((kappa, mu, N, theta, ts, L, der, rule))

ALGDIFF_METHOD = {"mid_point": "mid-point", "trapezoidal": "trapezoidal", "analytic": "analytic"}


def rust_taps(lines):
    out = subprocess.run([cargo_example("taps")], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, check=True).stdout.splitlines()
    assert len(out) == len(lines)
    res = []
    for line in out:
        assert not line.startswith("error"), line
        v = line.split()
        res.append(dict(delay=float(v[0]), cutoff=float(v[1]), window=float(v[2]), degree=int(v[3]),
                        noise_gain=float(v[4]), taps=np.array([float(x) for x in v[5:]])))
    return res


def algdiff(kappa, mu, N, theta, ts, T):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = AlgebraicDifferentiator(ts=ts, alpha=kappa, beta=mu, N=N, T=T, display=False)
        if theta == "free":
            d.set_theta(1.0, False)
        elif theta != "min":
            d.set_theta(float(theta), False)
    return d


def test_taps_delay_and_cutoff_agree_with_algdiff():
    lines, refs = [], []
    for kappa, mu, N, theta, ts, L, der, rule in CASES:
        T = L * ts
        assert int(T / ts) == L  # AlgDiff truncates T/ts; the grid avoids float round-down
        lines.append(f"{kappa} {mu} {N} {theta} {ts} {T!r} {rule} {der} dc_gain")
        d = algdiff(kappa, mu, N, theta, ts, T)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            w = d.discretize(der, ALGDIFF_METHOD[rule])[der][ALGDIFF_METHOD[rule]]
        refs.append(dict(taps=np.asarray(w, dtype=float), delay=d.get_delayDiscrete()[ALGDIFF_METHOD[rule]],
                         cutoff=d.get_cutoffFreq(), degree=d.get_degreeExactness(der)))
    ours = rust_taps(lines)
    assert len(CASES) > 300
    nan_cutoffs = 0
    for case, o, r in zip(CASES, ours, refs):
        assert o["taps"].shape == r["taps"].shape, case
        scale = np.max(np.abs(r["taps"]))
        assert np.max(np.abs(o["taps"] - r["taps"])) <= 1e-9 * scale, case
        assert abs(o["delay"] - r["delay"]) <= 1e-9 * max(abs(r["delay"]), case[4]), case
        if np.isnan(r["cutoff"]):
            nan_cutoffs += 1  # AlgDiff takes a fractional power of max(r, s) < 0 here
        else:
            assert abs(o["cutoff"] - r["cutoff"]) <= 1e-9 * r["cutoff"], case
        assert np.isfinite(o["cutoff"]) and o["cutoff"] > 0
        assert o["degree"] == r["degree"], case
    assert nan_cutoffs < len(CASES) // 10


def test_simpson_taps_are_composite_simpson_of_the_algdiff_kernel():
    lines, refs = [], []
    for kappa, mu, N, theta, ts, L, der, rule in CASES:
        if rule != "trapezoidal" or L % 2:
            continue
        T = L * ts
        lines.append(f"{kappa} {mu} {N} {theta} {ts} {T!r} simpson {der} dc_gain")
        d = algdiff(kappa, mu, N, theta, ts, T)
        t = np.arange(L + 1) * ts
        weights = np.array([simpson(np.eye(L + 1)[i], dx=ts) for i in range(L + 1)])
        raw = weights * d.evalKernelDer(t.copy(), der)
        g = np.sum(raw * (-np.arange(L + 1)) ** der) * ts ** der / math.factorial(der)
        refs.append(raw / g)
    ours = rust_taps(lines)
    assert len(refs) > 50
    for o, r in zip(ours, refs):
        assert np.max(np.abs(o["taps"] - r)) <= 1e-9 * np.max(np.abs(r))


def test_window_from_cutoff_matches_algdiff():
    # AlgDiff derives T from wc as int(T(wc)/ts)*ts; so do we.
    lines, refs = [], []
    for kappa, mu, N in [(1.0, 1.0, 0), (2.0, 3.0, 1), (4.0, 4.0, 2)]:
        for wc in [5.0, 37.0, 120.0]:
            lines.append(f"{kappa} {mu} {N} min 0.001 wc={wc} mid_point 1 dc_gain")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                d = AlgebraicDifferentiator(ts=0.001, alpha=kappa, beta=mu, N=N, T=None, wc=wc, display=False)
            refs.append(d.get_T())
    for o, T in zip(rust_taps(lines), refs):
        assert abs(o["window"] - T) <= 1e-9 * T
