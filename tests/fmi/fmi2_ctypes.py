"""A minimal ctypes FMI 2.0 host for negative tests: every function of the shared
library with its exact C signature, and a logger that records every message.

The logger is variadic in C (``fmi2CallbackLogger(env, name, status, category,
format, ...)``). The FMUs of this project always call it with the format ``"%s"``
and the message as the single variadic argument; on x86-64 System V a variadic
pointer argument is passed like the sixth fixed one, so the callback below is
declared with six parameters and reads the message directly. It records the
format too, so tests can check it is ``"%s"``.
"""

from __future__ import annotations

import ctypes as C
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
MODEL_EXCHANGE, CO_SIMULATION = 0, 1
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = range(4)

fmi2Component = C.c_void_p
fmi2Status = C.c_int
fmi2String = C.c_char_p
vr_p = C.POINTER(C.c_uint)

LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.c_char_p)
ALLOC = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
FREE = C.CFUNCTYPE(None, C.c_void_p)
STEP_FINISHED = C.CFUNCTYPE(None, C.c_void_p, C.c_int)


class CallbackFunctions(C.Structure):
    _fields_ = [
        ("logger", LOGGER),
        ("allocateMemory", ALLOC),
        ("freeMemory", FREE),
        ("stepFinished", STEP_FINISHED),
        ("componentEnvironment", C.c_void_p),
    ]


SIGNATURES = {
    "fmi2GetTypesPlatform": (C.c_char_p, []),
    "fmi2GetVersion": (C.c_char_p, []),
    "fmi2SetDebugLogging": (fmi2Status, [fmi2Component, C.c_int, C.c_size_t, C.POINTER(fmi2String)]),
    "fmi2Instantiate": (
        fmi2Component,
        [fmi2String, C.c_int, fmi2String, fmi2String, C.c_void_p, C.c_int, C.c_int],
    ),
    "fmi2FreeInstance": (None, [fmi2Component]),
    "fmi2SetupExperiment": (
        fmi2Status,
        [fmi2Component, C.c_int, C.c_double, C.c_double, C.c_int, C.c_double],
    ),
    "fmi2EnterInitializationMode": (fmi2Status, [fmi2Component]),
    "fmi2ExitInitializationMode": (fmi2Status, [fmi2Component]),
    "fmi2Terminate": (fmi2Status, [fmi2Component]),
    "fmi2Reset": (fmi2Status, [fmi2Component]),
    "fmi2GetReal": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_double)]),
    "fmi2GetInteger": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2GetBoolean": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2GetString": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(fmi2String)]),
    "fmi2SetReal": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_double)]),
    "fmi2SetInteger": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2SetBoolean": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_int)]),
    "fmi2SetString": (fmi2Status, [fmi2Component, vr_p, C.c_size_t, C.POINTER(fmi2String)]),
    "fmi2GetFMUstate": (fmi2Status, [fmi2Component, C.POINTER(C.c_void_p)]),
    "fmi2SetFMUstate": (fmi2Status, [fmi2Component, C.c_void_p]),
    "fmi2FreeFMUstate": (fmi2Status, [fmi2Component, C.POINTER(C.c_void_p)]),
    "fmi2SerializedFMUstateSize": (fmi2Status, [fmi2Component, C.c_void_p, C.POINTER(C.c_size_t)]),
    "fmi2SerializeFMUstate": (fmi2Status, [fmi2Component, C.c_void_p, C.c_void_p, C.c_size_t]),
    "fmi2DeSerializeFMUstate": (
        fmi2Status,
        [fmi2Component, C.c_void_p, C.c_size_t, C.POINTER(C.c_void_p)],
    ),
    "fmi2GetDirectionalDerivative": (
        fmi2Status,
        [fmi2Component, vr_p, C.c_size_t, vr_p, C.c_size_t, C.POINTER(C.c_double), C.POINTER(C.c_double)],
    ),
    "fmi2SetRealInputDerivatives": (
        fmi2Status,
        [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_int), C.POINTER(C.c_double)],
    ),
    "fmi2GetRealOutputDerivatives": (
        fmi2Status,
        [fmi2Component, vr_p, C.c_size_t, C.POINTER(C.c_int), C.POINTER(C.c_double)],
    ),
    "fmi2DoStep": (fmi2Status, [fmi2Component, C.c_double, C.c_double, C.c_int]),
    "fmi2CancelStep": (fmi2Status, [fmi2Component]),
    "fmi2GetStatus": (fmi2Status, [fmi2Component, C.c_int, C.POINTER(C.c_int)]),
    "fmi2GetRealStatus": (fmi2Status, [fmi2Component, C.c_int, C.POINTER(C.c_double)]),
    "fmi2GetIntegerStatus": (fmi2Status, [fmi2Component, C.c_int, C.POINTER(C.c_int)]),
    "fmi2GetBooleanStatus": (fmi2Status, [fmi2Component, C.c_int, C.POINTER(C.c_int)]),
    "fmi2GetStringStatus": (fmi2Status, [fmi2Component, C.c_int, C.POINTER(fmi2String)]),
}


@dataclass
class LogRecord:
    env: int | None
    instance: str
    status: int
    category: str
    fmt: str
    message: str


@dataclass
class Host:
    """One loaded FMU binary plus a recording logger."""

    lib: C.CDLL
    guid: str
    resources_uri: str
    records: list[LogRecord] = field(default_factory=list)
    env_token: int = 0xC0FFEE

    def __post_init__(self):
        for name, (res, args) in SIGNATURES.items():
            f = getattr(self.lib, name)
            f.restype = res
            f.argtypes = args

        def log(env, name, status, cat, fmt, arg):
            fmt_s = (fmt or b"").decode("utf-8", "replace")
            msg = (arg or b"").decode("utf-8", "replace") if fmt_s == "%s" else fmt_s
            self.records.append(
                LogRecord(env, (name or b"").decode(), status, (cat or b"").decode(), fmt_s, msg)
            )

        self._logger = LOGGER(log)
        # The FMUs declare canNotUseMemoryManagementFunctions="true": they never
        # call allocateMemory/freeMemory, so NULL is passed for both.
        self.callbacks = CallbackFunctions(
            self._logger, ALLOC(), FREE(), STEP_FINISHED(), C.c_void_p(self.env_token)
        )

    def __getattr__(self, name):
        if name.startswith("fmi2"):
            return getattr(self.lib, name)
        raise AttributeError(name)

    # ---- convenience -------------------------------------------------------

    def instantiate(
        self,
        name: bytes | None = b"inst",
        fmu_type: int = CO_SIMULATION,
        guid: bytes | None = None,
        resources: bytes | None = ...,
        callbacks=...,
        logging_on: bool = False,
    ):
        if guid is None:
            guid = self.guid.encode()
        if resources is ...:
            resources = self.resources_uri.encode()
        cb = C.byref(self.callbacks) if callbacks is ... else callbacks
        return self.lib.fmi2Instantiate(name, fmu_type, guid, resources, cb, 0, int(logging_on))

    def ready(self, start=0.0, stop=None, logging_on=False):
        """A fresh instance in StepComplete."""
        c = self.instantiate(logging_on=logging_on)
        assert c
        assert self.lib.fmi2SetupExperiment(c, 0, 0.0, start, stop is not None, stop or 0.0) == OK
        assert self.lib.fmi2EnterInitializationMode(c) == OK
        assert self.lib.fmi2ExitInitializationMode(c) == OK
        return c

    def get_real(self, c, *vrs):
        v = (C.c_double * len(vrs))()
        st = self.lib.fmi2GetReal(c, (C.c_uint * len(vrs))(*vrs), len(vrs), v)
        return st, list(v)

    def set_real(self, c, vrs, values):
        return self.lib.fmi2SetReal(
            c, (C.c_uint * len(vrs))(*vrs), len(vrs), (C.c_double * len(values))(*values)
        )

    def get_integer(self, c, *vrs):
        v = (C.c_int * len(vrs))()
        st = self.lib.fmi2GetInteger(c, (C.c_uint * len(vrs))(*vrs), len(vrs), v)
        return st, list(v)

    def set_integer(self, c, vrs, values):
        return self.lib.fmi2SetInteger(
            c, (C.c_uint * len(vrs))(*vrs), len(vrs), (C.c_int * len(values))(*values)
        )

    def errors(self):
        return [r for r in self.records if r.status in (ERROR, FATAL)]

    def last_error(self) -> str:
        errs = self.errors()
        return errs[-1].message if errs else ""

    def clear(self):
        self.records.clear()


def model_description(fmu: Path) -> ElementTree.Element:
    with zipfile.ZipFile(fmu) as z:
        return ElementTree.fromstring(z.read("modelDescription.xml"))


def value_references(fmu: Path) -> dict[str, tuple[str, int]]:
    """name -> (type, value reference)"""
    md = model_description(fmu)
    out = {}
    for sv in md.find("ModelVariables"):
        typ = next(iter(sv)).tag
        out[sv.get("name")] = (typ, int(sv.get("valueReference")))
    return out
