"""Regenerate reports/tuning: `modelfree tune CONFIG --plant PLANT.fmu` on the paper's two plants
(starting from alpha wrong by x0.1 and x10), on three plants nothing was tuned for (linear plants of
examples/plants/, packaged as FMUs of the plant library) and on a non-minimum-phase one; then `modelfree simulate` of the tuned
configuration on a tracking scenario against the shipped example (or the user's guess) on the
same scenario. Output noise std 0.01, seed 1.

    .venv/bin/python reports/tuning/run.py

Writes results.md, one PNG per case and the tuned configurations (tuned/) beside this file.
"""

from __future__ import annotations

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


def evidence(text: str) -> list:
    return [ln[2:] for ln in text.splitlines() if ln.startswith("# ")]


def plot(case, tuned, base, new, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = len(case.schedule[0][1])
    fig, ax = plt.subplots(3, 1, figsize=(10, 10), gridspec_kw=dict(height_ratios=[2, 1.2, 2]))
    exp = tuned.experiment
    if exp:
        t = exp["time"]
        a2 = ax[0].twinx()
        # The recorded columns, element by element (names.elements of the CSV's header).
        y, u = names.elements(exp, "controller.y"), names.elements(exp, "controller.u")
        true = names.elements(exp, "plant.y_true") or y
        for j in range(m):
            ax[0].plot(t, exp[y[j]], lw=0.4, alpha=0.5)
            ax[0].plot(t, exp[true[j]], lw=1.2, label=f"y{j + 1}")
            a2.step(t, exp[u[j]], "--", lw=0.8, where="post", label=f"u{j + 1}")
        ax[0].set_ylabel("y (noisy, and noise-free)")
        a2.set_ylabel("u (dashed)")
        ax[0].legend(loc="upper left", fontsize=7)
        a2.legend(loc="upper right", fontsize=7)
    ax[0].set_title(f"{case.title}: the experiment (mode = 3, simulated)", fontsize=9)
    ax[1].axis("off")
    lines = evidence(tuned.text) if tuned.ok else ["REFUSED: " + tuned.message]
    wrapped = []
    for ln in lines:
        while len(ln) > 150:
            wrapped.append(ln[:150])
            ln = "    " + ln[150:]
        wrapped.append(ln)
    ax[1].text(0, 1, "\n".join(wrapped[:16]), va="top", family="monospace", fontsize=6)
    ax[1].set_title("identified values and the tuner's evidence", fontsize=9)
    if new is not None:
        c0, c1 = base["col"], new["col"]
        ref, y0, y1 = names.elements(c1, "controller.y_ref_used"), names.elements(c0, "plant.y_true"), names.elements(c1, "plant.y_true")
        for j in range(m):
            ax[2].plot(c1["time"], c1[ref[j]], "k", lw=0.8)
            ax[2].plot(c0["time"], c0[y0[j]], ":", lw=1, label=f"y{j + 1}, {case.baseline_name} (RMS {base['rms'][j]:.3g})")
            ax[2].plot(c1["time"], c1[y1[j]], lw=1, label=f"y{j + 1}, tuned (RMS {new['rms'][j]:.3g})")
        ax[2].legend(fontsize=7)
        ax[2].set_title("closed loop on the scenario: reference (black), reference configuration (dotted), tuned", fontsize=9)
        ax[2].set_xlabel("t (s)")
    else:
        ax[2].axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def check_line(text: str) -> str:
    out = []
    for ln in evidence(text):
        if ": step " in ln:
            ch = ln.split(":")[0].strip()
            ratio = ln.split("(ratio ")[1].split(")")[0]
            te = ln.split("1/e in ")[1].split(" predicted, ")
            out.append(f"{ch}: 1/e {te[0]} / {te[1].split(' simulated')[0]}, RMS x{ratio}")
    return "; ".join(out)


def ch2(text: str, **kw) -> str:
    """The configuration with channel 2's keys set (Kp, Ki, Kd, window)."""
    import re

    t = text.split("[[channel]]")
    for k, v in kw.items():
        t[2] = re.sub(rf"\n{k} = [^\n]*", f"\n{k} = {v}", t[2])
    return "[[channel]]".join(t)


def r_max(text: str, work: Path) -> list:
    """r_max of each channel, as `modelfree check` reports it."""
    import re

    path = work / "r_max.toml"
    path.write_text(text)
    out = subprocess.run([str(T.modelfree_exe()), "check", str(path)], capture_output=True, text=True, check=True).stdout
    return [float(x) for x in re.findall(r"r_max = ([0-9.e+-]+)", out)]


def short_window_at_margin(tuned_text: str, a22: float, work: Path) -> str:
    short = ch2(tuned_text, window=0.05)
    scale = r_max(tuned_text, work)[1] / r_max(short, work)[1]
    return short.replace(f"[0.0, {a22!r}]", f"[0.0, {a22 * scale!r}]")


def diagnosis(case, tuned_text: str, shipped: dict, work: Path) -> list:
    """What the linear plant's y2 gap is made of: the tuned configuration with one change at
    a time on channel 2, on the same scenario."""
    cfg = T.tomllib.loads(tuned_text)
    a22 = cfg["alpha"][1][1]
    variants = [
        ("as tuned (tau_2 = 0.3 s: Kp 33.3, Ki 37.0, Kd 10)", tuned_text),
        # The first tuner's placement (a double pole, no integral action) at its tau = 2/Kd.
        ("without integral action (Kp 25, Ki 0, Kd 10: the first tuner's)", ch2(tuned_text, Kp=25.0, Ki=0.0, Kd=10.0)),
        ("alpha_22 = 10 (the shipped one)", tuned_text.replace(f"[0.0, {a22!r}]", "[0.0, 10.0]")),
        ("window_2 = 0.06 s", ch2(tuned_text, window=0.06)),
        ("window_2 = 0.05 s", ch2(tuned_text, window=0.05)),
        # The same shorter window with alpha_22 re-set to the tuned margin there: alpha is
        # proportional to 1/r_max at a given margin.
        ("window_2 = 0.05 s, alpha_22 at the tuned margin there", short_window_at_margin(tuned_text, a22, work)),
        ("tau_2 = 0.2 s (Kp 75, Ki 125, Kd 15)", ch2(tuned_text, Kp=75.0, Ki=125.0, Kd=15.0)),
        ("tau_2 = 0.2 s, window_2 = 0.05 s", ch2(tuned_text, Kp=75.0, Ki=125.0, Kd=15.0, window=0.05)),
        ("shipped gains (50, 50, 10), tuned alpha and window", ch2(tuned_text, Kp=50.0, Ki=50.0, Kd=10.0)),
    ]
    rows = ["| channel 2 of the tuned configuration | RMS e1 | RMS e2 | e2 / shipped | RMS u2 |", "|---|---|---|---|---|"]
    rows.append(f"| (the shipped example) | {shipped['rms'][0]:.3g} | {shipped['rms'][1]:.3g} | 1 | {shipped['rms_u'][1]:.3g} |")
    for name, text in variants:
        r = T.scenario(case, text, "variant", work)
        e2, ratio = (f"{r['rms'][1]:.3g}", f"{r['rms'][1] / shipped['rms'][1]:.2f}") if r["rms"][1] < 1e3 else ("diverged", "-")
        u2 = f"{r['rms_u'][1]:.3g}" if r["rms_u"][1] < 1e6 else "diverged"
        rows.append(f"| {name} | {r['rms'][0]:.3g} | {e2} | {ratio} | {u2} |")
        print(rows[-1], flush=True)
    return rows


def deviation_rows(case, tuned) -> list:
    """Declared worst deviation of each y against the measured one (the denoised y the
    controller sees) and the plant's own (y_true, noise-free), and whether the tuner flagged it."""
    ev = evidence(tuned.text)
    decl = [float(v) for v in [ln for ln in ev if ln.startswith("Declared before")][0].split("deviation of y [")[1].split("]")[0].split(",")]
    meas = [float(v) for v in [ln for ln in ev if ln.startswith("The experiment's worst deviation")][0].split(": [")[1].split("]")[0].split(",")]
    flagged = " ".join(ln for ln in ev if ln.startswith("WARNING"))
    cfg = T.tomllib.loads(tuned.text)
    rows = []
    true = names.elements(tuned.experiment, "plant.y_true")
    for j, c in enumerate(cfg["channel"]):
        y = tuned.experiment[true[j]]
        own = float(np.max(np.abs(y - y[0])))
        mark = "**flagged**" if f"channel {j + 1}: y moved" in flagged else "no"
        rows.append(f"| {case.title} | {c.get('name', j + 1)} | {decl[j]:.3g} | {meas[j]:.3g} | {own:.3g} | {mark} |")
    return rows


MARGINS = (1.5, 2.0, 3.0, 4.0, 6.0)


def margin_sweep(case, tuned_text: str, base: dict, work: Path) -> list:
    """The tuned configuration with its whole alpha rescaled to other F-loop margins (alpha is
    proportional to the margin at a given window), on the same scenario: what the default
    tune_margin is chosen on."""
    cfg = T.tomllib.loads(tuned_text)
    kept = max(cfg.get("tune_margin", 3.0), cfg.get("margin_warning", 2.0))
    runs = {mg: T.scenario(case, T.with_changes(tuned_text, alpha_factor=mg / kept), "margin", work) for mg in MARGINS}
    rows = []
    for j, c in enumerate(cfg["channel"]):
        cells = []
        for mg in MARGINS:
            rms = runs[mg]["rms"][j]
            cell = f"{rms:.3g} ({rms / base['rms'][j]:.2f})" if rms < 1e3 else "diverged"
            cells.append(f"**{cell}**" if mg == kept else cell)
        rows.append(f"| {case.title} | {T.NOISE_STD:g} | {c.get('name', j + 1)} | " + " | ".join(cells) + " |")
        print(rows[-1], flush=True)
    return rows


def main():
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], cwd=ROOT, check=True, capture_output=True)
    fmus = ROOT / "target" / "fmus"
    rows = ["| case | outcome | experiment | alpha measured (true) | noise | window | alpha | Kp, Ki, Kd | check: 1/e time pred. / sim., RMS sim./pred. | scenario RMS e | reference config's | ratio | RMS u, tuned / reference |",
            "|" + "---|" * 13]
    truth = {"linear": "1, 1 (diag)", "tanks": "64.94 (1/S)", "msd": "0.5 (1/m)", "coupled": "[[1, 0.4], [0.5, 2]]", "motor": "8 (K/T)", "nmp": "-"}
    (OUT / "tuned").mkdir(exist_ok=True)
    diag = []
    devs = ["| case | channel | declared | measured (denoised y) | the plant's own (y_true) | warning |", "|---|---|---|---|---|---|"]
    sweep = ["| case | noise std | channel | " + " | ".join(f"x{mg:g}" for mg in MARGINS) + " |", "|---|---|---|" + "---|" * len(MARGINS)]
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        cases = T.paper_cases(fmus) + T.new_plant_cases(work / "plants")
        for case in cases:
            tuned = T.tune(case, work)
            tuned.text, tuned.message = (x.replace(str(work), "work") for x in (tuned.text, tuned.message))
            base = T.scenario(case, case.baseline, "baseline", work)
            new = T.scenario(case, tuned.config.read_text(), "tuned", work) if tuned.ok else None
            plot(case, tuned, base, new, OUT / f"{case.key}.png")
            if not tuned.ok:
                rows.append(f"| {case.title} | refused: {tuned.message.split('nothing written: ')[-1]} | | | | | | | | | {', '.join(f'{r:.3g}' for r in base['rms'])} | | |")
                print(rows[-1], flush=True)
                continue
            (OUT / "tuned" / f"{case.key}.toml").write_text(tuned.text)
            cfg = T.tomllib.loads(tuned.text)
            ev = evidence(tuned.text)
            meas = "; ".join(ln.split("measured alpha ")[1].split(", noise")[0] for ln in ev if "measured alpha" in ln)
            noise = ", ".join(ln.split("noise std ")[1].split(",")[0] for ln in ev if "noise std" in ln)
            dur = [ln for ln in ev if ln.startswith("Declared before")][0]
            kpkd = "; ".join(f"{c['Kp']:.3g}, {c.get('Ki', 0.0):.3g}, {c['Kd']:.3g}" for c in cfg["channel"])
            windows = ", ".join(f"{c['estimator']['window']:g}" for c in cfg["channel"])
            alpha = "; ".join(", ".join(f"{v:.3g}" for v in row) for row in cfg["alpha"])
            ratio = max(n / b for n, b in zip(new["rms"], base["rms"]))
            key = case.key.split("_")[0]
            rows.append(
                f"| {case.title} | tuned | {dur.split(': ')[1].split(',')[0]} | {meas} ({truth[key]}) | {noise} | {windows} | {alpha} | {kpkd} | {check_line(tuned.text)} | "
                f"{', '.join(f'{r:.3g}' for r in new['rms'])} | {', '.join(f'{r:.3g}' for r in base['rms'])} ({case.baseline_name}) | {ratio:.2f} | "
                f"{', '.join(f'{r:.3g}' for r in new['rms_u'])} / {', '.join(f'{r:.3g}' for r in base['rms_u'])} |")
            print(rows[-1], flush=True)
            if case.key == "linear_x10":
                diag = diagnosis(case, tuned.config.read_text(), base, work)
            if case.key in ("linear_x10", "tanks_x10", "msd", "coupled", "motor"):
                sweep += margin_sweep(case, tuned.config.read_text(), base, work)
                devs += deviation_rows(case, tuned)
        # The same sweep at a tenth and three times the noise (tanks: no other noise level
        # is meaningful with their pumps; see README.md).
        for noise in (0.001, 0.03):
            T.NOISE_STD = noise
            for case in cases:
                if case.key not in ("linear_x10", "msd", "coupled", "motor"):
                    continue
                tuned = T.tune(case, work)
                if not tuned.ok:
                    reason = tuned.message.split("nothing written: ")[-1]
                    sweep.append(f"| {case.title} | {noise:g} | refused: {reason} |" + " |" * len(MARGINS))
                    continue
                base = T.scenario(case, case.baseline, "baseline", work)
                sweep += margin_sweep(case, tuned.config.read_text(), base, work)
        T.NOISE_STD = 0.01
    text = [
        "# The tuner's evidence, as `reports/tuning/run.py` measured it",
        "",
        "`modelfree tune START.toml --plant PLANT.fmu` (the controller FMU's mode = 3 simulated on the `simulate`",
        "master), then `modelfree simulate` of the tuned configuration and of the reference configuration on",
        "the same scenario. Output noise std 0.01 (m for the tanks and the mass), seed 1. Scenario RMS: the",
        "demo's measure, y_ref_used - y_true. Ratio: worst channel, tuned / reference. Check: the tuner's own",
        "closed-loop check (one external reference step per output), predicted by the pole placement vs",
        "simulated. The analysis is in README.md beside this file.",
        "",
        *rows,
        "",
        "## The experiment's worst deviation of y: declared, measured, the plant's own",
        "",
        "Declared when mode = 3 starts (the ultra-local model with expected_plant_gain); measured on the",
        "denoised y the controller sees; the plant's own from its noise-free y_true. Warning: the tuner's",
        "own check (measured beyond declared + 5 noise std of the denoised y), in the evidence and the FMU's log.",
        "",
        *devs,
        "",
        "## The F-loop margin alpha is proposed at (tune_margin)",
        "",
        "Scenario RMS e per channel (ratio to the reference configuration) with the tuned alpha rescaled",
        "to each margin (r_max over alpha_true/alpha at the tuned window; the rest as tuned), at the",
        "report's noise std 0.01 and at 0.001 and 0.03 (each tuned at that noise). Bold: the margin the",
        "tuner kept (tune_margin = 3, the default).",
        "",
        *sweep,
        "",
        "## Linear 2x2, channel 2: one change at a time (alpha x10 start)",
        "",
        *diag,
        "",
        "",
        "## Figures",
        "",
        *[f"![{c}]({c}.png)" for c in [c.key for c in cases]],
    ]
    (OUT / "results.md").write_text("\n".join(text) + "\n")


if __name__ == "__main__":
    main()
