"""Shared pytest fixtures. The build helpers live in ``fmubuild.py`` (this directory is on
``sys.path`` for every test): ``build_fmu(package, packager, fmu_name)`` builds a cdylib
with ``cargo build --release`` and runs its packaging example once per session."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fmubuild import build_fmu  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def built() -> tuple[Path, Path]:
    """(target/fmus, target/release/modelfree): the shipped FMUs and the ``modelfree`` command,
    built once per session with ./scripts/build-fmus (tests/simulate, tests/ssp)."""
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], cwd=ROOT, check=True, capture_output=True)
    return ROOT / "target" / "fmus", ROOT / "target" / "release" / "modelfree"


@pytest.fixture(scope="session")
def passthrough_fmu() -> Path:
    """``target/fmus/passthrough.fmu`` (release build)."""
    return build_fmu("modelfree-passthrough", "package_fmu", "passthrough")
