"""A generic ctypes harness for FMI 2.0 co-simulation FMUs, and the child side of the conformance
suite (tests/python/test_fmi_conformance.py).

Standard library only (ctypes, xml.etree, json, zipfile, ...): the suite runs every bad call in a
fresh `python -S` child process that imports this module, so that a crash (segfault, abort) of the
FMU shows as a failed case instead of taking pytest down. Everything the harness needs to know
about an FMU (GUID, value references, causality, variability, start values, default experiment,
log categories) is read from its modelDescription.xml, so the same cases run unchanged on every
FMU of the project.

Child protocol: `python -S -c BOOT` with a JSON request on stdin
`{"dir": <extracted FMU>, "case": <name in CASES>, "args": {...}}`; the child prints one line
`MARKER + json` on stdout with the case's result, which always includes `messages`: every message
the FMU logged, as {status, category, message, fmt, instance, env} dicts (`fmt` is the printf
format the FMU passed, `message` the `%s` argument).

The logger callback: fmi2CallbackLogger is variadic. On x86_64 SysV (and aarch64 Linux) the
variadic integer/pointer arguments are passed exactly like named ones (rdi, rsi, rdx, rcx, r8,
r9), so a non-variadic CFUNCTYPE with one extra `char*` parameter receives the single argument of
the FMU's "%s" format. The suite checks that every message came with format "%s".
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import struct
import sys
import time
import xml.etree.ElementTree as ET
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    byref,
    c_char_p,
    c_double,
    c_int,
    c_size_t,
    c_uint,
    c_void_p,
)
from pathlib import Path

MARKER = "@@FMU-HARNESS-RESULT@@"

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

# The component environment the harness hands to the FMU; the logger must receive it back.
ENV_SENTINEL = 0x5EED_F00D

# fmi2StatusKind
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED_KIND = range(4)

# Every function of the FMI 2.0 co-simulation interface (FMI 2.0.4 §2.1 and §4.2).
FMI2_CS_FUNCTIONS = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
]

# States of the co-simulation state machine (FMI 2.0.4 §4.2.4) the harness can drive an
# instance into. "Error" is reached by a failing call (an unknown value reference).
STATES = ["Instantiated", "InitializationMode", "StepComplete", "Terminated", "Error"]

# Where each function is allowed, transcribed from the standard's table of allowed calls
# (FMI 2.0.4 §4.2.4), restricted to the states above. Independent of fmi-export's fsm.rs.
# fmi2Terminate in "Error" is left out on purpose (the standard's table does not list it, the
# layer accepts it so that an importer's clean-up works); it is tested in neither direction.
_ALL = set(STATES)
ALLOWED = {
    "fmi2SetDebugLogging": _ALL,
    "fmi2SetupExperiment": {"Instantiated"},
    "fmi2EnterInitializationMode": {"Instantiated"},
    "fmi2ExitInitializationMode": {"InitializationMode"},
    "fmi2Terminate": {"StepComplete", "Error"},
    "fmi2Reset": _ALL,
    "fmi2GetReal": _ALL - {"Instantiated"},
    "fmi2GetInteger": _ALL - {"Instantiated"},
    "fmi2GetBoolean": _ALL - {"Instantiated"},
    "fmi2GetString": _ALL - {"Instantiated"},
    "fmi2SetReal": {"Instantiated", "InitializationMode", "StepComplete"},
    "fmi2SetInteger": {"Instantiated", "InitializationMode", "StepComplete"},
    "fmi2SetBoolean": {"Instantiated", "InitializationMode", "StepComplete"},
    "fmi2SetString": {"Instantiated", "InitializationMode", "StepComplete"},
    "fmi2GetFMUstate": _ALL,
    "fmi2SetFMUstate": _ALL,
    "fmi2FreeFMUstate": _ALL,
    "fmi2SerializedFMUstateSize": _ALL,
    "fmi2SerializeFMUstate": _ALL,
    "fmi2DeSerializeFMUstate": _ALL,
    "fmi2GetDirectionalDerivative": _ALL - {"Instantiated"},
    "fmi2SetRealInputDerivatives": {"Instantiated", "InitializationMode", "StepComplete"},
    "fmi2GetRealOutputDerivatives": {"StepComplete", "Terminated", "Error"},
    "fmi2DoStep": {"StepComplete"},
    "fmi2CancelStep": set(),  # only in stepInProgress, which a synchronous FMU never enters
    "fmi2GetStatus": {"StepComplete", "Terminated"},
    "fmi2GetRealStatus": {"StepComplete", "Terminated"},
    "fmi2GetIntegerStatus": {"StepComplete", "Terminated"},
    "fmi2GetBooleanStatus": {"StepComplete", "Terminated"},
    "fmi2GetStringStatus": {"StepComplete", "Terminated"},
}
# ... and the pairs the suite does not assert (see above).
NOT_ASSERTED = {("fmi2Terminate", "Error")}


# ---------------------------------------------------------------------------------------------
# The model description
# ---------------------------------------------------------------------------------------------

TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


class Variable:
    __slots__ = (
        "index", "name", "vr", "type", "causality", "variability", "initial", "start",
        "unit", "declared_type", "min", "max", "description", "derivative",
    )  # fmt: skip

    def __init__(self, **kw):
        for k in self.__slots__:
            setattr(self, k, kw.get(k))

    def __repr__(self):
        return f"<{self.type} {self.name} vr={self.vr} {self.causality}/{self.variability}>"

    @property
    def effective_initial(self):
        """`initial` with the defaults of FMI 2.0.4 §2.2.7 (None where none is allowed)."""
        if self.initial is not None:
            return self.initial
        c, v = self.causality, self.variability
        if c in ("input", "independent"):
            return None
        if c == "parameter":
            return "exact"
        if c == "calculatedParameter":
            return "calculated"
        if v == "constant":
            return "exact"
        return "calculated"


def _num(text, kind):
    if text is None:
        return None
    if kind == "Real":
        return float(text)
    if kind in ("Integer", "Enumeration"):
        return int(text)
    if kind == "Boolean":
        return text in ("true", "1")
    return text


class ModelInfo:
    """What the harness reads from modelDescription.xml."""

    def __init__(self, xml_text: str | bytes):
        root = ET.fromstring(xml_text)
        self.root = root
        self.guid = root.get("guid")
        self.model_name = root.get("modelName")
        self.fmi_version = root.get("fmiVersion")
        cs = root.find("CoSimulation")
        self.cs = dict(cs.attrib) if cs is not None else None
        self.model_identifier = cs.get("modelIdentifier") if cs is not None else None
        self.units = {u.get("name") for u in root.findall("UnitDefinitions/Unit")}
        self.type_units = {}
        for t in root.findall("TypeDefinitions/SimpleType"):
            r = t.find("Real")
            if r is not None:
                self.type_units[t.get("name")] = r.get("unit")
        self.log_categories = [c.get("name") for c in root.findall("LogCategories/Category")]
        de = root.find("DefaultExperiment")
        de = de.attrib if de is not None else {}
        self.start_time = float(de.get("startTime", "0"))
        self.stop_time = float(de["stopTime"]) if "stopTime" in de else None
        self.step_size = float(de["stepSize"]) if "stepSize" in de else None
        self.tolerance = float(de["tolerance"]) if "tolerance" in de else None
        self.has_default_experiment = bool(de)
        self.variables: list[Variable] = []
        for i, sv in enumerate(root.findall("ModelVariables/ScalarVariable"), start=1):
            kind = next(e for e in sv if e.tag in TYPES)
            self.variables.append(
                Variable(
                    index=i,
                    name=sv.get("name"),
                    vr=int(sv.get("valueReference")),
                    type=kind.tag,
                    causality=sv.get("causality", "local"),
                    variability=sv.get("variability", "continuous"),
                    initial=sv.get("initial"),
                    description=sv.get("description"),
                    start=_num(kind.get("start"), kind.tag),
                    unit=kind.get("unit"),
                    declared_type=kind.get("declaredType"),
                    min=_num(kind.get("min"), kind.tag),
                    max=_num(kind.get("max"), kind.tag),
                    derivative=int(kind.get("derivative")) if kind.get("derivative") else None,
                )
            )

        def unknowns(path):
            out = []
            for u in root.findall(path):
                deps = u.get("dependencies")
                out.append((int(u.get("index")), None if deps is None else [int(d) for d in deps.split()]))
            return out

        self.ms_outputs = unknowns("ModelStructure/Outputs/Unknown")
        self.ms_derivatives = unknowns("ModelStructure/Derivatives/Unknown")
        self.ms_initial_unknowns = unknowns("ModelStructure/InitialUnknowns/Unknown")

    # -- selections -------------------------------------------------------------------------
    def of(self, type_=None, causality=None, variability=None):
        return [
            v
            for v in self.variables
            if (type_ is None or v.type == type_)
            and (causality is None or v.causality == causality)
            and (variability is None or v.variability == variability)
        ]

    def by_name(self, name):
        return next(v for v in self.variables if v.name == name)

    def by_index(self, index):
        return self.variables[index - 1]

    def vrs(self, type_):
        return {v.vr for v in self.variables if v.type == type_}

    def unused_vr(self, type_):
        used = self.vrs(type_)
        return max(used) + 1 if used else 0

    @property
    def outputs(self):
        return [v for v in self.variables if v.causality == "output"]

    @property
    def real_outputs(self):
        return self.of("Real", "output")

    @property
    def real_inputs(self):
        return self.of("Real", "input")

    @property
    def real_parameters(self):
        return self.of("Real", "parameter")

    @property
    def fixed_real_parameters(self):
        return self.of("Real", "parameter", "fixed")

    @property
    def step(self):
        if self.step_size:
            return self.step_size
        if self.stop_time is not None and self.stop_time > self.start_time:
            return (self.stop_time - self.start_time) / 500
        return 1e-3


def read_model_info(fmu_or_dir) -> ModelInfo:
    p = Path(fmu_or_dir)
    if p.is_dir():
        return ModelInfo((p / "modelDescription.xml").read_bytes())
    import zipfile

    with zipfile.ZipFile(p) as z:
        return ModelInfo(z.read("modelDescription.xml"))


def extract(fmu: Path | str, dest: Path | str) -> Path:
    import zipfile

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


def binary_path(extract_dir: Path | str, info: ModelInfo | None = None) -> Path:
    extract_dir = Path(extract_dir)
    info = info or read_model_info(extract_dir)
    return extract_dir / "binaries" / "linux64" / f"{info.model_identifier}.so"


def fmu_dir_from_env() -> Path:
    default = Path(__file__).resolve().parents[2] / "target" / "fmu"
    return Path(os.environ.get("FJR_FMU_DIR", default))


def find_fmus() -> list[Path]:
    d = fmu_dir_from_env()
    # <Name>-fmi3.fmu are the FMI 3.0 packages of the same models (tests/python/test_fmi3.py).
    return sorted(p for p in d.glob("*.fmu") if not p.stem.endswith("-fmi3")) if d.is_dir() else []


# ---------------------------------------------------------------------------------------------
# ctypes binding
# ---------------------------------------------------------------------------------------------

# fmi2CallbackLogger(env, instanceName, status, category, message /* format */, ...): one extra
# char* receives the argument of the "%s" format (see the module docstring).
LOGGER = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p, c_char_p)


class CallbackFunctions(Structure):
    _fields_ = [
        ("logger", LOGGER),
        ("allocateMemory", c_void_p),
        ("freeMemory", c_void_p),
        ("stepFinished", c_void_p),
        ("componentEnvironment", c_void_p),
    ]


_libc = ctypes.CDLL(None)
CALLOC = ctypes.cast(_libc.calloc, c_void_p).value
FREE = ctypes.cast(_libc.free, c_void_p).value

C = c_void_p  # fmi2Component
P_UINT, P_INT, P_DBL, P_STR, P_VOIDP = POINTER(c_uint), POINTER(c_int), POINTER(c_double), POINTER(c_char_p), POINTER(c_void_p)

SIGNATURES = {
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (c_int, [C, c_int, c_size_t, P_STR]),
    "fmi2Instantiate": (c_void_p, [c_char_p, c_int, c_char_p, c_char_p, POINTER(CallbackFunctions), c_int, c_int]),
    "fmi2FreeInstance": (None, [C]),
    "fmi2SetupExperiment": (c_int, [C, c_int, c_double, c_double, c_int, c_double]),
    "fmi2EnterInitializationMode": (c_int, [C]),
    "fmi2ExitInitializationMode": (c_int, [C]),
    "fmi2Terminate": (c_int, [C]),
    "fmi2Reset": (c_int, [C]),
    "fmi2GetReal": (c_int, [C, P_UINT, c_size_t, P_DBL]),
    "fmi2GetInteger": (c_int, [C, P_UINT, c_size_t, P_INT]),
    "fmi2GetBoolean": (c_int, [C, P_UINT, c_size_t, P_INT]),
    "fmi2GetString": (c_int, [C, P_UINT, c_size_t, P_STR]),
    "fmi2SetReal": (c_int, [C, P_UINT, c_size_t, P_DBL]),
    "fmi2SetInteger": (c_int, [C, P_UINT, c_size_t, P_INT]),
    "fmi2SetBoolean": (c_int, [C, P_UINT, c_size_t, P_INT]),
    "fmi2SetString": (c_int, [C, P_UINT, c_size_t, P_STR]),
    "fmi2GetFMUstate": (c_int, [C, P_VOIDP]),
    "fmi2SetFMUstate": (c_int, [C, c_void_p]),
    "fmi2FreeFMUstate": (c_int, [C, P_VOIDP]),
    "fmi2SerializedFMUstateSize": (c_int, [C, c_void_p, POINTER(c_size_t)]),
    "fmi2SerializeFMUstate": (c_int, [C, c_void_p, c_void_p, c_size_t]),
    "fmi2DeSerializeFMUstate": (c_int, [C, c_void_p, c_size_t, P_VOIDP]),
    "fmi2GetDirectionalDerivative": (c_int, [C, P_UINT, c_size_t, P_UINT, c_size_t, P_DBL, P_DBL]),
    "fmi2SetRealInputDerivatives": (c_int, [C, P_UINT, c_size_t, P_INT, P_DBL]),
    "fmi2GetRealOutputDerivatives": (c_int, [C, P_UINT, c_size_t, P_INT, P_DBL]),
    "fmi2DoStep": (c_int, [C, c_double, c_double, c_int]),
    "fmi2CancelStep": (c_int, [C]),
    "fmi2GetStatus": (c_int, [C, c_int, P_INT]),
    "fmi2GetRealStatus": (c_int, [C, c_int, P_DBL]),
    "fmi2GetIntegerStatus": (c_int, [C, c_int, P_INT]),
    "fmi2GetBooleanStatus": (c_int, [C, c_int, P_INT]),
    "fmi2GetStringStatus": (c_int, [C, c_int, P_STR]),
}
assert set(SIGNATURES) == set(FMI2_CS_FUNCTIONS)


class HarnessError(Exception):
    """A precondition of a case failed (a call that should have succeeded did not)."""


def uints(values):
    values = list(values)
    return (c_uint * max(len(values), 1))(*values)


def doubles(values):
    values = list(values)
    return (c_double * max(len(values), 1))(*values)


def ints(values):
    values = list(values)
    return (c_int * max(len(values), 1))(*values)


def bits(x: float) -> int:
    return struct.unpack("<q", struct.pack("<d", x))[0]


class Fmu:
    """One loaded FMU binary with a logger that records every message."""

    def __init__(self, extract_dir, info: ModelInfo | None = None):
        self.dir = Path(extract_dir)
        self.info = info or read_model_info(self.dir)
        self.lib = ctypes.CDLL(str(binary_path(self.dir, self.info)))
        self.f = {}
        for name, (restype, argtypes) in SIGNATURES.items():
            fn = getattr(self.lib, name)
            fn.restype, fn.argtypes = restype, argtypes
            self.f[name] = fn
        self.messages: list[dict] = []
        self._logger = LOGGER(self._log)
        self.callbacks = self.make_callbacks()
        self.time = {}  # component -> the harness's idea of the FMU's time

    def _log(self, env, instance, status, category, fmt, arg):
        def s(b):
            return None if b is None else b.decode("utf-8", "replace")

        fmt_s = s(fmt)
        message = s(arg) if fmt_s == "%s" else fmt_s
        self.messages.append(
            {"env": env, "instance": s(instance), "status": status, "category": s(category), "fmt": fmt_s, "message": message}
        )

    def make_callbacks(self, logger=True):
        return CallbackFunctions(self._logger if logger else LOGGER(), CALLOC, FREE, None, ENV_SENTINEL)

    def __getattr__(self, name):
        f = self.__dict__.get("f")
        if f and name in f:
            return f[name]
        raise AttributeError(name)

    # -- lifecycle --------------------------------------------------------------------------
    def default_resource_uri(self):
        res = self.dir / "resources"
        return res.resolve().as_uri() if res.is_dir() else None

    def instantiate(self, name="inst", fmu_type=1, guid=None, resource=..., callbacks=..., logging_on=False):
        if guid is None:
            guid = self.info.guid
        if resource is ...:
            resource = self.default_resource_uri()
        if callbacks is ...:
            callbacks = self.callbacks
        enc = lambda x: x.encode() if isinstance(x, str) else x  # noqa: E731
        c = self.fmi2Instantiate(
            enc(name), fmu_type, enc(guid), enc(resource), None if callbacks is None else byref(callbacks), 0, int(logging_on)
        )
        return c

    def must(self, what, status, want=OK):
        if status != want:
            last = self.messages[-1]["message"] if self.messages else "no message"
            raise HarnessError(f"{what} returned {STATUS_NAMES.get(status, status)} (last message: {last})")
        return status

    def new(self, **kw):
        c = self.instantiate(**kw)
        if not c:
            raise HarnessError("fmi2Instantiate returned NULL: " + (self.messages[-1]["message"] if self.messages else "no message"))
        self.time[c] = self.info.start_time
        return c

    def setup(self, c, start=None, stop=None, tolerance=None):
        start = self.info.start_time if start is None else start
        self.time[c] = start
        return self.fmi2SetupExperiment(
            c, int(tolerance is not None), tolerance or 0.0, start, int(stop is not None), 0.0 if stop is None else stop
        )

    def drive(self, c, state, stop=None, start=None):
        """Brings a fresh instance `c` into `state` (one of STATES)."""
        if state == "Instantiated":
            return c
        self.must("fmi2SetupExperiment", self.setup(c, start=start, stop=stop))
        self.must("fmi2EnterInitializationMode", self.fmi2EnterInitializationMode(c))
        if state == "InitializationMode":
            return c
        self.must("fmi2ExitInitializationMode", self.fmi2ExitInitializationMode(c))
        if state == "StepComplete":
            return c
        if state == "Terminated":
            self.must("fmi2Terminate", self.fmi2Terminate(c))
            return c
        if state == "Error":
            n = self.info.unused_vr("Real")
            status, _ = self.get_real(c, [n])
            self.must("fmi2GetReal of an unknown value reference (to reach the Error state)", status, ERROR)
            return c
        raise ValueError(state)

    def ready(self, c, stop=None):
        return self.drive(c, "StepComplete", stop=stop)

    def step(self, c, h=None, t=None):
        h = self.info.step if h is None else h
        t = self.time[c] if t is None else t
        status = self.fmi2DoStep(c, t, h, 1)
        if status == OK:
            self.time[c] = t + h
        return status

    # -- typed access -----------------------------------------------------------------------
    def get_real(self, c, vrs):
        out = (c_double * max(len(vrs), 1))()
        status = self.fmi2GetReal(c, uints(vrs), len(vrs), out)
        return status, list(out[: len(vrs)])

    def set_real(self, c, vrs, values):
        return self.fmi2SetReal(c, uints(vrs), len(vrs), doubles(values))

    def get_integer(self, c, vrs):
        out = (c_int * max(len(vrs), 1))()
        status = self.fmi2GetInteger(c, uints(vrs), len(vrs), out)
        return status, list(out[: len(vrs)])

    def set_integer(self, c, vrs, values):
        return self.fmi2SetInteger(c, uints(vrs), len(vrs), ints(values))

    def get_boolean(self, c, vrs):
        out = (c_int * max(len(vrs), 1))()
        status = self.fmi2GetBoolean(c, uints(vrs), len(vrs), out)
        return status, list(out[: len(vrs)])

    def set_boolean(self, c, vrs, values):
        return self.fmi2SetBoolean(c, uints(vrs), len(vrs), ints(int(bool(v)) for v in values))

    def get_string(self, c, vrs):
        out = (c_char_p * max(len(vrs), 1))()
        status = self.fmi2GetString(c, uints(vrs), len(vrs), out)
        return status, [None if s is None else s.decode() for s in out[: len(vrs)]]

    def set_string(self, c, vrs, values):
        arr = (c_char_p * max(len(vrs), 1))(*[v.encode() for v in values])
        return self.fmi2SetString(c, uints(vrs), len(vrs), arr)

    def get(self, c, type_, vrs):
        return getattr(self, "get_" + type_.lower())(c, vrs)

    def set(self, c, type_, vrs, values):
        return getattr(self, "set_" + type_.lower())(c, vrs, values)

    def outputs(self, c):
        """Every output as (name, value bits or int), for bit-exact comparisons."""
        out = {}
        for type_ in ("Real", "Integer", "Boolean"):
            vars_ = [v for v in self.info.outputs if v.type == type_]
            if not vars_:
                continue
            status, values = self.get(c, type_, [v.vr for v in vars_])
            self.must(f"fmi2Get{type_} of the outputs", status)
            for v, x in zip(vars_, values):
                out[v.name] = bits(x) if type_ == "Real" else int(x)
        return out

    def set_inputs(self, c, k):
        """Sets every Real input to a deterministic value of step k (start + small variation)."""
        ins = self.info.real_inputs
        if not ins:
            return
        values = [clip(v, (v.start or 0.0) + 0.01 * math.sin(0.7 * k + j)) for j, v in enumerate(ins)]
        self.must("fmi2SetReal of the inputs", self.set_real(c, [v.vr for v in ins], values))

    # -- FMU state --------------------------------------------------------------------------
    def get_state(self, c, into=None):
        s = c_void_p(into)
        status = self.fmi2GetFMUstate(c, byref(s))
        return status, s.value

    def free_state(self, c, s):
        p = c_void_p(s)
        return self.fmi2FreeFMUstate(c, byref(p)), p.value

    def serialize(self, c, s):
        size = c_size_t(0)
        self.must("fmi2SerializedFMUstateSize", self.fmi2SerializedFMUstateSize(c, s, byref(size)))
        buf = ctypes.create_string_buffer(size.value)
        self.must("fmi2SerializeFMUstate", self.fmi2SerializeFMUstate(c, s, buf, size.value))
        return buf.raw

    def deserialize(self, c, data: bytes):
        buf = ctypes.create_string_buffer(data, len(data)) if data else ctypes.create_string_buffer(1)
        s = c_void_p()
        status = self.fmi2DeSerializeFMUstate(c, buf, len(data), byref(s))
        return status, s.value


def clip(v: Variable, x):
    if v.min is not None and x < v.min:
        x = v.min
    if v.max is not None and x > v.max:
        x = v.max
    return x


def perturbed(v: Variable):
    """A valid value of parameter v that differs from its start value."""
    s = v.start if v.start is not None else 0.0
    for candidate in (s + 0.1 * (abs(s) or 1.0), s - 0.1 * (abs(s) or 1.0), s * 0.5, s * 2.0):
        x = clip(v, candidate)
        if x != s and math.isfinite(x):
            return x
    return None


# ---------------------------------------------------------------------------------------------
# Cases (child side). Each returns a dict; "status" is the status of the call under test,
# "messages" (added by child_main) are those logged from `h.mark` on.
# ---------------------------------------------------------------------------------------------

CASES = {}


def case(fn):
    CASES[fn.__name__] = fn
    return fn


def _mark(h):
    h.mark = len(h.messages)


@case
def instantiate(h: Fmu, name="inst", null_name=False, fmu_type=1, guid=None, null_guid=False, resource="default",
                null_callbacks=False, null_logger=False):
    if resource == "default":
        resource = ...
    if guid == "invalid-utf8":
        guid = b"\xff\xfe{guid}"
    if name == "invalid-utf8":
        name = b"\xff\xfeinst"
    if resource == "invalid-utf8":
        resource = (h.default_resource_uri() or "file:///nonexistent").encode() + b"\xff"
    kw = dict(name=None if null_name else name, fmu_type=fmu_type, resource=resource, guid=guid)
    if null_callbacks:
        kw["callbacks"] = None
    elif null_logger:
        kw["callbacks"] = h.make_callbacks(logger=False)
    _mark(h)
    if null_guid:
        c = h.fmi2Instantiate(kw["name"].encode() if kw["name"] else None, fmu_type, None,
                              (h.default_resource_uri() or "").encode(), byref(h.callbacks), 0, 0)
    else:
        c = h.instantiate(**kw)
    result = {"null": not c, "status": None}
    if c:
        h.fmi2FreeInstance(c)
    return result


@case
def broken_resources(h: Fmu, form="encoded"):
    """Points resourceLocation at a copy of resources/ (in a folder with a space and a percent
    sign in its name) whose robot.toml is garbage: the FMU must have resolved the URI to that
    folder and refuse to instantiate, naming the file."""
    import shutil
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix="fjr conf %"))
    try:
        res = tmp / "resources"
        shutil.copytree(h.dir / "resources", res)
        (res / "robot.toml").write_text("this is [[ not a robot\n")
        uri = resource_uri(res, form)
        _mark(h)
        c = h.instantiate(resource=uri)
        if c:
            h.fmi2FreeInstance(c)
        return {"null": not c, "status": None, "uri": uri}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def resource_uri(path: Path, form: str) -> str:
    path = path.resolve()
    encoded = path.as_uri()  # file:///... percent-encoded
    if form == "file3":
        return encoded
    if form == "file3_slash":
        return encoded + "/"
    if form == "file1":
        return "file:" + encoded[len("file://"):]
    if form == "localhost":
        return "file://localhost" + encoded[len("file://"):]
    if form == "encoded":
        return encoded
    raise ValueError(form)


@case
def resource_variant(h: Fmu, form="file3"):
    """Instantiates with a resourceLocation form and runs a step."""
    import shutil
    import tempfile

    tmp = None
    try:
        if form in ("null", "empty"):
            uri = None if form == "null" else ""
        elif form in ("encoded", "encoded_all"):
            tmp = Path(tempfile.mkdtemp(prefix="fjr conf %"))
            shutil.copytree(h.dir / "resources", tmp / "resources")
            uri = (tmp / "resources").resolve().as_uri()
            if form == "encoded_all":  # every character percent-encoded, hex in lower case
                path = str((tmp / "resources").resolve())  # the raw path, not the encoded URI
                uri = "file://" + "".join(ch if ch == "/" else "%{:02x}".format(b) for ch in path for b in ch.encode())
        else:
            uri = resource_uri(h.dir / "resources", form)
        _mark(h)
        c = h.instantiate(resource=uri)
        result = {"null": not c, "uri": uri, "status": None}
        if c:
            h.ready(c)
            result["status"] = h.step(c)
            result["outputs"] = h.outputs(c)
            h.fmi2FreeInstance(c)
        return result
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)


@case
def copies_name_and_callbacks(h: Fmu):
    """The FMU copies instanceName and the callback struct at instantiate: the caller's buffers
    are overwritten afterwards and an error is still logged, with the original name."""
    name = ctypes.create_string_buffer(b"original-name")
    cb = h.make_callbacks()
    c = h.fmi2Instantiate(name, 1, h.info.guid.encode(), (h.default_resource_uri() or "").encode(), byref(cb), 0, 0)
    if not c:
        raise HarnessError("fmi2Instantiate returned NULL")
    ctypes.memset(name, ord("X"), len(name) - 1)
    ctypes.memset(byref(cb), 0, ctypes.sizeof(cb))
    h.ready(c)
    _mark(h)
    status, _ = h.get_real(c, [h.info.unused_vr("Real")])
    names = {m["instance"] for m in h.messages[h.mark:]}
    h.fmi2FreeInstance(c)
    return {"status": status, "instance_names": sorted(n for n in names if n is not None)}


def _valid_real_vr(info):
    vs = info.real_outputs or info.of("Real")
    return vs[0].vr if vs else 0


def _settable_real(info):
    for group in (info.real_inputs, info.of("Real", "parameter", "tunable"), info.real_parameters):
        if group:
            return group[0]
    return None


def call_valid(h: Fmu, c, fn):
    """Calls fn on c with arguments that are valid in a state where fn is allowed."""
    info = h.info
    t = h.time.get(c, info.start_time)
    if fn == "fmi2SetDebugLogging":
        return h.fmi2SetDebugLogging(c, 0, 0, None)
    if fn == "fmi2SetupExperiment":
        return h.fmi2SetupExperiment(c, 0, 0.0, info.start_time, 0, 0.0)
    if fn in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2CancelStep"):
        return h.f[fn](c)
    if fn.startswith("fmi2Get") and fn[7:] in ("Real", "Integer", "Boolean", "String"):
        type_ = fn[7:]
        vs = info.of(type_)
        return h.get(c, type_, [vs[0].vr if vs else 0])[0]
    if fn.startswith("fmi2Set") and fn[7:] in ("Real", "Integer", "Boolean", "String"):
        type_ = fn[7:]
        if type_ == "Real":
            v = _settable_real(info)
            return h.set_real(c, [v.vr if v else 0], [v.start if v and v.start is not None else 0.0])
        vs = [v for v in info.of(type_) if v.causality in ("input", "parameter")]
        value = {"Integer": 0, "Boolean": False, "String": ""}[type_]
        if vs and vs[0].start is not None:
            value = vs[0].start
        return h.set(c, type_, [vs[0].vr if vs else 0], [value])
    if fn == "fmi2GetFMUstate":
        status, s = h.get_state(c)
        return status
    if fn in ("fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate"):
        raise ValueError(f"{fn} is allowed in every state")
    if fn == "fmi2DeSerializeFMUstate":
        raise ValueError(f"{fn} is allowed in every state")
    if fn == "fmi2GetDirectionalDerivative":
        known = (info.real_inputs or info.real_parameters or info.of("Real"))[0].vr
        dv = doubles([1.0])
        out = doubles([0.0])
        return h.fmi2GetDirectionalDerivative(c, uints([_valid_real_vr(info)]), 1, uints([known]), 1, dv, out)
    if fn == "fmi2SetRealInputDerivatives":
        vr = (info.real_inputs or info.of("Real"))[0].vr
        return h.fmi2SetRealInputDerivatives(c, uints([vr]), 1, ints([1]), doubles([0.0]))
    if fn == "fmi2GetRealOutputDerivatives":
        return h.fmi2GetRealOutputDerivatives(c, uints([_valid_real_vr(info)]), 1, ints([1]), doubles([0.0]))
    if fn == "fmi2DoStep":
        return h.fmi2DoStep(c, t, info.step, 1)
    if fn == "fmi2GetStatus":
        v = c_int()
        return h.fmi2GetStatus(c, DO_STEP_STATUS, byref(v))
    if fn == "fmi2GetRealStatus":
        v = c_double()
        return h.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, byref(v))
    if fn == "fmi2GetIntegerStatus":
        v = c_int()
        return h.fmi2GetIntegerStatus(c, DO_STEP_STATUS, byref(v))
    if fn == "fmi2GetBooleanStatus":
        v = c_int()
        return h.fmi2GetBooleanStatus(c, TERMINATED_KIND, byref(v))
    if fn == "fmi2GetStringStatus":
        v = c_char_p()
        return h.fmi2GetStringStatus(c, PENDING_STATUS, byref(v))
    raise ValueError(fn)


@case
def call_in_state(h: Fmu, fn, state, stop=None):
    """Drives a fresh instance into `state`, then calls fn with valid arguments."""
    c = h.new()
    h.drive(c, state, stop=stop)
    _mark(h)
    status = call_valid(h, c, fn)
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def twice(h: Fmu, fn):
    """exitInitializationMode twice, enterInitializationMode twice, terminate twice: the second
    call is the one under test."""
    c = h.new()
    pre = {"fmi2EnterInitializationMode": "Instantiated", "fmi2ExitInitializationMode": "InitializationMode",
           "fmi2Terminate": "StepComplete"}[fn]
    h.drive(c, pre)
    h.must(f"the first {fn}", call_valid(h, c, fn))
    _mark(h)
    status = call_valid(h, c, fn)
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def after_error_state(h: Fmu, fn):
    """After a failed call the instance is in the Error state: fn is refused there."""
    c = h.new()
    h.drive(c, "Error")
    _mark(h)
    status = call_valid(h, c, fn)
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def get_vr(h: Fmu, type_, vr, state="StepComplete"):
    c = h.new()
    h.drive(c, state)
    _mark(h)
    status, _ = h.get(c, type_, [vr])
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def set_vr(h: Fmu, type_, vr, value=None, state="StepComplete"):
    c = h.new()
    h.drive(c, state)
    if value is None:
        value = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[type_]
    elif isinstance(value, str) and type_ == "Real":
        value = float(value)  # "nan", "inf", "-inf"
    _mark(h)
    status = h.set(c, type_, [vr], [value])
    extra = {}
    if status != OK and type_ == "Real" and state in ("StepComplete", "InitializationMode"):
        # a refused set must not have changed the value
        s2, (after,) = h.get_real(c, [vr])
        extra["value_after"] = after if math.isfinite(after) else repr(after)
    h.fmi2FreeInstance(c)
    return {"status": status, **extra}


@case
def do_step(h: Fmu, dt_offset=0.0, h_step=None, comm="now", stop=None, steps_before=0):
    c = h.new()
    h.ready(c, stop=stop)
    for _ in range(steps_before):
        h.must("fmi2DoStep", h.step(c))
    t = h.time[c]
    if comm == "nan":
        t = float("nan")
    elif comm == "inf":
        t = float("inf")
    else:
        t = t + dt_offset
    step = h.info.step if h_step is None else float(h_step)
    _mark(h)
    status = h.fmi2DoStep(c, t, step, 1)
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def steps_accumulated(h: Fmu, n=10, h_step=None, relative_offset=0.0):
    """A master that computes communication points as start + k*h (or slightly off) while the FMU
    accumulates t += h: every step must be accepted."""
    c = h.new()
    h.ready(c)
    step = h.info.step if h_step is None else h_step
    t0 = h.info.start_time
    status = OK
    _mark(h)
    for k in range(n):
        t = (t0 + k * step) * (1.0 + relative_offset) if k else t0
        status = h.fmi2DoStep(c, t, step, 1)
        if status != OK:
            break
    h.fmi2FreeInstance(c)
    return {"status": status, "steps": k + 1}


@case
def step_to_stop(h: Fmu, n=3):
    """setupExperiment with stopTime = start + n*h; n steps end exactly at the stop time."""
    c = h.new()
    step = h.info.step
    stop = h.info.start_time + n * step
    h.ready(c, stop=stop)
    status = OK
    _mark(h)
    for _ in range(n):
        status = h.step(c, step)
        if status != OK:
            break
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def setup_experiment(h: Fmu, start=None, stop=None, tolerance=None):
    c = h.new()
    f = lambda x: None if x is None else float(x)  # noqa: E731
    _mark(h)
    status = h.setup(c, start=f(start), stop=f(stop), tolerance=f(tolerance))
    h.fmi2FreeInstance(c)
    return {"status": status}


NULL_ARG_CALLS = {
    # (function, which argument is NULL): calls on a StepComplete instance
    "getReal.vr": lambda h, c: h.fmi2GetReal(c, None, 1, doubles([0])),
    "getReal.value": lambda h, c: h.fmi2GetReal(c, uints([_valid_real_vr(h.info)]), 1, None),
    "getInteger.vr": lambda h, c: h.fmi2GetInteger(c, None, 1, ints([0])),
    "getInteger.value": lambda h, c: h.fmi2GetInteger(c, uints([0]), 1, None),
    "getBoolean.vr": lambda h, c: h.fmi2GetBoolean(c, None, 1, ints([0])),
    "getBoolean.value": lambda h, c: h.fmi2GetBoolean(c, uints([0]), 1, None),
    "getString.vr": lambda h, c: h.fmi2GetString(c, None, 1, (c_char_p * 1)()),
    "getString.value": lambda h, c: h.fmi2GetString(c, uints([0]), 1, None),
    "setReal.vr": lambda h, c: h.fmi2SetReal(c, None, 1, doubles([0])),
    "setReal.value": lambda h, c: h.fmi2SetReal(c, uints([(_settable_real(h.info) or h.info.of("Real")[0]).vr]), 1, None),
    "setInteger.vr": lambda h, c: h.fmi2SetInteger(c, None, 1, ints([0])),
    "setInteger.value": lambda h, c: h.fmi2SetInteger(c, uints([0]), 1, None),
    "setBoolean.vr": lambda h, c: h.fmi2SetBoolean(c, None, 1, ints([0])),
    "setBoolean.value": lambda h, c: h.fmi2SetBoolean(c, uints([0]), 1, None),
    "setString.vr": lambda h, c: h.fmi2SetString(c, None, 1, (c_char_p * 1)(b"")),
    "setString.value": lambda h, c: h.fmi2SetString(c, uints([0]), 1, None),
    "setDebugLogging.categories": lambda h, c: h.fmi2SetDebugLogging(c, 1, 1, None),
    "setDebugLogging.category[0]": lambda h, c: h.fmi2SetDebugLogging(c, 1, 1, (c_char_p * 1)(None)),
    "getFMUstate.FMUstate": lambda h, c: h.fmi2GetFMUstate(c, None),
    "setFMUstate.FMUstate": lambda h, c: h.fmi2SetFMUstate(c, None),
    "freeFMUstate.FMUstate": lambda h, c: h.fmi2FreeFMUstate(c, None),
    "serializedFMUstateSize.FMUstate": lambda h, c: h.fmi2SerializedFMUstateSize(c, None, byref(c_size_t())),
    "serializedFMUstateSize.size": lambda h, c: _with_state(h, c, lambda s: h.fmi2SerializedFMUstateSize(c, s, None)),
    "serializeFMUstate.FMUstate": lambda h, c: h.fmi2SerializeFMUstate(c, None, ctypes.create_string_buffer(4096), 4096),
    "serializeFMUstate.serializedState": lambda h, c: _with_state(h, c, lambda s: h.fmi2SerializeFMUstate(c, s, None, 4096)),
    "deSerializeFMUstate.serializedState": lambda h, c: h.fmi2DeSerializeFMUstate(c, None, 64, byref(c_void_p())),
    "deSerializeFMUstate.FMUstate": lambda h, c: _with_bytes(h, c, lambda b: h.fmi2DeSerializeFMUstate(c, b, len(b), None)),
    "getStatus.value": lambda h, c: h.fmi2GetStatus(c, DO_STEP_STATUS, None),
    "getRealStatus.value": lambda h, c: h.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, None),
    "getIntegerStatus.value": lambda h, c: h.fmi2GetIntegerStatus(c, DO_STEP_STATUS, None),
    "getBooleanStatus.value": lambda h, c: h.fmi2GetBooleanStatus(c, TERMINATED_KIND, None),
    "getStringStatus.value": lambda h, c: h.fmi2GetStringStatus(c, PENDING_STATUS, None),
}


def _with_state(h, c, fn):
    status, s = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    h.mark = len(h.messages)
    return fn(s)


def _with_bytes(h, c, fn):
    status, s = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    data = h.serialize(c, s)
    buf = ctypes.create_string_buffer(data, len(data))
    h.mark = len(h.messages)
    return fn(buf.raw)


@case
def null_argument(h: Fmu, which):
    c = h.new()
    h.ready(c)
    _mark(h)
    status = NULL_ARG_CALLS[which](h, c)
    h.fmi2FreeInstance(c)
    return {"status": status}


def _null_component_call(h, fn):
    """fn with a NULL component and otherwise valid-looking arguments."""
    buf = ctypes.create_string_buffer(64)
    args = {
        "fmi2SetDebugLogging": (None, 0, 0, None),
        "fmi2FreeInstance": (None,),
        "fmi2SetupExperiment": (None, 0, 0.0, 0.0, 0, 0.0),
        "fmi2GetReal": (None, uints([0]), 1, doubles([0])),
        "fmi2GetInteger": (None, uints([0]), 1, ints([0])),
        "fmi2GetBoolean": (None, uints([0]), 1, ints([0])),
        "fmi2GetString": (None, uints([0]), 1, (c_char_p * 1)()),
        "fmi2SetReal": (None, uints([0]), 1, doubles([0])),
        "fmi2SetInteger": (None, uints([0]), 1, ints([0])),
        "fmi2SetBoolean": (None, uints([0]), 1, ints([0])),
        "fmi2SetString": (None, uints([0]), 1, (c_char_p * 1)(b"")),
        "fmi2GetFMUstate": (None, byref(c_void_p())),
        "fmi2SetFMUstate": (None, None),
        "fmi2FreeFMUstate": (None, byref(c_void_p())),
        "fmi2SerializedFMUstateSize": (None, None, byref(c_size_t())),
        "fmi2SerializeFMUstate": (None, None, buf, 64),
        "fmi2DeSerializeFMUstate": (None, buf, 64, byref(c_void_p())),
        "fmi2GetDirectionalDerivative": (None, uints([0]), 1, uints([0]), 1, doubles([1]), doubles([0])),
        "fmi2SetRealInputDerivatives": (None, uints([0]), 1, ints([1]), doubles([0])),
        "fmi2GetRealOutputDerivatives": (None, uints([0]), 1, ints([1]), doubles([0])),
        "fmi2DoStep": (None, 0.0, 1e-3, 1),
        "fmi2GetStatus": (None, 0, byref(c_int())),
        "fmi2GetRealStatus": (None, 2, byref(c_double())),
        "fmi2GetIntegerStatus": (None, 0, byref(c_int())),
        "fmi2GetBooleanStatus": (None, 3, byref(c_int())),
        "fmi2GetStringStatus": (None, 1, byref(c_char_p())),
    }.get(fn, (None,))
    return h.f[fn](*args)


@case
def null_component(h: Fmu, fn):
    # a live instance in the same process, so that a crash or a message would show
    c = h.new()
    h.ready(c)
    _mark(h)
    status = _null_component_call(h, fn)
    alive = h.get_real(c, [_valid_real_vr(h.info)])[0]
    h.fmi2FreeInstance(c)
    return {"status": status, "other_instance_ok": alive == OK}


def _snapshot_bytes(h: Fmu, c=None, steps=2):
    own = c is None
    if own:
        c = h.new()
        h.ready(c)
        for k in range(steps):
            h.set_inputs(c, k)
            h.must("fmi2DoStep", h.step(c))
    status, s = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    data = h.serialize(c, s)
    h.must("fmi2FreeFMUstate", h.free_state(c, s)[0])
    if own:
        h.fmi2FreeInstance(c)
    return data


def _header(data: bytes):
    """Offsets of the header fields of fmi-export's snapshot layout (fmi-export/src/snapshot.rs):
    magic[8], format u32, model id (u32 len + bytes), GUID (u32 len + bytes), state version u32,
    payload (u64 len + bytes), FNV-1a u64."""
    at = 8
    fmt_at = at
    at += 4
    (n,) = struct.unpack_from("<I", data, at)
    model_at = (at + 4, n)
    at += 4 + n
    (n,) = struct.unpack_from("<I", data, at)
    guid_at = (at + 4, n)
    return {"format": fmt_at, "model": model_at, "guid": guid_at}


def mangle(data: bytes, how: str) -> bytes:
    b = bytearray(data)
    if how == "truncated_last_byte":
        return bytes(b[:-1])
    if how == "truncated_half":
        return bytes(b[: len(b) // 2])
    if how == "header_only":
        return bytes(b[:12])
    if how == "empty":
        return b""
    if how == "corrupted_middle":
        b[len(b) // 2] ^= 0xFF
        return bytes(b)
    if how == "bad_magic":
        b[0] ^= 0xFF
        return bytes(b)
    if how == "trailing_byte":
        return bytes(b) + b"\0"
    if how == "format_version":
        at = _header(data)["format"]
        struct.pack_into("<I", b, at, struct.unpack_from("<I", b, at)[0] + 1)
        return bytes(b)
    if how == "other_model_id":
        at, n = _header(data)["model"]
        b[at] = ord("Z") if b[at] != ord("Z") else ord("Y")  # same length, another identifier
        return bytes(b)
    if how == "other_guid":
        at, n = _header(data)["guid"]
        i = at + n // 2
        b[i] = ord("0") if b[i] != ord("0") else ord("1")
        return bytes(b)
    raise ValueError(how)


@case
def deserialize_bad(h: Fmu, how, other_dir=None):
    c = h.new()
    h.ready(c)
    if how == "other_fmu":
        other = Fmu(other_dir)
        data = _snapshot_bytes(other)
    else:
        data = mangle(_snapshot_bytes(h, c), how)
    _mark(h)
    status, s = h.deserialize(c, data)
    h.fmi2FreeInstance(c)
    return {"status": status, "state_is_null": s is None, "nbytes": len(data)}


@case
def serialize_small_buffer(h: Fmu):
    c = h.new()
    h.ready(c)
    status, s = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    size = c_size_t()
    h.must("fmi2SerializedFMUstateSize", h.fmi2SerializedFMUstateSize(c, s, byref(size)))
    buf = ctypes.create_string_buffer(size.value)
    _mark(h)
    status = h.fmi2SerializeFMUstate(c, s, buf, size.value - 1)
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def free_null_state(h: Fmu):
    """fmi2FreeFMUstate with *FMUstate == NULL is a no-op (FMI 2.0.4 §2.1.8)."""
    c = h.new()
    h.ready(c)
    _mark(h)
    status, after = h.free_state(c, None)
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def debug_logging(h: Fmu, categories, on=1):
    c = h.new()
    arr = (c_char_p * max(len(categories), 1))(*[x.encode() for x in categories])
    _mark(h)
    status = h.fmi2SetDebugLogging(c, on, len(categories), arr)
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def status_query(h: Fmu, fn, kind):
    c = h.new()
    h.ready(c)
    h.must("fmi2DoStep", h.step(c))
    t = h.time[c]
    h.must("fmi2SetDebugLogging", h.fmi2SetDebugLogging(c, 1, 0, None))
    box = {"fmi2GetStatus": c_int, "fmi2GetRealStatus": c_double, "fmi2GetIntegerStatus": c_int,
           "fmi2GetBooleanStatus": c_int, "fmi2GetStringStatus": c_char_p}[fn]()
    _mark(h)
    status = h.f[fn](c, kind, byref(box))
    value = box.value
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    h.fmi2FreeInstance(c)
    return {"status": status, "value": value, "time": t}


@case
def reset_after_error(h: Fmu):
    c = h.new()
    h.drive(c, "Error")
    _mark(h)
    status = h.fmi2Reset(c)
    result = {"status": status}
    if status == OK:
        h.ready(c)
        result["step_after_reset"] = h.step(c)
    h.fmi2FreeInstance(c)
    return result


@case
def recover_by_set_state(h: Fmu):
    """FMI 2.0.4 §2.1.3: after fmi2Error the simulation may be restarted from a state stored
    before, with fmi2SetFMUstate; then stepping works again and gives the same outputs."""
    c = h.new()
    h.ready(c)
    _run(h, c, 2)
    t = h.time[c]
    status, s = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    reference = _run(h, c, 3, 2)
    h.must("fmi2SetFMUstate", h.fmi2SetFMUstate(c, s))
    h.time[c] = t
    status, _ = h.get_real(c, [h.info.unused_vr("Real")])
    h.must("fmi2GetReal of an unknown value reference", status, ERROR)
    _mark(h)
    status = h.fmi2SetFMUstate(c, s)
    result = {"status": status}
    if status == OK:
        h.time[c] = t
        again = _run(h, c, 3, 2)
        result["same_outputs"] = again == reference
    h.free_state(c, s)
    h.fmi2FreeInstance(c)
    return result


@case
def deserialize_into_existing(h: Fmu):
    """fmi2DeSerializeFMUstate into a previous state of this instance (fmpy's `state` argument
    for re-use): the state is replaced, and setting it restores the serialized time."""
    c = h.new()
    h.ready(c)
    _run(h, c, 2)
    t1 = h.time[c]
    status, s1 = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    data = h.serialize(c, s1)
    reference = _run(h, c, 3, 2)
    status, s2 = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    buf = ctypes.create_string_buffer(data, len(data))
    p = c_void_p(s2)
    _mark(h)
    status = h.fmi2DeSerializeFMUstate(c, buf, len(data), byref(p))
    result = {"status": status}
    if status == OK:
        h.must("fmi2SetFMUstate", h.fmi2SetFMUstate(c, p.value))
        h.time[c] = t1
        result["same_outputs"] = _run(h, c, 3, 2) == reference
        h.free_state(c, p.value)
    h.free_state(c, s1)
    h.fmi2FreeInstance(c)
    return result


@case
def nonzero_start(h: Fmu, start=0.5):
    """setupExperiment(start = t0 != 0): the first step is from t0; a step from 0 is refused."""
    c = h.new()
    h.drive(c, "StepComplete", start=start)
    wrong = h.fmi2DoStep(c, 0.0, h.info.step, 1) if start != 0.0 else None
    c2 = h.new()
    h.drive(c2, "StepComplete", start=start)
    _mark(h)
    status = h.step(c2)
    t = c_double()
    st = h.fmi2GetRealStatus(c2, LAST_SUCCESSFUL_TIME, byref(t))
    h.fmi2FreeInstance(c)
    h.fmi2FreeInstance(c2)
    return {"status": status, "step_from_zero": wrong, "last_time": t.value if st == OK else None,
            "expected_time": start + h.info.step}


@case
def null_logger_error(h: Fmu):
    """Instantiate with logger == NULL, then fail a call: the FMU must not call the NULL logger."""
    c = h.new(callbacks=h.make_callbacks(logger=False))
    h.ready(c)
    _mark(h)
    status, _ = h.get_real(c, [h.info.unused_vr("Real")])
    h.fmi2FreeInstance(c)
    return {"status": status}


@case
def selftest_crash(h: Fmu):
    """Writes through a NULL pointer: the runners must report the crash (the suite's self-test)."""
    c_int.from_address(8).value = 1
    return {"status": None}


@case
def platform_and_version(h: Fmu):
    return {"status": None, "types_platform": h.fmi2GetTypesPlatform().decode(), "version": h.fmi2GetVersion().decode()}


# -- positive behaviour (not part of the bad-call battery) -------------------------------------


def _run(h, c, steps, inputs_from=0):
    rows = []
    for k in range(steps):
        h.set_inputs(c, inputs_from + k)
        h.must("fmi2DoStep", h.step(c))
        rows.append(h.outputs(c))
    return rows


@case
def state_roundtrip(h: Fmu, warmup=5, steps=20):
    """get state, step, set back, step again: bit-identical outputs; also through
    serialize/deserialize in the same process and after fmi2GetFMUstate into an existing state."""
    c = h.new()
    h.ready(c)
    _run(h, c, warmup)
    t_saved = h.time[c]
    status, s = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    first = _run(h, c, steps, warmup)
    h.must("fmi2SetFMUstate", h.fmi2SetFMUstate(c, s))
    h.time[c] = t_saved
    second = _run(h, c, steps, warmup)
    # deserialized copy, set into the same instance
    data = h.serialize(c, s)
    status, s2 = h.deserialize(c, data)
    h.must("fmi2DeSerializeFMUstate", status)
    h.must("fmi2SetFMUstate (deserialized)", h.fmi2SetFMUstate(c, s2))
    h.time[c] = t_saved
    third = _run(h, c, steps, warmup)
    # get into an existing state object (overwrites it), then set
    t_now = h.time[c]
    status, s_again = h.get_state(c, into=s)
    h.must("fmi2GetFMUstate into an existing state", status)
    fourth_a = _run(h, c, 3, warmup + steps)
    h.must("fmi2SetFMUstate (overwritten state)", h.fmi2SetFMUstate(c, s_again))
    h.time[c] = t_now
    fourth_b = _run(h, c, 3, warmup + steps)
    for st_ in (s_again, s2):
        h.must("fmi2FreeFMUstate", h.free_state(c, st_)[0])
    h.fmi2FreeInstance(c)
    return {"status": OK, "first": first, "second": second, "third": third,
            "fourth_a": fourth_a, "fourth_b": fourth_b, "same_pointer": s_again == s}


@case
def serialize_continue(h: Fmu, path, warmup=5, steps=20):
    """Process A: run, serialize to `path`, continue; returns the continued outputs."""
    c = h.new()
    h.ready(c)
    _run(h, c, warmup)
    status, s = h.get_state(c)
    h.must("fmi2GetFMUstate", status)
    size = c_size_t()
    h.must("fmi2SerializedFMUstateSize", h.fmi2SerializedFMUstateSize(c, s, byref(size)))
    data = h.serialize(c, s)
    Path(path).write_bytes(data)
    t = h.time[c]
    cont = _run(h, c, steps, warmup)
    h.must("fmi2FreeFMUstate", h.free_state(c, s)[0])
    h.fmi2FreeInstance(c)
    return {"status": OK, "time": t, "continued": cont, "size": size.value, "nbytes": len(data)}


@case
def deserialize_continue(h: Fmu, path, time, fresh="instantiated", warmup=5, steps=20):
    """Process B: a fresh instance (only instantiated, or initialized), deserialize, set, continue."""
    c = h.new()
    if fresh == "initialized":
        h.ready(c)
    status, s = h.deserialize(c, Path(path).read_bytes())
    h.must("fmi2DeSerializeFMUstate", status)
    h.must("fmi2SetFMUstate", h.fmi2SetFMUstate(c, s))
    h.time[c] = time
    cont = _run(h, c, steps, warmup)
    h.must("fmi2FreeFMUstate", h.free_state(c, s)[0])
    h.fmi2FreeInstance(c)
    return {"status": OK, "continued": cont}


@case
def solo_run(h: Fmu, parameter, value, steps=50):
    """One instance with `parameter` = value, alone in its process: the reference for
    `pair_run` (a reference computed in the same process would share any global state)."""
    v = h.info.by_name(parameter)
    c = h.new(name="solo")
    h.must("fmi2SetReal of the parameter", h.set_real(c, [v.vr], [value]))
    h.ready(c)
    rows = [h.outputs(c)] + _run(h, c, steps)
    h.fmi2FreeInstance(c)
    return {"status": OK, "rows": rows}


@case
def pair_run(h: Fmu, parameter, a, b, steps=50):
    """Two instances in one process with `parameter` = a and b, instantiated, set up and stepped
    interleaved; returns both output series, the times and the parameters as read back."""
    info = h.info
    v = info.by_name(parameter)
    ca, cb = h.new(name="A"), h.new(name="B")
    h.must("fmi2SetReal (A)", h.set_real(ca, [v.vr], [a]))
    h.must("fmi2SetReal (B)", h.set_real(cb, [v.vr], [b]))
    h.ready(ca)
    h.ready(cb)
    ia, ib = [h.outputs(ca)], [h.outputs(cb)]
    times = [h.time[ca]]
    for k in range(steps):
        for c, rows in ((ca, ia), (cb, ib)):
            h.set_inputs(c, k)
            h.must("fmi2DoStep", h.step(c))
            rows.append(h.outputs(c))
        times.append(h.time[ca])
    names = [p.name for p in info.real_parameters]
    pa = h.get_real(ca, [p.vr for p in info.real_parameters])[1]
    pb = h.get_real(cb, [p.vr for p in info.real_parameters])[1]
    h.fmi2FreeInstance(ca)
    h.fmi2FreeInstance(cb)
    return {"status": OK, "a": ia, "b": ib, "times": times, "params_a": dict(zip(names, pa)), "params_b": dict(zip(names, pb))}


def _rss_kb():
    """Resident memory in kB: VmRSS from /proc, else the peak from getrusage (which grows with a
    leak just the same), so that the leak check runs everywhere."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        pass
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak // 1024 if sys.platform == "darwin" else peak


@case
def churn(h: Fmu, n=200):
    """Instantiate/free n times (every other one through initialization, a step, a state and
    termination; every fourth leaves its state for fmi2FreeInstance to free)."""
    rss = []
    for i in range(n):
        c = h.new(name=f"churn-{i}")
        if i % 2:
            h.ready(c)
            h.must("fmi2DoStep", h.step(c))
            status, s = h.get_state(c)
            h.must("fmi2GetFMUstate", status)
            if i % 4 == 1:
                h.must("fmi2FreeFMUstate", h.free_state(c, s)[0])
            h.must("fmi2Terminate", h.fmi2Terminate(c))
        h.fmi2FreeInstance(c)
        if i in (19, n - 1):
            rss.append(_rss_kb())
    return {"status": OK, "count": n, "rss_kb": rss}


@case
def reset_restores(h: Fmu, parameter, steps=3):
    info = h.info
    v = info.by_name(parameter)
    value = perturbed(v)
    c = h.new()
    h.must("fmi2SetReal of the parameter", h.set_real(c, [v.vr], [value]))
    h.ready(c)
    before = h.get_real(c, [v.vr])[1][0]
    _run(h, c, steps)
    _mark(h)
    status = h.fmi2Reset(c)
    h.must("fmi2Reset", status)
    h.drive(c, "InitializationMode")
    after = h.get_real(c, [v.vr])[1][0]
    all_params_after = h.get_real(c, [p.vr for p in info.real_parameters])[1]
    h.must("fmi2ExitInitializationMode", h.fmi2ExitInitializationMode(c))
    h.time[c] = info.start_time
    out_reset = [h.outputs(c)] + _run(h, c, steps)
    h.fmi2FreeInstance(c)
    f = h.new()
    h.ready(f)
    out_fresh = [h.outputs(f)] + _run(h, f, steps)
    h.fmi2FreeInstance(f)
    return {
        "status": status, "parameter": v.name, "start": v.start, "set_to": value, "before_reset": before,
        "after_reset": after, "params_after": [bits(x) for x in all_params_after],
        "params_start": [bits(p.start) for p in info.real_parameters],
        "outputs_after_reset": out_reset, "outputs_fresh": out_fresh,
    }


# ---------------------------------------------------------------------------------------------
# Child entry point and the parent's runners
# ---------------------------------------------------------------------------------------------


def run_case(request) -> dict:
    """Runs one case in this process (a fresh child): loads the FMU, runs, collects messages."""
    h = None
    try:
        h = Fmu(request["dir"])
        h.mark = 0
        result = CASES[request["case"]](h, **request.get("args", {}))
    except HarnessError as e:
        result = {"status": None, "harness_error": str(e)}
    except Exception as e:  # noqa: BLE001 - reported to the parent as a failure
        import traceback

        result = {"status": None, "harness_error": f"{type(e).__name__}: {e}", "traceback": traceback.format_exc()}
    messages = h.messages if h is not None else []
    result["messages"] = messages[getattr(h, "mark", 0) if h is not None else 0:]
    result["all_messages"] = messages
    return result


def child_main():
    """`python -S -c ...`: one request on stdin, one MARKER line on stdout."""
    result = run_case(json.loads(sys.stdin.read()))
    sys.stdout.write("\n" + MARKER + json.dumps(result) + "\n")
    sys.stdout.flush()


def fork_server_main():
    """A server that forks one child process per request (JSON lines on stdin, answers as JSON
    lines on the original stdout). The server itself never loads an FMU: each child loads the
    binary after the fork, runs one case, writes its result to a pipe and exits, so every case
    still runs in its own process (a crash kills only that child), without paying for a Python
    start-up per case. Anything written to fd 1 by an FMU goes to stderr."""
    import select
    import signal

    proto = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        timeout = request.get("timeout", 60)
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child
            os.close(r)
            code = 0
            try:
                data = json.dumps(run_case(request)).encode()
                with os.fdopen(w, "wb") as out:
                    out.write(data)
            except BaseException:  # noqa: BLE001
                code = 70
            os._exit(code)
        os.close(w)
        chunks, deadline, timed_out = [], time.monotonic() + timeout, False
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                timed_out = True
                os.kill(pid, signal.SIGKILL)
                break
            ready, _, _ = select.select([r], [], [], remaining)
            if ready:
                chunk = os.read(r, 1 << 16)
                if not chunk:
                    break
                chunks.append(chunk)
        os.close(r)
        _, wstatus = os.waitpid(pid, 0)
        returncode = -os.WTERMSIG(wstatus) if os.WIFSIGNALED(wstatus) else os.WEXITSTATUS(wstatus)
        answer = {"id": request.get("id"), "returncode": None if timed_out else returncode}
        try:
            answer["result"] = json.loads(b"".join(chunks)) if chunks else None
        except ValueError:
            answer["result"] = None
        proto.write(json.dumps(answer) + "\n")
        proto.flush()


_BOOT = "import sys; sys.path.insert(0, {dir!r}); import fmu_harness; fmu_harness.{main}()"


def _boot(main):
    return _BOOT.format(dir=str(Path(__file__).resolve().parent), main=main)


def _child_env():
    return {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "LANG": "C.UTF-8"}


def _finish(result, returncode, stderr, elapsed):
    if result is None:
        return {"crashed": True, "returncode": returncode, "stderr": stderr, "messages": [], "elapsed": elapsed}
    result["crashed"] = returncode != 0
    result["returncode"] = returncode
    result["stderr"] = stderr
    result["elapsed"] = elapsed
    return result


def run_child(extract_dir, case_name, args=None, timeout=60, python=None):
    """Runs one case in a fresh `python -S` process. Returns the result dict; a crash or a
    missing result gives {"crashed": True, "returncode": ..., "stderr": ...}."""
    import subprocess

    request = json.dumps({"dir": str(extract_dir), "case": case_name, "args": args or {}})
    t0 = time.monotonic()
    try:
        p = subprocess.run(
            [python or sys.executable, "-S", "-c", _boot("child_main")],
            input=request, capture_output=True, text=True, timeout=timeout, env=_child_env(),
        )
    except subprocess.TimeoutExpired as e:
        return {"crashed": True, "returncode": None, "stderr": f"timeout after {timeout} s: {e}", "messages": []}
    elapsed = time.monotonic() - t0
    for line in p.stdout.splitlines():
        if line.startswith(MARKER):
            return _finish(json.loads(line[len(MARKER):]), p.returncode, p.stderr[-2000:], elapsed)
    return _finish(None, p.returncode, (p.stderr + p.stdout)[-2000:], elapsed)


class ForkServer:
    """One `python -S` fork server (see fork_server_main); not thread-safe, use one per thread."""

    def __init__(self, python=None):
        import subprocess

        self.python = python or sys.executable
        self.stderr = tempfile_for_stderr()
        self.proc = subprocess.Popen(
            [self.python, "-S", "-c", _boot("fork_server_main")],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.stderr, text=True, env=_child_env(), bufsize=1,
        )
        self.n = 0

    def _stderr_tail(self, since):
        self.stderr.flush()
        self.stderr.seek(since)
        text = self.stderr.read().decode("utf-8", "replace")
        self.stderr.seek(0, 2)
        return text[-2000:]

    def run(self, extract_dir, case_name, args=None, timeout=60):
        self.n += 1
        since = self.stderr.seek(0, 2)
        request = {"id": self.n, "dir": str(extract_dir), "case": case_name, "args": args or {}, "timeout": timeout}
        t0 = time.monotonic()
        try:
            self.proc.stdin.write(json.dumps(request) + "\n")
            self.proc.stdin.flush()
            line = self.proc.stdout.readline()
        except (BrokenPipeError, OSError):
            line = ""
        elapsed = time.monotonic() - t0
        if not line:
            return {"crashed": True, "returncode": None, "stderr": "fork server died: " + self._stderr_tail(since),
                    "messages": [], "elapsed": elapsed}
        answer = json.loads(line)
        return _finish(answer["result"], answer["returncode"], self._stderr_tail(since), elapsed)

    def close(self):
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=10)
        except Exception:  # noqa: BLE001
            self.proc.kill()
        self.stderr.close()


def tempfile_for_stderr():
    import tempfile

    return tempfile.TemporaryFile()


def run_many(jobs, workers=4, python=None, fork=True):
    """Runs [(extract_dir, case, args, timeout)] on `workers` fork servers (or fresh interpreters
    when fork=False); returns the results in order."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    local = threading.local()
    servers = []
    lock = threading.Lock()

    def one(job):
        extract_dir, case_name, args, timeout = job
        if not fork:
            return run_child(extract_dir, case_name, args, timeout, python)
        server = getattr(local, "server", None)
        if server is None or server.proc.poll() is not None:
            server = local.server = ForkServer(python)
            with lock:
                servers.append(server)
        return server.run(extract_dir, case_name, args, timeout)

    try:
        with ThreadPoolExecutor(workers) as pool:
            return list(pool.map(one, jobs))
    finally:
        for server in servers:
            server.close()


def describe_returncode(rc):
    if rc is None:
        return "timeout"
    if rc < 0:
        import signal

        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exit code {rc}"
