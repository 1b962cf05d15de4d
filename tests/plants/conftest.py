"""Fixtures for the plant tests: the Rust plants through the `simulate` example of the
`modelfree-plant-models` crate, and the plant FMUs."""

import json
import subprocess
from pathlib import Path

import pytest

from plant_cases import run_rust_example

ROOT = Path(__file__).resolve().parents[2]


def cargo_build_executable(args: list[str], name: str) -> Path:
    """Build with cargo and return the path of the executable artifact called ``name``."""
    cmd = ["cargo", "build", "--message-format=json-render-diagnostics", *args]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr[-4000:]}")
    for line in res.stdout.splitlines():
        msg = json.loads(line)
        if msg.get("reason") == "compiler-artifact" and msg.get("executable"):
            if msg["target"]["name"] == name:
                return Path(msg["executable"])
    raise RuntimeError(f"cargo produced no executable {name!r}")


@pytest.fixture(scope="session")
def rust_simulate():
    """``run(config, h, u) -> dict`` of numpy arrays t, y, y_true, x from the Rust plants."""
    exe = cargo_build_executable(["-p", "modelfree-plant-models", "--example", "simulate"], "simulate")
    return lambda config, h, u: run_rust_example(exe, config, h, u)


@pytest.fixture(scope="session")
def plant_packager() -> Path:
    """The plants' packager (``package-plant-fmus``), built with the plant FMU library beside it."""
    return cargo_build_executable(["-p", "modelfree-plants", "--lib", "--bin", "package-plant-fmus"], "package-plant-fmus")


@pytest.fixture(scope="session")
def plant_fmus(plant_packager) -> dict:
    """Package ``target/fmus/{linear2x2,three_tanks}.fmu``; returns ``{"linear2x2": path,
    "three_tanks": path}``."""
    out = subprocess.run([str(plant_packager)], cwd=ROOT, check=True, capture_output=True, text=True)
    paths = [Path(line) for line in out.stdout.split()]
    fmus = {p.stem: p for p in paths}
    assert set(fmus) == {"linear2x2", "three_tanks"}, out.stdout
    return fmus
