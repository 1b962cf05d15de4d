"""The closed loop of bench-closed-loop (controller_linear2x2.fmu + linear2x2.fmu, the demo's
20 s linear scenario, h = 0.01 s, noise 0.01, seed 1) with fmpy masters, timed the same way
(only the stepping loop), side by side with the Rust master:

* `closed_loop.run`: the project's master loop (python/modelfree_py/closed_loop.py), which
  addresses variables by name and also reads F, y_f, dy, ddy and y_ref_used every step;
* a minimal FMU2Slave loop with the value references resolved once (the fastest plain fmpy
  master: get y, set y and setpoints, get u, set u, doStep both).

The trajectories of both are compared with the Rust master's (OUT/closed_loop_rust.json): the
same FMUs, inputs and seed must give the same u and y.

    python fmpy_closed_loop.py OUT_DIR FMU_DIR [SCENARIOS]
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from modelfree_py import names
from modelfree_py.closed_loop import ControllerFmu, PlantFmu, run

H = 0.01
STEPS = 2000
PLANT_START = {"noise_std": 0.01, "noise_seed": 1}


def setpoints(t: float) -> list[float]:
    return [1.0 if 1.0 <= t < 11.0 else 0.0, 0.5 if 4.0 <= t < 14.0 else 0.0]


class TimedController(ControllerFmu):
    """ControllerFmu whose first `control` call starts the clock (so instantiation is not
    timed, as in the Rust master)."""

    t0 = None

    def control(self, t, y, sp):
        if TimedController.t0 is None:
            TimedController.t0 = time.perf_counter()
        return super().control(t, y, sp)


def project_master(fmus: Path) -> tuple[float, np.ndarray, np.ndarray]:
    TimedController.t0 = None
    ctrl = TimedController(fmus / "controller_linear2x2.fmu")
    plant = PlantFmu(fmus / "linear2x2.fmu", PLANT_START)
    res = run("bench", ctrl, plant, STEPS * H, H, setpoints)
    elapsed = time.perf_counter() - TimedController.t0  # includes the final terminate/free
    assert not res.diverged, res.error
    return elapsed, res.y, res.u


def slave(path: Path, name: str):
    md = read_model_description(str(path))
    d = tempfile.mkdtemp(prefix=f"bench_{name}_")
    with zipfile.ZipFile(path) as z:
        z.extractall(d)
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    return s, vr, types, d


def minimal_master(fmus: Path) -> tuple[float, np.ndarray, np.ndarray]:
    c, cvr, _, cdir = slave(fmus / "controller_linear2x2.fmu", "controller")
    p, pvr, ptypes, pdir = slave(fmus / "linear2x2.fmu", "plant")
    for s in (c, p):
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    for k, v in PLANT_START.items():
        if ptypes[k] == "Integer":
            p.setInteger([pvr[k]], [int(v)])
        else:
            p.setReal([pvr[k]], [float(v)])
    for s in (c, p):
        s.exitInitializationMode()
    # The elements as each modelDescription.xml declares them.
    cn, pn = names.of_fmu(fmus / "controller_linear2x2.fmu"), names.of_fmu(fmus / "linear2x2.fmu")
    c_in = [cvr[n] for n in names.elements(cn, "y", "input") + names.elements(cn, "setpoint", "input")]
    c_out = [cvr[n] for n in names.elements(cn, "u", "output")]
    p_in = [pvr[n] for n in names.elements(pn, "u", "input")]
    p_out = [pvr[n] for n in names.elements(pn, "y", "output")]
    ys, us = [], []
    t0 = time.perf_counter()
    for k in range(STEPS):
        t = k * H
        y = p.getReal(p_out)
        sp = setpoints(t)
        c.setReal(c_in, [y[0], y[1], sp[0], sp[1]])
        u = c.getReal(c_out)
        p.setReal(p_in, u)
        c.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        p.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        ys.append(y)
        us.append(u)
    elapsed = time.perf_counter() - t0
    for s, d in ((c, cdir), (p, pdir)):
        s.terminate()
        s.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
    return elapsed, np.array(ys), np.array(us)


def main() -> None:
    out, fmus = Path(sys.argv[1]), Path(sys.argv[2])
    scenarios = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    rust = json.loads((out / "closed_loop_rust.json").read_text())
    ry, ru = np.array(rust["trace_y"]), np.array(rust["trace_u"])
    doc = {"fmpy": fmpy.__version__, "python": sys.version.split()[0], "scenario_steps": STEPS, "scenarios": scenarios}
    for key, master in (("project_master", project_master), ("minimal_master", minimal_master)):
        times, dy, du = [], 0.0, 0.0
        for _ in range(scenarios):
            s, y, u = master(fmus)
            times.append(s)
            dy = max(dy, float(np.max(np.abs(y - ry))))
            du = max(du, float(np.max(np.abs(u - ru))))
        best, med = STEPS / min(times), STEPS / float(np.median(times))
        doc[key] = {"steps_per_s_best": best, "steps_per_s_median": med, "steps_per_s": [STEPS / s for s in times],
                    "max_abs_dy_vs_rust": dy, "max_abs_du_vs_rust": du}
        print(f"fmpy {key}: {best:,.0f} steps/s (best of {scenarios}; median {med:,.0f}); vs the Rust master |dy| <= {dy:.1e}, |du| <= {du:.1e}")
        if dy > 1e-12 or du > 1e-9 * max(1.0, float(np.max(np.abs(ru)))):
            sys.exit(f"fmpy_closed_loop: {key} does not reproduce the Rust master's trajectory")
    (out / "closed_loop_fmpy.json").write_text(json.dumps(doc, indent=2) + "\n")


if __name__ == "__main__":
    main()
