"""The claims of reports/tuning, shown by tests: `modelfree tune --plant` from a wrong alpha,
then `modelfree simulate` of the tuned configuration on the demo's scenario against the shipped
hand-tuned example (tracking RMS within 1.5x), the three plants nothing was tuned for, and the
refusal of a non-minimum-phase plant."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))
from modelfree_py import tuning as T  # noqa: E402


@pytest.fixture(scope="session")
def fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], cwd=ROOT, check=True, capture_output=True)
    return ROOT / "target" / "fmus"


@pytest.fixture(scope="session")
def new_plants(tmp_path_factory) -> dict:
    cases = T.new_plant_cases(tmp_path_factory.mktemp("plants"))
    return {c.key: c for c in cases}


def paper(fmus: Path, key: str) -> T.Case:
    return next(c for c in T.paper_cases(fmus) if c.key == key)


def ratios(case: T.Case, work: Path) -> tuple:
    tuned = T.tune(case, work)
    assert tuned.ok, tuned.message
    base = T.scenario(case, case.baseline, "baseline", work)
    new = T.scenario(case, tuned.config.read_text(), "tuned", work)
    return tuned, [n / b for n, b in zip(new["rms"], base["rms"])], new, base


@pytest.mark.parametrize("key", ["tanks_x0.1", "tanks_x10"])
def test_three_tanks_tuned_from_a_wrong_alpha_tracks_within_1_5_of_the_shipped_example(fmus, tmp_path, key):
    tuned, r, new, base = ratios(paper(fmus, key), tmp_path)
    assert max(r) <= 1.5, (r, new["rms"], base["rms"])
    cfg = T.tomllib.loads(tuned.text)
    for j in range(2):
        assert 0.6 < cfg["channel"][j]["expected_plant_gain"] / 64.94 < 1.15


@pytest.mark.parametrize("key", ["linear_x0.1", "linear_x10"])
def test_linear_plant_tuned_from_a_wrong_alpha_tracks_within_1_5_of_the_shipped_example(fmus, tmp_path, key):
    # Both outputs: y2 was 1.75x at the x2 margin (reports/tuning/README.md), 1.01x at the x3
    # default tune_margin.
    _, r, new, base = ratios(paper(fmus, key), tmp_path)
    assert max(r) <= 1.5, (r, new["rms"], base["rms"])


# The mass's alpha is measured high (31 %: the spring force grows during the measurement, see
# reports/tuning/README.md); the coupled plant's within 7 %.
@pytest.mark.parametrize("key,truth,tol", [("msd", [[0.5]], 0.4), ("coupled", [[1.0, 0.4], [0.5, 2.0]], 0.15), ("motor", [[8.0]], 0.25)])
def test_plants_nothing_was_tuned_for_are_identified_and_track_better_than_the_guess(new_plants, tmp_path, key, truth, tol):
    tuned, r, new, base = ratios(new_plants[key], tmp_path)
    assert max(r) < 1.0, (r, new["rms"], base["rms"])
    # The measured alpha, every entry (the coupled plant's off-diagonal ones too).
    lines = [ln for ln in tuned.text.splitlines() if "measured alpha [" in ln]
    for j, ln in enumerate(lines):
        got = [float(v) for v in ln.split("measured alpha [")[1].split("]")[0].split(",")]
        for g, t in zip(got, truth[j]):
            assert abs(g - t) <= tol * t, (key, got, truth[j])
    # The tuner's own check: the closed loop follows the predicted pole placement.
    for ln in tuned.text.splitlines():
        if ": step " in ln:
            ratio = float(ln.split("(ratio ")[1].split(")")[0])
            assert 0.8 < ratio < 1.25, ln


# Seed 4 reads relative degree 1 and a dead time of 0.12 s (its r2/r1 is the lowest of the six).
# The PI written for it is stable but poorly damped on this plant: after a unit step |e| is still
# about 0.44 at 35 s, decaying slowly. The tuner's own check stepped by 2.2, into u's limit, and
# warned that its error RMS was 1.52x the prediction. A known gap, kept visible (issue 26's note).
MSD_SEEDS = [1, 2, 3, pytest.param(4, marks=pytest.mark.xfail(strict=True, reason="misidentified as relative degree 1; its loop is poorly damped")), 5, 6]


@pytest.mark.parametrize("seed", MSD_SEEDS)
def test_the_mass_spring_damper_tunes_reads_no_dead_time_and_tracks_at_each_seed(new_plants, tmp_path, seed):
    # Its order-2 onset starts from zero slope and its light damping bends dy within the
    # measurement, so the gain the onset is timed with is uncertain: a dead time within that
    # uncertainty is none (seeds 1 and 3 read 0.05 s without it).
    case = new_plants["msd"]
    tuned = T.tune(case, tmp_path, seed=seed)
    assert tuned.ok, tuned.message
    assert "relative degree 2 (order 2 configured)" in tuned.text and "dead time 0 s" in tuned.text, tuned.text
    ok, summary = T.tracks_step(case, tuned.text, tmp_path, ref_at=1.0, step=1.0)
    assert ok, summary


def test_a_non_minimum_phase_plant_is_refused_with_the_reason_and_nothing_is_written(new_plants, tmp_path):
    case = new_plants["nmp"]
    tuned = T.tune(case, tmp_path)
    assert not tuned.ok
    assert "tune refused, nothing written: channel 1: after the first jump of input 1 it moved" in tuned.message
    assert "non-minimum-phase (right-half-plane zero) response" in tuned.message
    assert not (tmp_path / "nmp_tuned.toml").exists()


def declared_deviation(text: str) -> list:
    line = next(ln for ln in text.splitlines() if ln.startswith("# Declared before the experiment"))
    return [float(v) for v in line.split("worst deviation of y [")[1].split("]")[0].split(",")]


@pytest.mark.parametrize("key", ["tanks_x10", "msd", "coupled", "motor", "linear_x10"])
def test_the_plant_keeps_the_declared_deviation_unless_it_is_open_loop_unstable(request, tmp_path, key):
    """The declared worst deviation is the ultra-local model's: the stable plants' own y
    (noise-free) stays within it, with 1 cm / 0.01 of noise on what the controller sees, and
    nothing is flagged; the linear plant's unstable pole carries y1 past it, which the tuner
    flags for channel 1 only."""
    case = paper(request.getfixturevalue("fmus"), key) if key.startswith(("tanks", "linear")) else request.getfixturevalue("new_plants")[key]
    tuned = T.tune(case, tmp_path)
    assert tuned.ok, tuned.message
    declared = declared_deviation(tuned.text)
    y_true = [tuned.experiment[f"plant.y_true[{j + 1}]"] for j in range(len(declared))]
    moved = [float(np.max(np.abs(y - y[0]))) for y in y_true]
    # The deviation flags (a closed-loop check worse than its prediction is warned apart).
    flagged = [ln for ln in tuned.text.splitlines() if ln.startswith("# WARNING: channel") and ": y moved " in ln]
    if key == "linear_x10":
        assert moved[0] > 10 * declared[0] and moved[1] <= declared[1], (moved, declared)
        assert len(flagged) == 1 and flagged[0].startswith("# WARNING: channel 1: y moved"), flagged
    else:
        assert all(m <= d for m, d in zip(moved, declared)), (moved, declared)
        assert flagged == [], flagged
