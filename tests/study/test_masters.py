"""The execution module takes another master beside the fmpy one (``study.Master``): a master
that simulates several runs per call gives the same table as the fmpy master, serially and on
Dask, whatever its batch size; a task of a master that fails gives its runs failed rows."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import cloudpickle
import pytest

from modelfree_py import study as S

from test_study import rows_equal

# the masters below are defined here: Dask's workers get them by value
cloudpickle.register_pickle_by_value(sys.modules[__name__])

SMALL = {"example": "linear", "t_end": 1.0, "seeds": 2, "grid": {"alpha[1,1]": [5, 10], "window[1]": [0.1, 0.2]}}


@dataclass(frozen=True)
class Batched:
    """A second master: hands ``batch`` runs at a time to the fmpy loop."""

    batch: int = 3

    def run(self, specs, controller, plant, example, t_end, h):
        rows = S.FMPY.run(specs, controller, plant, example, t_end, h)
        assert len(specs) <= self.batch
        return rows


@dataclass(frozen=True)
class FailsOn:
    """A master whose task fails for the batch holding ``run_id``."""

    run_id: int
    batch: int = 2

    def run(self, specs, controller, plant, example, t_end, h):
        if any(s["run_id"] == self.run_id for s in specs):
            raise RuntimeError("simulator crashed")
        return S.FMPY.run(specs, controller, plant, example, t_end, h)


@pytest.fixture(scope="module")
def fmpy_table(study_fmus):
    return S.run_study(S.Study.from_mapping(SMALL), study_fmus, serial=True, progress=False)


@pytest.mark.parametrize("batch", [1, 3, 8])
def test_a_batched_master_gives_the_fmpy_table_serially(study_fmus, fmpy_table, batch):
    table = S.run_study(S.Study.from_mapping(SMALL), study_fmus, serial=True, progress=False, master=Batched(batch))
    assert table.num_rows == 8 and set(table.column("status").to_pylist()) == {"ok"}
    assert rows_equal(table, fmpy_table)


def test_a_batched_master_on_dask_and_a_failing_task(study_fmus, fmpy_table):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        table = S.run_study(S.Study.from_mapping(SMALL), study_fmus, client=client, progress=False, master=Batched(3))
        failing = S.run_study(S.Study.from_mapping(SMALL), study_fmus, client=client, progress=False,
                              master=FailsOn(run_id=5))
    assert rows_equal(table, fmpy_table)
    rows = failing.to_pylist()
    # batches of 2: runs 4 and 5 fail together, the others are the fmpy master's rows
    assert [r["status"] for r in rows] == ["ok"] * 4 + ["error"] * 2 + ["ok"] * 2
    for r in rows[4:6]:
        assert r["error"] == "task failed: RuntimeError: simulator crashed"
    assert [r["rms_e1"] for r in rows[:4] + rows[6:]] == fmpy_table.column("rms_e1").to_pylist()[:4] + \
        fmpy_table.column("rms_e1").to_pylist()[6:]


def test_a_batch_of_no_runs_is_refused(study_fmus):
    with pytest.raises(ValueError, match="batch"):
        S.run_study(S.Study.from_mapping(SMALL), study_fmus, serial=True, progress=False, master=Batched(0))


# --------------------------------------------------------------------------------------------
# The Rust master (modelfree simulate --batch) against the fmpy master

# 2 x 2 grid x 2 seeds of 3 s: window[1] = 0 is refused by the controller (error), alpha[1,1] = 1
# with window[1] = 0.1 diverges, the others track; and a tanks sample with pump limits.
MIXED = {"example": "linear", "t_end": 3.0, "seeds": 2, "grid": {"alpha[1,1]": [1, 10], "window[1]": [0, 0.1]}}
TANKS_MC = {"example": "tanks", "t_end": 60.0, "samples": 3, "seed": 2, "random": {"mu1": "uniform(-20%, 20%)"}}


def same_table(a, b, rel: float = 1e-12) -> list[str]:
    """The differences between two study tables (none: the same table): the same columns,
    types and metadata, every number to ``rel``, the same statuses and FMU logs, and an error in
    the same runs (their texts are each master's own)."""
    if a.schema != b.schema or a.num_rows != b.num_rows or S.study_meta(a) != S.study_meta(b):
        return ["schema, size or metadata"]
    out = []
    for ra, rb in zip(a.to_pylist(), b.to_pylist()):
        for k in ra:
            x, y = ra[k], rb[k]
            if k == "error":
                ok = bool(x) == bool(y)
            elif isinstance(x, float) and isinstance(y, float):
                ok = (math.isnan(x) and math.isnan(y)) or x == y or abs(x - y) <= rel * max(abs(x), abs(y))
            else:
                ok = x == y
            if not ok:
                out.append(f"run {ra['run_id']} {k}: {x!r} vs {y!r}")
    return out


@pytest.mark.parametrize("definition", [SMALL, MIXED, TANKS_MC], ids=["small", "mixed", "tanks"])
def test_the_rust_master_gives_the_fmpy_table(study_fmus, definition):
    study = S.Study.from_mapping(definition)
    fmpy = S.run_study(study, study_fmus, serial=True, progress=False, master=S.FmpyMaster())
    rust = S.run_study(study, study_fmus, serial=True, progress=False, master=S.RustMaster(batch=5))
    assert same_table(fmpy, rust) == []
    # Bit for bit, in fact: the same FMUs, the same call sequence, numpy's summation order.
    assert same_table(fmpy, rust, rel=0.0) == []
    statuses = set(rust.column("status").to_pylist())
    if definition is MIXED:
        assert statuses == {"ok", "diverged", "error"}
        errors = [r["error"] for r in rust.to_pylist() if r["status"] == "error"]
        assert errors and all("window[1] = 0" in e and "fmi2SetReal" in e for e in errors), errors
    else:
        assert statuses == {"ok"}


def test_the_rust_master_on_dask_and_a_missing_command(study_fmus, fmpy_table):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        table = S.run_study(S.Study.from_mapping(SMALL), study_fmus, client=client, progress=False,
                            master=S.RustMaster(batch=3))
    assert same_table(fmpy_table, table, rel=0.0) == []
    broken = S.run_study(S.Study.from_mapping(SMALL), study_fmus, serial=True, progress=False,
                         master=S.RustMaster(exe="/nonexistent/modelfree", batch=4))
    rows = broken.to_pylist()
    assert [r["status"] for r in rows] == ["error"] * 8
    assert all("/nonexistent/modelfree" in r["error"] for r in rows), rows[0]["error"]


def test_the_rust_master_batches_runs_for_the_workers():
    assert S.RustMaster.for_study(100, 2, exe="m").batch == 13
    assert S.RustMaster.for_study(3, 2, exe="m").batch == 1
    assert S.RustMaster.for_study(100_000, 2, exe="m").batch == 250
