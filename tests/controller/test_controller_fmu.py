"""The controller FMU through real importers (fmpy, libcosimpy, fmutool) and a ctypes host:
validity, timing semantics, state, and one negative test per bad input and illegal sequence."""

from __future__ import annotations

import ctypes as C
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmi2_ctypes import DISCARD, ERROR, OK, WARNING, Host, model_description, value_references
from modelfree_build import EXAMPLES, FMU_DIR, controller_fmu, package

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fmubuild import FMI2_CS_FUNCTIONS, values_differing_from_declared_starts  # noqa: E402


# ---------------------------------------------------------------- static checks


def test_validate_fmu_finds_no_problem(shipped_fmu):
    assert validate_fmu(str(shipped_fmu)) == []


def test_fmutool_check_reports_nothing(shipped_fmu):
    exe = Path(sys.executable).parent / "fmutool"
    res = subprocess.run([str(exe), "-input", str(shipped_fmu), "-check"], capture_output=True, text=True)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert "compliant with FMI-2.0" in out and "No semantic error" in out, out
    assert not [line for line in out.splitlines() if line.split("|")[0].strip() in ("WARNING", "ERROR")], out


def test_exported_symbols_are_the_standard_list(shipped_fmu, tmp_path):
    with zipfile.ZipFile(shipped_fmu) as z:
        (so,) = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        z.extract(so, tmp_path)
    out = subprocess.run(["nm", "-D", "--defined-only", str(tmp_path / so)], capture_output=True, text=True, check=True).stdout
    fmi = {line.split()[-1] for line in out.splitlines() if line.split()[-1].startswith("fmi2")}
    assert fmi == set(FMI2_CS_FUNCTIONS)


def test_archive_holds_config_documentation_and_binary(shipped_fmu):
    md = read_model_description(str(shipped_fmu))
    with zipfile.ZipFile(shipped_fmu) as z:
        names = set(z.namelist())
        doc = z.read("documentation/index.html").decode()
    ident = md.coSimulation.modelIdentifier
    assert {"modelDescription.xml", f"binaries/linux64/{ident}.so", "resources/config.toml", "documentation/index.html"} <= names
    for word in ["u[1]", "window[1]", "r_max", "delay", "cutoff"]:
        assert word in doc


def test_same_configuration_gives_the_same_guid_and_bytes(tmp_path):
    a, b = tmp_path / "a.fmu", tmp_path / "b.fmu"
    assert package(EXAMPLES / "linear2x2.toml", a).returncode == 0
    assert package(EXAMPLES / "linear2x2.toml", b).returncode == 0
    assert a.read_bytes() == b.read_bytes()
    cfg = (EXAMPLES / "linear2x2.toml").read_text().replace("Kp = 2.0", "Kp = 2.5")
    (tmp_path / "c.toml").write_text(cfg)
    assert package(tmp_path / "c.toml", tmp_path / "c.fmu").returncode == 0
    guid = lambda p: model_description(p).get("guid")  # noqa: E731
    assert guid(a) == guid(b) != guid(tmp_path / "c.fmu")


# ---------------------------------------------------------------- fmpy


def test_simulate_fmu_runs_each_shipped_fmu_with_inputs_and_start_values(shipped_fmu):
    md = read_model_description(str(shipped_fmu))
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    t = np.linspace(0, 2, 5)
    sig = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    sig["time"] = t
    sig["setpoint[1]"] = 0.3
    res = simulate_fmu(str(shipped_fmu), stop_time=2.0, input=sig, start_values={"Kp[1]": 3.0}, output=["u[1]", "u[2]", "y_ref_used[1]"])
    assert len(res) > 10
    assert np.all(np.isfinite(res["u[1]"]))
    assert res["y_ref_used[1]"][-1] > res["y_ref_used[1]"][0]


def test_every_start_value_reads_back_right_after_instantiation(shipped_fmu):
    assert values_differing_from_declared_starts(shipped_fmu) == []


def test_start_values_of_finite_and_unlimited_limits_read_back(tmp_path):
    text = (EXAMPLES / "linear2x2.toml").read_text().replace('name = "u1"', 'name = "u1"\nu_min = -2.5\nu_max = 4.0\nrate_max = 30.0')
    cfg = tmp_path / "limits.toml"
    cfg.write_text(text)
    out = tmp_path / "limits.fmu"
    res = package(cfg, out)
    assert res.returncode == 0, res.stderr
    starts = {v.name: v.start for v in read_model_description(str(out)).modelVariables}
    assert (starts["u_min[1]"], starts["u_max[1]"], starts["rate_max[1]"]) == ("-2.5", "4.0", "30.0")
    assert float(starts["u_min[2]"]) == -1.7976931348623157e308 and float(starts["rate_max[2]"]) == 1.7976931348623157e308
    assert values_differing_from_declared_starts(out) == []


def test_infinite_limits_are_accepted_and_read_back_as_the_largest_double(linear_fmu):
    s, vr = open_slave(linear_fmu, "inf-limits")
    names = ["u_min[1]", "u_max[1]", "rate_max[1]"]
    s.setReal([vr[n] for n in names], [-5.0, 5.0, 10.0])
    assert s.getReal([vr[n] for n in names]) == [-5.0, 5.0, 10.0]
    s.setReal([vr[n] for n in names], [-np.inf, np.inf, np.inf])
    big = np.finfo(float).max
    assert s.getReal([vr[n] for n in names]) == [-big, big, big]
    # What was read back is accepted again and still means "no limit".
    s.setReal([vr[n] for n in names], [-big, big, big])
    # A measurement 1e6 below the reference: u[1] = Kp e / alpha = 2e5, far past any limit.
    s.setReal([vr["y[1]"]], [-1e6])
    assert s.getReal([vr["u[1]"]])[0] > 1e5
    s.terminate()
    s.freeInstance()


_EXTRACTED: dict[Path, Path] = {}


def open_slave(fmu: Path, name="c", start=0.0):
    """An FMU2Slave in StepComplete (the FMU is extracted afresh once per session)."""
    md = read_model_description(str(fmu))
    if fmu not in _EXTRACTED:
        d = FMU_DIR / ("x_" + fmu.stem)
        shutil.rmtree(d, ignore_errors=True)
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
        _EXTRACTED[fmu] = d
    d = _EXTRACTED[fmu]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(d), modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=start)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return s, vr


def test_direct_feedthrough_and_a_sample_never_pushed_twice(linear_fmu):
    a, vr = open_slave(linear_fmu, "a")
    b, _ = open_slave(linear_fmu, "b")
    ys = [0.0, 0.01, 0.03, 0.02, 0.05]
    for k, y in enumerate(ys):
        # a: set a wrong y, read u, then the right y, read again (redo); b: right y once.
        a.setReal([vr["y[1]"], vr["setpoint[1]"]], [y + 7.0, 1.0])
        u_wrong = a.getReal([vr["u[1]"]])[0]
        a.setReal([vr["y[1]"]], [y])
        ua = a.getReal([vr["u[1]"], vr["F[1]"], vr["dy[1]"]])
        ua2 = a.getReal([vr["u[1]"], vr["F[1]"], vr["dy[1]"]])
        b.setReal([vr["y[1]"], vr["setpoint[1]"]], [y, 1.0])
        ub = b.getReal([vr["u[1]"], vr["F[1]"], vr["dy[1]"]])
        assert ua == ub == ua2, k
        if k > 0:
            assert u_wrong != ua[0]  # u(t) really depends on y(t): direct feedthrough
        a.doStep(k * 0.01, 0.01)
        b.doStep(k * 0.01, 0.01)
    a.terminate(), b.terminate()
    a.freeInstance(), b.freeInstance()


def test_plain_order_step_then_read_commits_the_same_samples(linear_fmu):
    """Order A: set y(t), read u(t), step. Order B: step, read, then set y. The samples the
    controller commits are the same, so the outputs at the end agree."""
    a, vr = open_slave(linear_fmu, "a")
    b, _ = open_slave(linear_fmu, "b")
    rng = np.random.default_rng(3)
    ys = rng.normal(0, 0.01, 60)
    b.setReal([vr["y[1]"]], [ys[0]])
    for k, y in enumerate(ys):
        a.setReal([vr["y[1]"]], [y])
        a.getReal([vr["u[1]"]])
        a.doStep(k * 0.01, 0.01)
        b.doStep(k * 0.01, 0.01)
        b.getReal([vr["u[1]"]])  # provisional: y(t+h) not set yet
        if k + 1 < len(ys):
            b.setReal([vr["y[1]"]], [ys[k + 1]])
    outs = [vr[n] for n in ["u[1]", "u[2]", "F[1]", "F[2]", "y_f[1]", "dy[1]"]]
    a.setReal([vr["y[1]"]], [0.0])
    b.setReal([vr["y[1]"]], [0.0])
    assert a.getReal(outs) == b.getReal(outs)


def test_sample_period_holds_u_between_samples_and_variable_steps_are_handled(linear_fmu):
    s, vr = open_slave(linear_fmu, "hold")
    t, us = 0.0, []
    steps = [0.0025] * 8 + [0.004, 0.006, 0.0017, 0.0083] + [0.0025] * 8
    times = []
    for h in steps:
        # y piecewise constant on the 10 ms grid, so irregular steps see the same samples
        s.setReal([vr["y[1]"], vr["setpoint[1]"]], [0.1 * np.floor(t / 0.01 + 1e-9), 1.0])
        us.append(s.getReal([vr["u[1]"]])[0])
        times.append(t)
        s.doStep(t, h)
        t += h
    ref, vr2 = open_slave(linear_fmu, "ref")
    expected = {}
    for k in range(7):
        ref.setReal([vr2["y[1]"], vr2["setpoint[1]"]], [0.1 * k, 1.0])
        expected[k] = ref.getReal([vr2["u[1]"]])[0]
        ref.doStep(k * 0.01, 0.01)
    for ti, u in zip(times, us):
        k = int(np.floor(ti / 0.01 + 1e-9))
        assert u == expected[k], (ti, u, expected[k])
    assert len(set(us)) == len({int(np.floor(ti / 0.01 + 1e-9)) for ti in times})


def drive(s, vr, k0, k1, setpoint=("setpoint[1]", 1.0), outputs=("u[1]", "u[2]", "F[2]")):
    """Cycles k0..k1 of a fixed input pattern (y[1], y[2] and one setpoint) on an FMU2Slave,
    reading `outputs` before each step; returns what was read."""
    out = []
    for k in range(k0, k1):
        s.setReal([vr["y[1]"], vr["y[2]"], vr[setpoint[0]]], [0.01 * np.sin(k), 0.02 * np.cos(k), setpoint[1]])
        out.append(s.getReal([vr[name] for name in outputs]))
        s.doStep(k * 0.01, 0.01)
    return out


def test_state_save_restore_and_serialisation_continue_bit_identically(linear_fmu):
    s, vr = open_slave(linear_fmu, "st")

    def run(k0, k1):
        return drive(s, vr, k0, k1)

    run(0, 50)
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)
    first = run(50, 120)
    s.setFMUstate(state)
    assert run(50, 120) == first
    s.setFMUstate(s.deSerializeFMUstate(blob))
    assert run(50, 120) == first
    s.freeFMUstate(state)
    corrupt = bytearray(blob)
    corrupt[len(corrupt) // 2] ^= 0xFF
    with pytest.raises(Exception):
        s.deSerializeFMUstate(bytes(corrupt))
    with pytest.raises(Exception):
        s.deSerializeFMUstate(bytes(blob[: len(blob) // 2]))


def test_restoring_a_state_is_done_in_place_without_logging_the_instantiation_warnings_again(tmp_path):
    # The tanks configuration held to the default x2 margin rule (the shipped file lowers it to
    # x1.4, see its comment) triggers the stability-margin warning at fmi2Instantiate;
    # fmi2SetFMUstate restores the dynamic state and the tunables, it does not instantiate again.
    text = (EXAMPLES / "three_tanks.toml").read_text()
    assert "margin_warning = 1.4" in text
    cfg = tmp_path / "tanks_x2.toml"
    cfg.write_text(text.replace("margin_warning = 1.4", "margin_warning = 2.0"))
    fmu = tmp_path / "tanks_x2.fmu"
    res = package(cfg, fmu)
    assert res.returncode == 0, res.stderr
    assert "margin" in res.stderr
    d = tmp_path / "tanks"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    (so,) = (d / "binaries" / "linux64").glob("*.so")
    h = Host(C.CDLL(str(so)), model_description(fmu).get("guid"), (d / "resources").as_uri())
    vr = {k: v for k, (_, v) in value_references(fmu).items()}
    c = h.ready()
    warnings = [r.message for r in h.records if r.status == WARNING]
    assert any("margin" in w for w in warnings), warnings

    def run(k0, k1):
        out = []
        for k in range(k0, k1):
            assert h.set_real(c, [vr["y[1]"], vr["y[2]"]], [0.3 + 0.01 * np.sin(k), 0.2]) == OK
            out.append(h.get_real(c, vr["u[1]"], vr["u[2]"], vr["F[1]"])[1])
            assert h.fmi2DoStep(c, k * 1.0, 1.0, 1) == OK
        return out

    run(0, 20)
    state = C.c_void_p()
    assert h.fmi2GetFMUstate(c, C.byref(state)) == OK
    kp = h.get_real(c, vr["Kp[1]"])[1][0]
    first = run(20, 60)
    assert h.set_real(c, [vr["Kp[1]"]], [3.0 * kp]) == OK
    run(60, 70)
    h.clear()
    assert h.fmi2SetFMUstate(c, state) == OK
    assert [r.message for r in h.records if r.status == WARNING] == []
    assert h.get_real(c, vr["Kp[1]"])[1][0] == kp  # the tunable comes back with the state
    assert run(20, 60) == first
    assert h.fmi2FreeFMUstate(c, C.byref(state)) == OK
    h.fmi2FreeInstance(c)


def test_a_state_saved_with_other_windows_is_restored_by_rebuilding_for_them(linear_fmu):
    a, vr = open_slave(linear_fmu, "a")

    def run(s, k0, k1):
        return drive(s, vr, k0, k1, setpoint=("setpoint[2]", 0.5), outputs=("u[1]", "u[2]", "dy[1]"))

    run(a, 0, 40)
    blob = a.serializeFMUstate(a.getFMUstate())
    window = a.getReal([vr["window[1]"]])[0]
    expected = run(a, 40, 100)
    # Another instance of the same FMU, its window changed before initialisation.
    md = read_model_description(str(linear_fmu))
    b = FMU2Slave(guid=md.guid, unzipDirectory=str(_EXTRACTED[linear_fmu]), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="b")
    b.instantiate()
    b.setupExperiment(startTime=0.0)
    b.enterInitializationMode()
    b.setReal([vr["window[1]"]], [2 * window])
    b.exitInitializationMode()
    run(b, 0, 10)
    # Its own state, with the window set at initialisation, is restored in place.
    own = b.getFMUstate()
    again = run(b, 10, 30)
    b.setFMUstate(own)
    assert run(b, 10, 30) == again
    b.freeFMUstate(own)
    b.setFMUstate(b.deSerializeFMUstate(blob))
    assert b.getReal([vr["window[1]"]]) == [window]
    assert run(b, 40, 100) == expected
    b.terminate()
    b.freeInstance()


# ---------------------------------------------------------------- libcosimpy


def test_libcosimpy_runs_the_controller(linear_fmu):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    ex = CosimExecution.from_step_size(step_size=int(0.01 * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(linear_fmu), instance_name="ctrl"))
    vr = value_references(linear_fmu)
    ex.real_initial_value(idx, vr["setpoint[1]"][1], 1.0)
    assert ex.simulate_until(target_time=int(1.0 * 1e9))
    u1, yr = obs.last_real_values(idx, [vr["u[1]"][1], vr["y_ref_used[1]"][1]])
    assert np.isfinite(u1) and u1 != 0.0
    assert 0.0 < yr < 1.0


# ---------------------------------------------------------------- negative tests (ctypes)


def vr_array(*v):
    return (C.c_uint * len(v))(*v)


def test_unknown_value_reference_and_nvr_mismatch(ctrl: Host):
    c = ctrl.ready()
    st, _ = ctrl.get_real(c, 99999)
    assert st == ERROR and "99999" in ctrl.last_error()
    ctrl.clear()
    assert ctrl.fmi2GetReal(c, vr_array(ctrl.vr["u[1]"]), 1, None) == ERROR and ctrl.errors()
    assert ctrl.fmi2SetReal(c, None, 1, (C.c_double * 1)(1.0)) == ERROR
    st, v = ctrl.get_real(c, ctrl.vr["u[1]"])  # still usable
    assert st == OK and np.isfinite(v[0])
    ctrl.fmi2FreeInstance(c)


def test_nan_parameter_refused_nan_measurement_held(ctrl: Host):
    c = ctrl.ready()
    assert ctrl.set_real(c, [ctrl.vr["Kp[1]"]], [float("nan")]) == ERROR
    assert "Kp[1]" in ctrl.last_error() or "NaN" in ctrl.last_error() or "finite" in ctrl.last_error()
    assert ctrl.get_real(c, ctrl.vr["Kp[1]"])[1][0] == 2.0
    for k in range(3):
        assert ctrl.set_real(c, [ctrl.vr["y[1]"]], [0.001 * k]) == OK
        u_before = ctrl.get_real(c, ctrl.vr["u[1]"])[1][0]
        assert ctrl.fmi2DoStep(c, k * 0.01, 0.01, 1) == OK
    assert ctrl.set_real(c, [ctrl.vr["y[1]"]], [float("nan")]) == OK
    st, (u,) = ctrl.get_real(c, ctrl.vr["u[1]"])
    assert st == OK and u == u_before
    assert ctrl.get_integer(c, ctrl.vr["bad_samples"])[1] == [1]
    assert any("NaN" in r.message for r in ctrl.records)
    # Too many in a row: fmi2DoStep reports it.
    status = OK
    for k in range(3, 20):
        status = ctrl.fmi2DoStep(c, k * 0.01, 0.01, 1)
        if status != OK:
            break
    assert status == ERROR and "consecutive" in ctrl.last_error()
    ctrl.fmi2FreeInstance(c)


@pytest.mark.parametrize("step", [0.0, -0.01, float("nan"), float("inf")])
def test_bad_step_sizes_are_refused(ctrl: Host, step):
    c = ctrl.ready()
    assert ctrl.fmi2DoStep(c, 0.0, step, 1) == ERROR
    assert ctrl.errors()
    ctrl.fmi2FreeInstance(c)


def test_step_not_at_current_time_is_refused_and_instance_survives(ctrl: Host):
    c = ctrl.ready()
    assert ctrl.fmi2DoStep(c, 0.5, 0.01, 1) == ERROR
    assert "0.5" in ctrl.last_error()
    assert ctrl.fmi2DoStep(c, 0.0, 0.01, 1) == OK
    ctrl.fmi2FreeInstance(c)


def test_calls_in_illegal_states_are_refused(ctrl: Host):
    c = ctrl.instantiate()
    assert c
    assert ctrl.fmi2DoStep(c, 0.0, 0.01, 1) == ERROR
    assert "fmi2DoStep" in ctrl.last_error()
    assert ctrl.fmi2ExitInitializationMode(c) == ERROR
    ctrl.fmi2FreeInstance(c)
    c = ctrl.ready()
    # a fixed parameter after initialisation, and an output
    assert ctrl.set_real(c, [ctrl.vr["window[1]"]], [0.2]) == ERROR
    assert ctrl.set_real(c, [ctrl.vr["u[1]"]], [1.0]) == ERROR
    assert ctrl.set_real(c, [ctrl.vr["r_max[1]"]], [1.0]) == ERROR
    ctrl.fmi2FreeInstance(c)


def test_window_is_settable_before_initialisation_and_validated(ctrl: Host):
    c = ctrl.instantiate()
    assert ctrl.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    r_before = ctrl.get_real(c, ctrl.vr["r_max[1]"])[1][0]
    assert ctrl.set_real(c, [ctrl.vr["window[1]"]], [0.001]) == ERROR
    assert "window[1]" in ctrl.last_error()
    assert ctrl.fmi2EnterInitializationMode(c) == OK
    assert ctrl.set_real(c, [ctrl.vr["window[1]"]], [0.05]) == OK
    assert ctrl.fmi2ExitInitializationMode(c) == OK
    assert ctrl.get_real(c, ctrl.vr["window[1]"])[1][0] == 0.05
    assert ctrl.get_real(c, ctrl.vr["r_max[1]"])[1][0] > r_before  # shorter window, more margin
    ctrl.fmi2FreeInstance(c)


def test_null_or_non_file_resource_location_fails_cleanly(ctrl: Host):
    assert not ctrl.instantiate(resources=None)
    assert "resource" in ctrl.last_error()
    ctrl.clear()
    assert not ctrl.instantiate(resources=b"http://example.invalid/x")
    assert ctrl.errors()


def test_guid_mismatch_is_refused(ctrl: Host):
    assert not ctrl.instantiate(guid=b"00000000-0000-8000-8000-000000000000")
    assert "GUID" in ctrl.last_error()


def test_invalid_configuration_in_resources_names_the_key(ctrl: Host, linear_dir, tmp_path):
    d = tmp_path / "bad"
    shutil.copytree(linear_dir, d)
    cfg = (d / "resources" / "config.toml").read_text().replace("window = 0.08", "window = -3")
    (d / "resources" / "config.toml").write_text(cfg)
    h = Host(ctrl.lib, ctrl.guid, (d / "resources").as_uri())
    assert not h.instantiate()
    msg = h.last_error()
    assert "channel[2].estimator.window" in msg and "\n" not in msg, msg


def test_singular_alpha_is_refused_at_initialisation_and_at_the_step(ctrl: Host):
    c = ctrl.instantiate()
    assert ctrl.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert ctrl.fmi2EnterInitializationMode(c) == OK
    assert ctrl.set_real(c, [ctrl.vr["alpha[1,1]"]], [0.0]) == OK
    assert ctrl.fmi2ExitInitializationMode(c) == ERROR
    assert "singular" in ctrl.last_error()
    ctrl.fmi2FreeInstance(c)
    c = ctrl.ready()
    assert ctrl.set_real(c, [ctrl.vr["alpha[2,2]"]], [0.0]) == OK  # tunable: checked when applied
    st, _ = ctrl.get_real(c, ctrl.vr["u[1]"])
    assert st == OK
    assert ctrl.fmi2DoStep(c, 0.0, 0.01, 1) == ERROR
    assert "alpha" in ctrl.last_error() and "singular" in ctrl.last_error()
    ctrl.fmi2FreeInstance(c)
