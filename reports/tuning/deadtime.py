"""Plants with dead time against SIMC: `modelfree tune START.toml --plant PLANT.fmu -o TUNED.toml`
on a first-order plant with dead time (theta/tau = 0 ... 0.5), an integrating and a second-order
plant with 0.2 s of dead time (examples/plants/, FMUs of the plant library; nothing was tuned for them),
then `modelfree simulate` of the tuned configuration, and of a SIMC PI (Skogestad 2003) computed
from the true plant run as the controller FMU's classical mode, on the same scenario: a setpoint
step 0 -> 1 at t = 2 s, a load step of 0.5 on the plant's input at t = 12 s, 24 s in all. Output
noise std 0.01, seed 1, sample period 0.01 s.

    .venv/bin/python reports/tuning/deadtime.py

Writes deadtime.md and deadtime.png beside this file. The section "Draft README section" of an
existing deadtime.md is hand-written and kept; everything above it is regenerated.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))
from modelfree_py import tuning as T  # noqa: E402

OUT = Path(__file__).resolve().parent
REF_AT, LOAD_AT, LOAD, STOP = 2.0, 12.0, 0.5, 24.0
STEP = 1.0
#: |y| beyond this many steps: the loop diverged.
DIVERGED = 10.0
DRAFT = "## Draft README section"
#: The noise seeds of the robustness table (the main table's is 1).
SEEDS = (2, 3, 4, 5, 6)


def evidence(text: str) -> list:
    return [ln[2:] for ln in text.splitlines() if ln.startswith("# ")]


def outcome(tuned) -> tuple:
    """applied, slowed down or refused, and the tuner's words for it. Slowed down: the tuner says
    so (evidence or stderr), or the tuned gains place a larger tau than requested (then it says
    that it did not say so)."""
    if not tuned.ok:
        return "refused", tuned.message.split("nothing written: ")[-1]
    said = [ln for ln in evidence(tuned.text) + tuned.stderr.splitlines() if "slowed down" in ln]
    slower = T.tuned_tau(tuned.text) > T.REQUESTED_TAU * (1 + 1e-9)
    if said:
        return "slowed down", said[0].strip() + ("" if slower else " (yet the gains place tau as requested)")
    if slower:
        return "slowed down", "the gains place a larger tau than requested; the tuner does not say so"
    return "applied", ""


def measure(run: dict, tracks: tuple) -> dict:
    """RMS of y_ref_used - y_true before and after the load step, the overshoot of the reference
    step and the peak deviation after the load step; and the verdict of T.tracks_step (the
    criterion of tests/tuning/test_deadtime.py, on a run of its own)."""
    t, y, e = run["t"], run["y"], run["y_ref"] - run["y"]
    ref, load = t < LOAD_AT, t >= LOAD_AT
    finite = bool(np.all(np.isfinite(y)) and np.all(np.isfinite(e)))
    diverged = not run["complete"] or not finite or float(np.nanmax(np.abs(y))) > DIVERGED * STEP
    after = (t >= REF_AT) & ref
    out = dict(diverged=diverged, tracks=tracks[0] and not diverged, summary=tracks[1])
    if diverged:
        return out
    out.update(rms_ref=float(np.sqrt(np.mean(e[ref] ** 2))), overshoot=max(0.0, float(np.max(y[after])) - STEP) / STEP,
               rms_load=float(np.sqrt(np.mean(e[load] ** 2))), peak_load=float(np.max(np.abs(y[load] - STEP))))
    return out


def cells(m: dict) -> list:
    if m["diverged"]:
        return ["diverged"] * 4
    return [f"{m['rms_ref']:.3g}", f"{100 * m['overshoot']:.0f} %", f"{m['rms_load']:.3g}", f"{m['peak_load']:.3g}"]


def verdict(m: dict) -> str:
    return "diverged" if m["diverged"] else "tracks" if m["tracks"] else "**does not track**"


def tuned_summary(tuned) -> tuple:
    """The order the tuner read, its measured alpha and dead time (when the evidence names one)."""
    if not tuned.ok:
        return "–", "–"
    cfg = T.tomllib.loads(tuned.text)
    ev = "\n".join(evidence(tuned.text))
    alpha = re.search(r"measured alpha \[([^\]]*)\]", ev)
    dead = re.search(r"dead time[^0-9\n]*([0-9][0-9.eE+-]*) ?s", ev)
    order = cfg["channel"][0].get("order", 1)
    read = f"{order}, α {float(alpha.group(1)):.3g}" if alpha else f"{order}"
    return read, (f"{float(dead.group(1)):.3g} s" if dead else "–")


def plot(rows: list, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(rows)
    fig, axes = plt.subplots((n + 1) // 2, 2, figsize=(12, 2.6 * ((n + 1) // 2)), sharex=True)
    for ax, r in zip(axes.flat, rows):
        simc = r["simc_run"]
        ax.plot(simc["t"], simc["y_ref"], "k", lw=0.8, label="reference (generator)")
        ax.plot(simc["t"], simc["y"], lw=1, label="SIMC PI")
        if r["ipid_run"] is not None:
            ipid = r["ipid_run"]
            ax.plot(ipid["t"], ipid["y"], lw=1, label="iPID, tuned")
        ax.axvline(LOAD_AT, color="0.6", ls=":", lw=0.8)
        ax.set_ylim(-0.5, 2.5)
        ax.set_title(f"{r['dc'].case.title}: {r['outcome']}", fontsize=9)
        ax.legend(fontsize=6, loc="lower right")
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"y_true: setpoint step at {REF_AT:g} s, load step {LOAD:g} on u at {LOAD_AT:g} s (dotted); "
                 f"noise std {T.NOISE_STD:g}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def seed_cell(case, work: Path, seed: int) -> str:
    """The tuner's outcome on the same plant with another noise seed (experiment and check), and
    whether its loop tracks (T.tracks_step; the closed loop's own noise at seed 1)."""
    tuned = T.tune(case, work, seed=seed)
    if not tuned.ok:
        sn = re.search(r"best signal/noise ([0-9.]+) < ([0-9.]+)", tuned.message)
        why = tuned.message.replace(str(work), "work").split("nothing written: ")[-1]
        return f"refused (signal/noise {sn.group(1)} < {sn.group(2)})" if sn else "refused: " + why[:120]
    tau = T.tuned_tau(tuned.text)
    ok, _ = T.tracks_step(case, tuned.config.read_text(), work)
    return f"τ {tau:.3g} s, " + ("tracks" if ok else "**does not track**")


def main():
    started = time.monotonic()
    if "MODELFREE_EXE" not in os.environ:
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "modelfree-cli"], cwd=ROOT, check=True)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        for dc in T.dead_time_cases(work / "plants"):
            case = dc.case
            tuned = T.tune(case, work)
            tuned.text, tuned.message, tuned.stderr = (x.replace(str(work), "work")
                                                       for x in (tuned.text, tuned.message, tuned.stderr))
            label, said = outcome(tuned)
            ipid_run = None
            if tuned.ok:
                ipid_run = T.step_scenario(case, tuned.config.read_text(), "tuned", work, STOP, REF_AT, STEP, LOAD_AT, LOAD)
            simc_run = T.step_scenario(case, case.baseline, "simc", work, STOP, REF_AT, STEP, LOAD_AT, LOAD)
            # SIMC again at tau_c = the iPID's requested tau: the same speed asked of both.
            if dc.ratio is not None:
                kc, ti = T.simc_fopdt(T.FOPDT_GAIN, T.FOPDT_TAU, dc.theta, T.REQUESTED_TAU)
            elif case.key.startswith("integrating"):
                kc, ti = T.simc_integrating(0.5, dc.theta, T.REQUESTED_TAU)
            else:
                kc, ti = T.simc_fopdt(2.0, 1.15, dc.theta + 0.15, T.REQUESTED_TAU)
            slow_text = T.simc_config(kc, ti, f"tau_c = {T.REQUESTED_TAU:g} s")
            slow = T.step_scenario(case, slow_text, "simc_slow", work, STOP, REF_AT, STEP, LOAD_AT, LOAD)
            # The loops' verdicts: the tests' criterion, on a setpoint step alone.
            ipid = measure(ipid_run, T.tracks_step(case, tuned.config.read_text(), work)) if tuned.ok else None
            simc = measure(simc_run, T.tracks_step(case, case.baseline, work, tau=dc.tau_c))
            slow_m = measure(slow, T.tracks_step(case, slow_text, work, tau=T.REQUESTED_TAU))
            row = dict(dc=dc, tuned=tuned, outcome=label, said=said, ipid_run=ipid_run, simc_run=simc_run,
                       ipid=ipid, simc=simc, slow=slow_m, slow_gains=(kc, ti),
                       tau=T.tuned_tau(tuned.text) if tuned.ok else None, read=tuned_summary(tuned))
            row["seeds"] = [seed_cell(case, work, seed) for seed in SEEDS]
            rows.append(row)
            print(case.key, label, row["tau"], row["ipid"] and cells(row["ipid"]), cells(row["simc"]), row["seeds"], flush=True)
    plot(rows, OUT / "deadtime.png")
    write(rows)
    print(f"deadtime.py: {time.monotonic() - started:.1f} s", flush=True)


def write(rows: list) -> None:
    four = ["RMS e (ref step)", "overshoot", "RMS e (load)", "peak load dev."]
    cols = ["plant", "θ/τ", "outcome", "order, α read", "dead time read", "tuned τ (requested 1 s)", "iPID loop",
            *[f"iPID {c}" for c in four], "SIMC loop", *[f"SIMC {c}" for c in four], "ratio iPID/SIMC (ref, load)"]
    head = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    cols = ["plant", "SIMC PI at τc = θ: Kc, τI", "at τc = 1 s: Kc, τI", "loop", *four]
    slow = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        dc, ip, sm = r["dc"], r["ipid"], r["simc"]
        ratio = "–"
        if ip is not None and not ip["diverged"] and not sm["diverged"]:
            ratio = f"{ip['rms_ref'] / sm['rms_ref']:.2f}, {ip['rms_load'] / sm['rms_load']:.2f}"
        elif ip is not None and ip["diverged"]:
            ratio = "iPID diverged"
        theta = f"{dc.ratio:g}" if dc.ratio is not None else f"(θ = {dc.theta:g} s)"
        tau = f"{r['tau']:.3g} s" if r["tau"] is not None else "–"
        ipc = cells(ip) if ip is not None else ["–"] * 4
        said = r["said"].removeprefix("channel 1: ")
        said = said if len(said) <= 240 else said[:239] + "…"
        label = f"{r['outcome']}: “{said}”" if said else r["outcome"]
        row = [dc.case.title, theta, label, *r["read"], tau, verdict(ip) if ip is not None else "–", *ipc,
               verdict(sm), *cells(sm), ratio]
        head.append("| " + " | ".join(row) + " |")
        kc, ti = r["slow_gains"]
        row = [dc.case.title, f"{dc.kc:.3g}, {dc.tau_i:.3g} s", f"{kc:.3g}, {ti:.3g} s", verdict(r["slow"]), *cells(r["slow"])]
        slow.append("| " + " | ".join(row) + " |")
    cols = ["plant", *[f"seed {seed}" for seed in SEEDS]]
    seeds = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    seeds += ["| " + " | ".join([r["dc"].case.title, *r["seeds"]]) + " |" for r in rows]
    notes = []
    for r in rows:
        dc, tuned = r["dc"], r["tuned"]
        notes += [f"### {dc.case.title}", "", f"SIMC: {dc.simc_note}: Kc = {dc.kc:.4g}, τI = {dc.tau_i:.4g} s.", ""]
        for who, m in (("iPID", r["ipid"]), ("SIMC PI", r["simc"])):
            if m is not None:
                notes += [f"{who} on a setpoint step alone: {verdict(m)} ({m['summary'].split(': ', 1)[1]}).", ""]
        if tuned.ok:
            notes += ["The tuned configuration's evidence block:", "", "```", *evidence(tuned.text), "```", ""]
            warn = [ln for ln in tuned.stderr.splitlines() if ln.strip()]
            if warn:
                notes += ["`modelfree tune` on stderr:", "", "```", *warn, "```", ""]
        else:
            notes += ["Refused:", "", "```", tuned.message, "```", ""]
    counts = {k: sum(r["outcome"] == k for r in rows) for k in ("applied", "slowed down", "refused")}
    ipid_ok = [r["dc"].case.title for r in rows if r["ipid"] is not None and r["ipid"]["tracks"]]
    ipid_bad = [r["dc"].case.title for r in rows if r["ipid"] is not None and not r["ipid"]["tracks"]]
    simc_bad = [r["dc"].case.title for r in rows if not r["simc"]["tracks"]]
    facts = [
        f"- Outcomes: {counts['applied']} applied, {counts['slowed down']} slowed down, {counts['refused']} refused, of {len(rows)} plants.",
        f"- The tuned iPID tracks the reference step (the tests' criterion) on {len(ipid_ok)} of the {len(ipid_ok) + len(ipid_bad)} plants "
        f"it was tuned for" + (f"; it does not on: {', '.join(ipid_bad)}." if ipid_bad else "."),
        "- The SIMC PI tracks on every plant." if not simc_bad else f"- The SIMC PI does not settle on: {', '.join(simc_bad)}.",
    ]
    text = [
        "# Plants with dead time: `modelfree tune` against SIMC, as `reports/tuning/deadtime.py` measured it",
        "",
        "`modelfree tune START.toml --plant PLANT.fmu -o TUNED.toml` from the same start on every plant (order 1,",
        "window 0.1 s, `tune_time_constant = 1` s, u within ±10, `tune_amplitude = 0.5`, α = 1), then `modelfree",
        "simulate` of TUNED and of a SIMC PI (Skogestad 2003) computed from the true plant, run as the controller",
        "FMU's classical mode (mode = 2: α = 1, Kp = Kc, Ki = Kc/τI, no F and no y*' feedforward; e from the raw y).",
        "Both on the same master, plant FMU and noise (std 0.01, seed 1, Ts = 0.01 s) and the same reference",
        f"generator (transition time 1 s): setpoint 0 → {STEP:g} at t = {REF_AT:g} s, then a load step of {LOAD:g} on the",
        f"plant's input (before its dead time) at t = {LOAD_AT:g} s, {STOP:g} s in all. The plants are the linear plants",
        "of examples/plants/, FMUs of the plant library (exact zero-order hold, the dead time a queue of held inputs).",
        "",
        f"RMS e: y_ref_used − y_true over [0, {LOAD_AT:g}) s (ref step) and [{LOAD_AT:g}, {STOP:g}] s (load). Overshoot: the",
        f"peak of y_true above the setpoint before the load step, in % of the step. Peak load deviation: max |y_true − {STEP:g}|",
        "after the load step. Loop: \"tracks\" by the criterion of tests/tuning/test_deadtime.py, on a run of its own",
        "(a setpoint step at 1 s alone, max(15, 10 τ + 5) s after it, whole seconds; τ: the tuned one, SIMC's τc): |e| over the last",
        "20 % of the run below 5 % of the step, and its max over the second half below the first half's; diverged:",
        f"|y| > {DIVERGED:g} in the scenario or the run stopped. Outcome: refused (nothing",
        "written), slowed down (the tuner says so), applied. Tuned τ: what the tuned gains place (n = 1: Kp = 2/τ;",
        "n = 2: Kd = 3/τ). SIMC: τc = θ (tight tuning); for θ = 0, τc = 0.1 τ; second order: the half rule first.",
        "",
        *head,
        "",
        *facts,
        "",
        "## SIMC PI at the iPID's requested speed",
        "",
        "The SIMC PI above is tuned tight (τc = θ), far faster than the 1 s asked of the tuner when θ is small. The",
        "same rule at τc = 1 s, on the same scenario, separates the method from the speed asked:",
        "",
        *slow,
        "",
        "## Across noise seeds",
        "",
        "The same experiments with the plant's noise seeded 2 to 6 (std 0.01): the tuned τ and whether the tuned loop",
        "tracks a setpoint step (the criterion above, its closed-loop noise at seed 1).",
        "",
        *seeds,
        "",
        "## The tuner's words, case by case",
        "",
        *notes,
        "",
        "![closed loops](deadtime.png)",
        "",
    ]
    old = (OUT / "deadtime.md").read_text() if (OUT / "deadtime.md").exists() else ""
    draft = old[old.index(DRAFT):] if DRAFT in old else f"{DRAFT}\n\n(to be written from the table above)\n"
    (OUT / "deadtime.md").write_text("\n".join(text) + "\n" + draft)


if __name__ == "__main__":
    main()
