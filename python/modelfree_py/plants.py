"""The paper's two plants as plain Python models, twins of the Rust crate ``modelfree-plants``.

Fliess, Join, Mboup & Sira-Ramirez, *Vers une commande multivariable sans modele* (CIFA 2006):

* :class:`Linear2x2` -- the linear 2x2 system (Example 1): minimal realisation built with
  ``scipy.signal.tf2ss`` per transfer-matrix entry (controller canonical form, the Rust crate
  uses the same convention so the states are comparable), exact zero-order hold through
  ``scipy.linalg.expm`` of the augmented matrix ``[[A, B], [0, 0]] h``.
* :class:`ThreeTanks` -- the three tanks (Example 2): the same regularised flow law, limits and
  Dormand-Prince 5(4) integrator as the Rust crate, written with the same floating-point
  operations in the same order, so that both agree to round-off (the Rust side's ``log`` and
  ``pow`` come from libm, the same on every platform; Python's from the platform's libm).
* :class:`Gaussian` / :class:`Noisy` -- the same reproducible output noise (SplitMix64 seeding,
  xoshiro256++, Marsaglia polar method); see ``tools/plants/src/noise.rs`` for the specification.
* :func:`make_plant` builds either plant from the same configuration document (dict or TOML
  text) that the plant FMU reads; :func:`simulate` runs an input sequence.

All plants share one interface: ``n_inputs``, ``n_outputs``, ``time``, ``outputs`` (list of
floats at the current time, measured for :class:`Noisy`), ``state``, ``step(u, h)`` (inputs held
over ``h`` seconds), ``reset()``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np
import scipy.linalg
import scipy.signal

__all__ = [
    "SplitMix64",
    "Xoshiro256pp",
    "Gaussian",
    "Noisy",
    "Linear2x2",
    "ThreeTanksParams",
    "ThreeTanks",
    "linear2x2_realisation",
    "zoh",
    "sg",
    "make_plant",
    "simulate",
]

_M64 = 0xFFFFFFFFFFFFFFFF


# --------------------------------------------------------------------------------------------
# Noise
# --------------------------------------------------------------------------------------------


class SplitMix64:
    """SplitMix64: expands a 64-bit seed into the xoshiro256++ state."""

    def __init__(self, seed: int):
        self.state = seed & _M64

    def next_u64(self) -> int:
        """The next 64-bit output."""
        self.state = (self.state + 0x9E3779B97F4A7C15) & _M64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
        return z ^ (z >> 31)


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _M64


class Xoshiro256pp:
    """xoshiro256++ 1.0 (Blackman & Vigna); seeded through SplitMix64 unless ``s`` is given."""

    def __init__(self, seed: int = 0, s: list[int] | None = None):
        if s is None:
            sm = SplitMix64(seed)
            s = [sm.next_u64() for _ in range(4)]
        self.s = [v & _M64 for v in s]

    def next_u64(self) -> int:
        """The next 64-bit output."""
        s = self.s
        result = (_rotl((s[0] + s[3]) & _M64, 23) + s[0]) & _M64
        t = (s[1] << 17) & _M64
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        return result

    def next_f64(self) -> float:
        """Uniform double in [0, 1): the top 53 bits times 2**-53."""
        return float(self.next_u64() >> 11) * (1.0 / float(1 << 53))


class Gaussian:
    """Standard normal draws, Marsaglia polar method on xoshiro256++ (spare value kept)."""

    def __init__(self, seed: int = 0):
        self.rng = Xoshiro256pp(seed)
        self.spare: float | None = None

    def next_standard(self) -> float:
        """The next N(0, 1) draw."""
        if self.spare is not None:
            z = self.spare
            self.spare = None
            return z
        while True:
            a = 2.0 * self.rng.next_f64() - 1.0
            b = 2.0 * self.rng.next_f64() - 1.0
            q = a * a + b * b
            if 0.0 < q < 1.0:
                m = math.sqrt(-2.0 * math.log(q) / q)
                self.spare = b * m
                return a * m


class Noisy:
    """A plant with additive Gaussian output noise, one draw per output per sample time.

    A measurement is drawn at construction, after every ``step`` and after ``reset`` (which
    also restarts the generator); draws happen even with ``std = 0``.
    """

    def __init__(self, plant, std: float = 0.0, seed: int = 0):
        if not (math.isfinite(std) and std >= 0.0):
            raise ValueError(f"noise std must be finite and >= 0, got {std}")
        self.plant = plant
        self.std = float(std)
        self.seed = int(seed)
        self.gen = Gaussian(self.seed)
        self.n_inputs = plant.n_inputs
        self.n_outputs = plant.n_outputs
        self._measure()

    def _measure(self):
        std = self.std
        self.measured = [y + std * self.gen.next_standard() for y in self.plant.outputs]

    @property
    def outputs(self) -> list[float]:
        """Measured outputs at the current time."""
        return list(self.measured)

    @property
    def true_outputs(self) -> list[float]:
        """Noise-free outputs at the current time."""
        return self.plant.outputs

    @property
    def state(self) -> list[float]:
        """State of the noise-free plant."""
        return self.plant.state

    @property
    def time(self) -> float:
        """Current time in s."""
        return self.plant.time

    def step(self, u, h: float):
        """Advance by ``h`` s with ``u`` held, then draw a new measurement."""
        self.plant.step(u, h)
        self._measure()

    def reset(self):
        """Initial state, time 0, generator restarted."""
        self.plant.reset()
        self.gen = Gaussian(self.seed)
        self._measure()


def _check_step(u, n: int, h: float) -> list[float]:
    u = [float(v) for v in u]
    if len(u) != n:
        raise ValueError(f"expected {n} inputs, got {len(u)}")
    if not all(math.isfinite(v) for v in u):
        raise ValueError(f"inputs must be finite: {u}")
    if not (math.isfinite(h) and h >= 0.0):
        raise ValueError(f"step length must be finite and >= 0, got {h}")
    return u


# --------------------------------------------------------------------------------------------
# Linear 2x2
# --------------------------------------------------------------------------------------------

#: (numerator, denominator roots, input, output) of the nonzero entries; G11 = s^3/(... s) with
#: the common factor s cancelled (minimal realisation, see tools/plants/src/linear.rs).
LINEAR2X2_ENTRIES = [
    ([1.0, 0.0, 0.0], [-0.01, -0.1, 1.0], 0, 0),
    ([1.0, 1.0], [-0.003, 0.03, -0.3, -3.0], 0, 1),
    ([1.0, 0.0, 0.0], [-0.004, -0.04, 0.4, -4.0], 1, 1),
]


def linear2x2_realisation():
    """``(A, B, C)`` of the minimal 11-state realisation (``D = 0``), via ``scipy.signal.tf2ss``."""
    blocks = []
    for num, roots, inp, out in LINEAR2X2_ENTRIES:
        den = np.poly(roots)
        a, b, c, d = scipy.signal.tf2ss(num, den)
        assert np.all(d == 0.0), "strictly proper"
        blocks.append((a, b, c, inp, out))
    n = sum(bl[0].shape[0] for bl in blocks)
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    C = np.zeros((2, n))
    off = 0
    for a, b, c, inp, out in blocks:
        k = a.shape[0]
        A[off : off + k, off : off + k] = a
        B[off : off + k, inp] = b[:, 0]
        C[out, off : off + k] = c[0, :]
        off += k
    return A, B, C


def zoh(A, B, h: float):
    """Exact ZOH discretisation ``(Ad, Bd)`` for the step ``h``: expm([[A, B], [0, 0]] h)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


class Linear2x2:
    """The paper's linear 2x2 plant: inputs u1, u2; outputs y1, y2; 11 states."""

    n_inputs = 2
    n_outputs = 2
    n_states = 11

    def __init__(self, x0=None):
        self.A, self.B, self.C = linear2x2_realisation()
        x0 = np.zeros(self.n_states) if x0 is None else np.asarray(x0, dtype=float)
        if x0.shape != (self.n_states,) or not np.all(np.isfinite(x0)):
            raise ValueError("linear2x2: x0 must have 11 finite values")
        self.x0 = x0.copy()
        self.x = x0.copy()
        self.t = 0.0
        self._cache: tuple[float, np.ndarray, np.ndarray] | None = None

    @property
    def outputs(self) -> list[float]:
        """``y = C x``."""
        return [float(v) for v in self.C @ self.x]

    @property
    def state(self) -> list[float]:
        """The 11 states."""
        return [float(v) for v in self.x]

    @property
    def time(self) -> float:
        """Current time in s."""
        return self.t

    def step(self, u, h: float):
        """Advance by ``h`` s with ``u`` held (exact)."""
        u = _check_step(u, 2, h)
        if h == 0.0:
            return
        if self._cache is None or self._cache[0] != h:
            self._cache = (h, *zoh(self.A, self.B, h))
        _, ad, bd = self._cache
        self.x = ad @ self.x + bd @ np.array(u)
        self.t += h

    def reset(self):
        """Initial state, time 0."""
        self.x = self.x0.copy()
        self.t = 0.0


# --------------------------------------------------------------------------------------------
# Three tanks
# --------------------------------------------------------------------------------------------


@dataclass
class ThreeTanksParams:
    """Parameters (same names, units and defaults as the Rust ``ThreeTanksParams``)."""

    s: float = 0.0154  #: tank cross-section, m^2
    sp: float = 5e-5  #: pipe / outlet cross-section, m^2
    g: float = 9.81  #: gravity, m/s^2
    mu1: float = 0.5  #: coefficient of the pipe 1-3
    mu2: float = 0.675  #: coefficient of the outlet of tank 2
    mu3: float = 0.5  #: coefficient of the pipe 3-2
    height: float = 0.62  #: tank height, m (overflow)
    q_max: float = 1e-4  #: maximum pump flow, m^3/s
    x0: list = field(default_factory=lambda: [0.0, 0.0, 0.0])  #: initial levels, m
    rtol: float = 1e-10  #: integrator relative tolerance
    atol: float = 1e-12  #: integrator absolute tolerance, m
    h_init: float = 1e-3  #: first integration step, s
    delta: float = 1e-6  #: regularisation head of the sqrt law, m (0 = exact)

    def coefficients(self) -> list[float]:
        """``[C1, C2, C3]``, ``C_n = mu_n Sp sqrt(2 g) / S``."""
        r = self.sp * math.sqrt(2.0 * self.g) / self.s
        return [self.mu1 * r, self.mu2 * r, self.mu3 * r]

    def validate(self):
        """Raise ValueError on an invalid parameter."""
        for name in ("s", "g", "height", "rtol", "atol", "h_init"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"three_tanks: {name} must be finite and > 0, got {v}")
        for name in ("sp", "mu1", "mu2", "mu3", "q_max", "delta"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"three_tanks: {name} must be finite and >= 0, got {v}")
        if len(self.x0) != 3:
            raise ValueError("three_tanks: x0 must have 3 values")
        for i, v in enumerate(self.x0):
            if not (math.isfinite(v) and 0.0 <= v <= self.height):
                raise ValueError(f"three_tanks: x0[{i + 1}] must be in [0, height], got {v}")


def sg(d: float, delta: float) -> float:
    """``sign(d) sqrt|d|`` regularised below ``delta``: ``d / sqrt(sqrt(d^2 + delta^2))``."""
    if delta > 0.0:
        return d / math.sqrt(math.sqrt(d * d + delta * delta))
    if d > 0.0:
        return math.sqrt(d)
    if d < 0.0:
        return -math.sqrt(-d)
    return 0.0


# Dormand-Prince 5(4) tableau (same literals as the Rust crate).
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0
A64, A65 = 49.0 / 176.0, -5103.0 / 18656.0
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1, E3, E4 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0
E5, E6, E7 = -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0


def _combine(x, h, terms):
    out = []
    for i in range(3):
        acc = 0.0
        for j, (a, k) in enumerate(terms):
            if j == 0:
                acc = a * k[i]
            else:
                acc += a * k[i]
        out.append(x[i] + h * acc)
    return out


def _clamp(v: float, hi: float) -> float:
    return min(max(v, 0.0), hi)


class ThreeTanks:
    """The three tanks: inputs pump flows q1, q2 in m^3/s (clamped to [0, q_max]),
    outputs levels x1, x2, x3 in m. Same algorithm as ``tools/plants/src/tanks.rs``."""

    n_inputs = 2
    n_outputs = 3

    def __init__(self, params: ThreeTanksParams | None = None, **overrides):
        params = copy.deepcopy(params) if params is not None else ThreeTanksParams()
        for k, v in overrides.items():
            if k not in {f.name for f in fields(ThreeTanksParams)}:
                raise ValueError(f"three_tanks: unknown parameter {k}")
            setattr(params, k, v)
        params.x0 = [float(v) for v in params.x0]
        params.validate()
        self.params = params
        self.c = params.coefficients()
        self.reset()

    def reset(self):
        """Initial levels, time 0, initial step proposal, statistics cleared."""
        self.x = list(self.params.x0)
        self.t = 0.0
        self.h_next = self.params.h_init
        self.applied = [0.0, 0.0]
        self.accepted = 0
        self.rejected = 0
        self.forced = 0
        self.evaluations = 0

    @property
    def outputs(self) -> list[float]:
        """Levels x1, x2, x3 in m."""
        return list(self.x)

    @property
    def state(self) -> list[float]:
        """Levels x1, x2, x3 in m."""
        return list(self.x)

    @property
    def time(self) -> float:
        """Current time in s."""
        return self.t

    def derivatives(self, x, q) -> list[float]:
        """dx/dt in m/s at levels ``x`` with (clamped) pump flows ``q``, limits included."""
        h = self.params.height
        s = self.params.s
        c1, c2, c3 = self.c
        delta = self.params.delta
        xc = [_clamp(x[0], h), _clamp(x[1], h), _clamp(x[2], h)]
        f13 = c1 * sg(xc[0] - xc[2], delta)
        f32 = c3 * sg(xc[2] - xc[1], delta)
        f2 = c2 * sg(xc[1], delta)
        d = [-f13 + q[0] / s, f32 - f2 + q[1] / s, f13 - f32]
        for i in range(3):
            if (xc[i] <= 0.0 and d[i] < 0.0) or (xc[i] >= h and d[i] > 0.0):
                d[i] = 0.0
        return d

    def _f(self, x, q):
        self.evaluations += 1
        return self.derivatives(x, q)

    def step(self, u, h_total: float):
        """Advance by ``h_total`` s with pump flows ``u`` held (Dormand-Prince 5(4))."""
        u = _check_step(u, 2, h_total)
        qm = self.params.q_max
        q = [min(max(u[0], 0.0), qm), min(max(u[1], 0.0), qm)]
        self.applied = q
        if h_total == 0.0:
            return
        t0 = self.t
        rtol, atol, hmax = self.params.rtol, self.params.atol, self.params.height
        x = list(self.x)
        k1 = self._f(x, q)
        tau = 0.0
        while True:
            remaining = h_total - tau
            proposal = self.h_next
            hs = proposal
            last = False
            if hs >= remaining:
                hs = remaining
                last = True
            rejected = False
            while True:
                y2 = _combine(x, hs, [(A21, k1)])
                k2 = self._f(y2, q)
                y3 = _combine(x, hs, [(A31, k1), (A32, k2)])
                k3 = self._f(y3, q)
                y4 = _combine(x, hs, [(A41, k1), (A42, k2), (A43, k3)])
                k4 = self._f(y4, q)
                y5 = _combine(x, hs, [(A51, k1), (A52, k2), (A53, k3), (A54, k4)])
                k5 = self._f(y5, q)
                y6 = _combine(x, hs, [(A61, k1), (A62, k2), (A63, k3), (A64, k4), (A65, k5)])
                k6 = self._f(y6, q)
                yn = _combine(x, hs, [(B1, k1), (B3, k3), (B4, k4), (B5, k5), (B6, k6)])
                k7 = self._f(yn, q)
                ssum = 0.0
                for i in range(3):
                    e = hs * (
                        E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]
                    )
                    sc = atol + rtol * max(abs(x[i]), abs(yn[i]))
                    r = e / sc
                    ssum += r * r
                err = math.sqrt(ssum / 3.0)
                if err == 0.0:
                    fac = 5.0
                else:
                    fac = min(max(0.9 * err**-0.2, 0.2), 5.0)
                h_min = 1e-14 * (1.0 + abs(t0 + tau))
                if err <= 1.0 or hs <= h_min:
                    if err > 1.0:
                        self.forced += 1
                    self.accepted += 1
                    x = [_clamp(yn[0], hmax), _clamp(yn[1], hmax), _clamp(yn[2], hmax)]
                    k1 = k7
                    nxt = hs * (min(fac, 1.0) if rejected else fac)
                    if last and not rejected and nxt < proposal:
                        nxt = proposal
                    self.h_next = nxt
                    if last:
                        tau = h_total
                    else:
                        tau += hs
                    break
                self.rejected += 1
                rejected = True
                last = False
                hs *= min(fac, 1.0)
            if tau >= h_total:
                break
        self.x = x
        self.t = t0 + h_total


# --------------------------------------------------------------------------------------------
# Configuration and simulation
# --------------------------------------------------------------------------------------------


def make_plant(config) -> Noisy:
    """Build a plant from the configuration document the plant FMU reads (TOML text or dict):

    ``plant = "linear2x2" | "three_tanks"``, optional ``[noise]`` (``std``, ``seed``), optional
    ``[linear2x2]`` (``x0``) or ``[three_tanks]`` (fields of :class:`ThreeTanksParams`).
    """
    if isinstance(config, str):
        import tomllib

        config = tomllib.loads(config)
    config = dict(config)
    unknown = set(config) - {"plant", "noise", "linear2x2", "three_tanks"}
    if unknown:
        raise ValueError(f"plant config: unknown keys {sorted(unknown)}")
    kind = config.get("plant")
    noise = dict(config.get("noise") or {})
    if set(noise) - {"std", "seed"}:
        raise ValueError(f"plant config: unknown noise keys {sorted(set(noise) - {'std', 'seed'})}")
    std = float(noise.get("std", 0.0))
    seed = int(noise.get("seed", 0))
    if kind == "linear2x2":
        if "three_tanks" in config:
            raise ValueError('[three_tanks] given but plant = "linear2x2"')
        sec = dict(config.get("linear2x2") or {})
        if set(sec) - {"x0"}:
            raise ValueError(f"linear2x2: unknown keys {sorted(set(sec) - {'x0'})}")
        plant = Linear2x2(sec.get("x0"))
    elif kind == "three_tanks":
        if "linear2x2" in config:
            raise ValueError('[linear2x2] given but plant = "three_tanks"')
        plant = ThreeTanks(**dict(config.get("three_tanks") or {}))
    else:
        raise ValueError(f"plant config: unknown plant {kind!r}")
    return Noisy(plant, std, seed)


def simulate(plant, u_seq, h) -> dict:
    """Run ``plant`` from its current state through the inputs ``u_seq`` (one row per step).

    ``h`` is one step length or one per step. Returns numpy arrays ``t`` (n+1), ``y`` (measured,
    n+1 rows, the first before any step), ``y_true`` (noise-free; equals ``y`` for a plant
    without noise) and ``x`` (states).
    """
    u_seq = [list(map(float, u)) for u in u_seq]
    hs = [float(h)] * len(u_seq) if np.isscalar(h) else [float(v) for v in h]
    if len(hs) != len(u_seq):
        raise ValueError("one step length per input row")

    def true_y():
        return plant.true_outputs if hasattr(plant, "true_outputs") else plant.outputs

    t, y, yt, x = [plant.time], [plant.outputs], [true_y()], [plant.state]
    for u, hk in zip(u_seq, hs):
        plant.step(u, hk)
        t.append(plant.time)
        y.append(plant.outputs)
        yt.append(true_y())
        x.append(plant.state)
    return {
        "t": np.array(t),
        "y": np.array(y),
        "y_true": np.array(yt),
        "x": np.array(x),
    }


def params_dict(p: ThreeTanksParams) -> dict:
    """The parameters as a plain dict (for TOML/JSON configuration documents)."""
    return asdict(p)
