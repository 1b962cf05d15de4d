"""Shared pytest fixtures. The build helpers live in ``fmubuild.py`` (this directory is on
``sys.path`` for every test): ``build_fmu(package, packager, fmu_name)`` builds a cdylib
with ``cargo build --release`` and runs its packaging example once per session."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fmubuild import build_fmu  # noqa: E402


@pytest.fixture(scope="session")
def passthrough_fmu() -> Path:
    """``target/fmus/passthrough.fmu`` (release build)."""
    return build_fmu("modelfree-passthrough", "package_fmu", "passthrough")
