"""modelfree_py.study: a study on a local Dask cluster gives the same table as the same study run
serially; failed runs (FMU refusing a start value, diverged loop) are recorded, not dropped; the
random sample is reproducible; the CLI writes the table and the plots."""

from __future__ import annotations

import math

import pytest

from modelfree_py import study as S


def rows_equal(a, b) -> bool:
    """Tables equal cell by cell (NaN equal to NaN), same columns and types, same metadata."""
    if a.schema != b.schema or a.num_rows != b.num_rows or S.study_meta(a) != S.study_meta(b):
        return False
    for ra, rb in zip(a.to_pylist(), b.to_pylist()):
        for k in ra:
            x, y = ra[k], rb[k]
            if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
                continue
            if x != y:
                return False
    return True


# 5 x 5 grid x 4 noise seeds = 100 runs of 3 s of the linear example. window[1] = 0 is refused by
# the controller FMU when the start value is set (error), alpha[1,1] = 1 with window[1] >= 0.1
# diverges before 3 s (|y| > 1e6).
SWEEP = {
    "example": "linear",
    "t_end": 3.0,
    "seeds": 4,
    "grid": {"alpha[1,1]": [1, 5, 10, 20, 40], "window[1]": [0, 0.05, 0.1, 0.2, 0.5]},
}


@pytest.fixture(scope="module")
def serial_sweep(study_fmus):
    return S.run_study(S.Study.from_mapping(SWEEP), study_fmus, serial=True, progress=False)


def test_cluster_table_equals_serial_table_and_failures_are_recorded(study_fmus, serial_sweep):
    table = S.run_study(S.Study.from_mapping(SWEEP), study_fmus, workers=2, progress=False)
    assert table.num_rows == 100
    assert table.column("run_id").to_pylist() == list(range(100))
    assert rows_equal(table, serial_sweep)

    rows = table.to_pylist()
    refused = [r for r in rows if r["window[1]"] == 0]
    assert len(refused) == 20
    for r in refused:
        assert r["status"] == "error" and not r["diverged"]
        assert "window[1]" in r["error"] and "fmi2SetReal" in r["error"]
        assert math.isnan(r["rms_e1"])
    diverged = [r for r in rows if r["status"] == "diverged"]
    assert diverged, "alpha[1,1] = 1 with a long window should diverge"
    assert all(r["diverged"] and math.isinf(r["rms_e1"]) and r["t_stop"] < 3.0 for r in diverged)
    assert all(r["alpha[1,1]"] == 1 for r in diverged)
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) + len(diverged) + len(refused) == 100
    assert all(r["error"] == "" and math.isfinite(r["rms_e1"]) and r["t_stop"] == pytest.approx(3.0) for r in ok)
    # the runs after a failed one ran: every grid point and seed is in the table
    assert {(r["alpha[1,1]"], r["window[1]"], r["noise_seed"]) for r in rows} == {
        (a, w, s) for a in SWEEP["grid"]["alpha[1,1]"] for w in SWEEP["grid"]["window[1]"] for s in (1, 2, 3, 4)}
    # the noise seeds matter
    by_seed = {r["noise_seed"]: r["rms_e1"] for r in ok if r["alpha[1,1]"] == 10 and r["window[1]"] == 0.1}
    assert len(set(by_seed.values())) == 4


def test_external_scheduler_and_random_sample(study_fmus):
    from dask.distributed import LocalCluster

    study = S.Study.from_mapping({"example": "linear", "t_end": 1.5, "seed": 7, "samples": 3, "seeds": "5,9",
                                  "random": {"Kp[1]": "uniform(-50%, 50%)", "alpha[2,2]": "choice(5, 10, 20)"},
                                  "set": {"noise_std": 0.02}})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = S.run_study(study, study_fmus, scheduler=cluster.scheduler_address, progress=False)
    serial = S.run_study(study, study_fmus, serial=True, progress=False)
    assert rows_equal(remote, serial)
    assert remote.num_rows == 6 and set(remote.column("status").to_pylist()) == {"ok"}
    kp = remote.column("Kp[1]").to_pylist()
    assert all(1.0 <= v <= 3.0 for v in kp)  # nominal Kp[1] = 2, +-50 %
    assert kp[0] == kp[1] and kp[0] != kp[2]  # one draw, two noise seeds
    assert remote.column("noise_seed").to_pylist() == [5, 9] * 3
    assert set(remote.column("alpha[2,2]").to_pylist()) <= {5.0, 10.0, 20.0}
    # the same seed draws the same sample; another seed another one
    fmus = S.StudyFmus(study.ex, study_fmus)
    again = S.Study.from_mapping(study.to_mapping())
    assert [r["params"] for r in again.runs(fmus)] == [r["params"] for r in study.runs(fmus)]
    other = S.Study.from_mapping(dict(study.to_mapping(), seed=8))
    assert [r["params"] for r in other.runs(fmus)] != [r["params"] for r in study.runs(fmus)]


def test_plant_perturbations_in_percent(study_fmus):
    study = S.Study.from_mapping({"example": "tanks", "grid": {"mu1": "-20%,0%,20%"}, "set": {"mu3": "10%"}})
    runs = study.runs(S.StudyFmus(study.ex, study_fmus))
    assert [r["plant"]["mu1"] for r in runs] == pytest.approx([0.4, 0.5, 0.6])
    assert all(r["plant"]["mu3"] == pytest.approx(0.55) for r in runs)
    assert all(r["plant"]["x0[1]"] == 0.2 and r["plant"]["noise_std"] == 0.01 for r in runs)  # the example's
    assert all("mu1" not in r["controller"] for r in runs)


@pytest.mark.parametrize("bad", [
    {"grid": {"no_such_parameter": [1, 2]}},
    {"grid": {"alpha[1,1]": "5,x"}},
    {"random": {"mu1": "uniform(0.4)"}, "samples": 3},
    {"random": {"Kp[1]": "uniform(1, 2)"}},  # no samples
    {"grid": {"noise_seed": [1, 2]}},
    {"grid": {"mode": [0.5]}},  # Integer parameter
    {"grid": {"Kp[1]": [1, 2]}, "set": {"controller.Kp[1]": 3}},  # the same parameter twice
    {"example": "no_such_example"},
])
def test_bad_definitions_are_refused_before_running(study_fmus, bad):
    with pytest.raises(S.StudyError):
        study = S.Study.from_mapping({"example": "linear"} | bad)
        study.runs(S.StudyFmus(study.ex, study_fmus))


def test_cli_csv_and_plots(study_fmus, serial_sweep, tmp_path):
    out = tmp_path / "sweep.csv"
    args = ["--example", "linear", "--t-end", "3", "--seeds", "4", "--grid", "alpha[1,1]=1,5,10,20,40",
            "--grid", "window[1]=0,0.05,0.1,0.2,0.5", "--fmus", str(study_fmus), "--out", str(out),
            "--serial", "--master", "fmpy", "--no-progress", "--map", "window[1]", "alpha[1,1]", "--metric", "rms_e1"]
    assert S.main(args) == 0
    assert rows_equal(S.read_table(out), serial_sweep)  # CSV round trip of the same study
    assert (tmp_path / "sweep_map.png").stat().st_size > 10_000
    assert S.main(["--from", str(out), "--hist", "--metric", "rms_e1"]) == 0
    assert (tmp_path / "sweep_hist.png").stat().st_size > 10_000
    assert S.main(["--example", "linear", "--grid", "bogus=1", "--fmus", str(study_fmus), "--serial"]) == 2
    # a JSON study file, options adding to it
    spec = tmp_path / "study.json"
    spec.write_text('{"example": "tanks", "random": {"mu2": "normal(0%, 5%)"}, "samples": 4, "seeds": [3]}')
    assert S.main(["--study", str(spec), "--grid", "Ki[1]=0.01,0.02", "--fmus", str(study_fmus), "--dry-run"]) == 0
    study = S.build_study(S.parser().parse_args(["--study", str(spec), "--grid", "Ki[1]=0.01,0.02"]))
    assert study.n_runs == 8 and study.seeds == [3] and study.example == "tanks"
