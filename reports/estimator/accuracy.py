#!/usr/bin/env python3
"""Accuracy benchmark of the algebraic derivative estimators against causal peers.

Run by scripts/bench-estimator (which builds the Rust example first); writes accuracy.md,
accuracy.png, accuracy_window.png and accuracy_sweep.csv beside this file.

Signal: y(t) = sin(t) + sigma * white Gaussian noise, Ts = 1 ms, t in [0, 20] s, 4 fixed seeds per
noise level. Scored on t in [5, 20] s (every window <= 4 s is full of real samples by then).
RMS figures are sqrt(mean over seeds of the mean squared error).

Methods (each run causally: the estimate at t uses samples up to t only, unless said otherwise):
- ours: the Rust `Estimator::push` through core/examples/estimate.rs (mid-point rule,
  moment-corrected taps, engine `auto`), over a grid of windows;
- Savitzky-Golay (scipy.signal.savgol_coeffs) applied as a causal FIR, evaluated at the newest
  sample ("endpoint") or at the centre of the window ("centred", delay half a window);
- a constant-acceleration Kalman filter written here (state [y, y', y''], continuous white-jerk
  process noise of PSD q, R = sigma^2, steady-state gain), q tuned on a log grid;
- pynumdiff: its causal piece, `pynumdiff.kalman_filter` (the forward pass of `rtsdiff`), on the
  same constant-acceleration model; and `pynumdiff.rtsdiff` (non-causal RTS smoother) for reference.
"""
import csv
import math
import pathlib
import subprocess
import sys
import time
import warnings

import numpy as np
import scipy
from scipy import linalg, signal

warnings.filterwarnings("ignore", message=".*CVXPY.*")
import pynumdiff  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
BIN = ROOT / "target" / "release" / "examples" / "estimate"

TS = 1e-3
N = 20001
t = np.arange(N) * TS
SCORE = t >= 5.0
TT = t[SCORE]
SIGMAS = (0.01, 0.1)
SEEDS = (1, 2, 3, 4)
ORDERS = (1, 2)
MATCH = (0.025, 0.100)  # matched delays (s)
KF_LOG_Q = np.arange(-5.0, 6.01, 0.25)  # log10 of the jerk PSD q

# Window grid (s): geometric 5 ms .. 4 s plus round values, in whole samples.
WIN_TAPS = sorted(
    set(np.round(np.geomspace(5, 4000, 37)).astype(int).tolist()) | {10, 20, 50, 100, 200, 500, 1000, 2000}
)
FIXED_TAPS = (10, 20, 50, 100, 200, 500, 1000, 2000)

# Our kernel families per derivative order: (label, kappa, mu, N, theta).
FAMILIES = {
    1: [
        ("ours paper N=0 κ=μ=1", 1, 1, 0, "min"),
        ("ours delay-free N=1 κ=μ=1", 1, 1, 1, "free"),
        ("ours delay-free N=1 κ=μ=2", 2, 2, 1, "free"),
        ("ours delay-free N=2 κ=μ=1", 1, 1, 2, "free"),
        ("ours min-delay N=1 κ=μ=1", 1, 1, 1, "min"),
    ],
    2: [
        ("ours paper N=0 κ=μ=2", 2, 2, 0, "min"),
        ("ours delay-free N=1 κ=μ=2", 2, 2, 1, "free"),
        ("ours delay-free N=2 κ=μ=2", 2, 2, 2, "free"),
        ("ours min-delay N=1 κ=μ=2", 2, 2, 1, "min"),
    ],
}


def log(msg):
    print(f"[accuracy {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def truth(n, tt):
    return np.sin(tt + n * np.pi / 2)


def noisy(sigma, seed):
    rng = np.random.default_rng([seed, int(round(sigma * 1000))])
    return np.sin(t) + sigma * rng.standard_normal(N)


# ---------------------------------------------------------------- scoring
_X = np.column_stack([np.cos(TT), np.sin(TT), np.ones_like(TT)])
_PINV = np.linalg.pinv(_X)


def phase_lag(e, n):
    """Lag (s) and gain of an estimate at the signal frequency (1 rad/s), by least squares."""
    c = _PINV @ e
    x_est = c[0] - 1j * c[1]
    x_tr = np.exp(1j * (n * np.pi / 2 - np.pi / 2))
    lag = np.angle(x_tr / x_est)
    return lag, abs(x_est)


def score(ests, n, delay, clean=None):
    """ests: one estimate per seed (full length). delay: the method's own (nominal) delay, or
    None to use its measured lag. clean: optional noise-free estimate (for the noise/bias split)."""
    acc = {"raw": [], "own": [], "noise": []}
    for d in MATCH:
        acc[d] = []
    lags, gains = [], []
    tr0 = truth(n, TT)
    for e in ests:
        e = e[SCORE]
        lag, gain = phase_lag(e, n)
        lags.append(lag)
        gains.append(gain)
        own = lag if delay is None else delay
        acc["raw"].append(np.mean((e - tr0) ** 2))
        acc["own"].append(np.mean((e - truth(n, TT - own)) ** 2))
        for d in MATCH:
            acc[d].append(np.mean((e - truth(n, TT - d)) ** 2))
        if clean is not None:
            acc["noise"].append(np.mean((e - clean[SCORE]) ** 2))
    out = {k: math.sqrt(np.mean(v)) for k, v in acc.items() if v}
    out["lag"] = float(np.mean(lags))
    out["gain"] = float(np.mean(gains))
    out["own_delay"] = float(np.mean(lags)) if delay is None else delay
    out["per_seed_raw"] = [math.sqrt(v) for v in acc["raw"]]
    if clean is not None:
        c = clean[SCORE]
        out["bias_raw"] = math.sqrt(np.mean((c - tr0) ** 2))
        out["bias_own"] = math.sqrt(np.mean((c - truth(n, TT - out["own_delay"])) ** 2))
    return out


# ---------------------------------------------------------------- Rust (ours)
def rust_info(specs):
    r = subprocess.run([str(BIN), "--info", *specs], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    rows = []
    for line in r.stdout.splitlines():
        f = line.split()
        rows.append(
            dict(taps=int(f[0]), delay=float(f[1]), moments=f[2] == "true", gains=[float(x) for x in f[3:]])
        )
    return rows


def rust_accepts(sp):
    return subprocess.run([str(BIN), "--info", sp], capture_output=True).returncode == 0


def rust_run(specs, y):
    data = "\n".join(map(repr, y.tolist())).encode()
    r = subprocess.run([str(BIN), "--binary", *specs], input=data, capture_output=True)
    if r.returncode != 0:
        raise RuntimeError(r.stderr.decode())
    return np.frombuffer(r.stdout, dtype="<f8").reshape(N, len(specs))


def spec(k, m, nt, th, T, n, engine="auto"):
    th = th if isinstance(th, str) else repr(float(th))
    return f"{k},{m},{nt},{th},{float(T)!r},{n},{n},{engine}"


def ours_candidates(n):
    """(label, params, spec) for order n: window grids and the matched-delay settings."""
    out = []
    for label, k, m, nt, th in FAMILIES[n]:
        for L in WIN_TAPS:
            T = round(L * TS, 6)
            out.append((label, dict(k=k, m=m, N=nt, theta=th, T=T), spec(k, m, nt, th, T, n)))
    # Minimal-delay N=1: its delay is a fixed fraction of T; read it from a probe.
    probe = rust_info([spec(n, n, 1, "min", 1.0, n)])[0]
    frac = probe["delay"] + TS / 2  # (1 - theta*)/2 per second of window
    for d in MATCH:
        T = round(2 * (d + TS / 2) / TS) * TS  # paper N=0: delay T/2 - Ts/2
        out.append((f"ours paper N=0 κ=μ={n} @{d*1e3:g}ms", dict(k=n, m=n, N=0, theta="min", T=round(T, 6)),
                    spec(n, n, 0, "min", round(T, 6), n)))
        T = round((d + TS / 2) / frac / TS) * TS
        out.append((f"ours min-delay N=1 κ=μ={n} @{d*1e3:g}ms", dict(k=n, m=n, N=1, theta="min", T=round(T, 6)),
                    spec(n, n, 1, "min", round(T, 6), n)))
        for nt in (1, 2):
            for L in WIN_TAPS:
                T = round(L * TS, 6)
                th = 1 - 2 * (d + TS / 2) / T
                if th < -1 or T < 2 * d:
                    continue
                th = round(th, 12)
                out.append((f"ours N={nt} κ=μ={n}, θ for {d*1e3:g}ms", dict(k=n, m=n, N=nt, theta=th, T=T),
                            spec(n, n, nt, th, T, n)))
    return out


# ---------------------------------------------------------------- Savitzky-Golay
SG_FAILS = []  # settings where scipy's coefficients are wrong: (n, L, p, pos, relative error)


def sg_taps(L, p, n, pos, check=True):
    """Taps by age (index 0 = newest sample) of the SG filter evaluated at window position pos:
    scipy.signal.savgol_coeffs, unless they differ from the same least-squares filter computed in
    a well-conditioned basis by more than 1e-6 of the largest tap (scipy 1.17 fits in unscaled
    positions and its lstsq cut-off grows with the window), in which case that one is used."""
    c = signal.savgol_coeffs(L, p, deriv=n, delta=TS, pos=pos, use="dot")[::-1]
    if not check:
        return c
    ref = ls_taps(L, p, n, pos)
    err = float(np.max(np.abs(c - ref)) / np.max(np.abs(ref)))
    if err > 1e-6:
        SG_FAILS.append((n, L, p, pos, err))
        return ref
    return c


def sg_candidates(n):
    out = []
    for L in WIN_TAPS:
        for p in (n + 1, n + 2):
            if L > p + 1:
                out.append(("SG endpoint", dict(L=L, p=p), sg_taps(L, p, n, L - 1), 0.0))
        Lc = L if L % 2 else L + 1
        for p in (n, n + 2):
            if Lc > p + 1:
                out.append(("SG centred", dict(L=Lc, p=p), sg_taps(Lc, p, n, (Lc - 1) // 2), (Lc - 1) / 2 * TS))
    for d in MATCH:
        s = int(round(d / TS))
        for L in WIN_TAPS:
            for p in (n + 1, n + 2):
                if L - 1 >= s and L > p + 1:
                    out.append((f"SG shifted @{d*1e3:g}ms", dict(L=L, p=p, pos=L - 1 - s),
                                sg_taps(L, p, n, L - 1 - s), d))
        for p in (n, n + 2):
            out.append((f"SG centred @{d*1e3:g}ms", dict(L=2 * s + 1, p=p), sg_taps(2 * s + 1, p, n, s), d))
    # Drop duplicates (same label, same parameters).
    seen, uniq = set(), []
    for c in out:
        key = (c[0], tuple(sorted(c[1].items())))
        if key not in seen:
            seen.add(key)
            uniq.append(c)
    return uniq


def ls_taps(L, p, n, pos):
    """The same least-squares filter computed in a well-conditioned basis (positions scaled by the
    window, QR): the reference for the SG cross-check."""
    x = ((L - 1 - np.arange(L)) - pos) / L  # by age
    q, r = np.linalg.qr(np.vander(x, p + 1, increasing=True))
    return np.linalg.solve(r, q.T)[n] * math.factorial(n) / (L * TS) ** n


def fir(y, h):
    return signal.oaconvolve(y, h)[:N]


# ---------------------------------------------------------------- Kalman filter (ours, numpy)
# Scaled state z = [y, Ts y', Ts^2 y''] keeps the matrices well conditioned.
A_S = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
Q_S = np.array([[1 / 20, 1 / 8, 1 / 6], [1 / 8, 1 / 3, 1 / 2], [1 / 6, 1 / 2, 1.0]])  # times q Ts^5
C_S = np.array([[1.0, 0.0, 0.0]])
UNSCALE = np.array([1.0, 1 / TS, 1 / TS**2])


def kf_model_unscaled(q):
    """Discrete constant-acceleration model (continuous white jerk of PSD q) in [y, y', y'']."""
    T = TS
    A = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1.0]])
    Q = q * np.array([[T**5 / 20, T**4 / 8, T**3 / 6], [T**4 / 8, T**3 / 3, T**2 / 2], [T**3 / 6, T**2 / 2, T]])
    return A, Q


def kf_steady(q, r):
    """Steady-state a-priori covariance P (scaled state), gain K, and the error map Phi."""
    Qs = q * TS**5 * Q_S / r  # normalise R to 1
    P = linalg.solve_discrete_are(A_S.T, C_S.T, Qs, np.array([[1.0]]))
    S = P[0, 0] + 1.0
    K = (P @ C_S.T).ravel() / S
    F = (np.eye(3) - np.outer(K, C_S)) @ A_S  # posterior recursion x_k = F x_{k-1} + K y_k
    Phi = A_S @ (np.eye(3) - np.outer(K, C_S))  # a-priori error recursion
    return P, S, K, F, Phi


def impulse(F, K, n):
    """h_k = F^k K, k = 0..n-1, by doubling."""
    H = K[None, :]
    M = F
    while len(H) < n:
        H = np.vstack([H, H @ M.T])
        M = M @ M
    return H[:n]


def kf_run(y, q, r, lags=()):
    """Posterior estimates [y, y', y''] (unscaled) and, per lag s in samples, the fixed-lag
    smoothed estimate of the state at k - s given samples up to k."""
    P, S, K, F, Phi = kf_steady(q, r)
    H = impulse(F, K, N)
    X = np.column_stack([fir(y, H[:, i]) for i in range(3)])  # scaled posterior
    out = {0: X * UNSCALE}
    if lags:
        prior = np.vstack([np.zeros(3), X[:-1] @ A_S.T])
        nu = y - prior[:, 0]
        for s in lags:
            # G_j = P (Phi^T)^j C^T / S: gain of the innovation j samples later.
            G = np.empty((s + 1, 3))
            w = C_S.ravel().copy()
            for j in range(s + 1):
                G[j] = P @ w / S
                w = Phi.T @ w
            sm = np.zeros((N, 3))
            for i in range(3):
                c = np.convolve(nu, G[::-1, i])[:N]
                sm[s:, i] = prior[: N - s, i] + c[s:]
            out[s] = sm * UNSCALE
    return out


# ---------------------------------------------------------------- main
def row(sc, **kw):
    kw.update(sc)
    return kw


def fmt(x, nd=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if x == 0:
        return "0"
    a = abs(x)
    if a >= 1000 or a < 1e-3:
        return f"{x:.{nd - 1}e}"
    return f"{x:.{nd}g}"


def ms(x):
    return f"{x * 1e3:.1f}"


def main():
    t_start = time.time()
    if not BIN.exists():
        sys.exit(f"{BIN} missing: cargo build --release -p modelfree-core --example estimate")
    sig = {s: [noisy(s, seed) for seed in SEEDS] for s in SIGMAS}
    clean = np.sin(t)
    results = []  # dicts: order, sigma, method, params, delay, scores...
    keep = {}  # (order, sigma, method, params-key) -> seed-1 estimate, for the plots

    # ---- ours
    info_all = {}
    for n in ORDERS:
        cands = ours_candidates(n)
        specs = [c[2] for c in cands]
        info = rust_info(specs)
        info_all[n] = (cands, info)
        est_clean = rust_run(specs, clean)
        for s in SIGMAS:
            runs = [rust_run(specs, y) for y in sig[s]]
            for j, (label, params, sp) in enumerate(cands):
                sc = score([r[:, j] for r in runs], n, info[j]["delay"], clean=est_clean[:, j])
                results.append(row(sc, order=n, sigma=s, method=label, params=params, delay=info[j]["delay"],
                                    taps=info[j]["taps"], noise_gain=info[j]["gains"][n],
                                    moments=info[j]["moments"], spec=sp))
                keep[(n, s, label, sp)] = runs[0][:, j]
        log(f"ours order {n}: {len(cands)} settings x {len(SIGMAS)} noise levels x {len(SEEDS)} seeds")

    # ---- engine cross-check: direct vs sliding moments on the grid (sigma 0.1, seed 1)
    engine_check = []
    for n in ORDERS:
        for label, k, m, nt, th in FAMILIES[n]:
            Ls = [L for L in WIN_TAPS if L >= 40 or rust_accepts(spec(k, m, nt, th, round(L * TS, 6), n, "moments"))]
            sd = [spec(k, m, nt, th, round(L * TS, 6), n, "direct") for L in Ls]
            sm = [spec(k, m, nt, th, round(L * TS, 6), n, "moments") for L in Ls]
            y = sig[0.1][0]
            ed, em = rust_run(sd, y), rust_run(sm, y)
            diff = np.abs(ed - em).max(axis=0)
            scale = np.sqrt(np.mean(ed**2, axis=0))
            w = int(np.argmax(diff / scale))
            engine_check.append(dict(order=n, family=label, worst_rel=float(diff[w] / scale[w]),
                                     worst_abs=float(diff[w]), worst_taps=Ls[w],
                                     rel_at_max=float(diff[-1] / scale[-1]), max_taps=Ls[-1], min_taps=Ls[0]))
    log("engine cross-check done")

    # ---- Savitzky-Golay
    for n in ORDERS:
        cands = sg_candidates(n)
        for s in SIGMAS:
            for label, params, h, d in cands:
                ests = [fir(y, h) for y in sig[s]]
                sc = score(ests, n, d, clean=fir(clean, h))
                results.append(row(sc, order=n, sigma=s, method=label, params=params, delay=d, taps=len(h),
                                    noise_gain=float(np.sqrt(np.sum(h**2)))))
                keep[(n, s, label, tuple(sorted(params.items())))] = ests[0]
        log(f"Savitzky-Golay order {n}: {len(cands)} settings")

    # ---- Kalman filter (ours, numpy) and fixed-lag smoother
    lags = tuple(int(round(d / TS)) for d in MATCH)
    for s in SIGMAS:
        r = s * s
        for lq in KF_LOG_Q:
            q = 10.0**lq
            runs = [kf_run(y, q, r, lags) for y in sig[s]]
            cl = kf_run(clean, q, r, lags)
            for n in ORDERS:
                sc = score([x[0][:, n] for x in runs], n, None, clean=cl[0][:, n])
                results.append(row(sc, order=n, sigma=s, method="Kalman CA (numpy)", params=dict(log10q=lq), delay=None))
                keep[(n, s, "Kalman CA (numpy)", lq)] = runs[0][0][:, n]
                for d, lag in zip(MATCH, lags):
                    sc = score([x[lag][:, n] for x in runs], n, d, clean=cl[lag][:, n])
                    results.append(row(sc, order=n, sigma=s, method=f"Kalman CA fixed-lag @{d*1e3:g}ms",
                                        params=dict(log10q=lq), delay=d))
    log(f"Kalman: {len(KF_LOG_Q)} values of q")

    def best(order, sigma, method, key="raw", pred=None):
        rows = [r for r in results if r["order"] == order and r["sigma"] == sigma and r["method"] == method
                and (pred is None or pred(r))]
        return min(rows, key=lambda r: r[key]) if rows else None

    # ---- pynumdiff forward filter at our KF's tuned q (same model), and rtsdiff (non-causal)
    pnd = []
    for s in SIGMAS:
        r = s * s
        wanted = {}
        for n in ORDERS:
            for key in ("raw",) + MATCH:
                b = best(n, s, "Kalman CA (numpy)", key)
                wanted.setdefault(b["params"]["log10q"], []).append((n, key))
        for lq, uses in sorted(wanted.items()):
            A, Q = kf_model_unscaled(10.0**lq)
            runs = []
            for y in sig[s]:
                xh = pynumdiff.kalman_filter(y, np.array([y[0], 0.0, 0.0]), 100 * np.eye(3), A, Q,
                                             np.array([[1.0, 0.0, 0.0]]), np.array([[r]]), save_P=False)
                runs.append(xh)
            for n in ORDERS:
                sc = score([x[:, n] for x in runs], n, None)
                ours = kf_run(sig[s][0], 10.0**lq, r)[0][:, n]
                agree = float(np.max(np.abs(runs[0][SCORE, n] - ours[SCORE])))
                results.append(row(sc, order=n, sigma=s, method="pynumdiff.kalman_filter (CA)",
                                    params=dict(log10q=lq, log_qr_ratio=lq - math.log10(r)), delay=None,
                                    agree_numpy=agree))
        # rtsdiff (first derivative only), a few ratios around the filter's best
        b = best(1, s, "Kalman CA (numpy)")
        for dl in (-2.0, -1.0, 0.0):
            lqr = b["params"]["log10q"] - math.log10(r) + dl
            ests = [pynumdiff.rtsdiff(y, TS, 2, lqr, forwardbackward=False)[1] for y in sig[s]]
            sc = score(ests, 1, 0.0)
            results.append(row(sc, order=1, sigma=s, method="pynumdiff.rtsdiff (non-causal)",
                                params=dict(log_qr_ratio=lqr), delay=0.0))
        pnd.append(s)
    log("pynumdiff done")

    # ---- cross-check against scipy: with kappa = mu = n the moment-corrected taps are the unique
    # polynomial taps of their degree exact at the evaluation point, i.e. Savitzky-Golay filters.
    def find(n, s, m, pred):
        return next(r for r in results if r["order"] == n and r["sigma"] == s and r["method"] == m and pred(r))

    sg_check = []
    for n, ours_m, ours_taps, sg_m, sg_p in [
        (1, "ours paper N=0 κ=μ=1", 117, "SG centred", dict(L=117, p=1)),
        (1, "ours N=1 κ=μ=1, θ for 25ms", 431, "SG shifted @25ms", dict(L=431, p=2)),
        (2, "ours N=1 κ=μ=2, θ for 25ms", 1000, "SG shifted @25ms", dict(L=1000, p=3)),
    ]:
        a = find(n, 0.1, ours_m, lambda r: r["taps"] == ours_taps)
        b = find(n, 0.1, sg_m, lambda r: all(r["params"][k] == v for k, v in sg_p.items()))
        ea, eb = keep[key_of(a)][SCORE], keep[key_of(b)][SCORE]
        pos = b["params"].get("pos", (b["params"]["L"] - 1) // 2)
        ec = fir(sig[0.1][0], ls_taps(b["params"]["L"], b["params"]["p"], n, pos))[SCORE]
        rms = np.sqrt(np.mean(ec**2))
        sg_check.append(dict(ours=f"{ours_m}, {params_str(a)}", sg=f"{sg_m}, {params_str(b)}",
                             rel=float(np.max(np.abs(ea - eb)) / rms), ours_ls=float(np.max(np.abs(ea - ec)) / rms),
                             sg_ls=float(np.max(np.abs(eb - ec)) / rms)))

    # ---- sensitivity to a constant offset of the signal (the derivative should not change)
    offset_check = []
    base = sig[0.01][0]
    for sp_args in [(2, 2, 0, "min", 1.0, 2), (2, 2, 1, "free", 1.0, 2), (1, 1, 0, "min", 0.1, 1)]:
        ref = rust_run([spec(*sp_args, "direct")], base)[SCORE, 0]
        for off in (1e3, 1e6):
            e = rust_run([spec(*sp_args, "direct"), spec(*sp_args, "moments")], base + off)[SCORE]
            offset_check.append(dict(spec=spec(*sp_args), offset=off,
                                     direct=float(np.max(np.abs(e[:, 0] - ref))),
                                     moments=float(np.max(np.abs(e[:, 1] - ref)))))
    log("cross-checks done")

    write_csv(results)
    write_report(results, best, info_all, engine_check, keep, time.time() - t_start, sg_check, offset_check)
    log(f"total {time.time() - t_start:.0f} s")


def params_str(r):
    p = r["params"]
    m = r["method"]
    if m.startswith("ours"):
        th = p["theta"]
        ths = "" if th in ("min", "free") or p["N"] == 0 else f", θ={th:.4f}"
        return f"T={p['T'] * 1e3:g} ms ({r['taps']} taps{ths})"
    if m.startswith("SG"):
        extra = f", pos={p['pos']}" if "pos" in p else ""
        return f"{p['L']} samples, p={p['p']}{extra}"
    if "rtsdiff" in m or "pynumdiff" in m:
        return f"log_qr_ratio={p['log_qr_ratio']:.2f}"
    return f"q=1e{p['log10q']:g}"


def tune_value(r):
    p = r["params"]
    if r["method"].startswith("ours"):
        return r["taps"]
    if r["method"].startswith("SG"):
        return p["L"]
    return p["log10q"] if "log10q" in p else p["log_qr_ratio"]


def edge_flag(results, r):
    """'†' when the chosen setting is at an end of the grid searched for that method."""
    if r["method"].startswith("pynumdiff.kalman_filter"):
        return ""
    vals = {tune_value(x) for x in results
            if x["order"] == r["order"] and x["sigma"] == r["sigma"] and x["method"] == r["method"]}
    return "†" if len(vals) > 1 and tune_value(r) in (min(vals), max(vals)) else ""


def write_csv(results):
    cols = ["order", "sigma", "method", "setting", "delay_s", "lag_s", "rms_raw", "rms_own_delay",
            "rms_vs_t-25ms", "rms_vs_t-100ms", "rms_noise", "bias_raw", "bias_own"]
    with open(HERE / "accuracy_sweep.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in results:
            w.writerow([r["order"], r["sigma"], r["method"], params_str(r),
                        "" if r["delay"] is None else f"{r['delay']:.4g}", f"{r['lag']:.4g}",
                        f"{r['raw']:.4g}", f"{r['own']:.4g}", f"{r[MATCH[0]]:.4g}", f"{r[MATCH[1]]:.4g}",
                        f"{r['noise']:.4g}" if "noise" in r else "", f"{r.get('bias_raw', float('nan')):.4g}",
                        f"{r.get('bias_own', float('nan')):.4g}"])


def write_report(results, best, info_all, engine_check, keep, elapsed, sg_check, offset_check):
    L = []
    add = L.append
    add("# Accuracy of the algebraic derivative estimators")
    add("")
    add("Regenerate with `scripts/bench-estimator` (this file, accuracy.png, accuracy_window.png and "
        "accuracy_sweep.csv; `scripts/bench-estimator --accuracy` for this part only).")
    add("")
    add("**Set-up.** y(t) = sin(t) + σ·w(t), w white Gaussian, σ ∈ {0.01, 0.1}, sampled at 1 kHz for 20 s, "
        f"{len(SEEDS)} fixed seeds per noise level (`numpy.random.default_rng([seed, 1000σ])`, seeds "
        f"{', '.join(map(str, SEEDS))}). Scored on t ∈ [5, 20] s. RMS = √(mean over seeds of the mean squared "
        "error), against the true derivative y'(t) = cos t, y''(t) = −sin t. Windows and tunings are chosen on "
        "the same realisations they are scored on (the same for every method).")
    add("")
    add("* **raw RMS**: estimate at t against the truth at t (what a controller sees).")
    add("* **RMS at own delay**: against the truth at t − δ, δ the method's own delay: the design delay for FIR "
        "filters (`Estimator::delay()` for ours, the evaluation point for Savitzky–Golay), the measured lag "
        "for the Kalman filter (which has no design delay).")
    add("* **lag**: measured phase lag at the signal frequency (1 rad/s), from a least-squares fit of the "
        "estimate to a·cos t + b·sin t + c; it matches the design delay of the FIR filters.")
    add("")
    add("Methods: **ours** = the Rust `Estimator::push` (core/examples/estimate.rs: mid-point rule, "
        "`Correction::Moments`, `Evaluation::Auto`), windows on a geometric grid 5 ms – 4 s "
        f"({len(WIN_TAPS)} windows); **SG** = `scipy.signal.savgol_coeffs` applied as a causal FIR, "
        "evaluated at the newest sample (endpoint, polynomial order p ∈ {n+1, n+2}; p = n is the centred "
        "filter) or at the centre (delay half a window, p ∈ {n, n+2}), same window grid; **Kalman CA (numpy)** "
        "= constant-acceleration Kalman filter written here, state [y, y', y''], continuous white-jerk process "
        "noise of PSD q (Q = q·[[Ts⁵/20, Ts⁴/8, Ts³/6], [Ts⁴/8, Ts³/3, Ts²/2], [Ts³/6, Ts²/2, Ts]]), R = σ², "
        f"steady-state gain (DARE), q on a quarter-decade grid 1e{KF_LOG_Q[0]:g} – 1e{KF_LOG_Q[-1]:g}; "
        "**pynumdiff** (0.3): its `kalman_smooth` module offers no causal differentiator — `rtsdiff` is an RTS "
        "smoother (forward + backward), non-causal — so its causal piece is `pynumdiff.kalman_filter`, the "
        "forward pass of `rtsdiff`, run here on the same constant-acceleration model (x0 = [y0, 0, 0], "
        "P0 = 100·I as `rtsdiff` does) at the q our filter found best; `pynumdiff.rtsdiff(order=2)` itself "
        "is listed for reference (first derivative only: it returns no second derivative).")
    add("")

    def table_best(n, key, title, methods):
        add(f"### {title}")
        add("")
        add("| method | setting | σ | delay (ms) | lag (ms) | raw RMS | RMS at own delay |")
        add("|---|---|---|---|---|---|---|")
        for m in methods:
            for s in SIGMAS:
                b = best(n, s, m, key)
                if b is None:
                    continue
                d = "–" if b["delay"] is None else ms(b["delay"])
                ps = params_str(b) + edge_flag(results, b)
                add(f"| {m} | {ps} | {s:g} | {d} | {ms(b['lag'])} | **{fmt(b['raw'])}** | "
                    f"{fmt(b['own'])} |" if key == "raw" else
                    f"| {m} | {ps} | {s:g} | {d} | {ms(b['lag'])} | {fmt(b['raw'])} | "
                    f"**{fmt(b['own'])}** |")
        add("")

    main_methods = {n: [f[0] for f in FAMILIES[n]] + ["SG endpoint", "SG centred", "Kalman CA (numpy)",
                                                     "pynumdiff.kalman_filter (CA)"]
                    + (["pynumdiff.rtsdiff (non-causal)"] if n == 1 else []) for n in ORDERS}
    names = {1: "first derivative y'", 2: "second derivative y''"}

    add("## 0. Summary")
    add("")
    add("Best raw RMS (estimate at t against the truth at t; each method at its best setting, details in §1), and "
        "the RMS against the truth at t − 25 ms with every method tuned to a 25 ms delay (§3):")
    add("")
    add("| method | y' σ=0.01 | y' σ=0.1 | y'' σ=0.01 | y'' σ=0.1 | y' @25 ms σ=0.01 | y' @25 ms σ=0.1 |")
    add("|---|---|---|---|---|---|---|")

    def best_of(n, s, prefix, key, exclude=()):
        rows = [r for r in results if r["order"] == n and r["sigma"] == s and r["method"].startswith(prefix)
                and not any(x in r["method"] for x in exclude)]
        return min(rows, key=lambda r: r[key]) if rows else None

    # (label, raw-RMS method prefix, excluded substrings, 25 ms method prefix or None)
    summary = [("ours, best kernel (see §1)", "ours", ("@", "θ for"), "ours"),
               ("SG endpoint (25 ms: evaluated 25 ms before the newest sample)", "SG endpoint", (), "SG shifted @25ms"),
               ("SG centred", "SG centred", ("@",), "SG centred @25ms"),
               ("Kalman CA filter (numpy)", "Kalman CA (numpy)", (), "Kalman CA (numpy)"),
               ("Kalman CA fixed-lag smoother (numpy, lag = 25 samples)", None, (), "Kalman CA fixed-lag @25ms"),
               ("pynumdiff.kalman_filter (CA)", "pynumdiff.kalman_filter", (), "pynumdiff.kalman_filter"),
               ("pynumdiff.rtsdiff (non-causal)", "pynumdiff.rtsdiff", (), None)]
    for label, prefix, excl, m25 in summary:
        cells = []
        for n, s in [(1, 0.01), (1, 0.1), (2, 0.01), (2, 0.1)]:
            b = best_of(n, s, prefix, "raw", excl) if prefix else None
            cells.append("–" if b is None else fmt(b["raw"]))
        for s in SIGMAS:
            rows = [] if m25 is None else [
                r for r in results if r["order"] == 1 and r["sigma"] == s and r["method"].startswith(m25)
                and (r["delay"] is None or abs(r["delay"] - 0.025) < 0.00015)]
            if not rows:
                cells.append("–")
                continue
            b = min(rows, key=lambda r: r[0.025])
            note = f" ({b['method'].replace('ours ', '').replace(' @25ms', '')})" if m25 == "ours" else ""
            cells.append(fmt(b[0.025]) + note)
        add(f"| {label} | " + " | ".join(cells) + " |")
    add("")
    add("The best of ours per column: " + "; ".join(
        f"{nm}: {best_of(n, s, 'ours', 'raw', ('@', 'θ for'))['method']}, "
        f"{params_str(best_of(n, s, 'ours', 'raw', ('@', 'θ for')))}"
        for nm, n, s in [("y' σ=0.01", 1, 0.01), ("y' σ=0.1", 1, 0.1), ("y'' σ=0.01", 2, 0.01), ("y'' σ=0.1", 2, 0.1)])
        + ".")
    add("")
    add("† marks a setting at an end of the grid searched for that method (the optimum may lie beyond).")
    add("")
    add("## 1. Best raw RMS (each method tuned for the raw RMS)")
    add("")
    for n in ORDERS:
        table_best(n, "raw", f"{names[n]} — tuned for raw RMS", main_methods[n])
    add("## 2. Best RMS at the method's own delay (each method tuned for it)")
    add("")
    add("Delayed filters look much better once their delay is forgiven; the windows they pick are long, so "
        "the delays are large — this measures the shape of the estimate, not what a controller gets.")
    add("")
    for n in ORDERS:
        table_best(n, "own", f"{names[n]} — tuned for RMS at own delay",
                   [m for m in main_methods[n] if "pynumdiff" not in m])

    add("## 3. Matched delay: every method tuned to the same delay")
    add("")
    add("Each method's free settings minimise the RMS against the truth at t − d. Where a method has a design "
        "delay it is set to d: ours paper N=0 with T = 2d + Ts (mid-point delay T/2 − Ts/2); ours "
        "minimal-delay N=1 with the whole-sample window whose delay is nearest d; ours N=1 and N=2, κ=μ=n, "
        "with θ = 1 − 2(d + Ts/2)/T and T tuned (`Theta::Given`); SG with the evaluation point d before the newest "
        "sample (`pos`), window and p tuned; centred SG with 2d/Ts + 1 samples, p tuned. The Kalman filter "
        "has no delay setting: q is tuned for this score (its measured lag is shown); the fixed-lag Kalman "
        "smoother (same model, steady state, lag d/Ts samples) is the optimal linear estimator at that "
        "delay for this model.")
    add("")
    for n in ORDERS:
        for d in MATCH:
            tag = f"@{d*1e3:g}ms"
            methods = [f"ours paper N=0 κ=μ={n} {tag}", f"ours min-delay N=1 κ=μ={n} {tag}",
                       f"ours N=1 κ=μ={n}, θ for {d*1e3:g}ms", f"ours N=2 κ=μ={n}, θ for {d*1e3:g}ms",
                       f"SG shifted {tag}", f"SG centred {tag}",
                       "Kalman CA (numpy)", f"Kalman CA fixed-lag {tag}", "pynumdiff.kalman_filter (CA)"]
            add(f"### {names[n]}, d = {d*1e3:g} ms")
            add("")
            add("| method | setting | σ | delay (ms) | lag (ms) | RMS vs truth(t − d) | raw RMS |")
            add("|---|---|---|---|---|---|---|")
            for m in methods:
                for s in SIGMAS:
                    b = best(n, s, m, d)
                    if b is None:
                        continue
                    dd = "–" if b["delay"] is None else ms(b["delay"])
                    add(f"| {m} | {params_str(b) + edge_flag(results, b)} | {s:g} | {dd} | {ms(b['lag'])} | "
                        f"**{fmt(b[d])}** | "
                        f"{fmt(b['raw'])} |")
            add("")

    add("## 4. The paper kernels at fixed windows")
    add("")
    add("κ = μ = n, N = 0 (the least-squares polynomial kernels of the paper), delay T/2 − Ts/2. Predicted "
        "noise = σ·‖taps‖₂ (`taps(n).noise_gain()`); measured noise = RMS of (noisy − noise-free estimate); "
        "bias = RMS of the noise-free estimate's error (raw / at own delay).")
    add("")
    for n in ORDERS:
        fam = FAMILIES[n][0][0]
        add(f"### {names[n]} ({fam})")
        add("")
        add("| T (ms) | delay (ms) | noise gain | σ | predicted noise | measured noise | bias raw | bias at delay "
            "| raw RMS | RMS at delay |")
        add("|---|---|---|---|---|---|---|---|---|---|")
        for Lt in FIXED_TAPS:
            for s in SIGMAS:
                rs = [r for r in results if r["order"] == n and r["sigma"] == s and r["method"] == fam
                      and r["taps"] == Lt]
                if not rs:
                    continue
                r = rs[0]
                add(f"| {r['params']['T'] * 1e3:g} | {ms(r['delay'])} | {fmt(r['noise_gain'])} | {s:g} | "
                    f"{fmt(s * r['noise_gain'])} | {fmt(r['noise'])} | {fmt(r['bias_raw'])} | "
                    f"{fmt(r['bias_own'])} | {fmt(r['raw'])} | {fmt(r['own'])} |")
        add("")

    add("## 5. Checks")
    add("")
    add("**Direct vs sliding-moment engine** (σ = 0.1, seed 1, every grid window the moment engine accepts; worst "
        "max-abs difference relative to the RMS of the estimate):")
    add("")
    add("| order | kernel | shortest grid window accepted | worst relative diff | at taps | worst abs diff | "
        "relative diff at the longest window |")
    add("|---|---|---|---|---|---|---|")
    for e in engine_check:
        add(f"| {e['order']} | {e['family']} | {e['min_taps']} taps | {e['worst_rel']:.1e} | {e['worst_taps']} | "
            f"{e['worst_abs']:.1e} | {e['rel_at_max']:.1e} ({e['max_taps']} taps) |")
    add("")
    add("**Ours vs scipy's Savitzky–Golay.** With κ = μ = n the n-th derivative of the kernel is a Legendre "
        "(unweighted least-squares) kernel, and the moment-corrected taps are the unique polynomial taps of "
        "their degree that are exact at the evaluation point: they must equal SG filters of order p = n + N "
        "evaluated at the same point. Largest difference on seed 1, σ = 0.1, relative to the RMS of the estimate:")
    add("")
    add("| ours | SG | ours − SG | ours − LS | SG − LS |")
    add("|---|---|---|---|---|")
    for c in sg_check:
        add(f"| {c['ours']} | {c['sg']} | {c['rel']:.1e} | {c['ours_ls']:.1e} | {c['sg_ls']:.1e} |")
    add("")
    add("LS = the same least-squares filter computed in a well-conditioned basis (positions scaled by the "
        "window, QR). Where ours and SG differ by more than rounding, the error is scipy's: `savgol_coeffs` "
        "fits in unscaled sample positions, which loses digits for long windows and p ≥ 3.")
    add("")
    add("So the rows of ours with κ = μ = n and SG at equal windows and evaluation points coincide in the "
        "tables above; the delay-free ones differ only because the mid-point rule puts our evaluation point "
        "half a sample ahead of the newest sample (delay −Ts/2).")
    add("")
    fails = sorted(SG_FAILS, key=lambda f: -f[4])
    uniq = sorted({(f[0], f[2]) for f in fails})
    add(f"**scipy's `savgol_coeffs` is wrong for long windows** (scipy {scipy.__version__}): for "
        f"{len(fails)} of the SG settings above its coefficients differ from the well-conditioned "
        "least-squares filter by more than 1e-6 of the largest tap (worst: "
        + ", ".join(f"deriv {f[0]}, {f[1]} samples, p={f[2]}, pos={f[3]}: {f[4]:.1e}" for f in fails[:3])
        + "; (deriv, p) affected: " + ", ".join(f"({a}, {b})" for a, b in uniq) + "). It solves the "
        "Vandermonde system in unscaled positions with `lstsq`, whose cut-off now grows with the window "
        "(scipy issues #20825 and #25133). Those settings use the well-conditioned filter instead, so the SG "
        "rows are the true Savitzky–Golay filters." if fails else
        "scipy's `savgol_coeffs` agreed with the well-conditioned filter to 1e-6 for every SG setting used.")
    add("")
    add("**Constant offset** (σ = 0.01, seed 1; largest change of the estimate of the highest order when a "
        "constant is added to the signal, which should change nothing; reference: direct engine without offset):")
    add("")
    add("| estimator spec | offset | direct | sliding moments |")
    add("|---|---|---|---|")
    for c in offset_check:
        add(f"| `{c['spec']}` | {c['offset']:g} | {c['direct']:.1e} | {c['moments']:.1e} |")
    add("")
    pk = [r for r in results if r["method"].startswith("pynumdiff.kalman_filter")]
    worst = max(r["agree_numpy"] for r in pk)
    add(f"**pynumdiff forward filter vs ours**: same model and q; the largest difference of the estimates on "
        f"the scored interval (time-varying gain from P0 = 100·I vs our steady-state gain) is {worst:.1e} "
        "(units of the derivative), so their RMS agree.")
    add("")
    spread = []
    for n in ORDERS:
        for s in SIGMAS:
            b = best(n, s, FAMILIES[n][0][0], "raw")
            ps = b["per_seed_raw"]
            spread.append(f"order {n}, σ {s:g}: {min(ps):.3g} – {max(ps):.3g}")
    add("**Seed-to-seed spread** of the raw RMS of the best paper kernel (per-seed min – max): "
        + "; ".join(spread) + ". Differences between methods smaller than this spread are not significant "
        "for one realisation, though all methods see the same noise.")
    add("")
    add("The start-up of our estimator (buffer pre-filled with the first sample) is outside the scored "
        "interval. The full sweep (every window, tuning and score) is in accuracy_sweep.csv.")
    add("")

    # ---- plots
    plot_case(results, best, keep)
    add("## 6. Plots")
    add("")
    add("![estimates vs truth](accuracy.png)")
    add("")
    add("accuracy.png: seed 1, t ∈ [10, 13] s; top: y' at σ = 0.1, bottom: y'' at σ = 0.01, each method at its "
        "best raw-RMS setting (our best delay-free kernel is the same filter as the endpoint SG, evaluated half a "
        "sample ahead (delay −Ts/2), so the two curves overlap).")
    add("")
    add("![RMS vs window](accuracy_window.png)")
    add("")
    add("accuracy_window.png: raw RMS (solid) and RMS at own delay (dashed) of y' against the window, σ = 0.1.")
    add("")
    add(f"_Generated in {elapsed:.0f} s._")
    (HERE / "accuracy.md").write_text("\n".join(L) + "\n")


def key_of(r):
    m = r["method"]
    if m.startswith("ours"):
        return (r["order"], r["sigma"], m, r["spec"])
    if m.startswith("SG"):
        return (r["order"], r["sigma"], m, tuple(sorted(r["params"].items())))
    return (r["order"], r["sigma"], m, r["params"]["log10q"])


def plot_case(results, best, keep):
    fig, axes = plt.subplots(2, 1, figsize=(10, 8))
    win = (t >= 10) & (t <= 13)
    for ax, (n, s) in zip(axes, [(1, 0.1), (2, 0.01)]):
        ax.plot(t[win], truth(n, t[win]), "k", lw=2.5, label="truth")
        others = [best(n, s, f[0], "raw") for f in FAMILIES[n][1:]]
        best_other = min(others, key=lambda r: r["raw"])["method"]
        for m in [FAMILIES[n][0][0], best_other, "SG endpoint", "Kalman CA (numpy)"]:
            b = best(n, s, m, "raw")
            e = keep[key_of(b)]
            style = dict(lw=3, alpha=0.45) if m.startswith("SG") else dict(lw=1)
            ax.plot(t[win], e[win], label=f"{m}, {params_str(b)}: RMS {b['raw']:.3g}", **style)
        ax.set_title(f"{'first' if n == 1 else 'second'} derivative, σ = {s:g} (seed 1, best raw-RMS settings)")
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7, loc="lower left")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(HERE / "accuracy.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 5))
    n, s = 1, 0.1
    for i, m in enumerate([f[0] for f in FAMILIES[1]] + ["SG endpoint", "SG centred"]):
        rows = [r for r in results if r["order"] == n and r["sigma"] == s and r["method"] == m]
        if m.startswith("SG"):
            p = best(n, s, m, "raw")["params"]["p"]
            rows = [r for r in rows if r["params"]["p"] == p]
            m = f"{m} p={p}"
        rows.sort(key=lambda r: r["taps"])
        x = [r["taps"] for r in rows]
        c = f"C{i}"
        st = dict(lw=4, alpha=0.35) if m.startswith("SG") else dict(lw=1.3)
        ax.loglog(x, [r["raw"] for r in rows], "-", color=c, label=m, **st)
        ax.loglog(x, [r["own"] for r in rows], "--", color=c, **st)
    kb = best(n, s, "Kalman CA (numpy)", "raw")
    ax.axhline(kb["raw"], color="k", lw=1, ls=":", label=f"Kalman CA best raw ({params_str(kb)})")
    ax.set_xlabel("window (samples)")
    ax.set_ylabel("RMS error of y'")
    ax.set_title("y', σ = 0.1: raw RMS (solid) and RMS at own delay (dashed)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "accuracy_window.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
