"""Study throughput end to end through Dask: the linear example's full 20 s runs (2000 steps at
h = 0.01 s, noise seeds 1..N) on one LocalCluster of W single-threaded worker processes,
with the Rust master (modelfree simulate --batch) and with the fmpy master, in the same run.
Each timing is a whole ``run_study`` call on the running cluster (FMUs scattered, tasks, table
built); the cluster's start is not timed. Also the CPU seconds the workers and their
subprocesses spent (the machine is shared), a check that the fmpy rows equal the Rust
master's rows of the same runs, and the floors, timed after each study: one task's batch
without Dask, alone and W of them at once.

    python study_throughput.py OUT_DIR FMU_DIR [RUST_RUNS] [FMPY_RUNS] [WORKERS] [TABLES_DIR] [REPEATS]

Writes OUT_DIR/study_throughput.json and, in TABLES_DIR (default OUT_DIR), the table
study_throughput.md and .csv.
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from modelfree_py import study as S


def cpu_seconds() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def summary(steps: int, walls: list[float], cpus: list[float], batch: int, runs: int, per: int) -> dict:
    """Best and median throughput of repeated timings; ``per``: how many processes shared the
    wall time (workers, or batches run at once)."""
    return {"runs": runs, "steps": steps, "batch": batch, "wall_s": walls, "cpu_s": cpus,
            "steps_per_s_per_worker_best": steps / min(walls) / per,
            "steps_per_s_per_worker_median": steps / sorted(walls)[len(walls) // 2] / per,
            "steps_per_cpu_s_best": steps / min(cpus)}


def timed_study(client, fmus, study, master):
    """One whole ``run_study`` on the running cluster: (table, wall s, workers' CPU s)."""
    before = sum(client.run(cpu_seconds).values())
    t0 = time.perf_counter()
    table = S.run_study(study, fmus, client=client, progress=False, master=master)
    wall = time.perf_counter() - t0
    return table, wall, sum(client.run(cpu_seconds).values()) - before


class Floor:
    """One task's batch without Dask: ``modelfree simulate --batch`` on the FMUs extracted once
    (as a worker runs it), one process alone or ``n`` processes at once (what the cores give
    that many processes, whoever schedules them)."""

    def __init__(self, fmus: Path, runs: int, directory: Path):
        study = S.Study.from_mapping({"example": "linear", "seeds": runs})
        f = S.StudyFmus(study.ex, fmus)
        self.master = S.RustMaster()
        self.dirs = [str(S.local_fmu_dir(f.blobs[k])) for k in ("controller", "plant")]
        self.jobs = directory / "floor_runs.jsonl"
        self.jobs.write_text("\n".join(self.master.job_lines(study.runs(f), study.example, *study.horizon)) + "\n")
        self.runs, self.steps = runs, runs * round(study.horizon[0] / study.horizon[1])

    def time(self, n: int) -> tuple[float, float]:
        """(wall s, CPU s) of ``n`` batches at once; checks every result line."""
        cmd = [self.master.exe, "simulate", self.dirs[0], "--plant", self.dirs[1], "--batch", str(self.jobs), "--quiet"]
        c0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(n)]
        outs = [p.communicate()[0] for p in procs]
        wall = time.perf_counter() - t0
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        for p, out in zip(procs, outs):
            lines = out.splitlines()
            assert p.returncode == 0 and len(lines) == self.runs and all(json.loads(x)["status"] == "ok" for x in lines)
        return wall, c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime


def main(argv: list[str]) -> int:
    out, fmus = Path(argv[0]), Path(argv[1])
    rust_runs = int(argv[2]) if len(argv) > 2 else 2000
    fmpy_runs = int(argv[3]) if len(argv) > 3 else 20
    workers = int(argv[4]) if len(argv) > 4 else 2
    repeats = int(argv[6]) if len(argv) > 6 else 5
    from dask.distributed import Client, LocalCluster

    load_start = os.getloadavg()
    t0 = time.perf_counter()
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        cluster_s = time.perf_counter() - t0
        # A first small study on each master, untimed: the workers import the package and
        # write the FMUs once.
        for master in (S.RustMaster(batch=1), S.FmpyMaster()):
            S.run_study(S.Study.from_mapping({"example": "linear", "seeds": workers, "t_end": 0.1}), fmus, client=client,
                        progress=False, master=master)
        # The Rust master's study, each time followed by its floors (one task's batch without
        # Dask, alone and one per worker at once), so that all three meet the same machine.
        rust_master = S.RustMaster.for_study(rust_runs, workers)
        study = S.Study.from_mapping({"example": "linear", "seeds": rust_runs})
        timings: dict[str, tuple[list, list]] = {"rust": ([], []), "alone": ([], []), "two": ([], [])}
        with tempfile.TemporaryDirectory() as d:
            floor = Floor(fmus, rust_master.batch, Path(d))
            for _ in range(repeats):
                rust_table, wall, cpu = timed_study(client, fmus, study, rust_master)
                for k, (w, c) in (("rust", (wall, cpu)), ("alone", floor.time(1)), ("two", floor.time(workers))):
                    timings[k][0].append(w)
                    timings[k][1].append(c)
        assert set(rust_table.column("status").to_pylist()) == {"ok"}
        steps = sum(round(t / study.horizon[1]) for t in rust_table.column("t_stop").to_pylist())
        rust = summary(steps, *timings["rust"], rust_master.batch, rust_runs, workers)
        alone = summary(floor.steps, *timings["alone"], floor.runs, floor.runs, 1)
        two = summary(floor.steps * workers, *timings["two"], floor.runs, floor.runs * workers, workers)
        fmpy_study = S.Study.from_mapping({"example": "linear", "seeds": fmpy_runs})
        fmpy_table, wall, cpu = timed_study(client, fmus, fmpy_study, S.FmpyMaster())
        fmpy = summary(fmpy_runs * floor.steps // floor.runs, [wall], [cpu], 1, fmpy_runs, workers)
    same = all(a == b for a, b in zip(fmpy_table.drop(["error"]).to_pylist(), rust_table.slice(0, fmpy_runs).drop(["error"]).to_pylist()))
    doc = {"workers": workers, "steps_per_run": round(20.0 / 0.01), "cluster_start_s": cluster_s, "rust": rust, "fmpy": fmpy,
           "rust_alone": alone, "rust_two_at_once": two, "repeats": repeats,
           "fmpy_rows_equal_rust_rows": same, "loadavg_start": load_start, "loadavg_end": os.getloadavg(),
           "rust_vs_fmpy": rust["steps_per_s_per_worker_best"] / fmpy["steps_per_s_per_worker_best"]}
    out.mkdir(parents=True, exist_ok=True)
    (out / "study_throughput.json").write_text(json.dumps(doc, indent=2) + "\n")
    rows = [["master", "runs × steps", "runs per task", "wall, best (s)", "steps/s per worker, best (median)",
             "steps per CPU-second", "vs fmpy"]]
    for k, name in (("rust", "Rust (modelfree simulate --batch)"), ("fmpy", "fmpy (closed_loop.run)"),
                    ("rust_alone", "floor: one task's batch without Dask, alone"),
                    ("rust_two_at_once", f"floor: {workers} such batches at once, without Dask")):
        r = doc[k]
        rows.append([name, f"{r['runs']} × {doc['steps_per_run']}", str(r["batch"]), f"{min(r['wall_s']):.2f}",
                     f"{r['steps_per_s_per_worker_best'] / 1e3:.1f} k ({r['steps_per_s_per_worker_median'] / 1e3:.1f} k)",
                     f"{r['steps_per_cpu_s_best'] / 1e3:.1f} k",
                     f"{r['steps_per_s_per_worker_best'] / fmpy['steps_per_s_per_worker_best']:.0f} ×"])
    rows.append([f"{workers} workers; load average {load_start[0]:.1f} at the start, {doc['loadavg_end'][0]:.1f} at the end; "
                 f"fmpy rows equal the Rust master's: {'yes' if same else 'NO'}", "", "", "", "", "", ""])
    tables = Path(argv[5]) if len(argv) > 5 else out
    tables.mkdir(parents=True, exist_ok=True)
    md = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])] + ["| " + " | ".join(r) + " |" for r in rows[1:]]
    (tables / "study_throughput.md").write_text("\n".join(md) + "\n")
    import csv

    with open(tables / "study_throughput.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    for k in ("rust", "fmpy", "rust_alone", "rust_two_at_once"):
        r = doc[k]
        print(f"{k}: {r['runs']} runs ({r['steps']} steps), {r['batch']} per task, best {min(r['wall_s']):.2f} s: "
              f"{r['steps_per_s_per_worker_best'] / 1e6:.3f} M steps/s per worker, {r['steps_per_cpu_s_best'] / 1e6:.3f} M steps per CPU-s")
    print(f"fmpy rows equal the Rust master's: {same}; load {load_start} -> {doc['loadavg_end']}")
    return 0 if same and not math.isnan(doc["rust_vs_fmpy"]) else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
