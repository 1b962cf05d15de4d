"""The claims of reports/tuning, shown by tests: `modelfree tune --plant` from a wrong alpha,
then `modelfree simulate` of the tuned configuration on the demo's scenario against the shipped
hand-tuned example (tracking RMS within 1.5x), the two plants nothing was tuned for, and the
refusal of a non-minimum-phase plant."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python"))
from modelfree_py import tuning as T  # noqa: E402


@pytest.fixture(scope="session")
def fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], cwd=ROOT, check=True, capture_output=True)
    return ROOT / "target" / "fmus"


@pytest.fixture(scope="session")
def python_plants(tmp_path_factory) -> dict:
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
def test_linear_plant_tuned_from_a_wrong_alpha_y1_within_1_5_of_the_shipped_example(fmus, tmp_path, key):
    _, r, new, base = ratios(paper(fmus, key), tmp_path)
    assert r[0] <= 1.5, (r, new["rms"], base["rms"])


@pytest.mark.xfail(strict=True, reason="known gap (reports/tuning/README.md): y2's RMS is 1.75x the shipped "
                   "example's at the advised 0.07 s window (1.06x at 0.05 s, which the noise rule does not advise)")
def test_linear_plant_tuned_y2_within_1_5_of_the_shipped_example(fmus, tmp_path):
    _, r, new, base = ratios(paper(fmus, "linear_x10"), tmp_path)
    assert r[1] <= 1.5, (r, new["rms"], base["rms"])


# The mass's alpha is measured high (31 %: the spring force grows during the measurement, see
# reports/tuning/README.md); the coupled plant's within 7 %.
@pytest.mark.parametrize("key,truth,tol", [("msd", [[0.5]], 0.4), ("coupled", [[1.0, 0.4], [0.5, 2.0]], 0.15)])
def test_plants_nothing_was_tuned_for_are_identified_and_track_better_than_the_guess(python_plants, tmp_path, key, truth, tol):
    tuned, r, new, base = ratios(python_plants[key], tmp_path)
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


def test_a_non_minimum_phase_plant_is_refused_with_the_reason_and_nothing_is_written(python_plants, tmp_path):
    case = python_plants["nmp"]
    tuned = T.tune(case, tmp_path)
    assert not tuned.ok
    assert "tune refused, nothing written: channel 1: after the first jump of input 1 it moved" in tuned.message
    assert "non-minimum-phase (right-half-plane zero) response" in tuned.message
    assert not (tmp_path / "nmp_tuned.toml").exists()
