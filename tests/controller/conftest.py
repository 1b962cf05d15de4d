"""Fixtures for the controller-FMU tests: the shipped FMUs, extracted, and a recording ctypes
host per test (tests/fmi/fmi2_ctypes.py)."""

from __future__ import annotations

import ctypes
import sys
import zipfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parent / "fmi"))

from fmi2_ctypes import Host, model_description, value_references  # noqa: E402
from modelfree_build import controller_fmu  # noqa: E402

SHIPPED = ["linear2x2", "three_tanks"]


@pytest.fixture(scope="session", params=SHIPPED)
def shipped_fmu(request) -> Path:
    return controller_fmu(request.param)


@pytest.fixture(scope="session")
def linear_fmu() -> Path:
    return controller_fmu("linear2x2")


@pytest.fixture(scope="session")
def linear_dir(linear_fmu, tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("ctrl") / "linear fmu"
    with zipfile.ZipFile(linear_fmu) as z:
        z.extractall(d)
    return d


@pytest.fixture(scope="session")
def linear_lib(linear_dir) -> ctypes.CDLL:
    (so,) = (linear_dir / "binaries" / "linux64").glob("*.so")
    return ctypes.CDLL(str(so))


@pytest.fixture
def ctrl(linear_lib, linear_dir, linear_fmu) -> Host:
    """A fresh recording host on the linear example's controller library."""
    h = Host(linear_lib, model_description(linear_fmu).get("guid"), (linear_dir / "resources").as_uri())
    h.vr = {k: v for k, (_, v) in value_references(linear_fmu).items()}
    return h
