"""The command line of ``scripts/study`` (``python -m modelfree_py.study``)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from .execution import MASTERS, FmpyMaster, RustMaster, default_workers, run_study
from .fmus import StudyFmus
from .language import ALIASES, EXAMPLES, Study, StudyError, _assignment
from .table import read_table, summary, write_table


def build_study(args: argparse.Namespace) -> Study:
    d: dict[str, Any] = Study.load(args.study) if args.study else {}
    if args.example:
        d["example"] = args.example
    for key, attr in (("t_end", "t_end"), ("h", "h"), ("samples", "samples"), ("seed", "seed"), ("seeds", "seeds")):
        if getattr(args, attr) is not None:
            d[key] = getattr(args, attr)
    for key, items in (("grid", args.grid), ("random", args.random), ("set", args.set)):
        if items:
            d.setdefault(key, {})
            for item in items:
                name, value = _assignment(item)
                d[key][name] = value
    return Study.from_mapping(d)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scripts/study", description="Parameter sweeps and Monte Carlo studies of the closed loop on Dask.",
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=sys.modules[__package__].__doc__.split("\n\n", 1)[1])
    g = ap.add_argument_group("study definition")
    g.add_argument("--study", type=Path, help="study file (TOML or JSON); the options below add to it")
    g.add_argument("--example", choices=sorted(EXAMPLES) + sorted(ALIASES), help="linear (default) or tanks")
    g.add_argument("--grid", action="append", metavar="NAME=VALUES", help="swept parameter: 'alpha[1,1]=5,10,20', 'window[1]=geomspace(0.03,1,6)', 'mu1=-20%%,0%%,20%%'")
    g.add_argument("--random", action="append", metavar="NAME=DIST", help="sampled parameter: 'mu1=uniform(0.4,0.6)', 'mu2=uniform(-20%%,20%%)', normal(m,s), loguniform(a,b), choice(a,b,..)")
    g.add_argument("--samples", type=int, help="number of random draws")
    g.add_argument("--seed", type=int, help="seed of the random sample (default 0)")
    g.add_argument("--seeds", help="noise seeds: N (1..N), a:b, or 4,8,15 (default 1)")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", help="a fixed parameter value, e.g. noise_std=0 or 'Kp[1]=3'")
    g.add_argument("--t-end", type=float, dest="t_end", help="horizon (default: the example's)")
    g.add_argument("--h", type=float, help="communication step (default: the example's)")
    r = ap.add_argument_group("running")
    r.add_argument("--fmus", type=Path, default=Path("target/fmus"), help="directory of the FMUs (default target/fmus)")
    r.add_argument("--out", type=Path, default=Path("out/study/study.parquet"), help="results table: .parquet or .csv")
    r.add_argument("--scheduler", help="address of a running Dask scheduler (default: a LocalCluster started here)")
    r.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core)")
    r.add_argument("--serial", action="store_true", help="run in this process, no Dask")
    r.add_argument("--master", choices=sorted(MASTERS), default="rust",
                   help="rust (default): modelfree simulate --batch, batches of runs per task; fmpy: the Python master loop, one run per task")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--dry-run", action="store_true", help="print the runs and stop")
    p = ap.add_argument_group("plots (PNG next to the table)")
    p.add_argument("--from", dest="from_table", type=Path, help="plot an existing table instead of running a study")
    p.add_argument("--map", nargs=2, metavar=("X", "Y"), help="map of --metric over two grid parameters (diverged cells marked)")
    p.add_argument("--hist", action="store_true", help="robustness histogram of --metric over the random sample")
    p.add_argument("--metric", default="rms_e", help="metric of the plots (default rms_e, RMS of both tracking errors)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.from_table:
            table, out = read_table(args.from_table), args.from_table
        else:
            study = build_study(args)
            if args.dry_run:
                fmus = StudyFmus(study.ex, args.fmus)
                for spec in study.runs(fmus):
                    print(json.dumps({k: spec[k] for k in ("run_id", "sample", "noise_seed", "params")}))
                print(f"{study.n_runs} runs, t_end {study.horizon[0]:g} s, h {study.horizon[1]:g} s", file=sys.stderr)
                return 0
            t0 = time.perf_counter()
            workers = 1 if args.serial else (args.workers or default_workers())
            where = "in-process (serial)" if args.serial else (args.scheduler or f"LocalCluster, {workers} workers")
            master = RustMaster.for_study(study.n_runs, workers) if args.master == "rust" else FmpyMaster()
            print(f"study: {study.n_runs} runs of the {study.example} example, t_end {study.horizon[0]:g} s, h {study.horizon[1]:g} s, "
                  f"on {where}, {args.master} master ({master.batch} runs per task)", file=sys.stderr)
            table = run_study(study, args.fmus, serial=args.serial, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress,
                              master=master)
            out = write_table(table, args.out)
            s = summary(table)
            print(f"{table.num_rows} runs in {time.perf_counter() - t0:.1f} s: {s['ok']} ok, {s['diverged']} diverged, {s['error']} error; table: {out}")
        if args.map or args.hist:
            from . import plots as study_plots

            if args.map:
                png = out.with_name(out.stem + "_map.png")
                study_plots.plot_map(table, args.map[0], args.map[1], args.metric, png)
                print(f"map: {png}")
            if args.hist:
                png = out.with_name(out.stem + "_hist.png")
                study_plots.plot_robustness(table, args.metric, png)
                print(f"histogram: {png}")
    except StudyError as exc:
        print(f"study: {exc}", file=sys.stderr)
        return 2
    return 0
