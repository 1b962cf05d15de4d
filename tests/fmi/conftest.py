"""Fixtures for the FMI-layer tests: the pass-through FMU extracted once, and a fresh
recording ctypes host per test."""

from __future__ import annotations

import ctypes
import sys
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fmi2_ctypes import Host, model_description  # noqa: E402


@pytest.fixture(scope="session")
def passthrough_dir(passthrough_fmu, tmp_path_factory) -> Path:
    """The pass-through FMU extracted into a directory whose name needs
    percent-encoding in a file URI (space, non-ASCII)."""
    d = tmp_path_factory.mktemp("fmu") / "pass through é"
    with zipfile.ZipFile(passthrough_fmu) as z:
        z.extractall(d)
    (d / "resources").mkdir(exist_ok=True)
    return d


@pytest.fixture(scope="session")
def passthrough_lib(passthrough_dir) -> ctypes.CDLL:
    return ctypes.CDLL(str(passthrough_dir / "binaries" / "linux64" / "passthrough.so"))


@pytest.fixture(scope="session")
def passthrough_guid(passthrough_fmu) -> str:
    return model_description(passthrough_fmu).get("guid")


@pytest.fixture
def host(passthrough_lib, passthrough_dir, passthrough_guid) -> Host:
    """A fresh host (own logger, empty records) on the shared library."""
    return Host(passthrough_lib, passthrough_guid, (passthrough_dir / "resources").as_uri())
