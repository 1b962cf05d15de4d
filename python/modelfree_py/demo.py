"""The paper's two experiments in closed loop, through the FMUs: the model-free controller
(intelligent PID), the classical PID of the same law with F = 0, and ADRC (pyadrc) as the peer
users would pick instead. Writes PNG figures and a results table (Markdown and CSV).

    python -m modelfree_py.demo --out OUT_DIR [--fmus target/fmus]
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from . import names
from .closed_loop import AdrcPeer, ControllerFmu, PlantFmu, Result, parameters, run
from .examples import LINEAR, NOISE_STD, TANKS, Example

# ADRC tunings (pyadrc.StateSpace): per channel (order, b0, w_cl rad/s, k_eso); a b0 given as a
# function is computed from the plant FMU's parameters (its modelDescription's start values).
ADRC = {
    "linear": [
        ("ADRC, b0 = true gain", dict(orders=[1, 2], b0=[1.0, 1.0], w_cl=[20.0, 20.0], k_eso=[3.0, 3.0])),
        ("ADRC, b0 = alpha", dict(orders=[1, 2], b0=[10.0, 10.0], w_cl=[20.0, 20.0], k_eso=[3.0, 3.0])),
    ],
    "tanks": [
        ("ADRC, b0 = 1/S", dict(orders=[1, 1], b0=lambda p: [1 / p["S"]] * 2, w_cl=[0.3, 0.3], k_eso=[3.0, 3.0])),
    ],
}


def run_example(ex: Example, fmus: Path, seed: int = 1) -> list[Result]:
    plant_start = dict(ex.plant_start, noise_std=NOISE_STD, noise_seed=seed)
    plant = lambda: PlantFmu(fmus / ex.plant, plant_start)  # noqa: E731
    results = [
        run("model-free (iPID)" if ex.key == "linear" else "model-free (iPI)", ControllerFmu(fmus / ex.controller, mode=0), plant(), ex.t_end, ex.h, ex.setpoints, limit=ex.limit),
        run("classical PID (F = 0)" if ex.key == "linear" else "classical PI (F = 0)", ControllerFmu(fmus / ex.controller, mode=2), plant(), ex.t_end, ex.h, ex.setpoints, limit=ex.limit),
    ]
    transition = 2.0 if ex.key == "linear" else 200.0
    initial = [0.0, 0.0] if ex.key == "linear" else [0.2, 0.1]
    params = parameters(fmus / ex.plant)
    # The peer records its references under the controller's names, for the same metrics.
    references = names.elements(names.of_fmu(fmus / ex.controller), "y_ref_used", "output")
    # The tanks' pumps: the plant's own limit [0, q_max].
    limits = [(None, None)] * 2 if ex.key == "linear" else [(0.0, params["q_max"])] * 2
    for name, t in ADRC[ex.key]:
        b0 = t["b0"](params) if callable(t["b0"]) else t["b0"]
        peer = AdrcPeer(t["orders"], ex.h, b0, t["w_cl"], t["k_eso"], references, u_limits=limits, transition_time=[transition] * 2, initial=initial)
        results.append(run(name, peer, plant(), ex.t_end, ex.h, ex.setpoints, limit=ex.limit))
    return results


def fmt(v: float) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if not math.isfinite(v):
        return "inf"
    return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"


COLUMNS = ["rms_e1", "max_e1", "rms_e2", "max_e2", "rms_u1", "rms_u2", "diverged"]


def table(rows: list[tuple[Example, Result]]) -> str:
    head = "| example | controller | RMS e1 | max e1 | RMS e2 | max e2 | RMS u1 | RMS u2 | diverged |"
    lines = [head, "|" + "---|" * 9]
    for ex, r in rows:
        cells = [fmt(r.metrics[c]) for c in COLUMNS]
        lines.append(f"| {ex.key} | {r.name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(ex: Example, results: list[Result], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mf, pid = results[0], results[1]
    fig, ax = plt.subplots(5, 2, figsize=(12, 14), sharex=True)
    styles = ["-", "--", ":", "-."]
    # Channel j's recorded signals, by the names the controller declares (names.element).
    signal = lambda base, j: mf.extra[names.element(mf.extra, base, j + 1)]  # noqa: E731
    for j in range(2):
        a = ax[0, j]
        ref = signal("y_ref_used", j)
        a.plot(mf.t, ref, "k", lw=1, label="reference y*")
        for r, st in zip(results, styles):
            if len(r.t):
                a.plot(r.t, r.y_true[:, j], st, lw=1, label=r.name + (" (diverged)" if r.diverged else ""))
        a.set_ylabel(f"y{j + 1}{ex.unit}")
        lo, hi = np.min(ref), np.max(ref)
        a.set_ylim(lo - 0.3 * (hi - lo + 0.1), hi + 0.3 * (hi - lo + 0.1))
        a.set_title(f"output {j + 1} against reference")
        a.legend(fontsize=7)
        ax[1, j].plot(mf.t, mf.y[:, j], color="0.7", lw=0.5, label="measured (noisy)")
        ax[1, j].plot(mf.t, signal("y_f", j), lw=1, label="denoised y_f")
        ax[1, j].set_title(f"denoised output {j + 1} (model-free)")
        ax[1, j].legend(fontsize=7)
        ax[2, j].plot(mf.t, signal("dy", j), lw=0.8, label="dy (estimated)")
        ax[2, j].set_ylabel("dy")
        if names.element(mf.extra, "ddy", j + 1):
            twin = ax[2, j].twinx()
            twin.plot(mf.t, signal("ddy", j), color="tab:orange", lw=0.5, alpha=0.6)
            twin.set_ylabel("ddy (orange)")
        ax[2, j].set_title(f"estimated derivatives, channel {j + 1}")
        ax[3, j].plot(mf.t, signal("F", j), lw=0.8)
        ax[3, j].set_title(f"F{j + 1} (unknown part of the ultra-local model)")
        for r, st in zip(results, styles):
            if len(r.t) and r is not pid:
                front = r is mf
                ax[4, j].plot(r.t, r.u[:, j], st, lw=1.0 if front else 0.6, alpha=1.0 if front else 0.5, zorder=3 if front else 2, label=r.name)
        ax[4, j].set_title(f"control u{j + 1}")
        ax[4, j].legend(fontsize=7)
        ax[4, j].set_xlabel("t (s)")
    fig.suptitle(ex.title + f", output noise std {NOISE_STD}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_csv(rows: list[tuple[Example, Result]], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["example", "controller"] + COLUMNS)
        for ex, r in rows:
            w.writerow([ex.key, r.name] + [r.metrics[c] for c in COLUMNS])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("out"))
    ap.add_argument("--fmus", type=Path, default=Path("target/fmus"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for ex in (LINEAR, TANKS):
        # Progress: which run the minutes go to (a plain line each, also in a log).
        print(f"running the {ex.key} example: {ex.title}, {len(ADRC[ex.key]) + 2} controllers, "
              f"{ex.t_end:g} s in steps of {ex.h:g} s", flush=True)
        results = run_example(ex, args.fmus)
        plot(ex, results, args.out / f"{ex.key}.png")
        rows += [(ex, r) for r in results]
        for r in results:
            if r.error:
                print(f"{ex.key} / {r.name}: run ended early: {r.error}")
    md = table(rows)
    (args.out / "results.md").write_text(md)
    write_csv(rows, args.out / "results.csv")
    print(md)
    print(f"figures: {args.out / 'linear.png'}, {args.out / 'tanks.png'}; table: {args.out / 'results.md'}, {args.out / 'results.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
