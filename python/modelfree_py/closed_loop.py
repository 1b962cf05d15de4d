"""Closed-loop runner: a real master loop coupling a controller (the controller FMU, or a Python
peer such as ADRC) with a plant FMU.

At every communication point t_k (step h):

1. read the plant's measured outputs y(t_k) (and its noise-free outputs for the metrics);
2. give y(t_k) and the setpoints to the controller and read u(t_k) (the controller FMU has direct
   feedthrough, so u(t_k) uses y(t_k));
3. set u(t_k) on the plant, then step both from t_k to t_k + h.

A run stops early, marked diverged, when an output leaves |y| < 1e6 or an FMU call fails.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import zipfile
from ctypes import byref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from modelfree_py import names

Setpoints = Callable[[float], Sequence[float]]


#: Where the FMU instances that asked for their log put it, by instance name.
_LOGS: dict[str, list] = {}
_CALLBACKS = []


def _log_callbacks():
    """One set of FMI callbacks for the process, made once: fmpy's native logger proxy keeps the
    last logger it was given for every instance, so it must never be freed. Messages of an
    instance in _LOGS go there as (status, category, text), the others are printed as fmpy's
    default logger prints them."""
    if not _CALLBACKS:
        from fmpy.fmi2 import calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free, printLogMessage
        from fmpy.logging import addLoggerProxy

        def dispatch(c, instance, status, category, message):
            log = _LOGS.get(instance.decode())
            if log is None:
                printLogMessage(c, instance, status, category, message)
            else:
                log.append((status, category.decode(), message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(dispatch)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        _CALLBACKS.append((cb, dispatch))
    return _CALLBACKS[0][0]


class FmuComponent:
    """An FMI 2.0 co-simulation FMU driven through fmpy's FMU2Slave, addressed by variable name."""

    def __init__(self, path: Path | str, instance: str, start_values: dict | None = None, start_time: float = 0.0, log: list | None = None):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self._dir = tempfile.mkdtemp(prefix=f"mf_{instance}_")
        with zipfile.ZipFile(self.path) as z:
            z.extractall(self._dir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir, modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance)
        self._instance = instance if log is not None else None
        if log is None:
            self.slave.instantiate()
        else:
            _LOGS[instance] = log
            self.slave.instantiate(callbacks=_log_callbacks(), loggingOn=True)
        try:
            self.slave.setupExperiment(startTime=start_time)
            self.slave.enterInitializationMode()
            # Start values may give a 1-D array whole (names.expand): expanded once, here,
            # not in `set`, which the master loop calls every step.
            for name, value in names.expand(self.vars, start_values or {}).items():
                self.set({name: value})
            self.slave.exitInitializationMode()
        except Exception:
            # A refused start value must not leak the instance or its unzip folder.
            self.slave.freeInstance()
            shutil.rmtree(self._dir, ignore_errors=True)
            raise

    def vr(self, names: Sequence[str]) -> list[int]:
        return [self.vars[n].valueReference for n in names]

    def elements(self, base: str, causality: str | None = None) -> list[str]:
        """Array ``base``'s element names in index order, as the FMU declares them (``names``)."""
        return names.elements(self.vars, base, causality)

    def set(self, values: dict) -> None:
        reals = {k: v for k, v in values.items() if self.vars[k].type == "Real"}
        ints = {k: v for k, v in values.items() if self.vars[k].type == "Integer"}
        bools = {k: v for k, v in values.items() if self.vars[k].type == "Boolean"}
        if reals:
            self.slave.setReal(self.vr(list(reals)), [float(v) for v in reals.values()])
        if ints:
            self.slave.setInteger(self.vr(list(ints)), [int(v) for v in ints.values()])
        if bools:
            self.slave.setBoolean(self.vr(list(bools)), [bool(v) for v in bools.values()])

    def get(self, names: Sequence[str]) -> list:
        """Values by name: Reals (one call when all are Real), Integers and Booleans."""
        if all(self.vars[n].type == "Real" for n in names):
            return self.slave.getReal(self.vr(names))
        get = {"Real": self.slave.getReal, "Integer": self.slave.getInteger, "Boolean": self.slave.getBoolean}
        return [get[self.vars[n].type](self.vr([n]))[0] for n in names]

    def do_step(self, t: float, h: float) -> None:
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        try:
            self.slave.terminate()
        finally:
            self.slave.freeInstance()
            shutil.rmtree(self._dir, ignore_errors=True)
            if self._instance is not None:
                _LOGS.pop(self._instance, None)


def open_component(path: Path | str, instance: str, start_values: dict | None = None):
    """The FMU at ``path`` as a component of either standard: FmuComponent for FMI 2.0,
    fmi3_component.Fmu3Component for FMI 3.0 (the same interface)."""
    if read_model_description(str(path)).fmiVersion.startswith("3"):
        from modelfree_py.fmi3_component import Fmu3Component

        return Fmu3Component(path, instance, start_values)
    return FmuComponent(path, instance, start_values)


class ControllerFmu:
    """The controller FMU (FMI 2.0 or 3.0) as a closed-loop controller (m channels)."""

    def __init__(self, path, start_values: dict | None = None, mode: int = 0):
        start = dict(start_values or {})
        start.setdefault("mode", mode)
        self.fmu = open_component(path, "controller", start)
        self.u_names = self.fmu.elements("u", "output")
        self.m = len(self.u_names)
        self.y_names = self.fmu.elements("y", "input")
        self.setpoint_names = self.fmu.elements("setpoint", "input")
        # Recorded beside u, channel by channel as before: y_ref_used[1], y_ref_used[2], F[1], ...
        self.extra = [n for base in ("y_ref_used", "F", "y_f", "dy", "ddy", "u_runaway") for n in self.fmu.elements(base, "output")]

    def control(self, t: float, y: Sequence[float], setpoints: Sequence[float]) -> tuple[list[float], dict]:
        values = dict(zip(self.y_names, y))
        values.update(zip(self.setpoint_names, setpoints))
        self.fmu.set(values)
        out = self.fmu.get(self.u_names + self.extra)
        return out[: self.m], dict(zip(self.extra, out[self.m :]))

    def step(self, t: float, h: float) -> None:
        self.fmu.do_step(t, h)

    def close(self) -> None:
        self.fmu.close()


class AdrcPeer:
    """A peer users would pick instead: one pyadrc.StateSpace ADRC (linear extended state
    observer) per channel, reference smoothed by the same kind of transition the controller FMU
    generates (a degree-7 polynomial over `transition_time`)."""

    def __init__(self, orders: Sequence[int], ts: float, b0: Sequence[float], w_cl: Sequence[float], k_eso: Sequence[float],
                 reference_names: Sequence[str], u_limits: Sequence[tuple] | None = None,
                 transition_time: Sequence[float] | None = None, initial: Sequence[float] | None = None):
        """``reference_names``: the controller FMU's ``y_ref_used`` elements, under which the
        peer records its references as the controller does (``names.elements``)."""
        import pyadrc

        self.m = len(orders)
        self.reference_names = list(reference_names)
        lims = u_limits or [(None, None)] * self.m
        self.ctrl = [pyadrc.StateSpace(orders[j], ts, b0[j], w_cl[j], k_eso[j], m_lim=lims[j]) for j in range(self.m)]
        self.u = [0.0] * self.m
        self.gen = [Transition(initial[j] if initial else 0.0, transition_time[j] if transition_time else 1.0) for j in range(self.m)]
        self.tuning = dict(orders=list(orders), ts=ts, b0=list(b0), w_cl=list(w_cl), k_eso=list(k_eso), u_limits=list(lims))

    def control(self, t, y, setpoints):
        refs = []
        for j in range(self.m):
            self.gen[j].set(setpoints[j], t)
            refs.append(self.gen[j](t))
            self.u[j] = self.ctrl[j](y[j], self.u[j], refs[j])
        return list(self.u), dict(zip(self.reference_names, refs))

    def step(self, t, h):
        pass

    def close(self):
        pass


class Transition:
    """y* moving from its current value to a setpoint with a C3 degree-7 polynomial (at rest at
    both ends when started at rest): the same shape as the controller FMU's generator."""

    def __init__(self, value: float, duration: float):
        self.a, self.b, self.t0, self.d = value, value, 0.0, duration

    def set(self, target: float, t: float) -> None:
        if target != self.b:
            self.a, self.b, self.t0 = self(t), target, t

    def __call__(self, t: float) -> float:
        x = min(max((t - self.t0) / self.d, 0.0), 1.0)
        s = x**4 * (35 - 84 * x + 70 * x**2 - 20 * x**3)
        return self.a + (self.b - self.a) * s


def parameters(path: Path | str) -> dict[str, float]:
    """The start values of an FMU's Real parameters, by name, as its modelDescription.xml
    declares them: e.g. the three tanks' S and q_max, written once in the plant crate."""
    md = read_model_description(str(path))
    return {v.name: float(v.start) for v in md.modelVariables
            if v.causality == "parameter" and v.type == "Real" and v.start is not None}


class PlantFmu:
    """A plant FMU, FMI 2.0 or 3.0 (inputs u[i], outputs y[j] measured and y_true[j] noise-free)."""

    def __init__(self, path, start_values: dict | None = None):
        self.fmu = open_component(path, "plant", start_values)
        measured, true = self.fmu.elements("y", "output"), self.fmu.elements("y_true", "output")
        self.u_names = self.fmu.elements("u", "input")
        self.ny, self.nu = len(measured), len(self.u_names)
        self.names = measured + true

    def outputs(self) -> tuple[list[float], list[float]]:
        v = self.fmu.get(self.names)
        return v[: self.ny], v[self.ny :]

    def set_inputs(self, u) -> None:
        self.fmu.set(dict(zip(self.u_names, u)))

    def step(self, t, h) -> None:
        self.fmu.do_step(t, h)

    def close(self) -> None:
        self.fmu.close()


@dataclass
class Result:
    """Trajectories (rows = communication points) and the metrics of one run."""

    name: str
    t: np.ndarray
    y: np.ndarray
    y_true: np.ndarray
    u: np.ndarray
    extra: dict[str, np.ndarray]
    diverged: bool
    error: str = ""
    metrics: dict = field(default_factory=dict)

    def compute_metrics(self, m: int, skip: float = 0.0) -> dict:
        """The metrics of ``metric_specs`` over the recorded points from ``skip`` on; the
        tracking errors of a diverged run are inf (``mark_diverged``)."""
        keep = self.t >= skip
        out = {}
        for j in range(m):
            ref = self.extra.get(names.element(self.extra, "y_ref_used", j + 1))
            e = ref[keep] - self.y_true[keep, j] if ref is not None and len(ref) else np.array([np.inf])
            out[f"rms_e{j + 1}"] = float(np.sqrt(np.mean(e**2))) if not self.diverged else None
            out[f"max_e{j + 1}"] = float(np.max(np.abs(e))) if not self.diverged else None
        for i in range(self.u.shape[1]):
            ui = self.u[keep, i]
            out[f"rms_u{i + 1}"] = float(np.sqrt(np.mean(ui**2))) if len(ui) else math.nan
            flag = self.extra.get(names.element(self.extra, "u_runaway", i + 1))
            out[f"runaway_u{i + 1}"] = float(np.max(np.abs(flag[keep]))) if flag is not None and len(flag[keep]) else math.nan
        if self.diverged:
            mark_diverged(out, m)
        out["diverged"] = self.diverged
        self.metrics = out
        return out


def metric_specs(controller: Mapping[str, str], plant: Mapping[str, str]) -> dict:
    """What ``Result.compute_metrics`` computes, as ``modelfree simulate --batch`` metrics:
    per channel j the RMS and maximum of e_j = y_ref_used[j] - y_true[j], per input the RMS of
    u_i and whether u_runaway[i] was ever true (1, else 0), over the points at which a step
    starts. ``controller``, ``plant``: the FMUs' declared names (``names.declared``)."""
    refs = names.qualified("controller", names.elements(controller, "y_ref_used", "output"))
    true = names.qualified("plant", names.elements(plant, "y_true", "output"))
    u = names.qualified("controller", names.elements(controller, "u", "output"))
    runaway = names.qualified("controller", names.elements(controller, "u_runaway", "output"))
    specs = {}
    for j, e in enumerate(zip(refs, true), start=1):
        specs[f"rms_e{j}"] = {"rms": list(e)}
        specs[f"max_e{j}"] = {"max_abs": list(e)}
    for i, (ui, flag) in enumerate(zip(u, runaway), start=1):
        specs[f"rms_u{i}"] = {"rms": [ui]}
        specs[f"runaway_u{i}"] = {"max_abs": [flag]}
    return specs


def mark_diverged(metrics: dict, m: int) -> dict:
    """A diverged run has no tracking error to speak of: its RMS and maximum errors are inf."""
    for j in range(1, m + 1):
        metrics[f"rms_e{j}"] = metrics[f"max_e{j}"] = math.inf
    return metrics


def divergence_spec(limit: float, controller: Mapping[str, str], plant: Mapping[str, str]) -> dict:
    """``run``'s divergence rule as ``modelfree simulate --batch``'s ``diverged_if``: a
    noise-free output not finite or beyond ``limit`` in magnitude, or a control not finite."""
    return {"limit": limit, "abs_above": names.qualified("plant", names.elements(plant, "y_true", "output")),
            "not_finite": names.qualified("controller", names.elements(controller, "u", "output"))}


#: |y| beyond which ``run`` ends a run as diverged, by default
DIVERGENCE_LIMIT = 1e6


def run(name: str, controller, plant, t_end: float, h: float, setpoints: Setpoints, m: int = 2,
        limit: float = DIVERGENCE_LIMIT) -> Result:
    """Run the closed loop from 0 to t_end with communication step h; closes both components."""
    n = int(round(t_end / h))
    ts, ys, ytrue, us = [], [], [], []
    extra: dict[str, list] = {}
    diverged, error = False, ""
    try:
        for k in range(n):
            t = k * h
            y, y_true = plant.outputs()
            u, ex = controller.control(t, y[:m], setpoints(t))
            if not all(np.isfinite(y_true)) or max(abs(v) for v in y_true) > limit or not all(np.isfinite(u)):
                diverged = True
                break
            ts.append(t)
            ys.append(y)
            ytrue.append(y_true)
            us.append(u)
            for key, v in ex.items():
                extra.setdefault(key, []).append(v)
            plant.set_inputs(u)
            controller.step(t, h)
            plant.step(t, h)
    except Exception as exc:  # an FMU error ends the run; it is recorded, never hidden
        diverged, error = True, f"{type(exc).__name__}: {exc}"
    finally:
        controller.close()
        plant.close()
    rows = lambda a, w: np.array(a, dtype=float).reshape(len(a), w) if a else np.zeros((0, w))  # noqa: E731
    res = Result(name, np.array(ts), rows(ys, len(ys[0]) if ys else m), rows(ytrue, len(ytrue[0]) if ytrue else m),
                 rows(us, m), {k: np.array(v) for k, v in extra.items()}, diverged, error)
    res.compute_metrics(m)
    return res
