"""Plots of a study table (modelfree_py.study): a map of a metric over two grid parameters, with
the diverged and failed cells marked, and a robustness histogram over a random sample of plant
perturbations."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .table import study_meta


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def plot_map(table, x: str, y: str, metric: str, path: Path | str) -> Path:
    """Cells: every combination of the values of grid parameters ``x`` and ``y``; colour: the
    mean of ``metric`` over the cell's runs (other parameters, noise seeds) on a log scale. A cell
    with a diverged run is marked "diverged n/N" (hatched, no colour), one with an FMU error
    "error n/N"."""
    from matplotlib.colors import LogNorm

    plt = _plt()
    for c in (x, y, metric):
        if c not in table.column_names:
            raise ValueError(f"no column {c!r} in the table (columns: {', '.join(table.column_names)})")
    xs_all = np.array(table.column(x).to_pylist(), dtype=float)
    ys_all = np.array(table.column(y).to_pylist(), dtype=float)
    vals = np.array(table.column(metric).to_pylist(), dtype=float)
    status = np.array(table.column("status").to_pylist())
    xv, yv = np.unique(xs_all), np.unique(ys_all)
    mean = np.full((len(yv), len(xv)), np.nan)
    n_div = np.zeros_like(mean, dtype=int)
    n_err = np.zeros_like(mean, dtype=int)
    n_all = np.zeros_like(mean, dtype=int)
    for i, yy in enumerate(yv):
        for j, xx in enumerate(xv):
            sel = (xs_all == xx) & (ys_all == yy)
            n_all[i, j] = sel.sum()
            n_div[i, j] = (sel & (status == "diverged")).sum()
            n_err[i, j] = (sel & (status == "error")).sum()
            ok = sel & (status == "ok")
            if ok.any() and n_div[i, j] == 0 and n_err[i, j] == 0:
                mean[i, j] = float(np.mean(vals[ok]))
    finite = mean[np.isfinite(mean) & (mean > 0)]
    fig, ax = plt.subplots(figsize=(1.15 * len(xv) + 3.2, 0.75 * len(yv) + 2.4))
    norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size and finite.min() < finite.max() else None
    masked = np.ma.masked_invalid(mean)
    im = ax.imshow(masked, origin="lower", cmap="viridis", norm=norm, aspect="auto")
    for i in range(len(yv)):
        for j in range(len(xv)):
            if n_div[i, j] or n_err[i, j]:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.93", edgecolor="0.7", hatch="///", lw=0))
                label = []
                if n_div[i, j]:
                    label.append(f"diverged\n{n_div[i, j]}/{n_all[i, j]}")
                if n_err[i, j]:
                    label.append(f"error\n{n_err[i, j]}/{n_all[i, j]}")
                ax.text(j, i, "\n".join(label), ha="center", va="center", fontsize=7, color="tab:red", weight="bold",
                        bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))
            elif np.isfinite(mean[i, j]):
                light = norm is not None and norm(mean[i, j]) > 0.6
                ax.text(j, i, _fmt(mean[i, j]), ha="center", va="center", fontsize=7, color="k" if light else "w")
    ax.set_xticks(range(len(xv)), [_fmt(v) for v in xv])
    ax.set_yticks(range(len(yv)), [_fmt(v) for v in yv])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    cb = fig.colorbar(im, ax=ax)
    cb.set_label(f"{metric} (mean over {int(n_all.max())} run(s) per cell)")
    meta = study_meta(table)
    st = meta.get("study", {})
    ax.set_title(f"{st.get('example', '')} example: {metric} over {y} × {x}\n"
                 f"t_end {meta.get('t_end', '?')} s, noise seeds {st.get('seeds', '?')}; hatched: diverged (|y| > 1e6) or FMU error",
                 fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_robustness(table, metric: str, path: Path | str, params: list[str] | None = None) -> Path:
    """Histogram of ``metric`` over the runs of a random sample (diverged and failed runs
    counted in the title, median and 95th percentile marked), and ``metric`` against each
    sampled parameter's deviation from its nominal value (in %)."""
    plt = _plt()
    meta = study_meta(table)
    st = meta.get("study", {})
    nominal = meta.get("nominal", {})
    if params is None:
        params = list(st.get("random", {})) or [c for c in st.get("grid", {})]
    vals = np.array(table.column(metric).to_pylist(), dtype=float)
    status = np.array(table.column("status").to_pylist())
    ok = (status == "ok") & np.isfinite(vals)
    n = len(vals)
    fig, axes = plt.subplots(1, 1 + len(params), figsize=(5.2 + 3.4 * len(params), 4.0), squeeze=False)
    ax = axes[0, 0]
    v = vals[ok]
    if v.size:
        ax.hist(v, bins=min(30, max(5, int(math.sqrt(v.size)) * 2)), color="tab:blue", alpha=0.8)
        med, p95 = np.median(v), np.percentile(v, 95)
        ax.axvline(med, color="k", ls="--", lw=1, label=f"median {_fmt(med)}")
        ax.axvline(p95, color="tab:red", ls=":", lw=1.2, label=f"95th percentile {_fmt(p95)}")
        ax.legend(fontsize=8)
    ax.xaxis.set_major_locator(plt.MaxNLocator(4))
    ax.set_xlabel(metric)
    ax.set_ylabel("runs")
    n_div, n_err = int((status == "diverged").sum()), int((status == "error").sum())
    ax.set_title(f"{n} runs: {int(ok.sum())} ok, {n_div} diverged, {n_err} error", fontsize=9)
    for k, p in enumerate(params):
        a = axes[0, k + 1]
        x = np.array(table.column(p).to_pylist(), dtype=float)
        nom = nominal.get(p)
        dev = (x / nom - 1.0) * 100.0 if nom else x
        a.scatter(dev[ok], vals[ok], s=10, alpha=0.7)
        bad = ~ok
        if bad.any():
            top = np.nanmax(vals[ok]) if ok.any() else 1.0
            a.scatter(dev[bad], np.full(bad.sum(), top), marker="x", color="tab:red", label="diverged / error")
            a.legend(fontsize=7)
        a.set_xlabel(f"{p}: deviation from nominal {_fmt(nom)} (%)" if nom else p, fontsize=8)
        a.set_ylabel(metric)
    dists = ", ".join(f"{p} ~ {st.get('random', {}).get(p, 'grid')}" for p in params)
    fig.suptitle(f"{st.get('example', '')} example: robustness of {metric} to {dists}\n"
                 f"(t_end {meta.get('t_end', '?')} s, sample seed {st.get('seed', '?')}, noise seeds {st.get('seeds', '?')})", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
