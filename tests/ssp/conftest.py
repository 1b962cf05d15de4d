"""Fixtures for the SSP tests: the shipped FMUs and the ``modelfree`` command, built once per
session with ./scripts/build-fmus."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def built() -> tuple[Path, Path]:
    """(target/fmus, target/release/modelfree)."""
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], cwd=ROOT, check=True, capture_output=True)
    return ROOT / "target" / "fmus", ROOT / "target" / "release" / "modelfree"
