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


def values_differing_from_declared_starts(fmu: Path) -> list[str]:
    """Instantiate ``fmu`` with fmpy and enter initialization mode (the first state in which
    FMI 2.0 allows a get; nothing is set), then read back every variable that declares a start
    value (parameters, inputs); returns one line per value that differs from its start in
    modelDescription.xml or is not finite (empty when all agree)."""
    import math
    import shutil
    import tempfile

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    unzipped = extract(str(fmu), unzipdir=tempfile.mkdtemp(prefix="starts_"))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="starts")
    problems = []
    try:
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        declared = [v for v in md.modelVariables if v.start is not None]
        assert declared, f"{fmu.name} declares no start value"
        for v in declared:
            if v.type == "Real":
                (got,) = slave.getReal([v.valueReference])
                want = float(v.start)
                ok = math.isfinite(got) and got == want
            elif v.type in ("Integer", "Enumeration"):
                (got,) = slave.getInteger([v.valueReference])
                want = int(v.start)
                ok = got == want
            elif v.type == "Boolean":
                (got,) = slave.getBoolean([v.valueReference])
                want = v.start in ("true", "1", True)
                ok = bool(got) == want
            else:
                (got,) = slave.getString([v.valueReference])
                got = got.decode() if isinstance(got, bytes) else got
                want = v.start
                ok = got == want
            if not ok:
                problems.append(f"{v.name} ({v.causality}): declared start {v.start!r}, read {got!r}")
        slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    return problems
