"""A fuzzer over FMI 3.0 call sequences for the project's <Name>-fmi3.fmu (the FMI 3.0 counterpart
of fmi_fuzz.py).

Each sequence is a random run of calls, legal and illegal, on a few instances of the FMUs loaded
into one process: fmi3InstantiateCoSimulation with good and bad tokens, resource paths and event
mode, fmi3EnterInitializationMode with random times (NaN, inf included), get and set of Float64,
Int32 and Boolean with random value references and nValues (right, short, long), extreme values,
fmi3DoStep with random times and step sizes and NULL out-arguments, FMU states got, set, freed,
serialized and deserialized with the bytes mutated, instances passed to another FMU's functions,
NULL instances, reset, terminate, free.

Sequences run in batches, each in a forked child with a timeout: a child killed by a signal is a
*crash*, one that does not finish in time a *hang*. Checked on every call: the status is one of
fmi3OK..fmi3Fatal (`bad_status`), fmi3Fatal never answers (a caught panic, `panic`), fmi3GetFloat64
never returns fmi3OK with a non-finite value (`nonfinite_ok`); at the end of a batch nothing was
written to stderr (`stderr`).

    FJR_FMU_DIR=target/fmu .venv/bin/python tests/python/fmi3_fuzz.py --seconds 300
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import random
import tempfile
import time
import zipfile
from ctypes import POINTER, byref, c_bool, c_char_p, c_double, c_int, c_int32, c_size_t, c_uint8, c_uint32, c_void_p
from pathlib import Path
from xml.etree import ElementTree

SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e-300, 5e-324, 1e-3, 1e3, 1e300, -1e300, 1.7976931348623157e308,
           math.nan, math.inf, -math.inf]
STEPS = [1e-3, 1e-3, 1e-3, 5e-4, 1e-2, 0.1, 1e-9, 0.0, -1e-3, 1.0, 1e6, math.nan, math.inf]
LOGGER = ctypes.CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)


class Fmu:
    def __init__(self, folder: Path):
        root = ElementTree.parse(folder / "modelDescription.xml").getroot()
        self.token = root.get("instantiationToken").encode()
        self.mid = root.find("CoSimulation").get("modelIdentifier")
        self.resources = (str(folder / "resources") + "/").encode()
        self.vars = []  # (vr, type, count)
        for v in root.find("ModelVariables"):
            dims = [int(d.get("start")) for d in v.findall("Dimension")]
            self.vars.append((int(v.get("valueReference")), v.tag, math.prod(dims) if dims else 1))
        self.lib = ctypes.CDLL(str(folder / "binaries" / "x86_64-linux" / f"{self.mid}.so"))
        L = self.lib
        L.fmi3InstantiateCoSimulation.restype = c_void_p
        L.fmi3InstantiateCoSimulation.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool, c_bool,
                                                  c_void_p, c_size_t, c_void_p, LOGGER, c_void_p]
        L.fmi3FreeInstance.argtypes = [c_void_p]
        L.fmi3FreeInstance.restype = None
        L.fmi3EnterInitializationMode.argtypes = [c_void_p, c_bool, c_double, c_double, c_bool, c_double]
        for f in ("ExitInitializationMode", "Terminate", "Reset", "EnterStepMode", "EnterEventMode"):
            getattr(L, f"fmi3{f}").argtypes = [c_void_p]
        for t, ct in (("Float64", c_double), ("Int32", c_int32), ("Boolean", c_uint8)):
            getattr(L, f"fmi3Get{t}").argtypes = [c_void_p, POINTER(c_uint32), c_size_t, POINTER(ct), c_size_t]
            getattr(L, f"fmi3Set{t}").argtypes = [c_void_p, POINTER(c_uint32), c_size_t, POINTER(ct), c_size_t]
        L.fmi3DoStep.argtypes = [c_void_p, c_double, c_double, c_bool, c_void_p, c_void_p, c_void_p, c_void_p]
        L.fmi3GetFMUState.argtypes = [c_void_p, POINTER(c_void_p)]
        L.fmi3SetFMUState.argtypes = [c_void_p, c_void_p]
        L.fmi3FreeFMUState.argtypes = [c_void_p, POINTER(c_void_p)]
        L.fmi3SerializedFMUStateSize.argtypes = [c_void_p, c_void_p, POINTER(c_size_t)]
        L.fmi3SerializeFMUState.argtypes = [c_void_p, c_void_p, c_void_p, c_size_t]
        L.fmi3DeserializeFMUState.argtypes = [c_void_p, c_void_p, c_size_t, POINTER(c_void_p)]


def _noop_logger(env, status, category, message):
    pass


LOG = LOGGER(_noop_logger)


def run_sequence(fmus: list[Fmu], seed: int, stats: dict, calls: int = 60) -> None:
    rng = random.Random(seed)
    live: list[tuple[Fmu, int]] = []
    states: list[tuple[Fmu, int, c_void_p]] = []
    blobs: list[bytes] = []

    def status(s):
        stats["calls"] += 1
        if s not in range(5):
            stats["bad_status"] += 1
        if s == 4:
            stats["panic"] += 1
        return s

    def pick():
        if live and rng.random() < 0.9:
            return rng.choice(live)
        f = rng.choice(fmus)
        return f, (None if rng.random() < 0.5 else (rng.choice(live)[1] if live else None))

    def values(f, types):
        chosen = [v for v in f.vars if v[1] in types] or f.vars
        vs = [rng.choice(chosen) if rng.random() < 0.9 else (rng.randrange(10**6), "Float64", 1)
              for _ in range(rng.randint(0, 4))]
        n = sum(c for _, _, c in vs)
        n = max(0, n + rng.choice([0, 0, 0, -1, 1]))
        return (c_uint32 * max(len(vs), 1))(*[v[0] for v in vs]), len(vs), n

    for _ in range(calls):
        action = rng.randrange(14)
        if action == 0 and len(live) < 4:
            f = rng.choice(fmus)
            token = f.token if rng.random() < 0.85 else rng.choice([b"{bad}", None, rng.choice(fmus).token])
            res = f.resources if rng.random() < 0.9 else rng.choice([None, b"/nonexistent/", b"\xff"])
            c = f.lib.fmi3InstantiateCoSimulation(b"fuzz", token, res, False, rng.random() < 0.3, rng.random() < 0.05,
                                                  rng.random() < 0.5, None, 0, None, LOG, None)
            if c:
                live.append((f, c))
        elif action == 1:
            f, c = pick()
            t = rng.choice([0.0, 0.0, 1.0, -1.0, math.nan, math.inf])
            status(f.lib.fmi3EnterInitializationMode(c, rng.random() < 0.5, rng.choice(SPECIAL), t,
                                                     rng.random() < 0.5, rng.choice([10.0, 100.0, t, math.nan])))
        elif action == 2:
            f, c = pick()
            status(rng.choice([f.lib.fmi3ExitInitializationMode, f.lib.fmi3Terminate, f.lib.fmi3EnterStepMode,
                               f.lib.fmi3EnterEventMode])(c))
        elif action in (3, 4):
            f, c = pick()
            vr, nvr, n = values(f, {"Float64"})
            buf = (c_double * max(n, 1))()
            s = status(f.lib.fmi3GetFloat64(c, vr, nvr, buf if rng.random() < 0.95 else None, n))
            if s == 0 and not all(math.isfinite(x) for x in buf[:n]):
                stats["nonfinite_ok"] += 1
        elif action == 5:
            f, c = pick()
            vr, nvr, n = values(f, {"Float64"})
            buf = (c_double * max(n, 1))(*[rng.choice(SPECIAL) if rng.random() < 0.5 else rng.uniform(-2, 2)
                                           for _ in range(max(n, 1))])
            status(f.lib.fmi3SetFloat64(c, vr, nvr, buf, n))
        elif action == 6:
            f, c = pick()
            t = rng.choice(["Int32", "Boolean"])
            vr, nvr, n = values(f, {t})
            ct = c_int32 if t == "Int32" else c_uint8
            buf = (ct * max(n, 1))(*[rng.choice([0, 1, 2, -1, 255 if t == "Boolean" else 2**31 - 1])
                                    for _ in range(max(n, 1))])
            fn = getattr(f.lib, f"fmi3{rng.choice(['Get', 'Set'])}{t}")
            status(fn(c, vr, nvr, buf, n))
        elif action in (7, 8, 9):
            f, c = pick()
            t = ctypes.c_double(0.0)
            flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool()]
            out = [byref(x) for x in flags] + [byref(t)]
            if rng.random() < 0.05:
                out[rng.randrange(4)] = None
            status(f.lib.fmi3DoStep(c, rng.choice([0.0, 1e-3, rng.uniform(0, 1), math.nan]), rng.choice(STEPS),
                                    True, *out))
        elif action == 10:
            f, c = pick()
            st = c_void_p()
            if status(f.lib.fmi3GetFMUState(c, byref(st))) == 0 and st.value:
                states.append((f, c, st))
                size = c_size_t()
                if status(f.lib.fmi3SerializedFMUStateSize(c, st, byref(size))) == 0:
                    raw = (ctypes.c_uint8 * size.value)()
                    if status(f.lib.fmi3SerializeFMUState(c, st, raw, size.value)) == 0:
                        blobs.append(bytes(raw))
        elif action == 11 and states:
            f, c, st = rng.choice(states)
            f2, c2 = pick()
            if rng.random() < 0.5:
                status(f2.lib.fmi3SetFMUState(c2, st))
            elif (f, c) in live:
                status(f.lib.fmi3FreeFMUState(c, byref(st)))
                states.remove((f, c, st))
        elif action == 12 and blobs:
            f, c = pick()
            data = bytearray(rng.choice(blobs))
            mode = rng.randrange(3)
            if mode == 0 and data:
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            elif mode == 1:
                data = data[: rng.randrange(len(data) + 1)]
            st = c_void_p()
            raw = (ctypes.c_uint8 * max(len(data), 1)).from_buffer_copy(bytes(data) or b"\0")
            if status(f.lib.fmi3DeserializeFMUState(c, raw, len(data), byref(st))) == 0 and (f, c) in live:
                states.append((f, c, st))
        elif action == 13 and live:
            f, c = rng.choice(live)
            if rng.random() < 0.5:
                status(f.lib.fmi3Reset(c))
            else:
                f.lib.fmi3FreeInstance(c)
                live.remove((f, c))
                states[:] = [s for s in states if s[1] != c]
    for f, c in live:
        f.lib.fmi3FreeInstance(c)
    stats["sequences"] += 1


KEYS = ("sequences", "calls", "crashes", "hangs", "nonfinite_ok", "panic", "bad_status", "stderr")


def fuzz(folders: list[Path], seconds: float, seed: int = 1, batch: int = 40, timeout: float = 60.0) -> dict:
    """Runs batches of sequences in forked children until `seconds` have passed."""
    totals = dict.fromkeys(KEYS, 0)
    totals["findings"] = []
    end = time.monotonic() + seconds
    next_seed = seed
    while time.monotonic() < end:
        with tempfile.TemporaryDirectory() as tmp:
            report, err = Path(tmp) / "report.json", Path(tmp) / "stderr"
            pid = os.fork()
            if pid == 0:  # child
                code = 0
                try:
                    fd = os.open(err, os.O_WRONLY | os.O_CREAT)
                    os.dup2(fd, 2)
                    fmus = [Fmu(f) for f in folders]
                    stats = dict.fromkeys(KEYS, 0)
                    for s in range(next_seed, next_seed + batch):
                        (Path(tmp) / "current").write_text(str(s))
                        run_sequence(fmus, s, stats)
                    report.write_text(json.dumps(stats))
                except BaseException:
                    code = 1
                os._exit(code)
            started = time.monotonic()
            while True:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    break
                if time.monotonic() - started > timeout:
                    os.kill(pid, 9)
                    os.waitpid(pid, 0)
                    status = None
                    break
                time.sleep(0.05)
            current = (Path(tmp) / "current").read_text() if (Path(tmp) / "current").exists() else "?"
            if status is None:
                totals["hangs"] += 1
                totals["findings"].append(f"hang in sequence {current}")
            elif os.WIFSIGNALED(status):
                totals["crashes"] += 1
                totals["findings"].append(f"signal {os.WTERMSIG(status)} in sequence {current}")
            elif report.exists():
                for k, v in json.loads(report.read_text()).items():
                    totals[k] += v
            else:
                totals["findings"].append(f"the child failed in sequence {current}")
            if err.exists() and err.read_bytes():
                totals["stderr"] += 1
                totals["findings"].append(f"stderr: {err.read_bytes()[:200]!r}")
        next_seed += batch
    return totals


def extract(fmu: Path, into: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(into)
    return into


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    fmu_dir = Path(os.environ.get("FJR_FMU_DIR", Path(__file__).resolve().parents[2] / "target" / "fmu"))
    with tempfile.TemporaryDirectory() as tmp:
        folders = [extract(p, Path(tmp) / p.stem) for p in sorted(fmu_dir.glob("*-fmi3.fmu"))]
        print(json.dumps(fuzz(folders, args.seconds, args.seed), indent=1))


if __name__ == "__main__":
    main()
