"""The paper's 2x2 model-free controller written plainly in Python with numpy, the way users
write it today, on the same cycle as the Rust controller:

* one ring buffer per channel (stored twice, so the window is one contiguous slice) and one
  np.dot of the (orders x L) tap matrix with it: y_f, dy (and ddy) at once;
* F = [y^(n)]_e - alpha u_prev - beta;
* u = alpha^-1 (y*^(n) - F - beta + Kp e + Ki int e + Kd de) with np.linalg.solve;
* the reference y* from a degree-7 transition polynomial (C3 Hermite septic) per channel.

It reads the taps, the settings, the inputs and the Rust controller's u from the trace files
written by `bench-trace`, checks that it produces the same u (to 1e-9, relative to max(1, |u|)),
then times it over many cycles in the two regimes the Rust benchmarks use (best of 3 runs, and
the median), and writes OUT/python.json.

    python numpy_ipid.py OUT_DIR [CYCLES]
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

TOL = 1e-9
REPEATS = 3  # timed runs per regime; the best is reported (and the median)
MOVING_PERIOD = 100  # cycles between setpoint changes in the "moving" regime (as in Rust)


class Transition:
    """y* and its first three derivatives: at rest, or moving to a setpoint along the degree-7
    polynomial that starts from the current (y*, y*', y*'', y*''') and ends at rest."""

    # d^k/dx^k x^i = FALL[k][i] x^(i-k)
    FALL = [[math.perm(i, k) if i >= k else 0.0 for i in range(8)] for k in range(4)]
    # Value and first three derivatives of x^4..x^7 at x = 1.
    END = np.array([[1, 1, 1, 1], [4, 5, 6, 7], [12, 20, 30, 42], [24, 60, 120, 210]], dtype=float)

    def __init__(self, value: float, duration: float):
        self.c = [value] + [0.0] * 7
        self.t0 = 0.0
        self.d = duration
        self.target = value

    def __call__(self, t: float) -> list[float]:
        x = (t - self.t0) / self.d
        if x >= 1.0:
            return [self.target, 0.0, 0.0, 0.0]
        x = max(x, 0.0)
        out = []
        for k in range(4):
            v = 0.0
            for i in range(7, k - 1, -1):
                v = v * x + self.c[i] * self.FALL[k][i]
            out.append(v / self.d**k)
        return out

    def set(self, setpoint: float, t: float) -> None:
        if setpoint == self.target:
            return
        s = self(t)
        d = self.d
        c = [s[0], s[1] * d, s[2] * d * d / 2.0, s[3] * d**3 / 6.0]
        residual = [
            setpoint - (c[0] + c[1] + c[2] + c[3]),
            -(c[1] + 2.0 * c[2] + 3.0 * c[3]),
            -(2.0 * c[2] + 6.0 * c[3]),
            -(6.0 * c[3]),
        ]
        self.c = c + list(np.linalg.solve(self.END, residual))
        self.t0 = t
        self.target = setpoint


class NumpyIpid:
    """The m x m intelligent PID with algebraic derivative estimates, derivative form of F."""

    def __init__(self, spec: dict):
        ch = spec["channels"]
        self.m = len(ch)
        self.ts = spec["ts"]
        self.alpha = np.array(spec["alpha"], dtype=float)
        self.order = [c["order"] for c in ch]
        self.kp = np.array([c["kp"] for c in ch])
        self.ki = np.array([c["ki"] for c in ch])
        self.kd = np.array([c["kd"] for c in ch])
        self.beta = np.array([c["beta"] for c in ch])
        self.taps = [np.array(c["taps"], dtype=float) for c in ch]  # (orders, L)
        self.len = [t.shape[1] for t in self.taps]
        self.buf = [np.zeros(2 * n) for n in self.len]
        self.pos = [0] * self.m
        self.first = True
        self.gen = [Transition(c["initial_reference"], c["transition_time"]) for c in ch]
        self.u = np.array(spec["u0"], dtype=float)
        self.integ = np.zeros(self.m)

    def step(self, t: float, y, setpoint) -> np.ndarray:
        m = self.m
        ref = []
        for j in range(m):
            self.gen[j].set(setpoint[j], t)
            ref.append(self.gen[j](t))
        est = []
        for j in range(m):
            n, b = self.len[j], self.buf[j]
            if self.first:
                b[:] = y[j]
            else:
                p = self.pos[j] - 1 if self.pos[j] > 0 else n - 1
                b[p] = y[j]
                b[p + n] = y[j]
                self.pos[j] = p
            est.append(np.dot(self.taps[j], b[self.pos[j] : self.pos[j] + n]))
        self.first = False
        y_n = np.array([est[j][self.order[j]] for j in range(m)])
        f = y_n - self.alpha @ self.u - self.beta
        r = np.array(ref)
        e = r[:, 0] - np.asarray(y)
        de = r[:, 1] - np.array([est[j][1] for j in range(m)])
        self.integ += self.ki * e * self.ts
        r_n = np.array([ref[j][self.order[j]] for j in range(m)])
        v = r_n - f - self.beta + self.kp * e + self.integ + self.kd * de
        self.u = np.linalg.solve(self.alpha, v)
        return self.u


def check(spec: dict) -> float:
    """Run the trace's inputs; the largest |u_numpy - u_rust| / max(1, |u_rust|)."""
    c = NumpyIpid(spec)
    worst = 0.0
    for k, (y, sp, u_rust) in enumerate(zip(spec["y"], spec["setpoint"], spec["u"])):
        u = c.step(k * spec["ts"], y, sp)
        for a, b in zip(u, u_rust):
            worst = max(worst, abs(a - b) / max(1.0, abs(b)))
    return worst


def timed(spec: dict, regime: str, cycles: int) -> float:
    """Seconds per cycle over `cycles` cycles (inputs from the trace, cyclically)."""
    c = NumpyIpid(spec)
    ys = spec["y"]
    n = len(ys)
    ts = spec["ts"]
    sp_at_rest = [0.0, 0.0]
    moving = ([0.5, -0.25], [-0.5, 0.25])
    warm = 3 * max(c.len) + 10
    for k in range(warm):
        c.step(k * ts, ys[k % n], sp_at_rest if regime == "steady" else moving[(k // MOVING_PERIOD) % 2])
    t0 = time.perf_counter()
    for k in range(warm, warm + cycles):
        sp = sp_at_rest if regime == "steady" else moving[(k // MOVING_PERIOD) % 2]
        c.step(k * ts, ys[k % n], sp)
    return (time.perf_counter() - t0) / cycles


def main() -> None:
    out = Path(sys.argv[1])
    cycles = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
    rows = []
    for taps in (10, 100, 1000):
        spec = json.loads((out / f"trace_taps{taps}.json").read_text())
        err = check(spec)
        ok = bool(err <= TOL)
        row = {"taps": taps, "check_cycles": len(spec["u"]), "max_rel_u_error": err, "same_u": ok,
               "rust_sliding_moments": [c["sliding_moments"] for c in spec["channels"]]}
        for regime in ("steady", "moving"):
            runs = sorted(timed(spec, regime, cycles) * 1e9 for _ in range(REPEATS))
            row[f"{regime}_ns"] = runs[0]
            row[f"{regime}_ns_median"] = runs[len(runs) // 2]
        rows.append(row)
        print(f"numpy {taps:5d} taps: |du| <= {err:.2e} over {len(spec['u'])} cycles ({'same u' if ok else 'DIFFERENT u'}); "
              f"{row['steady_ns'] / 1e3:.1f} us/cycle steady, {row['moving_ns'] / 1e3:.1f} us/cycle moving")
    doc = {"numpy": np.__version__, "python": sys.version.split()[0], "cycles": cycles, "repeats": REPEATS, "tolerance": TOL, "rows": rows}
    (out / "python.json").write_text(json.dumps(doc, indent=2) + "\n")
    if not all(r["same_u"] for r in rows):
        sys.exit("numpy_ipid: the numpy controller does not reproduce the Rust u to 1e-9")


if __name__ == "__main__":
    main()
