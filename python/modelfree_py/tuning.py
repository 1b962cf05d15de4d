"""The tuner's evidence (reports/tuning): `modelfree tune CONFIG --plant PLANT.fmu` on a set of
plants, then `modelfree simulate` of the tuned configuration on a tracking scenario, against a
reference configuration (the shipped hand-tuned example, or the user's guess) on the same
scenario. Everything runs through the command line; the plants nothing was tuned for are Python
models packaged as FMUs of the project's plant library (`plant = "lti"`)."""

from __future__ import annotations

import csv
import functools
import os
import subprocess
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from modelfree_py import names
from modelfree_py.examples import LINEAR, TANKS

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
NOISE_STD = 0.01

#: The linear plants of these cases, one TOML file each (``plant = "lti"``): the plant library
#: (fmu/plant-models) discretises them exactly and draws their noise; ``build_plant`` packages one.
PLANTS = EXAMPLES / "plants"


@dataclass(frozen=True)
class LtiPlant:
    """A linear plant x' = A x + B (u + load)(t - dead_time), y = C x, defined by its file in
    examples/plants/."""

    path: Path

    @functools.cached_property
    def params(self) -> dict:
        """The file's ``[lti]`` section: name, description, a, b, c, dead_time."""
        with open(self.path, "rb") as f:
            return tomllib.load(f)["lti"]

    @property
    def name(self) -> str:
        return self.params["name"]

    @property
    def dead_time(self) -> float:
        """The input dead time (s): the start value of the FMU's fixed parameter `dead_time`."""
        return float(self.params.get("dead_time", 0.0))


MASS_SPRING_DAMPER = LtiPlant(PLANTS / "mass_spring_damper.toml")
COUPLED = LtiPlant(PLANTS / "coupled_two_by_two.toml")
DC_MOTOR = LtiPlant(PLANTS / "dc_motor_position.toml")
NON_MINIMUM_PHASE = LtiPlant(PLANTS / "non_minimum_phase.toml")


def build_plant(plant: LtiPlant, out_dir: Path) -> Path:
    """Packages the plant as `<out_dir>/<name>.fmu`, with the release build of the plant
    library (linux64) and its packager (``package-plant-fmus --config``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{plant.name}.fmu"
    res = subprocess.run([str(_plant_packager()), "--config", str(plant.path), "--output", str(out)], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr)
    return out


@functools.cache
def _plant_packager() -> Path:
    """target/release/package-plant-fmus, built with the plant library beside it."""
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "modelfree-plants"], cwd=ROOT, check=True, capture_output=True)
    return ROOT / "target" / "release" / "package-plant-fmus"


@dataclass
class Case:
    """One tuning case: the configuration the user starts from, the plant, the experiment's
    start values, the tracking scenario and the configuration compared against."""

    key: str
    title: str
    start_config: str
    plant: Path
    plant_start: dict
    controller_start: dict
    stop_time: float
    #: rows (time, setpoint of each channel), piecewise constant.
    schedule: tuple
    #: the configuration the tuned one is measured against (its text) and what it is.
    baseline: str
    baseline_name: str
    expect_refusal: bool = False


def modelfree_exe() -> Path:
    """target/release/modelfree, or the executable $MODELFREE_EXE names (another build)."""
    return Path(os.environ.get("MODELFREE_EXE") or ROOT / "target" / "release" / "modelfree")


def _run(args: list, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(modelfree_exe()), *map(str, args)], cwd=cwd, capture_output=True, text=True)


def _starts(d: dict, prefix: str, declared: Iterable[str]) -> list:
    """``--start-value`` options for the values of ``d`` (arrays given whole expanded to the
    elements ``declared`` names)."""
    out = []
    for k, v in names.expand(declared, d).items():
        out += ["--start-value", f"{prefix}.{k}", repr(v)]
    return out


@dataclass
class Tuned:
    ok: bool
    message: str
    config: Path | None = None
    text: str = ""
    experiment: dict = field(default_factory=dict)
    check: dict = field(default_factory=dict)
    #: what `modelfree tune` wrote on standard error (the refusal, or warnings of a proposal).
    stderr: str = ""


def read_columns(path: Path) -> dict:
    with open(path) as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.array([[float(c) for c in r] for r in rows[1:]])
    return {h: data[:, i] for i, h in enumerate(head)}


def tune(case: Case, work: Path, seed: int = 1) -> Tuned:
    """`modelfree tune START --plant PLANT -o TUNED` with the case's start values."""
    work.mkdir(parents=True, exist_ok=True)
    cfg = work / f"{case.key}_start.toml"
    cfg.write_text(case.start_config)
    out = work / f"{case.key}_tuned.toml"
    out.unlink(missing_ok=True)
    args = ["tune", cfg, "--plant", case.plant, "-o", out, "--record-experiment", work / f"{case.key}_exp.csv",
            "--record-check", work / f"{case.key}_check.csv",
            *_starts(dict(case.plant_start, noise_std=NOISE_STD, noise_seed=seed), "plant", names.of_fmu(case.plant)),
            *_starts(case.controller_start, "controller", names.of_config(modelfree_exe(), cfg))]
    res = _run(args, work)
    exp, check = (read_columns(p) if p.exists() else {} for p in (work / f"{case.key}_exp.csv", work / f"{case.key}_check.csv"))
    if res.returncode != 0:
        # A refusal by the closed-loop check keeps its record.
        return Tuned(False, res.stderr.strip(), experiment=exp, check=check, stderr=res.stderr)
    return Tuned(True, res.stdout, out, out.read_text(), exp, check, stderr=res.stderr)


def loop_names(config: Path, plant: Path) -> dict[str, list[str]]:
    """The closed loop's variables as ``modelfree simulate`` names them, element by element in
    index order: the controller's ``setpoint``, ``y_ref_used``, ``u`` and ``u_runaway`` (from
    ``modelfree model-description CONFIG``), the plant's ``y_true`` and ``load``."""
    ctrl, pl = names.of_config(modelfree_exe(), config), names.of_fmu(plant)
    out = {b: names.qualified("controller", names.elements(ctrl, b, c))
           for b, c in (("setpoint", "input"), ("y_ref_used", "output"), ("u", "output"), ("u_runaway", "output"))}
    out.update({b: names.qualified("plant", names.elements(pl, b, c)) for b, c in (("y_true", "output"), ("load", "input"))})
    return out


def scenario(case: Case, config_text: str, name: str, work: Path, seed: int = 1) -> dict:
    """`modelfree simulate CONFIG --plant PLANT` on the case's setpoint schedule; RMS of the
    tracking error y_ref_used - y_true per channel (the demo's measure), and when the runaway
    diagnostic first flagged each input (``runaway``)."""
    cfg = work / f"{case.key}_{name}.toml"
    cfg.write_text(config_text)
    m = len(case.schedule[0][1])
    v = loop_names(cfg, case.plant)
    sched = work / f"{case.key}_schedule.csv"
    with open(sched, "w") as f:
        f.write("time," + ",".join(v["setpoint"][:m]) + "\n")
        for t, row in case.schedule:
            f.write(f"{t}," + ",".join(repr(float(x)) for x in row) + "\n")
    out = work / f"{case.key}_{name}_scenario.csv"
    outs = []
    for j in range(m):
        outs += ["--output-variable", v["y_true"][j], "--output-variable", v["y_ref_used"][j]]
    for i in range(m):
        outs += ["--output-variable", v["u"][i], "--output-variable", v["u_runaway"][i]]
    args = ["simulate", cfg, "--plant", case.plant, "--stop-time", case.stop_time, "--input-file", sched,
            *_starts(dict(case.plant_start, noise_std=NOISE_STD, noise_seed=seed), "plant", names.of_fmu(case.plant)), *outs,
            "--output-file", out, "-q"]
    res = _run(args, work)
    if res.returncode not in (0, 8):
        raise RuntimeError(res.stderr)
    col = read_columns(out)
    e = np.array([col[v["y_ref_used"][j]] - col[v["y_true"][j]] for j in range(m)])
    rms = [float(np.sqrt(np.mean(ej**2))) if np.all(np.isfinite(ej)) else float("inf") for ej in e]
    u = [col[v["u"][i]] for i in range(m)]
    rms_u = [float(np.sqrt(np.mean(ui**2))) if np.all(np.isfinite(ui)) else float("inf") for ui in u]
    # When the controller's runaway diagnostic first flagged each input (None: never).
    runaway = [next((float(t) for t, f in zip(col["time"], col[v["u_runaway"][i]]) if f), None) for i in range(m)]
    return dict(col=col, rms=rms, rms_u=rms_u, runaway=runaway, diverged=res.returncode != 0 or not np.all(np.isfinite(e)))


def with_changes(text: str, alpha_factor: float = 1.0, channel: dict | None = None, inputs: list | None = None) -> str:
    """A configuration text with alpha scaled, channel estimator windows set, and lines added to
    each [[input]] (e.g. tune_amplitude)."""
    cfg = tomllib.loads(text)
    out = []
    input_k = -1
    for line in text.splitlines():
        if line.startswith("alpha = "):
            alpha = [[v * alpha_factor for v in row] for row in cfg["alpha"]]
            line = f"alpha = {alpha}"
        if channel and line.startswith("window = ") and "window" in channel:
            line = f"window = {channel['window']}"
        out.append(line)
        if line.strip() == "[[input]]":
            input_k += 1
            if inputs:
                out.append(inputs[input_k])
    return "\n".join(out) + "\n"


def paper_cases(fmus: Path) -> list:
    """The paper's two plants from alpha x0.1 and x10 (the shipped examples otherwise)."""
    lin = (EXAMPLES / "linear2x2.toml").read_text()
    tanks = (EXAMPLES / "three_tanks.toml").read_text()
    lin_sched, tank_sched = LINEAR.schedule, TANKS.schedule
    # The levels 0.2 / 0.1 / 0.15 m are the equilibrium of these flows (m^3/s).
    tank_u0 = {"u_manual": [2.476e-5, 2.251e-5]}
    cases = []
    for f in (0.1, 10.0):
        cases.append(Case(
            f"linear_x{f:g}", f"linear 2x2, alpha x{f:g}",
            with_changes(lin, f, inputs=["tune_amplitude = 10.0", "tune_amplitude = 10.0"]),
            fmus / LINEAR.plant, LINEAR.plant_start, {}, LINEAR.t_end, lin_sched, lin, "shipped linear2x2.toml"))
    for f in (0.1, 10.0):
        # The shipped 1 s window cannot see the pumps through 1 cm of level noise (signal/noise
        # 1.2 at the largest amplitude that fits in the pump range): the experiment runs with
        # 10 s, and the tuner advises the window the noise allows.
        cases.append(Case(
            f"tanks_x{f:g}", f"three tanks, alpha x{f:g} (experiment window 10 s)",
            with_changes(tanks, f, channel={"window": 10.0}, inputs=["tune_amplitude = 2e-5", "tune_amplitude = 2e-5"]),
            fmus / TANKS.plant, TANKS.plant_start, tank_u0, TANKS.t_end, tank_sched,
            tanks, "shipped three_tanks.toml"))
    return cases


MSD_GUESS = '''name = "msd"
description = "A first guess for a mass-spring-damper: alpha from a rough force/mass, window and gains by rule of thumb"
sample_period = 0.01
alpha = [[5.0]]
reference = "generator"
[[channel]]
name = "x"
order = 2
Kp = 4.0
Kd = 4.0
transition_time = 1.0
[channel.estimator]
window = 0.1
[[input]]
name = "F"
u_min = -50.0
u_max = 50.0
tune_amplitude = 5.0
'''

MOTOR_GUESS = '''name = "motor"
description = "A first guess for a DC motor position loop: alpha from a rough gain, window and gains by rule of thumb"
sample_period = 0.01
alpha = [[20.0]]
reference = "generator"
[[channel]]
name = "theta"
order = 2
Kp = 4.0
Kd = 4.0
transition_time = 1.0
[channel.estimator]
window = 0.1
[[input]]
name = "V"
u_min = -24.0
u_max = 24.0
tune_amplitude = 2.0
'''

COUPLED_GUESS = '''name = "coupled"
description = "A first guess for a coupled 2x2 plant: diagonal alpha, one window, gains by rule of thumb"
sample_period = 0.01
alpha = [[5.0, 0.0], [0.0, 5.0]]
reference = "generator"
[[channel]]
name = "y1"
Kp = 2.0
transition_time = 1.0
[channel.estimator]
window = 0.1
[[channel]]
name = "y2"
Kp = 2.0
transition_time = 1.0
[channel.estimator]
window = 0.1
[[input]]
name = "u1"
u_min = -20.0
u_max = 20.0
tune_amplitude = 1.0
[[input]]
name = "u2"
u_min = -20.0
u_max = 20.0
tune_amplitude = 1.0
'''

NMP_GUESS = '''name = "nmp"
sample_period = 0.01
alpha = [[1.0]]
reference = "generator"
[[channel]]
Kp = 2.0
tune_time_constant = 2.0
transition_time = 1.0
[channel.estimator]
window = 0.1
[[input]]
u_min = -10.0
u_max = 10.0
tune_amplitude = 1.0
'''


def new_plant_cases(plants: Path) -> list:
    """Three plants nothing in the project was tuned for, and a non-minimum-phase one."""
    msd = build_plant(MASS_SPRING_DAMPER, plants)
    coupled = build_plant(COUPLED, plants)
    motor = build_plant(DC_MOTOR, plants)
    nmp = build_plant(NON_MINIMUM_PHASE, plants)
    return [
        Case("msd", "mass-spring-damper, from a guess", MSD_GUESS, msd, {}, {}, 20.0,
             ((0.0, (0.0,)), (1.0, (0.1,)), (8.0, (-0.05,)), (14.0, (0.0,))), MSD_GUESS, "the guess"),
        Case("coupled", "coupled 2x2, from a diagonal guess", COUPLED_GUESS, coupled, {}, {}, 20.0,
             ((0.0, (0.0, 0.0)), (1.0, (1.0, 0.0)), (6.0, (1.0, 0.5)), (11.0, (0.0, 0.5)), (15.0, (0.0, 0.0))),
             COUPLED_GUESS, "the guess"),
        # Added after tune_margin's default was chosen on the others: a held-out check of it.
        Case("motor", "DC motor position, from a guess", MOTOR_GUESS, motor, {}, {}, 20.0,
             ((0.0, (0.0,)), (1.0, (1.0,)), (8.0, (-0.5,)), (14.0, (0.0,))), MOTOR_GUESS, "the guess"),
        Case("nmp", "non-minimum phase (1 - s)/(s + 1)^2", NMP_GUESS, nmp, {}, {}, 10.0,
             ((0.0, (0.0,)), (1.0, (0.5,))), NMP_GUESS, "the guess", expect_refusal=True),
    ]


# Plants with an input dead time, nothing was tuned for (reports/tuning/deadtime.py,
# tests/tuning/test_deadtime.py): a first-order plant with the dead time as its FMU parameter, an
# integrating one and a second-order one.
FOPDT = LtiPlant(PLANTS / "first_order_dead_time.toml")
#: K and tau of K/(tau s + 1) = c b / (s - a), from the file.
FOPDT_TAU = -1.0 / FOPDT.params["a"][0][0]
FOPDT_GAIN = FOPDT.params["c"][0][0] * FOPDT.params["b"][0][0] * FOPDT_TAU
#: theta / tau of the first-order plant's cases.
FOPDT_RATIOS = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)
INTEGRATING_DEAD_TIME = LtiPlant(PLANTS / "integrating_dead_time.toml")
SECOND_ORDER_DEAD_TIME = LtiPlant(PLANTS / "second_order_dead_time.toml")

#: What a user would start from on a SISO loop of unknown dead time: order 1, a 0.1 s window, a
#: requested closed-loop time constant of 1 s (Kp, Ki: the placement at that tau), u within +-10
#: and an excitation of 0.5.
DEAD_TIME_START = '''name = "deadtime"
description = "A plausible start for a SISO loop: order 1, window 0.1 s, tau = 1 s requested"
sample_period = 0.01
alpha = [[1.0]]
reference = "generator"
[[channel]]
name = "y"
order = 1
Kp = 2.0
Ki = 1.0
tune_time_constant = 1.0
transition_time = 1.0
[channel.estimator]
window = 0.1
[[input]]
name = "u"
u_min = -10.0
u_max = 10.0
tune_amplitude = 0.5
'''
#: The closed-loop time constant DEAD_TIME_START requests (s).
REQUESTED_TAU = 1.0


@dataclass
class DeadTimeCase:
    """A plant with dead time: the tuning case, the true dead time and (first-order plant) its
    ratio to tau, and the SIMC PI computed from the true plant."""

    case: Case
    theta: float
    ratio: float | None
    #: SIMC (Skogestad 2003): Kc, tau_I, the closed-loop tau_c they were computed for, and how.
    kc: float
    tau_i: float
    tau_c: float
    simc_note: str


def simc_fopdt(k: float, tau: float, theta: float, tau_c: float) -> tuple:
    """SIMC PI of K e^(-theta s)/(tau s + 1): Kc = tau/(K (tau_c + theta)), tau_I = min(tau, 4 (tau_c + theta))."""
    return tau / (k * (tau_c + theta)), min(tau, 4.0 * (tau_c + theta))


def simc_integrating(k: float, theta: float, tau_c: float) -> tuple:
    """SIMC PI of k e^(-theta s)/s: Kc = 1/(k (tau_c + theta)), tau_I = 4 (tau_c + theta)."""
    return 1.0 / (k * (tau_c + theta)), 4.0 * (tau_c + theta)


def simc_config(kc: float, tau_i: float, note: str) -> str:
    """The SIMC PI as the controller FMU's classical mode (mode = 2: alpha u = Kp e + Ki int e, no
    F and no feedforward of y*'), alpha = 1, so Kp = Kc and Ki = Kc/tau_I; e from the raw y, the
    same reference generator, limits and anti-windup as the iPID's configuration."""
    return f'''name = "simc_pi"
description = "SIMC PI (Skogestad 2003) from the true plant: {note}"
sample_period = 0.01
alpha = [[1.0]]
reference = "generator"
mode = "classical_pid"
anti_windup = "conditional"
[[channel]]
name = "y"
order = 1
Kp = {kc!r}
Ki = {kc / tau_i!r}
transition_time = 1.0
[channel.estimator]
window = 0.1
[[input]]
name = "u"
u_min = -10.0
u_max = 10.0
'''


def dead_time_cases(plants: Path) -> list:
    """The first-order plant at each theta/tau of FOPDT_RATIOS, the integrating and the
    second-order plant (each with 0.2 s of dead time), as FMUs of the plant library."""
    fopdt = build_plant(FOPDT, plants)
    integ = build_plant(INTEGRATING_DEAD_TIME, plants)
    second = build_plant(SECOND_ORDER_DEAD_TIME, plants)
    sched = ((0.0, (0.0,)), (2.0, (1.0,)))
    out = []
    for r in FOPDT_RATIOS:
        theta = r * FOPDT_TAU
        # SIMC's tight tuning tau_c = theta; without dead time, tau_c = 0.1 tau.
        tau_c = theta if theta > 0 else 0.1 * FOPDT_TAU
        kc, ti = simc_fopdt(FOPDT_GAIN, FOPDT_TAU, theta, tau_c)
        note = f"FOPDT K = 2, tau = 1 s, theta = {theta:g} s, tau_c = {tau_c:g} s"
        note += " (0.1 tau, as theta = 0)" if theta == 0 else " (= theta)"
        case = Case(f"fopdt_{r:g}", f"first order, theta/tau = {r:g}", DEAD_TIME_START, fopdt,
                    {"dead_time": theta}, {}, 24.0, sched, simc_config(kc, ti, note), "SIMC PI")
        out.append(DeadTimeCase(case, theta, r, kc, ti, tau_c, note))
    theta = INTEGRATING_DEAD_TIME.dead_time
    k_int = INTEGRATING_DEAD_TIME.params["c"][0][0] * INTEGRATING_DEAD_TIME.params["b"][0][0]
    kc, ti = simc_integrating(k_int, theta, theta)
    note = "integrating k = 0.5, theta = 0.2 s, tau_c = theta"
    out.append(DeadTimeCase(Case("integrating", "integrating, theta = 0.2 s", DEAD_TIME_START, integ, {}, {}, 24.0, sched,
                                 simc_config(kc, ti, note), "SIMC PI"), theta, None, kc, ti, theta, note))
    # The same with twice the excitation: at 0.5, y' moves by 0.25/s only (the first-order
    # plant's by 1/s), and a refusal for the signal/noise asks to raise tune_amplitude.
    out.append(DeadTimeCase(Case("integrating_a1", "integrating, theta = 0.2 s, tune_amplitude 1", DEAD_TIME_START, integ, {},
                                 {"tune_amplitude": [1.0]}, 24.0, sched, simc_config(kc, ti, note), "SIMC PI"), theta, None, kc, ti, theta, note))
    # SIMC's half rule: half of the smaller lag (0.3 s) goes to tau, half to theta.
    theta = SECOND_ORDER_DEAD_TIME.dead_time
    tau1, theta_eff = 1.0 + 0.3 / 2, theta + 0.3 / 2
    kc, ti = simc_fopdt(2.0, tau1, theta_eff, theta_eff)
    note = f"second order, half rule: tau = {tau1:g} s, theta = {theta_eff:g} s, tau_c = theta"
    out.append(DeadTimeCase(Case("second_order", "second order (s + 1)(0.3 s + 1), theta = 0.2 s", DEAD_TIME_START,
                                 second, {}, {}, 24.0, sched, simc_config(kc, ti, note), "SIMC PI"),
                            theta, None, kc, ti, theta_eff, note))
    return out


def step_scenario(case: Case, config_text: str, name: str, work: Path, stop_time: float, ref_at: float = 2.0,
                  step: float = 1.0, load_at: float | None = None, load: float = 0.0, seed: int = 1) -> dict:
    """`modelfree simulate CONFIG --plant PLANT` of a setpoint step 0 -> step at ref_at (through
    the controller's reference generator) and, at load_at, a load step on the plant's input
    (plant.load[1]); the columns t, y (y_true), y_ref (y_ref_used), u, and whether it ran to the end."""
    cfg = work / f"{case.key}_{name}.toml"
    cfg.write_text(config_text)
    v = {base: found[0] for base, found in loop_names(cfg, case.plant).items() if found}
    sched = work / f"{case.key}_{name}_inputs.csv"
    rows = [(0.0, 0.0, 0.0), (ref_at, step, 0.0)] + ([(load_at, step, load)] if load_at is not None else [])
    sched.write_text(f"time,{v['setpoint']},{v['load']}\n" + "".join(f"{t!r},{r!r},{d!r}\n" for t, r, d in rows))
    out = work / f"{case.key}_{name}_scenario.csv"
    outs = []
    for name in (v["y_true"], v["y_ref_used"], v["u"]):
        outs += ["--output-variable", name]
    args = ["simulate", cfg, "--plant", case.plant, "--stop-time", stop_time, "--input-file", sched,
            *_starts(dict(case.plant_start, noise_std=NOISE_STD, noise_seed=seed), "plant", names.of_fmu(case.plant)), *outs,
            "--output-file", out, "-q"]
    res = _run(args, work)
    if res.returncode not in (0, 8):
        raise RuntimeError(res.stderr)
    col = read_columns(out)
    return dict(t=col["time"], y=col[v["y_true"]], y_ref=col[v["y_ref_used"]], u=col[v["u"]],
                complete=res.returncode == 0, stderr=res.stderr)


def tuned_tau(text: str) -> float | None:
    """The closed-loop time constant a tuned configuration's gains place: what its gains imply
    under tune::gains_for's placement (with integral action n = 1: Kp = 2/tau, n = 2: Kd =
    3/tau; without K_I: Kp = 1/tau, Kd = 2/tau)."""
    ch = tomllib.loads(text)["channel"][0]
    n, ki = ch.get("order", 1), ch.get("Ki", 0.0)
    if n == 1:
        return (2.0 if ki else 1.0) / ch["Kp"]
    return (3.0 if ki else 2.0) / ch["Kd"]


def tracks_step(case: Case, config_text: str, work: Path, ref_at: float = 1.0, step: float = 1.0,
                tau: float | None = None) -> tuple:
    """Whether the closed loop of a configuration (`modelfree simulate`, a setpoint step at ref_at
    through the reference generator) is stable and tracks: after the step, |e| over the last 20 %
    of the run below 5 % of the step, and its max over the second half below the first half's.
    The run lasts max(15, 10 tau + 5) s after the step (whole seconds: a plant with dead time
    takes one step size), tau = the loop's time constant (default: what an iPID configuration's
    gains place). Returns (tracks, a one-line summary)."""
    import math

    tau = tuned_tau(config_text) if tau is None else tau
    stop = ref_at + math.ceil(max(15.0, 10.0 * tau + 5.0))
    run = step_scenario(case, config_text, "step", work, stop, ref_at=ref_at, step=step)
    t, e = run["t"], run["y_ref"] - run["y"]
    if not (run["complete"] and np.all(np.isfinite(e))):
        return False, f"{case.key}: the run stopped or diverged ({run['stderr'].strip()[-200:]})"
    after = t >= ref_at
    t, e = t[after], np.abs(e[after])
    mid = ref_at + 0.5 * (stop - ref_at)
    first, second = float(np.max(e[t < mid])), float(np.max(e[t >= mid]))
    last = float(np.max(e[t >= ref_at + 0.8 * (stop - ref_at)]))
    summary = (f"{case.key}: tau {tau:.3g} s, {stop - ref_at:g} s after the step: max |e| {first:.3g} then {second:.3g}, "
               f"over the last 20 % {last:.3g}")
    return last < 0.05 * step and second < first, summary
