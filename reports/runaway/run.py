"""Regenerate reports/runaway: the controller's runaway diagnostic (core::controller::runaway)
measured through `modelfree simulate` on the paper's linear example (when it warns, at which u
and rate, and what finite u limits do to the loop), and its false alarms over every committed
example and report case (the shipped and the tuned configurations of reports/tuning, on their
scenarios, three noise seeds each). Output noise std 0.01.

    .venv/bin/python reports/runaway/run.py

Writes results.md and runaway.png beside this file (about a minute once the FMUs are built).
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))
from modelfree_py import names  # noqa: E402
from modelfree_py import tuning as T  # noqa: E402

OUT = Path(__file__).resolve().parent
FMUS = ROOT / "target" / "fmus"
SEEDS = (1, 2, 3)
WARNING = re.compile(r"u\[(\d)\] grows without bound while the references are steady \((\S+) at (\S+) s, settled at (\S+), (\S+) per s, doubling every (\S+) s\)")


def linear_run(work: Path, tag: str, stop: float, seed: int, starts: dict) -> tuple[dict, list]:
    """The issue's run: y1* = 1 from 1 s, y2* = 0.5 from 5 s; the CSV's columns and the warnings."""
    sched = work / "issue.csv"
    sched.write_text("time,setpoint[1],setpoint[2]\n0,0,0\n1,1,0\n5,1,0.5\n")
    out = work / f"linear_{tag}_{seed}.csv"
    args = ["simulate", ROOT / "examples" / "linear2x2.toml", "--plant", FMUS / "linear2x2.fmu", "--stop-time", stop,
            "--input-file", sched, *T._starts(dict(noise_std=T.NOISE_STD, noise_seed=seed), "plant", names.of_fmu(FMUS / "linear2x2.fmu")),
            *T._starts(starts, "controller", names.of_fmu(FMUS / "controller_linear2x2.fmu")), "--output-file", out]
    res = T._run(args, work)
    if res.returncode not in (0, 8):
        raise RuntimeError(res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("warning: ")]
    return T.read_columns(out), lines


def first(t, mask):
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if len(idx) else None


def fmt(x, spec=".4g"):
    return "never" if x is None else format(x, spec)


def detection(work: Path) -> tuple[list, dict]:
    rows = ["| seed | warned at (s) | u[2] then | settled at | rate (per s) | doubling (s) | u[1] warned | y2 worst \\|e\\| from 8 s to the warning |",
            "|---|---|---|---|---|---|---|---|"]
    shown = None
    for seed in (1, 2, 3, 4, 5):
        col, lines = linear_run(work, "free", 30.0, seed, {})
        found = [WARNING.search(ln) for ln in lines]
        u2 = [f for f in found if f and f.group(1) == "2"]
        u1 = [f for f in found if f and f.group(1) == "1"]
        assert len(u2) == 1, lines
        _, u, at, settled, rate, doubling = u2[0].groups()
        t = col["time"]
        win = (t >= 8.0) & (t <= float(at))
        err = np.max(np.abs(col[names.elements(col, "plant.y_true")[1]][win] - 0.5))
        rows.append(f"| {seed} | {at} | {u} | {settled} | {rate} | {doubling} | {'yes' if u1 else 'no'} | {err:.3g} |")
        if seed == 1:
            shown = dict(col=col, at=float(at))
    return rows, shown


def limits(work: Path) -> tuple[list, dict]:
    rows = ["| u[2] limits | warned at (s) | u[2] at its limit from (s) | y2 leaves 0.5 ± 0.1 at (s) | y2 at 60 s |", "|---|---|---|---|---|"]
    runs = {}
    for lim in (10.0, 30.0, 100.0, 300.0, 1000.0):
        col, lines = linear_run(work, f"lim{lim:g}", 60.0, 1, {"u_min[2]": -lim, "u_max[2]": lim})
        t, u2, y2 = col["time"], col[names.elements(col, "controller.u")[1]], col[names.elements(col, "plant.y_true")[1]]
        warned = [WARNING.search(ln) for ln in lines]
        at = next((float(w.group(3)) for w in warned if w and w.group(1) == "2"), None)
        sat = first(t, np.abs(u2) >= lim * (1 - 1e-12))
        lost = first(t, (t >= 8.0) & (np.abs(y2 - 0.5) > 0.1))
        rows.append(f"| ±{lim:g} | {fmt(at)} | {fmt(sat)} | {fmt(lost)} | {y2[-1]:.3g} |")
        runs[lim] = dict(col=col, at=at, lost=lost)
    return rows, runs


def false_alarms(work: Path) -> tuple[list, int, int]:
    """Every reports/tuning case: the reference configuration and the tuned one (when the tuner
    wrote one), on the case's scenario, three seeds."""
    rows = ["| case | configuration | scenario (s) | runs | inputs flagged (first at) |", "|---|---|---|---|---|"]
    cases = T.paper_cases(FMUS) + T.new_plant_cases(work / "plants")
    runs = flagged = 0
    for case in cases:
        configs = [(case.baseline_name, case.baseline)]
        tuned = ROOT / "reports" / "tuning" / "tuned" / f"{case.key}.toml"
        if tuned.exists():
            configs.append(("tuned (reports/tuning/tuned)", tuned.read_text()))
        for name, text in configs:
            hits = []
            seeds = SEEDS + ((4, 5, 6, 7, 8, 9, 10) if case.key.startswith("tanks") else ())
            for seed in seeds:
                r = T.scenario(case, text, f"fa_{seed}", work, seed=seed)
                runs += 1
                if any(x is not None for x in r["runaway"]):
                    flagged += 1
                    hits.append(f"seed {seed}: " + ", ".join(f"u[{i + 1}] at {x:g} s" for i, x in enumerate(r["runaway"]) if x is not None))
            rows.append(f"| {case.title} | {name} | {case.stop_time:g} | {len(seeds)} | {'; '.join(hits) or 'none'} |")
            print(rows[-1], flush=True)
    return rows, runs, flagged


def plot(shown: dict, runs: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(10, 10), sharex=True)
    col, at = shown["col"], shown["at"]
    t = col["time"]
    y, ref, u = (names.elements(col, b) for b in ("plant.y_true", "controller.y_ref_used", "controller.u"))
    ax[0].plot(t, col[y[0]], label="y1 (noise-free)")
    ax[0].plot(t, col[y[1]], label="y2 (noise-free)")
    ax[0].plot(t, col[ref[1]], "k--", lw=0.8, label="y2*")
    ax[0].set_ylabel("y")
    ax[0].set_title("The linear example, no u limits: y tracks while u2 grows without bound")
    ax[1].plot(t, col[u[0]], label="u1")
    ax[1].plot(t, col[u[1]], label="u2")
    ax[1].axvline(at, color="r", lw=1, label=f"u_runaway[2] set ({at:g} s)")
    ax[1].set_yscale("symlog", linthresh=5)
    ax[1].set_ylabel("u (symlog)")
    for lim, r in runs.items():
        c = r["col"]
        ax[2].plot(c["time"], c["plant.y_true[2]"], label=f"y2, u2 limited to ±{lim:g}")
    ax[2].set_ylim(-0.5, 1.5)
    ax[2].set_ylabel("y2")
    ax[2].set_xlabel("t (s)")
    ax[2].set_title("The same run with finite limits on u2: y2 is lost soon after u2 reaches its limit")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main():
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], cwd=ROOT, check=True, capture_output=True)
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        det, shown = detection(work)
        lim, runs = limits(work)
        fa, n_runs, n_flagged = false_alarms(work)
        plot(shown, runs, OUT / "runaway.png")
    text = ["# reports/runaway: measured (run.py)", "",
            "## The linear example warns on u[2]", "",
            "`modelfree simulate examples/linear2x2.toml --plant target/fmus/linear2x2.fmu`, y1* = 1 from 1 s,",
            "y2* = 0.5 from 5 s (2 s transitions), noise 0.01, 30 s; from the warning line on standard error.", "",
            *det, "", "## The same run with finite limits on u[2] (60 s, seed 1)", "", *lim, "",
            "## False alarms over the committed cases", "",
            "reports/tuning's cases on their scenarios (the demo's schedules for the paper's plants), with",
            "the configuration each is compared against and the tuned one, seeds 1-3 (the three tanks 1-10).", "",
            *fa, "", f"**{n_flagged} of {n_runs} runs flagged an input.**", ""]
    (OUT / "results.md").write_text("\n".join(text))
    print("\n".join(text))


if __name__ == "__main__":
    main()
