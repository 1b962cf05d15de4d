"""Static checks of the pass-through FMU: modelDescription.xml validity, the FMU
Manipulation Toolbox lint, the exported symbols, reproducible packaging."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import zipfile
from pathlib import Path

from fmubuild import FMI2_CS_FUNCTIONS, ROOT, build_fmu
from fmpy.validation import validate_fmu

from fmi2_ctypes import model_description

VENV_BIN = Path(sys.executable).parent


def test_validate_fmu_reports_no_problem(passthrough_fmu):
    assert validate_fmu(str(passthrough_fmu)) == []


def test_fmutool_check_is_clean(passthrough_fmu):
    fmutool = VENV_BIN / "fmutool"
    res = subprocess.run(
        [str(fmutool), "-input", str(passthrough_fmu), "-check"],
        capture_output=True,
        text=True,
    )
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert "compliant with FMI-2.0" in out, out
    assert "No semantic error" in out, out
    for line in out.splitlines():
        assert not line.startswith(("ERROR", "WARNING", "CRITICAL")), line


def _exported(so: Path) -> set[str]:
    res = subprocess.run(
        ["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True
    )
    return {line.split()[-1] for line in res.stdout.splitlines() if line.strip()}


def test_exported_symbols_are_exactly_the_fmi2_cs_functions(passthrough_dir):
    so = passthrough_dir / "binaries" / "linux64" / "passthrough.so"
    assert _exported(so) == set(FMI2_CS_FUNCTIONS)
    assert len(FMI2_CS_FUNCTIONS) == 34


def test_archive_layout(passthrough_fmu):
    with zipfile.ZipFile(passthrough_fmu) as z:
        names = z.namelist()
        assert z.testzip() is None
        infos = {i.filename: i for i in z.infolist()}
    assert names[0] == "modelDescription.xml"
    assert "binaries/linux64/passthrough.so" in names
    assert "documentation/index.html" in names
    assert all("\\" not in n for n in names)
    assert all(i.date_time == (1980, 1, 1, 0, 0, 0) for i in infos.values())
    # the shared library is executable when extracted by unzip
    assert (infos["binaries/linux64/passthrough.so"].external_attr >> 16) & 0o111


def test_packaging_is_reproducible(passthrough_fmu, tmp_path):
    # Run the packaging example again into another file: same bytes.
    first = hashlib.sha256(passthrough_fmu.read_bytes()).hexdigest()
    exe = ROOT / "target" / "release" / "examples" / "package_fmu"
    other = tmp_path / "again.fmu"
    subprocess.run([str(exe), str(other)], check=True, capture_output=True)
    assert hashlib.sha256(other.read_bytes()).hexdigest() == first
    # and the cached builder returns the same path
    assert build_fmu("modelfree-passthrough", "package_fmu", "passthrough") == passthrough_fmu


def test_model_description_content(passthrough_fmu):
    md = model_description(passthrough_fmu)
    assert md.get("fmiVersion") == "2.0"
    guid = md.get("guid")
    assert len(guid) == 36 and guid.count("-") == 4
    assert md.find("ModelExchange") is None
    cs = md.find("CoSimulation")
    assert cs.get("modelIdentifier") == "passthrough"
    assert cs.get("canGetAndSetFMUstate") == "true"
    assert cs.get("canSerializeFMUstate") == "true"
    assert cs.get("canBeInstantiatedOnlyOncePerProcess") == "false"
    assert cs.get("needsExecutionTool") == "false"
    assert cs.get("providesDirectionalDerivative") == "false"
    cats = [c.get("name") for c in md.find("LogCategories")]
    assert {"logStatusError", "logStatusWarning", "logCalls", "logAll"} <= set(cats)
    variables = list(md.find("ModelVariables"))
    for sv in variables:
        assert sv.get("variability") is not None, sv.get("name")
        typ = next(iter(sv)).tag
        if typ in ("Integer", "Boolean", "String"):
            assert sv.get("variability") != "continuous"
    names = [sv.get("name") for sv in variables]
    outputs = md.find("ModelStructure/Outputs")
    out_names = {names[int(u.get("index")) - 1]: u.get("dependencies") for u in outputs}
    assert out_names == {"u": str(names.index("y") + 1), "steps": ""}
    iu = md.find("ModelStructure/InitialUnknowns")
    assert {names[int(u.get("index")) - 1] for u in iu} == {"u", "steps", "gain_at_init"}
