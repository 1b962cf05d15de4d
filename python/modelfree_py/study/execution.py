"""Executing a study's runs: a *master* simulates runs (each run spec to a result row, see
``table.ROW_COLUMNS``) and a *dispatcher* hands the runs to it, in this process one after the
other or as tasks on a Dask cluster. The masters:

* ``FMPY`` (``FmpyMaster``): the fmpy master loop of ``closed_loop.run``, one run per task;
* ``RustMaster``: ``modelfree simulate --batch``, the Rust master, a batch of runs per task in
  one process that loads the FMUs once (the same rows, metrics computed as the points come).

Another master (e.g. one that hands a batch of runs to a compiled simulator) implements
``Master``: a picklable object with ``batch`` (the runs per task) and ``run(specs, controller,
plant, example, t_end, h)`` returning one row per spec, in order, never raising for a failed run
(a failed run is a row with ``status = error``). ``run_study(..., master=...)`` then uses it on
either dispatcher; the table does not depend on the master's batch size or on where it ran."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import io
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Protocol, Sequence

from .. import names

from ..closed_loop import DIVERGENCE_LIMIT, ControllerFmu, PlantFmu, divergence_spec, mark_diverged, metric_specs, run
from .fmus import FmuBlob, StudyFmus, local_fmu, local_fmu_dir, scratch
from .language import EXAMPLES, Study
from .table import METRICS, failed_row, make_table


@functools.lru_cache(maxsize=None)
def declared(fmu_dir: Path) -> dict[str, str]:
    """The declared names of an extracted FMU, read once per process and FMU."""
    return names.of_fmu(fmu_dir)


class Master(Protocol):
    """What simulates the runs of a study (see the module doc)."""

    #: runs handed to one ``run`` call (one Dask task)
    batch: int

    def run(self, specs: Sequence[dict], controller: FmuBlob, plant: FmuBlob, example: str, t_end: float,
            h: float) -> list[dict]:
        """One result row per spec, in order; a failed run is a row, not an exception."""
        ...


# --------------------------------------------------------------------------------------------
# The fmpy master: one run (on a worker or in-process)


def _fmu_messages(text: str) -> tuple[list[str], list[str]]:
    errors, other = [], []
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        (errors if line.startswith(("[ERROR]", "[FATAL]")) else other).append(line)
    return errors, other


def _unique(lines: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(lines))


def result_row(run_id: int, metrics: dict | None, *, diverged: bool, error: str, log: str, points: int, h: float) -> dict:
    """The table row of one run, whichever master ran it: ``metrics`` (None if the run failed),
    whether it diverged, its error ("" if none), what the FMUs printed (fmpy's ``[LABEL]
    message`` lines: errors go to ``error``, the rest to ``fmu_log``) and the points it
    recorded."""
    row: dict[str, Any] = {"run_id": run_id}
    errors, other = _fmu_messages(log)
    if error and errors:
        error = error + " | " + " | ".join(_unique(errors))
    row["error"] = error
    row["fmu_log"] = " | ".join(_unique(other))[:4000]
    t_stop = float(points) * h
    if metrics is None or error:
        row.update({m: math.nan for m in METRICS})
        row.update(status="error", diverged=False, t_stop=t_stop)
        return row
    row.update({k: float(metrics[k]) for k in METRICS if k in metrics})
    row["rms_e"] = float(math.sqrt((metrics["rms_e1"] ** 2 + metrics["rms_e2"] ** 2) / 2))
    row.update(status="diverged" if diverged else "ok", diverged=bool(diverged), t_stop=t_stop)
    return row


def execute(spec: dict, controller: FmuBlob, plant: FmuBlob, example: str, t_end: float, h: float) -> dict:
    """Run one closed loop; never raises: a failure is returned as ``status = error``."""
    res, error = None, ""
    log = io.StringIO()
    try:
        ex = EXAMPLES[example]
        ctrl_path, plant_path = local_fmu(controller), local_fmu(plant)
        with scratch(), contextlib.redirect_stdout(log):
            c = ControllerFmu(ctrl_path, spec["controller"])
            try:
                p = PlantFmu(plant_path, spec["plant"])
            except BaseException:
                c.close()
                raise
            res = run(f"run {spec['run_id']}", c, p, t_end, h, ex.setpoints)
        error = res.error
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
    return result_row(spec["run_id"], None if res is None else res.metrics, diverged=res is not None and res.diverged,
                      error=error, log=log.getvalue(), points=0 if res is None else len(res.t), h=h)


@dataclass(frozen=True)
class FmpyMaster:
    """The closed loop of ``closed_loop.run`` (fmpy), one run per task."""

    batch: int = 1

    def run(self, specs: Sequence[dict], controller: FmuBlob, plant: FmuBlob, example: str, t_end: float,
            h: float) -> list[dict]:
        return [execute(spec, controller, plant, example, t_end, h) for spec in specs]


FMPY = FmpyMaster()


# --------------------------------------------------------------------------------------------
# The Rust master: modelfree simulate --batch, a batch of runs per call


def default_modelfree() -> str:
    """The ``modelfree`` command: $MODELFREE, else this checkout's target/release/modelfree
    (built by scripts/build-fmus), else ``modelfree`` on the PATH."""
    if os.environ.get("MODELFREE"):
        return os.environ["MODELFREE"]
    built = Path(__file__).resolve().parents[3] / "target" / "release" / "modelfree"
    if built.is_file():
        return str(built)
    return shutil.which("modelfree") or "modelfree"


#: runs per batch: enough that starting the process and loading the FMUs (a few ms) is small
#: beside the batch, few enough that every worker gets several batches (load balance)
BATCH_RANGE = (1, 250)


@dataclass(frozen=True)
class RustMaster:
    """``modelfree simulate --batch``: each call writes its runs as JSON lines (start values,
    the example's setpoint schedule as inputs, ``closed_loop.run``'s metrics and divergence
    rule) and reads one result line per run. ``exe``: the ``modelfree`` command."""

    exe: str = field(default_factory=default_modelfree)
    batch: int = 64

    @classmethod
    def for_study(cls, n_runs: int, workers: int, exe: str | None = None) -> "RustMaster":
        """A batch size giving each worker about four batches."""
        lo, hi = BATCH_RANGE
        batch = max(lo, min(hi, math.ceil(n_runs / (4 * max(workers, 1)))))
        return cls(exe or default_modelfree(), batch)

    def job_lines(self, specs: Sequence[dict], example: str, t_end: float, h: float, controller: Mapping[str, str],
                  plant: Mapping[str, str]) -> list[str]:
        """The ``--batch`` lines of ``specs``; ``controller``, ``plant``: the FMUs' declared
        names (``names.declared``), from which the inputs, metrics and divergence rule name
        their variables."""
        ex = EXAMPLES[example]
        inputs = ex.setpoint_columns(names.qualified("controller", names.elements(controller, "setpoint", "input")))
        metrics = metric_specs(controller, plant)
        diverged_if = divergence_spec(DIVERGENCE_LIMIT, controller, plant)
        lines = []
        for spec in specs:
            start = {f"controller.{k}": v for k, v in spec["controller"].items()}
            start.update({f"plant.{k}": v for k, v in spec["plant"].items()})
            lines.append(json.dumps({"id": spec["run_id"], "stop_time": t_end, "step": h, "start_values": start,
                                     "inputs": inputs, "metrics": metrics, "diverged_if": diverged_if}))
        return lines

    def run(self, specs: Sequence[dict], controller: FmuBlob, plant: FmuBlob, example: str, t_end: float,
            h: float) -> list[dict]:
        try:
            ctrl_path, plant_path = local_fmu_dir(controller), local_fmu_dir(plant)
            with tempfile.TemporaryDirectory(prefix="mf_batch_") as d:
                runs = Path(d) / "runs.jsonl"
                lines = self.job_lines(specs, example, t_end, h, declared(ctrl_path), declared(plant_path))
                runs.write_text("\n".join(lines) + "\n")
                proc = subprocess.run([self.exe, "simulate", str(ctrl_path), "--plant", str(plant_path), "--batch", str(runs),
                                       "--quiet"], capture_output=True, text=True)
            lines = proc.stdout.splitlines()
            if proc.returncode != 0 or len(lines) != len(specs):
                why = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
                raise RuntimeError(f"modelfree simulate --batch: {why}")
        except Exception as exc:  # the batch as a whole failed: every run is a failed row
            return [result_row(s["run_id"], None, diverged=False, error=f"{type(exc).__name__}: {exc}", log="", points=0, h=h)
                    for s in specs]
        rows = []
        m = len(EXAMPLES[example].schedule[0][1])
        for spec, line in zip(specs, lines):
            r = json.loads(line)
            if r["id"] != spec["run_id"]:
                raise RuntimeError(f"modelfree simulate --batch: result {r['id']} for run {spec['run_id']}")
            diverged = r["status"] == "diverged"
            metrics = None
            if r["status"] != "error":
                metrics = {k: (math.nan if v is None else v) for k, v in r["metrics"].items()}
                if diverged:
                    mark_diverged(metrics, m)
            log = "\n".join(f"[{x['status']}] {x['message']}" for x in r["log"])
            rows.append(result_row(spec["run_id"], metrics, diverged=diverged, error=r["error"], log=log, points=r["points"], h=h))
        return rows


MASTERS = {"rust": RustMaster, "fmpy": FmpyMaster}


# --------------------------------------------------------------------------------------------
# Dispatching the runs to a master


#: Dask settings for the cluster a study starts. Its workers spend nearly all their time
#: waiting on a master's process, so what Dask does by the clock was a tenth of a core of a
#: 2-core machine: the workers' statistical profiler (every 10 ms), the event-loop tick (20 ms)
#: and the system monitor (0.5 s). Measured on an idle LocalCluster of two workers: 4.3 s of CPU
#: per 30 s with Dask's defaults, 1.2 s with these. For a cluster started elsewhere, set the
#: same keys in its Dask configuration (README, "Studies").
QUIET_DASK = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
              "distributed.admin.system-monitor.interval": "2s"}


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True)



def _ensure_code(client) -> None:
    """Upload modelfree_py (zipped) to workers that cannot import it (a remote cluster)."""

    def has_module() -> bool:
        try:
            import modelfree_py.study  # noqa: F401
        except ImportError:
            return False
        return True

    if all(client.run(has_module).values()):
        return
    pkg = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as d:
        archive = Path(d) / "modelfree_py.zip"
        import zipfile

        with zipfile.ZipFile(archive, "w") as z:
            for f in sorted(pkg.rglob("*.py")):
                z.write(f, f"modelfree_py/{f.relative_to(pkg).as_posix()}")
        client.upload_file(str(archive))


def _batches(runs: list[dict], size: int) -> list[list[dict]]:
    if size < 1:
        raise ValueError(f"a master's batch must be at least 1 run, not {size}")
    return [runs[i:i + size] for i in range(0, len(runs), size)]


def run_serial(master: Master, runs: list[dict], job: tuple, progress: bool) -> dict[int, dict]:
    """Every run in this process, one batch after the other."""
    rows: dict[int, dict] = {}
    with _progress(len(runs), progress, "study (serial)") as bar:
        for batch in _batches(runs, master.batch):
            for spec, row in zip(batch, master.run(batch, *job)):
                rows[spec["run_id"]] = row
            bar.update(len(batch))
    return rows


def run_dask(master: Master, runs: list[dict], job: tuple, client, token: str, progress: bool) -> dict[int, dict]:
    """Every run as tasks of ``client``'s cluster (one task per batch), the FMUs scattered once to
    every worker; a task that fails (e.g. its worker died) gives its runs failed rows."""
    from dask.distributed import as_completed

    _ensure_code(client)
    ctrl_blob, plant_blob, *rest = job
    # Named by their SHA-256, so that Dask does not hash the megabytes again (tokenize): that
    # took about 0.1 s of the client's CPU per study.
    named = {f"modelfree-fmu-{b.sha256}": b for b in (ctrl_blob, plant_blob)}
    scattered = client.scatter(named, broadcast=True)
    ctrl_f, plant_f = (scattered[f"modelfree-fmu-{b.sha256}"] for b in (ctrl_blob, plant_blob))
    futures = {}
    for batch in _batches(runs, master.batch):
        f = client.submit(master.run, batch, ctrl_f, plant_f, *rest, pure=False,
                          key=f"modelfree-run-{batch[0]['run_id']}-{token}")
        futures[f] = batch
    rows: dict[int, dict] = {}
    with _progress(len(runs), progress, "study") as bar:
        for f in as_completed(list(futures)):
            batch = futures.pop(f)
            try:
                for spec, row in zip(batch, f.result(), strict=True):
                    rows[spec["run_id"]] = row
            except Exception as exc:  # the task itself failed: recorded, the study goes on
                for spec in batch:
                    rows[spec["run_id"]] = failed_row(spec["run_id"], exc)
            f.release()
            bar.update(len(batch))
    return rows


def run_study(study: Study, fmus_dir: Path | str = "target/fmus", *, serial: bool = False, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True, client=None, master: Master = FMPY):
    """Run every run of the study with ``master``; returns the results as a pyarrow Table sorted
    by run id.

    ``serial``: in this process, one run after the other. Otherwise on a Dask cluster: the given
    ``client``, the scheduler at ``scheduler``, or a LocalCluster started here with ``workers``
    worker processes (default: one per core) of one thread each, closed at the end."""
    fmus = StudyFmus(study.ex, fmus_dir)
    runs = study.runs(fmus)
    t_end, h = study.horizon
    job = (fmus.blobs["controller"], fmus.blobs["plant"], study.example, t_end, h)
    if serial:
        rows = run_serial(master, runs, job, progress)
    else:
        with contextlib.ExitStack() as stack:
            if client is None:
                from dask.distributed import Client, LocalCluster

                if scheduler:
                    client = stack.enter_context(Client(scheduler))
                else:
                    import dask

                    stack.enter_context(dask.config.set(QUIET_DASK))
                    cluster = stack.enter_context(LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                                                               processes=True, dashboard_address=None))
                    client = stack.enter_context(Client(cluster))
            token = hashlib.sha256(json.dumps([study.to_mapping(), time.time_ns()]).encode()).hexdigest()[:10]
            rows = run_dask(master, runs, job, client, token, progress)
    return make_table(study, fmus, runs, rows)
