"""Build FMUs with cargo, once per session (imported by tests/conftest.py).

Any test file can use (``from fmubuild import build_fmu``):

* ``build_fmu(package, packager, fmu_name, release=True, kind="example")`` —
  ``cargo build --release -p <package> --lib --example <packager>`` (the cdylib and its
  packaging program; ``kind="bin"`` for a ``[[bin]]``), then runs the packager with
  ``target/fmus/<fmu_name>.fmu`` as its only argument; it must write the FMU there
  (see ``fmu/passthrough/examples/package_fmu.rs``). Cached: a second call in the same
  session returns the same path without rebuilding.
* the session fixture ``passthrough_fmu`` (tests/conftest.py) — the pass-through FMU
  built that way.
* ``FMI2_CS_FUNCTIONS`` — the FMI 2.0 common + co-simulation function names.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
FMU_DIR = ROOT / "target" / "fmus"

FMI2_CS_FUNCTIONS = frozenset(
    """
    fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate
    fmi2FreeInstance fmi2SetupExperiment fmi2EnterInitializationMode
    fmi2ExitInitializationMode fmi2Terminate fmi2Reset fmi2GetReal fmi2GetInteger
    fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean
    fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate
    fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
    fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives
    fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus
    fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus
    """.split()
)


def cargo_build(args: list[str]) -> list[dict]:
    """Run ``cargo build --message-format=json-render-diagnostics ARGS`` in the workspace;
    return the JSON messages. Raises with cargo's stderr on failure."""
    cmd = ["cargo", "build", "--message-format=json-render-diagnostics", *args]
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr[-6000:]}")
    return [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]


def _executable(messages: list[dict], name: str, kind: str) -> Path:
    for msg in messages:
        if (
            msg.get("reason") == "compiler-artifact"
            and msg.get("executable")
            and msg["target"]["name"] == name
            and kind in msg["target"]["kind"]
        ):
            return Path(msg["executable"])
    raise RuntimeError(f"cargo produced no {kind} executable {name!r}")


@functools.lru_cache(maxsize=None)
def build_fmu(
    package: str, packager: str, fmu_name: str, release: bool = True, kind: str = "example"
) -> Path:
    """Build ``package``'s cdylib and its packaging program ``packager`` (an example, or a
    binary with ``kind="bin"``), run it with ``target/fmus/<fmu_name>.fmu`` as its only
    argument, and return that path (cached per session)."""
    if kind not in ("example", "bin"):
        raise ValueError(f"kind must be 'example' or 'bin', not {kind!r}")
    args = ["-p", package, "--lib", f"--{kind}", packager]
    if release:
        args.insert(0, "--release")
    exe = _executable(cargo_build(args), packager, kind)
    out = FMU_DIR / f"{fmu_name}.fmu"
    FMU_DIR.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(
        [str(exe), str(out)], cwd=ROOT, capture_output=True, text=True, env=dict(os.environ)
    )
    if res.returncode != 0 or not out.is_file():
        raise RuntimeError(f"packaging {fmu_name} failed:\n{res.stdout}\n{res.stderr}")
    return out
