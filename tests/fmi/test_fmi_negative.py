"""Negative tests of the generic FMI 2.0 layer through raw ctypes calls on the
pass-through FMU. One bad input or illegal call sequence per test, each on a fresh
instance; every test checks the returned status, the log line, and that the host
(this process) and the instance survive."""

from __future__ import annotations

import ctypes as C
import math

import pytest

from fmi2_ctypes import (
    CO_SIMULATION,
    DISCARD,
    DO_STEP_STATUS,
    ERROR,
    FATAL,
    LAST_SUCCESSFUL_TIME,
    MODEL_EXCHANGE,
    OK,
    PENDING_STATUS,
    TERMINATED,
    WARNING,
    CallbackFunctions,
    SIGNATURES,
)

# value references (see fmu/passthrough/src/lib.rs)
Y, U, GAIN, BIAS, GAIN_AT_INIT = 0, 1, 2, 3, 4  # declared in this order: dense from 0
STEPS, DISCARD_AT_STEP, PANIC_AT_STEP = 7, 8, 9
ENABLED = 5
LABEL = 6


def still_usable(host, c, t=None):
    """The instance still answers legal calls after a refusal."""
    st, _ = host.get_real(c, Y, U)
    assert st == OK
    if t is not None:
        assert host.fmi2DoStep(c, t, 0.1, 1) == OK


def refused(host, fragment, call):
    msg = host.last_error()
    assert call in msg, host.records
    assert fragment in msg, msg
    return msg


# ---- fmi2Instantiate ------------------------------------------------------


def test_instantiate_null_callbacks(host):
    assert not host.instantiate(callbacks=None)


def test_instantiate_null_logger(host):
    cb = CallbackFunctions()
    assert not host.instantiate(callbacks=C.byref(cb))


def test_instantiate_model_exchange_refused(host):
    assert not host.instantiate(fmu_type=MODEL_EXCHANGE)
    refused(host, "fmuType", "fmi2Instantiate")


def test_instantiate_unknown_fmu_type_refused(host):
    assert not host.instantiate(fmu_type=7)
    refused(host, "fmuType", "fmi2Instantiate")


@pytest.mark.parametrize("guid", [b"", b"   "])
def test_instantiate_empty_guid_refused(host, guid):
    assert not host.instantiate(guid=guid)
    refused(host, "fmuGUID", "fmi2Instantiate")


def test_instantiate_null_guid_refused(host):
    c = host.lib.fmi2Instantiate(
        b"inst", CO_SIMULATION, None, host.resources_uri.encode(), C.byref(host.callbacks), 0, 0
    )
    assert not c
    refused(host, "fmuGUID", "fmi2Instantiate")


def test_instantiate_wrong_guid_refused(host):
    assert not host.instantiate(guid=b"{00000000-0000-0000-0000-000000000000}")
    refused(host, "GUID mismatch", "fmi2Instantiate")


@pytest.mark.parametrize("name", [None, b""])
def test_instantiate_missing_instance_name_refused(host, name):
    assert not host.instantiate(name=name)
    refused(host, "instanceName", "fmi2Instantiate")


def test_instantiate_null_resource_location_warns(host):
    c = host.instantiate(resources=None)
    assert c
    warnings = [r for r in host.records if r.status == WARNING]
    assert warnings and "fmuResourceLocation is NULL" in warnings[0].message
    host.fmi2FreeInstance(c)


def test_instantiate_non_file_uri_warns(host):
    c = host.instantiate(resources=b"http://example.org/resources/")
    assert c
    warnings = [r for r in host.records if r.status == WARNING]
    assert warnings and "not a file: URI" in warnings[0].message
    host.fmi2FreeInstance(c)


def test_instantiate_decodes_percent_encoded_file_uri(host, passthrough_dir):
    uri = (passthrough_dir / "resources").as_uri()
    assert "%20" in uri and "%C3%A9" in uri
    c = host.instantiate(resources=uri.encode(), logging_on=True)
    assert c
    assert not [r for r in host.records if r.status != OK]
    trace = [r.message for r in host.records if r.message.startswith("fmi2Instantiate")]
    assert f"resource directory {passthrough_dir / 'resources'}" in trace[0]
    host.fmi2FreeInstance(c)


def test_instantiate_accepts_file_colon_slash_form(host, passthrough_dir):
    uri = "file:" + str(passthrough_dir / "resources").replace(" ", "%20")
    c = host.instantiate(resources=uri.encode(), logging_on=True)
    assert c
    assert not [r for r in host.records if r.status != OK]
    host.fmi2FreeInstance(c)


def test_logger_gets_environment_instance_name_and_percent_s(host):
    c = host.instantiate(name=b"my instance", logging_on=True)
    host.fmi2DoStep(c, 0.0, 0.1, 1)  # illegal: logs an error
    assert host.records
    for r in host.records:
        assert r.env == host.env_token
        assert r.instance == "my instance"
        assert r.fmt == "%s"
    host.fmi2FreeInstance(c)


def test_types_platform_and_version(host):
    assert host.fmi2GetTypesPlatform() == b"default"
    assert host.fmi2GetVersion() == b"2.0"


# ---- NULL / foreign instance ---------------------------------------------


def _zero_args(argtypes):
    out = []
    for t in argtypes[1:]:
        if t is C.c_double:
            out.append(0.0)
        elif t in (C.c_int, C.c_size_t):
            out.append(0)
        else:
            out.append(None)
    return out


@pytest.mark.parametrize(
    "name",
    [n for n, (_, a) in SIGNATURES.items() if a and a[0] is C.c_void_p and n != "fmi2Instantiate"],
)
def test_null_instance_is_refused_by_every_function(host, name):
    _, argtypes = SIGNATURES[name]
    f = getattr(host.lib, name)
    res = f(None, *_zero_args(argtypes))
    if name != "fmi2FreeInstance":
        assert res == ERROR


def test_foreign_instance_pointer_is_refused(host):
    junk = C.create_string_buffer(256)
    assert host.fmi2DoStep(C.cast(junk, C.c_void_p), 0.0, 0.1, 1) == ERROR
    assert host.fmi2Terminate(C.cast(junk, C.c_void_p)) == ERROR


# ---- illegal call sequences ----------------------------------------------


def test_do_step_before_initialization(host):
    c = host.instantiate()
    assert host.fmi2DoStep(c, 0.0, 0.1, 1) == ERROR
    refused(host, "state Instantiated", "fmi2DoStep")
    # the refusal changed nothing: the normal sequence still works
    assert host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    assert host.fmi2EnterInitializationMode(c) == OK
    assert host.fmi2ExitInitializationMode(c) == OK
    still_usable(host, c, t=0.0)
    host.fmi2FreeInstance(c)


def test_do_step_in_initialization_mode(host):
    c = host.instantiate()
    host.fmi2EnterInitializationMode(c)
    assert host.fmi2DoStep(c, 0.0, 0.1, 1) == ERROR
    refused(host, "InitializationMode", "fmi2DoStep")
    host.fmi2FreeInstance(c)


def test_get_real_in_instantiated(host):
    c = host.instantiate()
    st, _ = host.get_real(c, U)
    assert st == ERROR
    refused(host, "illegal call sequence", "fmi2GetReal")
    host.fmi2FreeInstance(c)


def test_exit_initialization_without_enter(host):
    c = host.instantiate()
    assert host.fmi2ExitInitializationMode(c) == ERROR
    refused(host, "Instantiated", "fmi2ExitInitializationMode")
    host.fmi2FreeInstance(c)


def test_setup_experiment_after_enter_initialization(host):
    c = host.instantiate()
    host.fmi2EnterInitializationMode(c)
    assert host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == ERROR
    refused(host, "InitializationMode", "fmi2SetupExperiment")
    host.fmi2FreeInstance(c)


def test_enter_initialization_twice(host):
    c = host.instantiate()
    assert host.fmi2EnterInitializationMode(c) == OK
    assert host.fmi2EnterInitializationMode(c) == ERROR
    refused(host, "InitializationMode", "fmi2EnterInitializationMode")
    host.fmi2FreeInstance(c)


def test_terminate_in_instantiated(host):
    c = host.instantiate()
    assert host.fmi2Terminate(c) == ERROR
    refused(host, "Instantiated", "fmi2Terminate")
    host.fmi2FreeInstance(c)


def test_do_step_after_terminate(host):
    c = host.ready()
    assert host.fmi2Terminate(c) == OK
    assert host.fmi2DoStep(c, 0.0, 0.1, 1) == ERROR
    refused(host, "state Terminated", "fmi2DoStep")
    st, _ = host.get_real(c, U)
    assert st == OK  # getters stay allowed in Terminated
    assert host.fmi2Terminate(c) == ERROR
    host.fmi2FreeInstance(c)


def test_set_real_after_terminate(host):
    c = host.ready()
    host.fmi2Terminate(c)
    assert host.set_real(c, [Y], [1.0]) == ERROR
    refused(host, "Terminated", "fmi2SetReal")
    host.fmi2FreeInstance(c)


def test_cancel_step_without_async_step(host):
    c = host.ready()
    assert host.fmi2CancelStep(c) == ERROR
    refused(host, "StepComplete", "fmi2CancelStep")
    still_usable(host, c, t=0.0)
    host.fmi2FreeInstance(c)


def test_enter_initialization_without_setup_experiment_warns_and_works(host):
    c = host.instantiate()
    assert host.fmi2EnterInitializationMode(c) == OK
    assert any("fmi2SetupExperiment was not called" in r.message for r in host.records)
    assert host.fmi2ExitInitializationMode(c) == OK
    assert host.fmi2DoStep(c, 0.0, 0.1, 1) == OK
    host.fmi2FreeInstance(c)


def test_inputs_may_be_set_before_setup_experiment(host):
    # The FMU Compliance Checker does this.
    c = host.instantiate()
    assert host.set_real(c, [Y], [2.0]) == OK
    assert host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    host.fmi2EnterInitializationMode(c)
    host.fmi2ExitInitializationMode(c)
    assert host.get_real(c, U) == (OK, [2.0])
    host.fmi2FreeInstance(c)


# ---- bad arguments: getters / setters -------------------------------------


def test_get_real_null_value_reference_array(host):
    c = host.ready()
    v = (C.c_double * 1)()
    assert host.fmi2GetReal(c, None, 1, v) == ERROR
    refused(host, "vr is NULL with nvr = 1", "fmi2GetReal")
    still_usable(host, c)
    host.fmi2FreeInstance(c)


def test_get_real_null_value_array(host):
    c = host.ready()
    assert host.fmi2GetReal(c, (C.c_uint * 1)(U), 1, None) == ERROR
    refused(host, "value is NULL", "fmi2GetReal")
    host.fmi2FreeInstance(c)


def test_get_real_zero_length_with_null_pointers_is_ok(host):
    c = host.ready()
    assert host.fmi2GetReal(c, None, 0, None) == OK
    assert host.fmi2SetReal(c, None, 0, None) == OK
    host.fmi2FreeInstance(c)


def test_set_real_null_values(host):
    c = host.ready()
    assert host.fmi2SetReal(c, (C.c_uint * 1)(Y), 1, None) == ERROR
    refused(host, "value is NULL", "fmi2SetReal")
    host.fmi2FreeInstance(c)


def test_get_real_unknown_value_reference(host):
    c = host.ready()
    st, _ = host.get_real(c, 99)
    assert st == ERROR
    refused(host, "unknown Real value reference 99", "fmi2GetReal")
    host.fmi2FreeInstance(c)


def test_get_integer_with_real_only_value_reference(host):
    c = host.ready()
    st, _ = host.get_integer(c, 4)  # vr 4 is Real (gain_at_init), no Integer 4
    assert st == ERROR
    refused(host, "unknown Integer value reference 4", "fmi2GetInteger")
    host.fmi2FreeInstance(c)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_set_real_non_finite_refused_and_value_kept(host, bad):
    c = host.ready()
    assert host.set_real(c, [Y], [1.5]) == OK
    assert host.set_real(c, [Y], [bad]) == ERROR
    refused(host, "is not finite", "fmi2SetReal")
    assert host.get_real(c, Y) == (OK, [1.5])
    host.fmi2FreeInstance(c)


def test_set_real_refusal_is_atomic(host):
    c = host.ready()
    assert host.set_real(c, [Y, GAIN], [1.0, 1.0]) == OK
    # first value fine, second an output: nothing may change
    assert host.set_real(c, [Y, U], [5.0, 3.0]) == ERROR
    assert host.get_real(c, Y) == (OK, [1.0])
    host.fmi2FreeInstance(c)


def test_set_output_refused(host):
    c = host.ready()
    assert host.set_real(c, [U], [1.0]) == ERROR
    refused(host, "'u'", "fmi2SetReal")
    refused(host, "causality output", "fmi2SetReal")
    host.fmi2FreeInstance(c)


def test_set_output_refused_before_initialization(host):
    c = host.instantiate()
    assert host.set_real(c, [U], [1.0]) == ERROR
    refused(host, "cannot be set in this state", "fmi2SetReal")
    host.fmi2FreeInstance(c)


def test_set_calculated_parameter_refused(host):
    c = host.instantiate()
    assert host.set_real(c, [GAIN_AT_INIT], [2.0]) == ERROR
    refused(host, "calculatedParameter", "fmi2SetReal")
    host.fmi2FreeInstance(c)


def test_set_fixed_parameter_after_initialization_refused(host):
    c = host.instantiate()
    assert host.set_real(c, [BIAS], [0.5]) == OK  # Instantiated: allowed
    host.fmi2EnterInitializationMode(c)
    assert host.set_real(c, [BIAS], [0.25]) == OK  # InitializationMode: allowed
    host.fmi2ExitInitializationMode(c)
    assert host.set_real(c, [BIAS], [1.0]) == ERROR
    refused(host, "variability fixed", "fmi2SetReal")
    refused(host, "StepComplete", "fmi2SetReal")
    assert host.get_real(c, BIAS) == (OK, [0.25])
    host.fmi2FreeInstance(c)


def test_set_tunable_parameter_and_input_after_initialization_ok(host):
    c = host.ready()
    assert host.set_real(c, [GAIN, Y], [3.0, 2.0]) == OK
    assert host.get_real(c, U) == (OK, [6.0])
    host.fmi2FreeInstance(c)


def test_set_integer_output_refused(host):
    c = host.ready()
    assert host.set_integer(c, [STEPS], [3]) == ERROR
    refused(host, "'steps'", "fmi2SetInteger")
    host.fmi2FreeInstance(c)


def test_set_integer_parameter_below_min_refused(host):
    c = host.instantiate()
    assert host.set_integer(c, [DISCARD_AT_STEP], [-1]) == ERROR
    refused(host, "outside", "fmi2SetInteger")
    host.fmi2FreeInstance(c)


def test_boolean_and_string_roundtrip(host):
    c = host.instantiate()
    label = (C.c_char_p * 1)(b"hello %s %n")
    assert host.fmi2SetString(c, (C.c_uint * 1)(LABEL), 1, label) == OK
    host.fmi2EnterInitializationMode(c)
    host.fmi2ExitInitializationMode(c)
    out = (C.c_char_p * 1)()
    assert host.fmi2GetString(c, (C.c_uint * 1)(LABEL), 1, out) == OK
    assert out[0] == b"hello %s %n"
    b = (C.c_int * 1)(0)
    assert host.fmi2SetBoolean(c, (C.c_uint * 1)(ENABLED), 1, b) == OK
    assert host.set_real(c, [Y], [4.0]) == OK
    assert host.get_real(c, U) == (OK, [0.0])
    got = (C.c_int * 1)(7)
    assert host.fmi2GetBoolean(c, (C.c_uint * 1)(ENABLED), 1, got) == OK
    assert got[0] == 0
    host.fmi2FreeInstance(c)


def test_set_string_null_value_refused(host):
    c = host.instantiate()
    vals = (C.c_char_p * 1)(None)
    assert host.fmi2SetString(c, (C.c_uint * 1)(LABEL), 1, vals) == ERROR
    refused(host, "NULL or not UTF-8", "fmi2SetString")
    host.fmi2FreeInstance(c)


def test_set_string_fixed_parameter_after_initialization_refused(host):
    c = host.ready()
    vals = (C.c_char_p * 1)(b"x")
    assert host.fmi2SetString(c, (C.c_uint * 1)(LABEL), 1, vals) == ERROR
    refused(host, "'label'", "fmi2SetString")
    host.fmi2FreeInstance(c)


# ---- fmi2SetDebugLogging -------------------------------------------------


def test_set_debug_logging_unknown_category(host):
    c = host.instantiate()
    cats = (C.c_char_p * 2)(b"logCalls", b"noSuchCategory")
    assert host.fmi2SetDebugLogging(c, 1, 2, cats) == ERROR
    refused(host, "noSuchCategory", "fmi2SetDebugLogging")
    # nothing changed: logCalls stays off
    host.clear()
    host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    assert not [r for r in host.records if r.category == "logCalls"]
    host.fmi2FreeInstance(c)


def test_set_debug_logging_null_categories(host):
    c = host.instantiate()
    assert host.fmi2SetDebugLogging(c, 1, 1, None) == ERROR
    refused(host, "categories is NULL", "fmi2SetDebugLogging")
    host.fmi2FreeInstance(c)


def test_set_debug_logging_enables_selected_category(host):
    c = host.instantiate()
    cats = (C.c_char_p * 1)(b"logCalls")
    assert host.fmi2SetDebugLogging(c, 1, 1, cats) == OK
    host.clear()
    host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    assert [r for r in host.records if r.category == "logCalls"]
    assert host.fmi2SetDebugLogging(c, 0, 0, None) == OK
    host.clear()
    host.fmi2EnterInitializationMode(c)
    assert not host.records
    host.fmi2FreeInstance(c)


# ---- fmi2SetupExperiment / fmi2DoStep arguments ---------------------------


@pytest.mark.parametrize(
    "args, fragment",
    [
        ((0, 0.0, math.nan, 0, 0.0), "startTime"),
        ((0, 0.0, 0.0, 1, -1.0), "stopTime"),
        ((0, 0.0, 0.0, 1, math.inf), "stopTime"),
        ((1, -1e-6, 0.0, 0, 0.0), "tolerance"),
    ],
)
def test_setup_experiment_bad_arguments(host, args, fragment):
    c = host.instantiate()
    assert host.fmi2SetupExperiment(c, *args) == ERROR
    refused(host, fragment, "fmi2SetupExperiment")
    assert host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
    host.fmi2FreeInstance(c)


@pytest.mark.parametrize("h", [0.0, -0.1, math.nan, math.inf])
def test_do_step_bad_step_size(host, h):
    c = host.ready()
    assert host.fmi2DoStep(c, 0.0, h, 1) == ERROR
    refused(host, "communicationStepSize", "fmi2DoStep")
    still_usable(host, c, t=0.0)
    host.fmi2FreeInstance(c)


@pytest.mark.parametrize("t", [0.5, -0.1, math.nan, 1e-6])
def test_do_step_wrong_communication_point(host, t):
    c = host.ready()
    assert host.fmi2DoStep(c, t, 0.1, 1) == ERROR
    refused(host, "does not match the instance's time", "fmi2DoStep")
    still_usable(host, c, t=0.0)
    host.fmi2FreeInstance(c)


def test_do_step_tolerates_rounding_of_communication_point(host):
    c = host.ready()
    t = 0.0
    for _ in range(10):
        assert host.fmi2DoStep(c, t, 0.1, 1) == OK
        t += 0.1
    # 0.1 * 10 accumulated is 0.9999999999999999; the host may pass 1.0
    assert host.fmi2DoStep(c, 1.0, 0.1, 1) == OK
    assert host.get_integer(c, STEPS) == (OK, [11])
    host.fmi2FreeInstance(c)


def test_do_step_past_stop_time(host):
    c = host.ready(stop=0.25)
    assert host.fmi2DoStep(c, 0.0, 0.2, 1) == OK
    assert host.fmi2DoStep(c, 0.2, 0.1, 1) == ERROR
    refused(host, "stopTime", "fmi2DoStep")
    assert host.fmi2DoStep(c, 0.2, 0.05, 1) == OK
    host.fmi2FreeInstance(c)


# ---- unsupported functions ---------------------------------------------------


def test_directional_derivative_unsupported(host):
    c = host.ready()
    vu, vk = (C.c_uint * 1)(U), (C.c_uint * 1)(Y)
    dk, du = (C.c_double * 1)(1.0), (C.c_double * 1)()
    assert host.fmi2GetDirectionalDerivative(c, vu, 1, vk, 1, dk, du) == ERROR
    refused(host, "providesDirectionalDerivative", "fmi2GetDirectionalDerivative")
    still_usable(host, c, t=0.0)
    host.fmi2FreeInstance(c)


def test_set_real_input_derivatives_unsupported(host):
    c = host.ready()
    assert (
        host.fmi2SetRealInputDerivatives(c, (C.c_uint * 1)(Y), 1, (C.c_int * 1)(1), (C.c_double * 1)(1.0))
        == ERROR
    )
    refused(host, "canInterpolateInputs", "fmi2SetRealInputDerivatives")
    host.fmi2FreeInstance(c)


def test_get_real_output_derivatives_unsupported(host):
    c = host.ready()
    out = (C.c_double * 1)()
    assert host.fmi2GetRealOutputDerivatives(c, (C.c_uint * 1)(U), 1, (C.c_int * 1)(1), out) == ERROR
    refused(host, "maxOutputDerivativeOrder", "fmi2GetRealOutputDerivatives")
    host.fmi2FreeInstance(c)


# ---- status functions ---------------------------------------------------------


def test_status_functions(host):
    c = host.ready()
    s = C.c_int(-1)
    assert host.fmi2GetStatus(c, DO_STEP_STATUS, C.byref(s)) == DISCARD
    r = C.c_double(-1.0)
    assert host.fmi2DoStep(c, 0.0, 0.5, 1) == OK
    assert host.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, C.byref(r)) == OK
    assert r.value == 0.5
    b = C.c_int(-1)
    assert host.fmi2GetBooleanStatus(c, TERMINATED, C.byref(b)) == OK
    assert b.value == 0
    i = C.c_int(-1)
    assert host.fmi2GetIntegerStatus(c, TERMINATED, C.byref(i)) == DISCARD
    p = C.c_char_p()
    assert host.fmi2GetStringStatus(c, PENDING_STATUS, C.byref(p)) == DISCARD
    assert host.fmi2GetBooleanStatus(c, TERMINATED, None) == ERROR
    assert host.fmi2GetRealStatus(c, 99, C.byref(r)) == DISCARD
    host.fmi2FreeInstance(c)


def test_status_in_instantiated_is_illegal(host):
    c = host.instantiate()
    b = C.c_int(-1)
    assert host.fmi2GetBooleanStatus(c, TERMINATED, C.byref(b)) == ERROR
    refused(host, "Instantiated", "fmi2GetBooleanStatus")
    host.fmi2FreeInstance(c)


def test_discard_then_terminated_status(host):
    c = host.instantiate()
    assert host.set_integer(c, [DISCARD_AT_STEP], [3]) == OK
    host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    host.fmi2EnterInitializationMode(c)
    host.fmi2ExitInitializationMode(c)
    assert host.fmi2DoStep(c, 0.0, 0.1, 1) == OK
    assert host.fmi2DoStep(c, 0.1, 0.1, 1) == OK
    assert host.fmi2DoStep(c, 0.2, 0.1, 1) == DISCARD
    assert any(r.status == DISCARD and "discard_at_step" in r.message for r in host.records)
    b = C.c_int(0)
    assert host.fmi2GetBooleanStatus(c, TERMINATED, C.byref(b)) == OK
    assert b.value == 1
    r = C.c_double()
    assert host.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, C.byref(r)) == OK
    assert r.value == pytest.approx(0.2)
    # StepFailed: no more steps, getters and terminate allowed
    assert host.fmi2DoStep(c, 0.2, 0.1, 1) == ERROR
    refused(host, "StepFailed", "fmi2DoStep")
    assert host.get_integer(c, STEPS) == (OK, [2])
    assert host.fmi2Terminate(c) == OK
    host.fmi2FreeInstance(c)


# ---- panics --------------------------------------------------------------------


def test_panic_in_model_becomes_fatal_and_host_survives(host):
    c = host.instantiate()
    assert host.set_integer(c, [PANIC_AT_STEP], [2]) == OK
    host.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    host.fmi2EnterInitializationMode(c)
    host.fmi2ExitInitializationMode(c)
    assert host.fmi2DoStep(c, 0.0, 0.1, 1) == OK
    assert host.fmi2DoStep(c, 0.1, 0.1, 1) == FATAL
    fatal = [r for r in host.records if r.status == FATAL]
    assert fatal and "panic" in fatal[0].message and "fmi2DoStep" in fatal[0].message
    # everything but fmi2FreeInstance is refused with fmi2Fatal from now on
    st, _ = host.get_real(c, U)
    assert st == FATAL
    assert host.fmi2Reset(c) == FATAL
    assert host.fmi2Terminate(c) == FATAL
    host.fmi2FreeInstance(c)
    # the library still works for new instances
    c2 = host.ready()
    still_usable(host, c2, t=0.0)
    host.fmi2FreeInstance(c2)


# ---- reset ----------------------------------------------------------------------


def test_reset_returns_to_instantiated_with_start_values(host):
    c = host.ready()
    host.set_real(c, [GAIN, Y], [4.0, 1.0])
    host.fmi2DoStep(c, 0.0, 0.1, 1)
    assert host.fmi2Reset(c) == OK
    assert host.fmi2DoStep(c, 0.1, 0.1, 1) == ERROR  # Instantiated again
    assert host.fmi2SetupExperiment(c, 0, 0.0, 10.0, 0, 0.0) == OK
    host.fmi2EnterInitializationMode(c)
    host.fmi2ExitInitializationMode(c)
    assert host.get_real(c, GAIN, U) == (OK, [1.0, 0.0])
    assert host.get_integer(c, STEPS) == (OK, [0])
    assert host.fmi2DoStep(c, 10.0, 0.1, 1) == OK
    host.fmi2FreeInstance(c)


# ---- FMU state ------------------------------------------------------------------


def _get_state(host, c):
    s = C.c_void_p()
    assert host.fmi2GetFMUstate(c, C.byref(s)) == OK
    assert s.value
    return s


def _serialize(host, c, s) -> bytes:
    n = C.c_size_t()
    assert host.fmi2SerializedFMUstateSize(c, s, C.byref(n)) == OK
    buf = (C.c_char * n.value)()
    assert host.fmi2SerializeFMUstate(c, s, buf, n.value) == OK
    return bytes(buf)


def _deserialize(host, c, data: bytes):
    s = C.c_void_p()
    st = host.fmi2DeSerializeFMUstate(c, data, len(data), C.byref(s))
    return st, s


def _run(host, c, t0, n, h=0.1):
    out = []
    t = t0
    for k in range(n):
        host.set_real(c, [Y], [math.sin(t) * 3.0 + k])
        assert host.fmi2DoStep(c, t, h, 0) == OK
        t += h
        out.append(host.get_real(c, U, Y, GAIN)[1] + host.get_integer(c, STEPS)[1])
    return out


def test_restored_state_continues_bit_identically(host):
    c = host.ready()
    host.set_real(c, [GAIN], [1.7])
    _run(host, c, 0.0, 5)
    s = _get_state(host, c)
    t = 0.5
    first = _run(host, c, t, 7)
    assert host.fmi2SetFMUstate(c, s) == OK
    second = _run(host, c, t, 7)
    assert first == second  # exact float equality
    # serialized → deserialized → another instance
    blob = _serialize(host, c, s)
    c2 = host.instantiate()
    st, s2 = _deserialize(host, c2, blob)
    assert st == OK
    assert host.fmi2SetFMUstate(c2, s2) == OK
    assert _run(host, c2, t, 7) == first
    for inst, state in ((c, s), (c2, s2)):
        assert host.fmi2FreeFMUstate(inst, C.byref(state)) == OK
        assert not state.value
    host.fmi2FreeInstance(c)
    host.fmi2FreeInstance(c2)


def test_get_fmu_state_reuses_existing_handle(host):
    c = host.ready()
    s = _get_state(host, c)
    before = s.value
    host.fmi2DoStep(c, 0.0, 0.1, 1)
    assert host.fmi2GetFMUstate(c, C.byref(s)) == OK
    assert s.value == before
    blob = _serialize(host, c, s)
    host.fmi2DoStep(c, 0.1, 0.1, 1)
    assert host.fmi2SetFMUstate(c, s) == OK
    assert host.get_integer(c, STEPS) == (OK, [1])
    assert _serialize(host, c, s) == blob
    host.fmi2FreeFMUstate(c, C.byref(s))
    host.fmi2FreeInstance(c)


def test_restore_brings_back_time_and_state_machine(host):
    c = host.ready()
    s = _get_state(host, c)  # StepComplete at t=0
    host.fmi2DoStep(c, 0.0, 0.1, 1)
    host.fmi2Terminate(c)
    assert host.fmi2SetFMUstate(c, s) == OK
    assert host.fmi2DoStep(c, 0.1, 0.1, 1) == ERROR  # time is 0 again
    assert host.fmi2DoStep(c, 0.0, 0.1, 1) == OK
    host.fmi2FreeFMUstate(c, C.byref(s))
    host.fmi2FreeInstance(c)


def test_set_fmu_state_null_refused(host):
    c = host.ready()
    assert host.fmi2SetFMUstate(c, None) == ERROR
    refused(host, "FMUstate is NULL", "fmi2SetFMUstate")
    host.fmi2FreeInstance(c)


def test_free_fmu_state_null_is_ignored(host):
    c = host.ready()
    s = C.c_void_p()
    assert host.fmi2FreeFMUstate(c, C.byref(s)) == OK
    assert host.fmi2FreeFMUstate(c, None) == OK
    host.fmi2FreeInstance(c)


def test_get_fmu_state_null_pointer_refused(host):
    c = host.ready()
    assert host.fmi2GetFMUstate(c, None) == ERROR
    host.fmi2FreeInstance(c)


_FNV_BASIS, _FNV_PRIME, _MASK = 0xCBF29CE484222325, 0x100000001B3, 0xFFFFFFFFFFFFFFFF


def _fnv1a64(data: bytes) -> int:
    """FNV-1a 64 over bytes: how the layer hashes the GUID into a state blob."""
    h = _FNV_BASIS
    for b in data:
        h = ((h ^ b) * _FNV_PRIME) & _MASK
    return h


def _checksum(data: bytes) -> int:
    """The blob checksum as fmustate.rs documents it (written independently here): FNV-1a steps
    on little-endian 64-bit words in four interleaved lanes, the tail zero-padded, then the
    lanes and the length folded in."""
    step = lambda h, w: ((h ^ w) * _FNV_PRIME) & _MASK  # noqa: E731
    padded = data + bytes(32 - len(data) % 32)
    lanes = [_FNV_BASIS] * 4
    for at in range(0, len(padded), 32):
        for i in range(4):
            lanes[i] = step(lanes[i], int.from_bytes(padded[at + 8 * i : at + 8 * i + 8], "little"))
    h = _FNV_BASIS
    for lane in lanes:
        h = step(h, lane)
    return step(h, len(data))


def _blob(host):
    c = host.ready()
    s = _get_state(host, c)
    blob = _serialize(host, c, s)
    host.fmi2FreeFMUstate(c, C.byref(s))
    return c, blob


def test_deserialize_garbage_refused(host):
    c, _ = _blob(host)
    st, s = _deserialize(host, c, b"this is not an FMU state, not at all" * 3)
    assert st == ERROR and not s.value
    refused(host, "bad magic", "fmi2DeSerializeFMUstate")
    still_usable(host, c, t=0.0)
    host.fmi2FreeInstance(c)


@pytest.mark.parametrize("keep", [0, 8, 40, -1])
def test_deserialize_truncated_refused(host, keep):
    c, blob = _blob(host)
    data = blob[:keep] if keep >= 0 else blob[:-1]
    st, s = _deserialize(host, c, data)
    assert st == ERROR and not s.value
    assert "fmi2DeSerializeFMUstate" in host.last_error()
    host.fmi2FreeInstance(c)


def test_deserialize_corrupted_refused(host):
    c, blob = _blob(host)
    bad = bytearray(blob)
    bad[30] ^= 0x40
    st, s = _deserialize(host, c, bytes(bad))
    assert st == ERROR
    refused(host, "checksum", "fmi2DeSerializeFMUstate")
    host.fmi2FreeInstance(c)


def test_deserialize_foreign_fmu_state_refused(host):
    c, blob = _blob(host)
    # Same layout, valid checksum, but another FMU's GUID hash.
    foreign = bytearray(blob)
    foreign[12:20] = _fnv1a64(b"some-other-guid").to_bytes(8, "little")
    foreign[-8:] = _checksum(bytes(foreign[:-8])).to_bytes(8, "little")
    st, s = _deserialize(host, c, bytes(foreign))
    assert st == ERROR
    refused(host, "another FMU", "fmi2DeSerializeFMUstate")
    host.fmi2FreeInstance(c)


def test_deserialize_unknown_format_version_refused(host):
    c, blob = _blob(host)
    v = bytearray(blob)
    v[8:12] = (99).to_bytes(4, "little")
    v[-8:] = _checksum(bytes(v[:-8])).to_bytes(8, "little")
    st, _ = _deserialize(host, c, bytes(v))
    assert st == ERROR
    refused(host, "version 99", "fmi2DeSerializeFMUstate")
    host.fmi2FreeInstance(c)


def test_serialize_into_too_small_buffer_refused(host):
    c = host.ready()
    s = _get_state(host, c)
    n = C.c_size_t()
    host.fmi2SerializedFMUstateSize(c, s, C.byref(n))
    buf = (C.c_char * (n.value - 1))()
    assert host.fmi2SerializeFMUstate(c, s, buf, n.value - 1) == ERROR
    refused(host, "smaller than the serialized size", "fmi2SerializeFMUstate")
    host.fmi2FreeFMUstate(c, C.byref(s))
    host.fmi2FreeInstance(c)


def test_foreign_fmu_state_handle_refused(host):
    c = host.ready()
    junk = C.create_string_buffer(64)
    assert host.fmi2SetFMUstate(c, C.cast(junk, C.c_void_p)) == ERROR
    refused(host, "not an FMU state of this FMU", "fmi2SetFMUstate")
    host.fmi2FreeInstance(c)


def test_status_codes_are_distinct():
    assert len({OK, WARNING, DISCARD, ERROR, FATAL}) == 5
