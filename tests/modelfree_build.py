"""Build the controller FMUs with the project's own CLI (`modelfree package`), once per session."""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FMU_DIR = ROOT / "target" / "fmus"
EXAMPLES = ROOT / "examples"


@functools.lru_cache(maxsize=None)
def cli() -> Path:
    """target/release/modelfree, built together with the controller cdylib it packages."""
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "modelfree-controller", "-p", "modelfree-cli"], cwd=ROOT, check=True)
    return ROOT / "target" / "release" / "modelfree"


def package(config: Path, out: Path) -> subprocess.CompletedProcess:
    """Run `modelfree package CONFIG -o OUT`; returns the completed process (not checked)."""
    return subprocess.run([str(cli()), "package", str(config), "-o", str(out)], capture_output=True, text=True)


@functools.lru_cache(maxsize=None)
def controller_fmu(name: str) -> Path:
    """target/fmus/controller_<name>.fmu from examples/<name>.toml."""
    FMU_DIR.mkdir(parents=True, exist_ok=True)
    out = FMU_DIR / f"controller_{name}.fmu"
    res = package(EXAMPLES / f"{name}.toml", out)
    if res.returncode != 0:
        raise RuntimeError(f"modelfree package {name} failed:\n{res.stdout}\n{res.stderr}")
    return out
