"""`modelfree simulate --export-ssp`: the loop as an SSP 1.0 archive. It is valid against the
Modelica Association's schemas (lxml, and pyssp-standard's own reader), libcosim and ecos run
it and track as `modelfree simulate` does, `modelfree simulate LOOP.ssp` gives back the same
CSV to the last digit (also with its start values in a separate .ssv file), and a broken SSP
gets a one-line error naming the element."""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pyssp_standard
import pytest
from lxml import etree

from modelfree_py import names
from modelfree_py.examples import NOISE_STD

SCHEMAS = Path(pyssp_standard.__file__).parent / "resources"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
}
#: Exit code of `modelfree simulate` for an SSP it cannot run (README, "Errors").
EXIT_SSP = 10
#: The linear example with constant setpoints, as the hand couplings of NOTES.md ran it.
H, T_END = 0.01, 20.0
SETPOINTS = (1.0, 0.5)


def simulate(modelfree: Path, *args, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run([str(modelfree), "simulate", *map(str, args), "--quiet"], capture_output=True, text=True)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def linear_args(fmus: Path, stop: float = T_END) -> list:
    sp = names.elements(names.of_fmu(fmus / "controller_linear2x2.fmu"), "setpoint", "input")
    args = [fmus / "controller_linear2x2.fmu", "--plant", fmus / "linear2x2.fmu", "--stop-time", stop, "--step", H,
            "--start-value", "plant.noise_std", NOISE_STD]
    for name, value in zip(sp, SETPOINTS):
        args += ["--start-value", name, value]
    return args


@pytest.fixture(scope="module")
def linear(built, tmp_path_factory) -> tuple[Path, Path]:
    """The linear loop exported (and run): (loop.ssp, the CSV of the exporting run)."""
    fmus, modelfree = built
    d = tmp_path_factory.mktemp("ssp")
    simulate(modelfree, *linear_args(fmus), "--export-ssp", d / "loop.ssp", "--output-file", d / "exported.csv")
    return d / "loop.ssp", d / "exported.csv"


def ssd_of(ssp: Path) -> bytes:
    with zipfile.ZipFile(ssp) as z:
        return z.read("SystemStructure.ssd")


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, k] for k, name in enumerate(rows[0])}


def rms_tracking(values) -> list[float]:
    """Per channel, the RMS of y_ref_used[j] - y_true[j] over the points after the first."""
    return [float(np.sqrt(np.mean((np.asarray(r[1:]) - np.asarray(y[1:])) ** 2))) for r, y in values]


def channels(fmus: Path) -> list[tuple[str, str]]:
    ref = names.elements(names.of_fmu(fmus / "controller_linear2x2.fmu"), "y_ref_used", "output")
    true = names.elements(names.of_fmu(fmus / "linear2x2.fmu"), "y_true", "output")
    return list(zip(ref, true))


# ---------------------------------------------------------------- the file


def test_the_export_is_valid_against_the_ssp_1_0_schemas(linear):
    ssp, _ = linear
    doc = etree.fromstring(ssd_of(ssp))
    ssd_schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "SystemStructureDescription.xsd")))
    assert ssd_schema.validate(doc), ssd_schema.error_log
    # The inline parameter sets, each against the parameter-values schema on its own.
    ssv_schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "SystemStructureParameterValues.xsd")))
    sets = doc.findall(".//ssv:ParameterSet", NS)
    assert len(sets) == 2
    for s in sets:
        assert ssv_schema.validate(etree.ElementTree(s)), ssv_schema.error_log
    # A schema that can fail: the same file without a component's required source.
    broken = etree.fromstring(ssd_of(ssp))
    del broken.find(".//ssd:Component", NS).attrib["source"]
    assert not ssd_schema.validate(broken)


def test_pyssp_standard_reads_what_the_run_used(built, linear):
    """pyssp-standard (an independent reader, which checks the file with xmlschema) finds both
    components, every connection the run printed, the start values and the experiment."""
    from pyssp_standard.ssp import SSP

    fmus, modelfree = built
    ssp, _ = linear
    printed = subprocess.run([str(modelfree), "simulate", *map(str, linear_args(fmus)), "--export-ssp", ssp.parent / "again.ssp",
                              "--export-only"], capture_output=True, text=True, check=True).stderr
    used = [k.removesuffix(" (given)") for k in re.search(r"connected: (.*)", printed).group(1).split(", ")]
    with SSP(ssp, mode="r") as archive:
        assert sorted(Path(r).name for r in archive.resources) == ["controller.fmu", "plant.fmu"]
        with archive.system_structure as ssd:
            ssd.__check_compliance__()
            got = [f"{c.start_element}.{c.start_connector} -> {c.end_element}.{c.end_connector}" for c in ssd.connections()]
            assert sorted(got) == sorted(used)
            parts = {c.name: c for c in ssd.system.elements}
            assert sorted(parts) == ["controller", "plant"]
            values = {}
            for c in parts.values():
                for b in c.parameter_bindings:
                    for p in b.ssv.parameters:
                        values[f"{c.name}.{p['name']}"] = float(p["type_value"].parameter["value"])
            sp = names.elements(names.of_fmu(fmus / "controller_linear2x2.fmu"), "setpoint", "input")
            assert values == {"plant.noise_std": NOISE_STD, **{f"controller.{n}": v for n, v in zip(sp, SETPOINTS)}}
            assert (ssd.default_experiment.start_time, ssd.default_experiment.stop_time) == (0.0, T_END)
    # Written twice, the archive is the same bytes.
    assert (ssp.parent / "again.ssp").read_bytes() == ssp.read_bytes()


# ---------------------------------------------------------------- other engines


def test_libcosim_runs_the_export_and_tracks_as_simulate_does(built, linear):
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    fmus, _ = built
    ssp, exported = linear
    log_output_level(CosimLogLevel.ERROR)
    # No step given: libcosim takes the one the SSP declares (the OSP annotation).
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    vr = {side: {v.name: v.valueReference for v in read_model_description(str(fmus / f)).modelVariables}
          for side, f in (("controller", "controller_linear2x2.fmu"), ("plant", "linear2x2.fmu"))}
    pairs = channels(fmus)
    got = [([], []) for _ in pairs]
    for k in range(round(T_END / H) + 1):
        if k:
            assert ex.step()
            for (ref, true), (r, y) in zip(pairs, got):
                r.append(obs.last_real_values(index["controller"], [vr["controller"][ref]])[0])
                y.append(obs.last_real_values(index["plant"], [vr["plant"][true]])[0])
    assert ex.status().current_time == round(T_END * 1e9)
    theirs = rms_tracking([([0.0] + r, [0.0] + y) for r, y in got])
    ours = rms_tracking([(read_csv(exported)[f"controller.{a}"], read_csv(exported)[f"plant.{b}"]) for a, b in pairs])
    print("libcosim RMS", theirs, "modelfree simulate RMS", ours)
    for a, b in zip(theirs, ours):
        assert abs(a - b) <= 0.05 * b, (theirs, ours)


def test_ecos_runs_the_export_and_tracks_as_simulate_does(built, linear):
    from ecospy import EcosSimulation

    fmus, _ = built
    ssp, exported = linear
    sim = EcosSimulation(ssp_path=str(ssp), step_size=H)
    # ecos applies an SSP's parameter sets only when named at init.
    assert sim.init(0.0, "start_values")
    pairs = channels(fmus)
    got = [([0.0], [0.0]) for _ in pairs]
    for _ in range(round(T_END / H)):
        sim.step()
        for (ref, true), (r, y) in zip(pairs, got):
            r.append(sim.get_real(f"controller::{ref}"))
            y.append(sim.get_real(f"plant::{true}"))
    assert sim.get_time() == pytest.approx(T_END)
    sim.terminate()
    sim.free()
    theirs = rms_tracking(got)
    data = read_csv(exported)
    ours = rms_tracking([(data[f"controller.{a}"], data[f"plant.{b}"]) for a, b in pairs])
    print("ecos RMS", theirs, "modelfree simulate RMS", ours)
    for a, b in zip(theirs, ours):
        assert abs(a - b) <= 0.05 * b, (theirs, ours)


# ---------------------------------------------------------------- round trip


def tanks_args(fmus: Path) -> list:
    """The tanks with every kind of start value (Real, Integer, Boolean), a recorded subset and
    a start time that is not 0."""
    x0 = names.elements(names.of_fmu(fmus / "three_tanks.fmu"), "x0", "parameter")
    args = [fmus / "controller_three_tanks.fmu", "--plant", fmus / "three_tanks.fmu", "--start-time", 10, "--stop-time", 300,
            "--start-value", "plant.noise_std", 1e-4, "--start-value", "plant.noise_seed", 7, "--start-value", "controller.tune_apply", "false",
            "--output-variable", "controller.u[1]", "--output-variable", "plant.y_true[2]", "--output-variable", "controller.bad_samples"]
    for name, value in zip(x0, (0.2, 0.1, 0.15)):
        args += ["--start-value", name, value]
    return args


def connect_args(fmus: Path) -> list:
    """The linear loop fed back through an explicit connection: channel 1 measured without
    noise (plant.y_true[1]); the default rule connects the rest."""
    return linear_args(fmus, stop=5.0) + ["--connect", "plant.y_true[1]=controller.y[1]"]


@pytest.mark.parametrize("case", ["linear", "tanks", "connect"])
def test_simulate_runs_the_ssp_it_wrote_to_the_same_csv(built, tmp_path, case):
    fmus, modelfree = built
    args = {"linear": linear_args, "tanks": tanks_args, "connect": connect_args}[case](fmus)
    simulate(modelfree, *args, "--export-ssp", tmp_path / "loop.ssp", "--output-file", tmp_path / "direct.csv")
    if case == "connect":
        doc = etree.fromstring(ssd_of(tmp_path / "loop.ssp"))
        ends = {(k.get("startElement"), k.get("startConnector"), k.get("endConnector")) for k in doc.findall(".//ssd:Connection", NS)}
        assert ("plant", "y_true[1]", "y[1]") in ends and ("plant", "y[2]", "y[2]") in ends
        assert ("plant", "y[1]", "y[1]") not in ends
    simulate(modelfree, tmp_path / "loop.ssp", "--output-file", tmp_path / "from_ssp.csv")
    assert (tmp_path / "from_ssp.csv").read_bytes() == (tmp_path / "direct.csv").read_bytes()
    # And from the folder of the extracted archive.
    shutil.unpack_archive(tmp_path / "loop.ssp", tmp_path / "loop", "zip")
    simulate(modelfree, tmp_path / "loop", "--output-file", tmp_path / "from_folder.csv")
    assert (tmp_path / "from_folder.csv").read_bytes() == (tmp_path / "direct.csv").read_bytes()


def move_parameters_to_ssv(folder: Path) -> None:
    """Rewrites an extracted SSP: each component's inline parameter set goes to its own
    resources/<component>.ssv, which the binding names as its source."""
    path = folder / "SystemStructure.ssd"
    doc = etree.parse(str(path))
    for c in doc.findall(".//ssd:Component", NS):
        binding = c.find("ssd:ParameterBindings/ssd:ParameterBinding", NS)
        values = binding.find("ssd:ParameterValues", NS)
        pset = values.find("ssv:ParameterSet", NS)
        binding.remove(values)
        binding.set("source", f"resources/{c.get('name')}.ssv")
        etree.ElementTree(pset).write(str(folder / "resources" / f"{c.get('name')}.ssv"), xml_declaration=True, encoding="UTF-8")
    doc.write(str(path), xml_declaration=True, encoding="UTF-8")


def test_simulate_runs_an_ssp_whose_values_are_in_an_ssv_file(built, linear, tmp_path):
    fmus, modelfree = built
    ssp, exported = linear
    shutil.unpack_archive(ssp, tmp_path / "loop", "zip")
    move_parameters_to_ssv(tmp_path / "loop")
    schema = etree.XMLSchema(etree.parse(str(SCHEMAS / "SystemStructureDescription.xsd")))
    assert schema.validate(etree.parse(str(tmp_path / "loop" / "SystemStructure.ssd"))), schema.error_log
    assert not etree.parse(str(tmp_path / "loop" / "SystemStructure.ssd")).findall(".//ssv:Parameter", NS)
    zipped = shutil.make_archive(str(tmp_path / "ssv"), "zip", tmp_path / "loop")
    Path(zipped).rename(tmp_path / "ssv.ssp")
    simulate(modelfree, tmp_path / "ssv.ssp", "--output-file", tmp_path / "out.csv")
    assert (tmp_path / "out.csv").read_bytes() == exported.read_bytes()


def test_options_given_with_an_ssp_override_it(built, linear, tmp_path):
    fmus, modelfree = built
    ssp, _ = linear
    simulate(modelfree, ssp, "--stop-time", 1, "--start-value", "plant.noise_std", 0, "--output-file", tmp_path / "a.csv")
    simulate(modelfree, *linear_args(fmus, stop=1), "--start-value", "plant.noise_std", 0, "--output-file", tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert read_csv(tmp_path / "a.csv")["time"][-1] == 1.0


# ---------------------------------------------------------------- bad input


def rewrite(ssp: Path, out: Path, edit=None, drop: str | None = None) -> Path:
    """A copy of `ssp` at `out`, its SystemStructure.ssd passed through `edit` (bytes -> bytes),
    without the entry `drop`."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if item.filename == drop:
                continue
            data = src.read(item)
            if item.filename == "SystemStructure.ssd" and edit:
                data = edit(data)
            dst.writestr(item, data)
    return out


@pytest.mark.parametrize("case, edit, drop, says", [
    ("unknown connector", lambda b: b.replace(b'startConnector="y[1]"', b'startConnector="y[7]"', 1), None,
     ['<ssd:Connection startElement="plant" startConnector="y[7]"', "has no variable y[7]"]),
    ("unknown parameter", lambda b: b.replace(b'name="noise_std"><ssv:Real', b'name="noise_level"><ssv:Real', 1), None,
     ['<ssv:Parameter name="noise_level">', "has no variable noise_level"]),
    ("bad value", lambda b: b.replace(b'<ssv:Real value="0.01"/>', b'<ssv:Real value="a lot"/>', 1), None,
     ['<ssv:Parameter name="noise_std">', '"a lot" is not a Real']),
    ("missing FMU", None, "resources/plant.fmu", ['<ssd:Component name="plant" source="resources/plant.fmu">', "no file resources/plant.fmu"]),
    ("malformed", lambda b: b[: len(b) // 2], None, ["SystemStructure.ssd: "]),
    ("missing attribute", lambda b: b.replace(b' source="resources/plant.fmu"', b"", 1), None, ["SystemStructure.ssd: ", "source"]),
    ("foreign component", lambda b: b.replace(b'Component name="plant"', b'Component name="tank"', 1).replace(b'Element="plant"', b'Element="tank"'),
     None, ["no component named plant", "found: controller, tank"]),
    ("no ssd", None, "SystemStructure.ssd", ["no SystemStructure.ssd"]),
])
def test_a_broken_ssp_gets_one_line_naming_the_element(built, linear, tmp_path, case, edit, drop, says):
    _, modelfree = built
    ssp, _ = linear
    bad = rewrite(ssp, tmp_path / "bad.ssp", edit, drop)
    r = simulate(modelfree, bad, "--output-file", tmp_path / "out.csv", check=False)
    assert r.returncode == EXIT_SSP, (case, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for s in says:
        assert s in lines[0], (case, lines[0])
    assert not (tmp_path / "out.csv").exists()


def test_a_file_that_is_no_zip_is_refused(built, tmp_path):
    _, modelfree = built
    (tmp_path / "loop.ssp").write_text("not an archive")
    r = simulate(modelfree, tmp_path / "loop.ssp", check=False)
    assert r.returncode == EXIT_SSP and "loop.ssp" in r.stderr and "ZIP" in r.stderr, r.stderr


def test_what_ssp_1_0_cannot_hold_is_refused_before_anything_is_written(built, tmp_path):
    fmus, modelfree = built
    table = tmp_path / "ref.csv"
    table.write_text("time,setpoint[1]\n0,1\n")
    r = simulate(modelfree, *linear_args(fmus), "--input-file", table, "--export-ssp", tmp_path / "a.ssp", check=False)
    assert r.returncode == 2 and "--input-file" in r.stderr, r.stderr
    fmi3 = fmus / "fmi3"
    r = simulate(modelfree, fmi3 / "controller_linear2x2.fmu", "--plant", fmi3 / "linear2x2.fmu", "--export-ssp", tmp_path / "b.ssp",
                 "--export-only", check=False)
    assert r.returncode == 2 and "FMI 3.0" in r.stderr, r.stderr
    r = simulate(modelfree, *linear_args(fmus), "--start-value", "plant.y[1]", 1, "--export-ssp", tmp_path / "c.ssp", check=False)
    assert r.returncode == 4 and "plant.y[1]" in r.stderr, r.stderr
    assert not list(tmp_path.glob("*.ssp"))
    r = simulate(modelfree, tmp_path / "none.ssp", check=False)
    assert r.returncode == 1 and "none.ssp" in r.stderr


def test_the_plant_comes_from_the_ssp_or_from_plant_never_both(built, linear):
    fmus, modelfree = built
    ssp, _ = linear
    r = simulate(modelfree, ssp, "--plant", fmus / "linear2x2.fmu", check=False)
    assert r.returncode == 2 and "names its plant" in r.stderr, r.stderr
    r = simulate(modelfree, fmus / "controller_linear2x2.fmu", check=False)
    assert r.returncode == 2 and "--plant" in r.stderr and "needs a plant" in r.stderr, r.stderr


# ---------------------------------------------------------------- the README


def test_the_readme_commands_run_as_written_and_give_the_same_csv(built, tmp_path):
    """The README's two lines ("Exchanging the loop: SSP"), run as written from a folder that
    has the repository's examples/ and target/: the second gives the CSV the first command
    gives when it simulates instead of exporting."""
    _, modelfree = built
    root = Path(__file__).resolve().parents[2]
    text = (root / "README.md").read_text()
    block = text.split("### Exchanging the loop: SSP", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    lines = block.replace("\\\n", " ").strip().splitlines()
    assert len(lines) == 2 and "--export-ssp loop.ssp --export-only" in lines[0] and lines[1].startswith("modelfree simulate loop.ssp")
    for d in ("examples", "target"):
        (tmp_path / d).symlink_to(root / d)
    env = {"PATH": f"{modelfree.parent}:/usr/bin:/bin"}
    for line in lines:
        subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, check=True, capture_output=True)
    direct = lines[0].replace("--export-ssp loop.ssp --export-only", "--output-file direct.csv")
    subprocess.run(["bash", "-c", direct], cwd=tmp_path, env=env, check=True, capture_output=True)
    assert (tmp_path / "out.csv").read_bytes() == (tmp_path / "direct.csv").read_bytes()
