"""A fuzzer over FMI 2.0 call sequences, for the project's FMUs (or any FMI 2.0 co-simulation FMU).

Each *sequence* is a random run of calls, legal and illegal, on a few instances of several FMUs
loaded into one process: instantiate (with good and bad arguments), set-up, initialization, get
and set with random value references and values (extremes included: NaN, inf, DBL_MIN, 1e300),
doStep with random times and step sizes (up to 1e300), FMU states got, set, freed, serialized and
deserialized, with the bytes mutated (bit flips, truncation, and crafted edits written back with a
valid checksum), components passed to another FMU's functions, NULL components, status queries.

Isolation: sequences run in batches, each batch in a forked child process that loads the FMU
binaries afresh; the parent waits with a timeout. A child killed by a signal is a *crash*, one
that does not finish in time a *hang*; the child reports, before each sequence, which one it
starts, so the finding names the sequence's seed (replay it with `--replay SEED`).

Findings besides crashes and hangs, checked on every call:
- `nonfinite_ok`: fmi2GetReal returned fmi2OK with a NaN or infinite value;
- `slow`: a call took longer than 2 s (CPU time of the calling thread, so that the load of the
  machine does not count);
- `panic`: a call answered fmi2Fatal for an internal error (a panic caught at the boundary);
- `bad_status`: a status outside fmi2OK..fmi2Fatal;
- `stderr`: the FMUs wrote to the process's stderr (it belongs to the importer).

Short run (in the test suite, tests/python/test_fmi_fuzz.py): about 60 s over the four FMUs.
Longer run (a documented command):

    FJR_FMU_DIR=target/fmu .venv/bin/python tests/python/fmi_fuzz.py --seconds 600

It prints the figures (sequences, calls, crashes, hangs, non-finite-with-OK, ...) as JSON.
Standard library only, besides fmu_harness (the project's ctypes binding).
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import random
import signal
import struct
import sys
import tempfile
import time
from ctypes import byref, c_double, c_int, c_size_t, c_void_p
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fmu_harness as fh  # noqa: E402

SLOW_CALL_S = 2.0
MAX_INSTANCES = 4

SPECIAL = [
    0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, -1e-300, 2.2250738585072014e-308, 5e-324, 1e-9, 1e-3,
    1e3, 1e6, 1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308,
    math.nan, math.inf, -math.inf,
]
STEP_SIZES = [1e-3, 1e-3, 1e-3, 5e-4, 1e-2, 0.1, 1e-9, 1e-300, 0.0, -1e-3, 1.0, 10.0, 1e6, 1e300,
              math.nan, math.inf, -math.inf]


def fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def payload_offset(data: bytes) -> int | None:
    """Where the payload of a serialized state of this exporter starts (None: not one)."""
    try:
        at = 12
        for _ in range(2):
            (n,) = struct.unpack_from("<I", data, at)
            at += 4 + n
        at += 4 + 8
        return at if at <= len(data) - 8 else None
    except struct.error:
        return None


def with_checksum(body: bytes) -> bytes:
    return body + struct.pack("<Q", fnv1a64(body))


def mutate_state(rng: random.Random, data: bytes) -> tuple[str, bytes]:
    """A mutated copy of serialized state bytes, and the kind of mutation."""
    kind = rng.choice(["flip", "truncate", "extend", "crafted_float", "crafted_byte", "crafted_state", "none"])
    b = bytearray(data)
    if kind == "none" or not b:
        return "none", bytes(b)
    if kind == "flip":
        for _ in range(rng.randint(1, 4)):
            k = rng.randrange(len(b))
            b[k] ^= 1 << rng.randrange(8)
        return kind, bytes(b)
    if kind == "truncate":
        return kind, bytes(b[: rng.randrange(len(b))])
    if kind == "extend":
        return kind, bytes(b) + bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
    start = payload_offset(data)
    if start is None:
        return "flip", bytes(b[:-1])
    body = bytearray(data[:-8])
    if kind == "crafted_state":
        body[start] = rng.randrange(9)  # the instance state: 6 is Fatal, 7.. do not decode
    elif kind == "crafted_byte":
        k = rng.randrange(start, len(body))
        body[k] = rng.choice([0, 1, 0x7F, 0x80, 0xFF, rng.randrange(256)])
    else:
        if len(body) - start < 8:
            return "none", bytes(data)
        k = rng.randrange(start, len(body) - 7)
        body[k : k + 8] = struct.pack("<d", rng.choice(SPECIAL))
    return kind, with_checksum(bytes(body))


class Findings(Exception):
    pass


class Fuzzer:
    """Runs sequences in this process (a forked child) on loaded FMUs."""

    def __init__(self, dirs: list[Path], report):
        self.fmus = [fh.Fmu(d) for d in dirs]
        self.report = report  # callable(dict), writes a line to the parent
        self.calls = 0
        self.findings: list[dict] = []
        self.max_call_s = 0.0
        self.statuses = [0] * 6
        self.sequence_seed = None

    # -- checks --------------------------------------------------------------------------
    def finding(self, kind, detail):
        self.findings.append({"kind": kind, "seed": self.sequence_seed, "detail": detail})

    def timed(self, what, fn, *args, **kw):
        t0 = time.thread_time()
        r = fn(*args, **kw)
        dt = time.thread_time() - t0
        self.calls += 1
        self.max_call_s = max(self.max_call_s, dt)
        if dt > SLOW_CALL_S:
            self.finding("slow", f"{what} took {dt:.2f} s")
        return r

    def status(self, what, h, s):
        if not isinstance(s, int) or not 0 <= s <= 4:
            self.finding("bad_status", f"{what} returned {s}")
            return s
        self.statuses[s] += 1
        if s == fh.FATAL and h.messages and "panic" in (h.messages[-1]["message"] or ""):
            self.finding("panic", f"{what}: {h.messages[-1]['message']}")
        return s

    # -- one sequence --------------------------------------------------------------------
    def sequence(self, seed: int):
        self.sequence_seed = seed
        rng = random.Random(seed)
        pool = []  # dicts: fmu, c, t, states
        for fmu in self.fmus:
            fmu.messages.clear()
        for _ in range(rng.randint(5, 150)):
            op = rng.choices(OPS, weights=WEIGHTS)[0]
            op(self, rng, pool)
        for inst in pool:
            if rng.random() < 0.5:
                for s in list(inst["states"]):
                    self.status("fmi2FreeFMUstate", inst["fmu"], self.timed("fmi2FreeFMUstate", inst["fmu"].free_state, inst["c"], s)[0])
            self.timed("fmi2FreeInstance", inst["fmu"].fmi2FreeInstance, inst["c"])
        pool.clear()


def _pick(rng, pool):
    return rng.choice(pool) if pool else None


def _value(rng, v):
    r = rng.random()
    if r < 0.35 and v is not None:
        lo = v.min if v.min is not None else -10.0
        hi = v.max if v.max is not None else 10.0
        lo, hi = max(lo, -1e6), min(hi, 1e6)
        return rng.uniform(lo, hi) if lo <= hi else lo
    if r < 0.5 and v is not None and v.start is not None:
        return v.start
    if r < 0.6 and v is not None and (v.min is not None or v.max is not None):
        return rng.choice([x for x in (v.min, v.max) if x is not None])
    return rng.choice(SPECIAL)


def _vrs(rng, info, type_):
    valid = sorted(info.vrs(type_))
    n = rng.choice([0, 1, 1, 1, 2, 3, 5, 8])
    out = []
    for _ in range(n):
        if valid and rng.random() < 0.85:
            out.append(rng.choice(valid))
        else:
            out.append(rng.choice([len(valid), len(valid) + 1, 2**31, 2**32 - 1, rng.randrange(2**32)]))
    return out


def op_instantiate(fz, rng, pool):
    if len(pool) >= MAX_INSTANCES:
        return
    h = rng.choice(fz.fmus)
    kw = {}
    r = rng.random()
    if r < 0.05:
        kw["guid"] = "{00000000-0000-0000-0000-000000000000}"
    elif r < 0.08:
        kw["name"] = ""
    elif r < 0.10:
        kw["fmu_type"] = rng.choice([0, 2, -1])
    elif r < 0.12:
        kw["resource"] = rng.choice(["http://x/y", "file:///nonexistent/dir", "file:///bad%zz"])
    elif r < 0.14:
        kw["logging_on"] = True
    c = fz.timed("fmi2Instantiate", h.instantiate, *(), **kw)
    if c:
        pool.append({"fmu": h, "c": c, "t": h.info.start_time, "states": []})


def op_free(fz, rng, pool):
    inst = _pick(rng, pool)
    if inst:
        pool.remove(inst)
        fz.timed("fmi2FreeInstance", inst["fmu"].fmi2FreeInstance, inst["c"])


def op_setup(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    start = rng.choice([0.0, 0.0, 0.0, 1.0, -1.0] + SPECIAL)
    stop = rng.choice([None, None, 15.0, 1.0, start] + SPECIAL)
    tol = rng.choice([None, None, 1e-6] + SPECIAL)
    s = fz.timed("fmi2SetupExperiment", h.setup, inst["c"], start, stop, tol)
    if fz.status("fmi2SetupExperiment", h, s) == fh.OK:
        inst["t"] = start


def _simple(name):
    def op(fz, rng, pool):
        inst = _pick(rng, pool)
        if inst:
            h = inst["fmu"]
            s = fz.status(name, h, fz.timed(name, h.f[name], inst["c"]))
            if name == "fmi2Reset" and s == fh.OK:
                inst["t"] = h.info.start_time
            if name == "fmi2ExitInitializationMode" and s == fh.OK:
                st = c_double()
                h.fmi2GetRealStatus(inst["c"], fh.LAST_SUCCESSFUL_TIME, byref(st))
    op.__name__ = name
    return op


def op_get(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    type_ = rng.choices(["Real", "Integer", "Boolean", "String"], weights=[8, 1, 1, 0.3])[0]
    vrs = _vrs(rng, h.info, type_)
    if type_ == "String":
        s, _ = fz.timed("fmi2GetString", h.get_string, inst["c"], vrs) if not vrs else (fz.timed("fmi2GetString", h.fmi2GetString, inst["c"], fh.uints(vrs), len(vrs), (ctypes.c_char_p * len(vrs))()), None)
        fz.status("fmi2GetString", h, s)
        return
    s, values = fz.timed(f"fmi2Get{type_}", h.get, inst["c"], type_, vrs)
    fz.status(f"fmi2Get{type_}", h, s)
    if type_ == "Real" and s == fh.OK:
        bad = [(vr, x) for vr, x in zip(vrs, values) if not math.isfinite(x)]
        if bad:
            fz.finding("nonfinite_ok", f"{h.info.model_identifier}: fmi2GetReal({bad[0][0]}) = {bad[0][1]} with fmi2OK")


def op_set(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    type_ = rng.choices(["Real", "Integer", "Boolean", "String"], weights=[8, 1, 1, 0.3])[0]
    vrs = _vrs(rng, h.info, type_)
    if type_ == "Real":
        by_vr = {v.vr: v for v in h.info.of("Real")}
        values = [_value(rng, by_vr.get(vr)) for vr in vrs]
    elif type_ == "Integer":
        by_vr = {v.vr: v for v in h.info.of("Integer")}
        values = [rng.choice([0, 1, 2, -1, 10, 2**31 - 1, -(2**31), (by_vr.get(vr).start if vr in by_vr else 0) or 0]) for vr in vrs]
    elif type_ == "Boolean":
        values = [rng.random() < 0.5 for _ in vrs]
    else:
        values = ["x" for _ in vrs]
    s = fz.timed(f"fmi2Set{type_}", h.set, inst["c"], type_, vrs, values)
    fz.status(f"fmi2Set{type_}", h, s)


def op_step(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    for _ in range(rng.choice([1, 1, 1, 5, 20])):
        step = rng.choice(STEP_SIZES) if rng.random() < 0.3 else h.info.step
        t = inst["t"] if rng.random() < 0.9 else rng.choice(SPECIAL)
        s = fz.status("fmi2DoStep", h, fz.timed("fmi2DoStep", h.fmi2DoStep, inst["c"], t, step, rng.randrange(2)))
        if s != fh.OK:
            break
        inst["t"] = t + step
        if rng.random() < 0.3:
            op_get(fz, rng, [inst])


def op_get_state(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    into = rng.choice(inst["states"]) if inst["states"] and rng.random() < 0.3 else None
    s, p = fz.timed("fmi2GetFMUstate", h.get_state, inst["c"], into)
    if fz.status("fmi2GetFMUstate", h, s) == fh.OK and p and p not in inst["states"]:
        inst["states"].append(p)


def op_set_state(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    others = [s for i in pool if i["fmu"] is h and i is not inst for s in i["states"]]
    r = rng.random()
    if inst["states"] and r < 0.8:
        p = rng.choice(inst["states"])
    elif others and r < 0.9:
        p = rng.choice(others)  # a state of another instance of the same FMU: refused
    else:
        return
    s = fz.status("fmi2SetFMUstate", h, fz.timed("fmi2SetFMUstate", h.fmi2SetFMUstate, inst["c"], p))
    if s == fh.OK:
        st = c_double()
        if h.fmi2GetRealStatus(inst["c"], fh.LAST_SUCCESSFUL_TIME, byref(st)) == fh.OK:
            inst["t"] = st.value


def op_free_state(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst or not inst["states"]:
        return
    h = inst["fmu"]
    p = rng.choice(inst["states"])
    s, after = fz.timed("fmi2FreeFMUstate", h.free_state, inst["c"], p)
    if fz.status("fmi2FreeFMUstate", h, s) == fh.OK:
        inst["states"].remove(p)


def op_serialize(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst or not inst["states"]:
        return
    h = inst["fmu"]
    p = rng.choice(inst["states"])
    size = c_size_t()
    s = fz.status("fmi2SerializedFMUstateSize", h, fz.timed("fmi2SerializedFMUstateSize", h.fmi2SerializedFMUstateSize, inst["c"], p, byref(size)))
    if s != fh.OK:
        return
    n = size.value if rng.random() < 0.9 else max(0, size.value - rng.randint(1, 8))
    buf = ctypes.create_string_buffer(max(n, 1))
    s = fz.status("fmi2SerializeFMUstate", h, fz.timed("fmi2SerializeFMUstate", h.fmi2SerializeFMUstate, inst["c"], p, buf, n))
    if s != fh.OK:
        return
    kind, data = mutate_state(rng, buf.raw[:n])
    target = inst if rng.random() < 0.7 else (_pick(rng, [i for i in pool if i["fmu"] is h]) or inst)
    s, q = fz.timed("fmi2DeSerializeFMUstate", target["fmu"].deserialize, target["c"], data)
    if fz.status("fmi2DeSerializeFMUstate", h, s) == fh.OK and q:
        if q not in target["states"]:
            target["states"].append(q)
        if rng.random() < 0.8:
            s = fz.status("fmi2SetFMUstate", h, fz.timed("fmi2SetFMUstate", h.fmi2SetFMUstate, target["c"], q))
            if s == fh.OK:
                st = c_double()
                if h.fmi2GetRealStatus(target["c"], fh.LAST_SUCCESSFUL_TIME, byref(st)) == fh.OK:
                    target["t"] = st.value
                op_get(fz, rng, [target])
                op_step(fz, rng, [target])


def op_foreign(fz, rng, pool):
    """A component of one FMU given to another FMU's functions, or a NULL component."""
    inst = _pick(rng, pool)
    others = [f for f in fz.fmus if inst and f.info.model_identifier != inst["fmu"].info.model_identifier]
    h = rng.choice(others) if others and rng.random() < 0.8 else rng.choice(fz.fmus)
    c = inst["c"] if inst and h is not inst["fmu"] else None
    which = rng.choice(["fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2Terminate", "fmi2Reset",
                        "fmi2GetFMUstate", "fmi2FreeInstance", "fmi2EnterInitializationMode"])
    if which == "fmi2DoStep":
        s = fz.timed(which, h.fmi2DoStep, c, 0.0, 1e-3, 1)
    elif which == "fmi2GetReal":
        s, _ = fz.timed(which, h.get_real, c, [0, 1])
    elif which == "fmi2SetReal":
        s = fz.timed(which, h.set_real, c, [0], [1.0])
    elif which == "fmi2GetFMUstate":
        p = c_void_p()
        s = fz.timed(which, h.fmi2GetFMUstate, c, byref(p))
        if p.value:
            fz.finding("foreign_accepted", f"{h.info.model_identifier}.fmi2GetFMUstate made a state for a foreign component")
    elif which == "fmi2FreeInstance":
        fz.timed(which, h.fmi2FreeInstance, c)
        return
    else:
        s = fz.timed(which, h.f[which], c)
    if fz.status(which, h, s) != fh.ERROR:
        fz.finding("foreign_accepted", f"{h.info.model_identifier}.{which} of a foreign/NULL component returned {s}")


def op_status(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    kind = rng.choice([0, 1, 2, 3, 4, -1, 99])
    which = rng.choice(["fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"])
    out = {"fmi2GetStatus": c_int(), "fmi2GetRealStatus": c_double(), "fmi2GetIntegerStatus": c_int(),
           "fmi2GetBooleanStatus": c_int(), "fmi2GetStringStatus": ctypes.c_char_p()}[which]
    s = fz.status(which, h, fz.timed(which, h.f[which], inst["c"], kind, byref(out)))
    if which == "fmi2GetRealStatus" and s == fh.OK and not math.isfinite(out.value):
        fz.finding("nonfinite_ok", f"fmi2GetRealStatus = {out.value} with fmi2OK")


def op_logging(fz, rng, pool):
    inst = _pick(rng, pool)
    if not inst:
        return
    h = inst["fmu"]
    names = rng.sample(["logEvents", "logAll", "logStatusError", "nonsense"], rng.randint(0, 2))
    arr = (ctypes.c_char_p * max(len(names), 1))(*[n.encode() for n in names])
    s = fz.timed("fmi2SetDebugLogging", h.fmi2SetDebugLogging, inst["c"], rng.randrange(2), len(names), arr)
    fz.status("fmi2SetDebugLogging", h, s)


def op_run(fz, rng, pool):
    """A legal run: set-up, initialization, a few steps with inputs (so that deep states occur)."""
    inst = _pick(rng, pool)
    if not inst:
        return
    h, c = inst["fmu"], inst["c"]
    for name in ("fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode"):
        s = fz.timed(name, h.setup, c) if name == "fmi2SetupExperiment" else fz.timed(name, h.f[name], c)
        if fz.status(name, h, s) != fh.OK:
            return
    inst["t"] = h.info.start_time
    for k in range(rng.randint(1, 30)):
        ins = h.info.real_inputs
        if ins:
            values = [fh.clip(v, (v.start or 0.0) + rng.uniform(-5, 5)) for v in ins]
            fz.status("fmi2SetReal", h, fz.timed("fmi2SetReal", h.set_real, c, [v.vr for v in ins], values))
        s = fz.status("fmi2DoStep", h, fz.timed("fmi2DoStep", h.fmi2DoStep, c, inst["t"], h.info.step, 1))
        if s != fh.OK:
            return
        inst["t"] += h.info.step
    op_get(fz, rng, [inst])


OPS_WEIGHTS = [
    (op_instantiate, 6), (op_free, 1.5), (op_setup, 3), (_simple("fmi2EnterInitializationMode"), 4),
    (_simple("fmi2ExitInitializationMode"), 4), (_simple("fmi2Terminate"), 1.5), (_simple("fmi2Reset"), 1.5),
    (op_get, 10), (op_set, 10), (op_step, 8), (op_get_state, 3), (op_set_state, 2), (op_free_state, 1.5),
    (op_serialize, 4), (op_foreign, 1.5), (op_status, 1.5), (op_logging, 0.5), (op_run, 4),
    (_simple("fmi2CancelStep"), 0.3),
]
OPS = [o for o, _ in OPS_WEIGHTS]
WEIGHTS = [w for _, w in OPS_WEIGHTS]


# ---------------------------------------------------------------------------------------------
# The parent: batches in forked children, with a timeout
# ---------------------------------------------------------------------------------------------


def _child(dirs, seeds, wfd, stderr_path):
    err = os.open(stderr_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.dup2(err, 2)
    out = os.fdopen(wfd, "w", buffering=1)

    def report(d):
        out.write(json.dumps(d) + "\n")

    try:
        fz = Fuzzer(dirs, report)
        for seed in seeds:
            report({"start": seed})
            calls0 = fz.calls
            try:
                fz.sequence(seed)
            except fh.HarnessError as e:  # pragma: no cover - a harness precondition
                fz.finding("harness", f"{e}")
            except Exception as e:  # noqa: BLE001 - a bug of the fuzzer itself
                import traceback

                fz.finding("fuzzer_errors", f"{type(e).__name__}: {e}\n{traceback.format_exc()}")
            report({"done": seed, "calls": fz.calls - calls0})
        report({"end": True, "findings": fz.findings, "max_call_s": fz.max_call_s, "statuses": fz.statuses})
    except Exception as e:  # noqa: BLE001 - a bug of the fuzzer itself, reported to the parent
        import traceback

        report({"fuzzer_error": f"{type(e).__name__}: {e}", "traceback": traceback.format_exc()})
    out.flush()
    os._exit(0)


def run_batch(dirs, seeds, timeout):
    """Runs `seeds` in one forked child. Returns (records, outcome, stderr text)."""
    r, w = os.pipe()
    fd, stderr_path = tempfile.mkstemp(prefix="fmi-fuzz-stderr-")
    os.close(fd)
    pid = os.fork()
    if pid == 0:  # child
        os.close(r)
        _child(dirs, seeds, w, stderr_path)
    os.close(w)
    os.set_blocking(r, False)
    buf = b""
    deadline = time.monotonic() + timeout
    outcome = None
    import select

    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            outcome = "hang"
            break
        ready, _, _ = select.select([r], [], [], min(left, 0.5))
        if ready:
            chunk = os.read(r, 65536)
            if chunk:
                buf += chunk
                continue
            _, st = os.waitpid(pid, 0)
            outcome = "crash" if os.WIFSIGNALED(st) or os.WEXITSTATUS(st) != 0 else "ok"
            if outcome == "crash":
                outcome = f"crash (signal {os.WTERMSIG(st)})" if os.WIFSIGNALED(st) else f"crash (exit {os.WEXITSTATUS(st)})"
            break
    os.close(r)
    records = [json.loads(line) for line in buf.decode(errors="replace").splitlines() if line.strip()]
    stderr_text = Path(stderr_path).read_text(errors="replace")
    os.unlink(stderr_path)
    return records, outcome, stderr_text


def fuzz(dirs, seconds, seed=0, batch=40, timeout=60.0, log=None):
    """Fuzzes for about `seconds`; returns the figures."""
    stats = {"sequences": 0, "calls": 0, "batches": 0, "crashes": 0, "hangs": 0, "nonfinite_ok": 0,
             "slow": 0, "panic": 0, "bad_status": 0, "foreign_accepted": 0, "stderr": 0, "harness": 0,
             "fuzzer_errors": 0, "max_call_s": 0.0, "statuses": [0] * 6, "findings": [], "seed": seed,
             "fmus": [d.name for d in dirs]}
    t_end = time.monotonic() + seconds
    next_seed = seed * 1_000_000_000
    while time.monotonic() < t_end:
        seeds = list(range(next_seed, next_seed + batch))
        next_seed += batch
        records, outcome, stderr_text = run_batch(dirs, seeds, timeout)
        stats["batches"] += 1
        started = [r["start"] for r in records if "start" in r]
        done = {r["done"] for r in records if "done" in r}
        stats["sequences"] += len(done)
        stats["calls"] += sum(r.get("calls", 0) for r in records)
        for r in records:
            if "end" in r:
                stats["max_call_s"] = max(stats["max_call_s"], r["max_call_s"])
                stats["statuses"] = [a + b for a, b in zip(stats["statuses"], r["statuses"])]
                for f in r["findings"]:
                    stats[f["kind"]] = stats.get(f["kind"], 0) + 1
                    stats["findings"].append(f)
            if "fuzzer_error" in r:
                stats["fuzzer_errors"] += 1
                stats["findings"].append({"kind": "fuzzer_error", "detail": r["fuzzer_error"], "traceback": r["traceback"]})
        if outcome != "ok":
            culprit = started[-1] if started and started[-1] not in done else None
            kind = "hangs" if outcome == "hang" else "crashes"
            stats[kind] += 1
            stats["sequences"] += 1 if culprit is not None else 0
            stats["findings"].append({"kind": outcome, "seed": culprit, "detail": stderr_text[-2000:]})
        elif stderr_text.strip():
            stats["stderr"] += 1
            stats["findings"].append({"kind": "stderr", "seed": started[-1] if started else None, "detail": stderr_text[-2000:]})
        if log:
            log(stats)
    stats["findings"] = stats["findings"][:50]
    return stats


def problems(stats) -> int:
    return sum(stats[k] for k in ("crashes", "hangs", "nonfinite_ok", "slow", "panic", "bad_status",
                                  "foreign_accepted", "stderr", "harness", "fuzzer_errors"))


def extracted_dirs(fmu_dir: Path, into: Path) -> list[Path]:
    # <Name>-fmi3.fmu are FMI 3.0 (tests/python/fmi3_fuzz.py fuzzes those).
    fmus = sorted(p for p in Path(fmu_dir).glob("*.fmu") if not p.stem.endswith("-fmi3"))
    if not fmus:
        raise SystemExit(f"no .fmu files in {fmu_dir} (build them: cargo run --release -p build-fmu -- --out target/fmu)")
    return [fh.extract(f, into / f.stem) for f in fmus]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fmu-dir", type=Path, default=fh.fmu_dir_from_env())
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=int(time.time()) % 100000)
    p.add_argument("--batch", type=int, default=40)
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per batch before it counts as a hang")
    p.add_argument("--replay", type=int, help="run one sequence (its seed) in this process, verbosely")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="fmi-fuzz-") as tmp:
        dirs = extracted_dirs(a.fmu_dir, Path(tmp))
        if a.replay is not None:
            fz = Fuzzer(dirs, print)
            fz.sequence(a.replay)
            print(json.dumps({"calls": fz.calls, "findings": fz.findings}, indent=1))
            return 1 if fz.findings else 0
        t0 = time.monotonic()
        stats = fuzz(dirs, a.seconds, seed=a.seed, batch=a.batch, timeout=a.timeout,
                     log=lambda s: print(f"{time.monotonic() - t0:7.1f} s  {s['sequences']} sequences, {s['calls']} calls, "
                                         f"{problems(s)} problems", file=sys.stderr))
        stats["seconds"] = round(time.monotonic() - t0, 1)
        print(json.dumps(stats, indent=1))
        return 1 if problems(stats) else 0


if __name__ == "__main__":
    sys.exit(main())
