"""Fixtures for the study tests: the FMUs built once per session with ./scripts/build-fmus and
copied to a directory of the session's own (so a concurrent rebuild cannot change them)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

NEEDED = ["controller_linear2x2.fmu", "controller_three_tanks.fmu", "linear2x2.fmu", "three_tanks.fmu"]


@pytest.fixture(scope="session")
def study_fmus(tmp_path_factory) -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], cwd=ROOT, check=True, capture_output=True)
    out = tmp_path_factory.mktemp("study_fmus")
    for name in NEEDED:
        shutil.copy2(ROOT / "target" / "fmus" / name, out / name)
    return out
