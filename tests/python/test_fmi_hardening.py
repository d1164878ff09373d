"""The hardened FMI boundary, through the built FMUs (issue 9's seven defects, each a test that
failed before its fix): a bounded Plant doStep, no non-finite value with fmi2OK, crafted FMU states
refused, FMU states freed with their instance (tests/python/test_fmi_valgrind.py), one handle tag
per model, panics kept off stderr (fmi-export's `a_panic_writes_nothing_to_the_importers_stderr`),
a diverging plant named where it starts.

Every case runs in its own `python -S` child process (a crash fails the case, not pytest), with
the FMU binaries loaded through ctypes (fmu_harness.Fmu).
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
import time
from pathlib import Path
import xml.etree.ElementTree as ET

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import fmu_harness as fh  # noqa: E402
from fmi_fuzz import payload_offset, with_checksum  # noqa: E402

NAMES = ["Trajectory", "Plant", "Dafc", "Mfpic"]


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    fmu_dir = fh.fmu_dir_from_env()
    fmus = {p.stem: p for p in sorted(fmu_dir.glob("*.fmu"))} if fmu_dir.is_dir() else {}
    missing = [n for n in NAMES if n not in fmus]
    if missing:
        pytest.fail(f"FMUs {missing} missing in {fmu_dir} (cargo run --release -p build-fmu -- --out target/fmu)")
    tmp = tmp_path_factory.mktemp("hardening")
    return {n: str(fh.extract(fmus[n], tmp / n)) for n in NAMES}


PRELUDE = f"""
import json, math, struct, sys, time, ctypes
sys.path.insert(0, {str(HERE)!r})
import fmu_harness as fh
from fmi_fuzz import payload_offset, with_checksum
from ctypes import byref, c_double, c_void_p
"""


def child(code: str, timeout=60):
    """Runs `code` (which sets `result`) in a fresh interpreter; returns (result, stderr)."""
    script = PRELUDE + code + "\nprint('@@' + json.dumps(result))\n"
    p = subprocess.run([sys.executable, "-S", "-c", script], capture_output=True, text=True, timeout=timeout)
    lines = [line for line in p.stdout.splitlines() if line.startswith("@@")]
    assert p.returncode == 0 and lines, f"child failed (exit {p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return json.loads(lines[-1][2:]), p.stderr


# -- 1. a bounded doStep ------------------------------------------------------------------------


def test_plant_declares_a_usable_internal_step_range_and_a_work_bound(dirs):
    info = fh.read_model_info(dirs["Plant"])
    step = info.by_name("max_internal_step")
    assert step.min == 1e-6, "1e-9 made one 1 ms step take 5 s"
    bound = info.by_name("max_internal_steps")
    assert bound.type == "Integer" and bound.start == 100_000


def test_no_call_takes_longer_than_two_seconds_whatever_its_arguments(dirs):
    # CPU time of the calling thread, so that other processes on the machine do not count.
    code = f"""
dirs = {dirs!r}
slowest = {{}}
statuses = {{}}
for name, d in dirs.items():
    h = fh.Fmu(d)
    for t, step in [(0.0, 1e6), (0.0, 1e300), (0.0, 1e-300), (0.0, math.inf), (0.0, math.nan),
                    (1e300, 1e-3), (0.0, 50.0), (0.0, 49.99)]:
        c = h.new(); h.ready(c)
        t0 = time.thread_time()
        s = h.fmi2DoStep(c, t, step, 1)
        dt = time.thread_time() - t0
        slowest[name] = max(slowest.get(name, 0.0), dt)
        statuses[f"{{name}} {{t}} {{step}}"] = s
        h.fmi2FreeInstance(c)
    if name == "Plant":
        # at the declared minimum internal step, long steps are refused quickly as well
        c = h.new()
        h.must("set", h.set_real(c, [h.info.by_name("max_internal_step").vr], [1e-6]))
        h.ready(c)
        for step in (1e-3, 1.0, 1e6):
            t0 = time.thread_time(); s = h.fmi2DoStep(c, h.time[c], step, 1); dt = time.thread_time() - t0
            slowest["Plant at 1e-6"] = max(slowest.get("Plant at 1e-6", 0.0), dt)
            statuses[f"Plant at 1e-6: {{step}}"] = s
            if s == 0: h.time[c] += step
            else: statuses.setdefault("message", h.messages[-1]["message"])
        h.fmi2FreeInstance(c)
result = {{"slowest": slowest, "statuses": statuses}}
"""
    result, _ = child(code, timeout=300)
    for name, dt in result["slowest"].items():
        assert dt < 2.0, f"{name}: a call took {dt:.2f} s"
    st = result["statuses"]
    assert st[f"Plant {0.0} {1e6}"] == fh.ERROR and st[f"Plant {0.0} {1e300}"] == fh.ERROR
    assert st[f"Plant {0.0} {49.99}"] == fh.OK, "a 50 s communication step is within the default bound"
    assert st[f"Plant at 1e-6: {1e-3}"] == fh.OK and st[f"Plant at 1e-6: {1.0}"] == fh.ERROR
    assert "max_internal_steps" in st["message"] and "shorter communication step" in st["message"], st["message"]


# -- 2. no non-finite value with fmi2OK -------------------------------------------------------


def test_trajectory_t_f_range_runs_and_a_failed_initialization_hands_out_nothing(dirs):
    code = f"""
h = fh.Fmu({dirs["Trajectory"]!r})
info = h.info
t_f = info.by_name("t_f")
out_vrs = [v.vr for v in info.real_outputs]
res = {{"min": t_f.min}}
c = h.new()
h.must("t_f at its minimum", h.set_real(c, [t_f.vr], [t_f.min]))
h.ready(c)
s, values = h.get_real(c, out_vrs)
res["at_min"] = [s, all(math.isfinite(x) for x in values)]
h.fmi2FreeInstance(c)
c = h.new()
res["dbl_min"] = h.set_real(c, [t_f.vr], [2.2250738585072014e-308])
h.fmi2FreeInstance(c)
c = h.new()
# a motion whose acceleration overflows: initialization fails, and no getter says OK afterwards
q_end = info.by_name("q_end[1]")
h.must("q_end", h.set_real(c, [q_end.vr], [1e308]))
h.must("t_f", h.set_real(c, [t_f.vr], [t_f.min]))
h.setup(c); h.fmi2EnterInitializationMode(c)
res["exit"] = h.fmi2ExitInitializationMode(c)
res["exit_message"] = h.messages[-1]["message"]
got = []
for _ in range(2):
    for vr in out_vrs:
        s, (x,) = h.get_real(c, [vr])
        got.append([s, x if math.isfinite(x) else str(x)])
    h.fmi2Terminate(c)
res["got"] = got
h.fmi2FreeInstance(c)
result = res
"""
    r, _ = child(code)
    assert r["min"] == 1e-3, "the declared minimum of t_f was DBL_MIN, where nothing runs"
    assert r["at_min"] == [fh.OK, True]
    assert r["dbl_min"] == fh.ERROR
    assert r["exit"] == fh.ERROR and "ddq_ref" in r["exit_message"], r["exit_message"]
    bad = [(s, x) for s, x in r["got"] if s == fh.OK and isinstance(x, str)]
    assert not bad, f"non-finite values handed out with fmi2OK: {bad[:3]}"


# -- 3. crafted FMU states --------------------------------------------------------------------


def _crafted_code(d, craft):
    return f"""
h = fh.Fmu({d!r})
c = h.new(); h.ready(c)
for _ in range(5):
    h.set_inputs(c, _); h.must("step", h.step(c))
s, p = h.get_state(c)
data = h.serialize(c, p)
start = payload_offset(data)
body = bytearray(data[:-8])
{craft}
status, q = h.deserialize(c, with_checksum(bytes(body)))
result = {{"status": status, "message": h.messages[-1]["message"] if h.messages else "",
          "pointer": bool(q), "time": h.time[c]}}
if q:
    result["set"] = h.fmi2SetFMUstate(c, q)
    st, values = h.get_real(c, [v.vr for v in h.info.real_outputs])
    result["get"] = [st, all(math.isfinite(x) for x in values)]
    result["step"] = h.fmi2DoStep(c, h.time[c], h.info.step, 1)
h.fmi2FreeInstance(c)
"""


def _replace_all(old: float, new: float):
    return (f"old, new = struct.pack('<d', {old!r}), struct.pack('<d', {new!r})\n"
            "assert old in body[start:], 'value not found in the payload'\n"
            "body[start:] = bytes(body[start:]).replace(old, new)\n")


CRAFTS = {
    "NaN time": "t = struct.pack('<d', h.time[c])\nk = bytes(body).index(t, start)\nbody[k:k+8] = struct.pack('<d', math.nan)\n",
    "Fatal instance state": "body[start] = 6\n",
    "NaN value": "x = h.get_real(c, [h.info.real_outputs[0].vr])[1][0]\nk = bytes(body).index(struct.pack('<d', x), start)\nbody[k:k+8] = struct.pack('<d', math.nan)\n",
}


def _controller_value_replaced(variable: str, new: str):
    """Replaces the controller's own copy of output `variable`'s value (its last occurrence in the
    payload: the model comes last, after the values) by the expression `new`; the output itself
    stays finite, so only the model's check of what it restores can refuse the state."""
    return (f"x = h.get_real(c, [h.info.by_name({variable!r}).vr])[1][0]\n"
            "old = struct.pack('<d', x)\n"
            "assert x != 0 and bytes(body).count(old, start) >= 2, (x, 'not in the values and the model')\n"
            "k = bytes(body).rindex(old, start)\n"
            f"body[k:k+8] = struct.pack('<d', {new})\n")


@pytest.mark.parametrize("name, variable, new", [
    ("Dafc", "yhat[2,5]", "math.nan"), ("Dafc", "int_e[1]", "math.inf"), ("Mfpic", "tau_d[3]", "math.nan")])
def test_a_controller_state_holding_a_non_finite_integrator_is_refused_naming_it(dirs, name, variable, new):
    # Before: accepted with fmi2OK (only the values and the inputs were checked).
    r, _ = child(_crafted_code(dirs[name], _controller_value_replaced(variable, new)))
    assert r["status"] == fh.ERROR and not r["pointer"], r
    assert "refused" in r["message"] and f"`{variable}` must be finite" in r["message"], r["message"]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("craft", sorted(CRAFTS))
def test_crafted_states_are_refused_with_a_message(dirs, name, craft):
    r, _ = child(_crafted_code(dirs[name], CRAFTS[craft]))
    assert r["status"] == fh.ERROR and not r["pointer"], r
    assert "refused" in r["message"], r["message"]


def test_a_plant_state_with_a_tiny_internal_step_is_refused(dirs):
    # Before: accepted, and one 1 ms step then took about 1e297 internal steps. The state holds
    # max_internal_step at its start value (the SCARA's default, 1 ms; the rotor damping B =
    # 0.001 has the same bits and becomes 1e-300 too, which is a valid damping).
    root = ET.parse(Path(dirs["Plant"]) / "modelDescription.xml").getroot()
    step = next(v for v in root.iter("ScalarVariable") if v.get("name") == "max_internal_step")
    r, _ = child(_crafted_code(dirs["Plant"], _replace_all(float(step[0].get("start")), 1e-300)))
    assert r["status"] == fh.ERROR and "max_internal_step" in r["message"], r["message"]


@pytest.mark.parametrize("name", NAMES)
def test_every_byte_of_a_state_crafted_with_a_valid_checksum_is_refused_or_safe(dirs, name):
    """Each payload byte set to a few values (the checksum written again): deserializing, setting,
    reading and stepping never crash, never answer fmi2Fatal, never hand out a non-finite value
    with fmi2OK (before: a Trajectory state with 100 joints panicked)."""
    code = f"""
h = fh.Fmu({dirs[name]!r})
c = h.new(); h.ready(c)
for _ in range(3):
    h.set_inputs(c, _); h.must("step", h.step(c))
s, p = h.get_state(c)
data = h.serialize(c, p)
start = payload_offset(data)
n = len(data) - 8 - start
positions = range(start, len(data) - 8) if n <= 1500 else sorted(set(range(start, start + 400)) | set(range(start, len(data) - 8, max(1, n // 600))))
outcomes = {{}}
fatal = []
nonfinite = []
out_vrs = [v.vr for v in h.info.real_outputs]
for k in positions:
    for value in (0, 100, 0xFF, data[k] ^ 1):
        body = bytearray(data[:-8]); body[k] = value
        st, q = h.deserialize(c, with_checksum(bytes(body)))
        outcomes[st] = outcomes.get(st, 0) + 1
        if st == fh.FATAL: fatal.append(k)
        if st == fh.OK and q:
            calls = [h.fmi2SetFMUstate(c, q)]
            g, values = h.get_real(c, out_vrs)
            calls.append(g)
            if g == fh.OK and not all(math.isfinite(x) for x in values): nonfinite.append(k)
            rs = c_double(); h.fmi2GetRealStatus(c, fh.LAST_SUCCESSFUL_TIME, byref(rs))
            calls.append(h.fmi2DoStep(c, rs.value, h.info.step, 1))
            if fh.FATAL in calls: fatal.append(k)
            h.free_state(c, q)
            h.fmi2Reset(c); h.ready(c)
result = {{"outcomes": outcomes, "fatal": fatal[:10], "nonfinite": nonfinite[:10], "bytes": n}}
"""
    r, stderr = child(code, timeout=600)
    assert not r["fatal"], f"fmi2Fatal at payload offsets {r['fatal']}"
    assert not r["nonfinite"], f"non-finite outputs with fmi2OK at {r['nonfinite']}"
    assert str(fh.ERROR) in r["outcomes"], r
    assert "panicked" not in stderr


# -- 5. one handle tag per model --------------------------------------------------------------


def test_a_component_of_another_fmu_is_refused_with_a_clear_error(dirs):
    code = f"""
dirs = {dirs!r}
fmus = {{n: fh.Fmu(d) for n, d in dirs.items()}}
comps = {{n: h.ready(h.new(name=f"{{n}}-instance")) for n, h in fmus.items()}}
res = {{}}
for owner, c in comps.items():
    for name, h in fmus.items():
        if name == owner: continue
        before = len(fmus[owner].messages)
        statuses = [h.fmi2DoStep(c, 0.0, 1e-3, 1), h.get_real(c, [0])[0], h.set_real(c, [0], [1.0]),
                    h.fmi2Reset(c), h.fmi2Terminate(c)]
        h.fmi2FreeInstance(c)  # refused: not freed by another model's library
        msgs = [m["message"] for m in fmus[owner].messages[before:]]
        res[f"{{owner}}->{{name}}"] = [statuses, msgs[:1]]
    # still alive, and still usable by its own library
    res[owner + " alive"] = fmus[owner].step(c)
    fmus[owner].fmi2FreeInstance(c)
result = res
"""
    r, _ = child(code)
    for key, value in r.items():
        if key.endswith(" alive"):
            assert value == fh.OK, key
            continue
        statuses, msgs = value
        owner, name = key.split("->")
        assert statuses == [fh.ERROR] * 5, (key, statuses)
        assert msgs and f"instance of `{owner}`, not of `{name}`" in msgs[0], (key, msgs)


# -- 7. a diverging plant ---------------------------------------------------------------------


def test_a_plant_driven_far_outside_its_rating_names_the_voltage(dirs):
    code = f"""
h = fh.Fmu({dirs["Plant"]!r})
c = h.new(); h.ready(c)
h.must("v", h.set_real(c, [h.info.by_name("v[1]").vr], [1e6]))
statuses = []
for _ in range(200):
    s = h.step(c); statuses.append(s)
    if s != 0: break
result = {{"statuses": statuses, "message": h.messages[-1]["message"]}}
"""
    r, _ = child(code)
    # Before: fmi2OK for many steps while |dq| grew to 1e92, then "D(q) is not positive definite".
    assert r["statuses"] == [fh.ERROR], r
    assert "v[1] = 1000000 V" in r["message"] and "v_max[1]" in r["message"], r["message"]


def test_an_unstable_integration_is_named_before_the_state_is_absurd(dirs):
    code = f"""
h = fh.Fmu({dirs["Plant"]!r})
info = h.info
c = h.new()
h.must("method", h.set_integer(c, [info.by_name("integration_method").vr], [2]))
h.must("step", h.set_real(c, [info.by_name("max_internal_step").vr], [1e-2]))
h.ready(c)
dq = [info.by_name(f"dq[{{i}}]").vr for i in range(1, 5)]
largest = 0.0
status = 0
for _ in range(5000):
    status = h.step(c, h=1e-2)
    if status != 0: break
    largest = max(largest, max(abs(x) for x in h.get_real(c, dq)[1]))
result = {{"status": status, "largest": largest, "message": h.messages[-1]["message"] if h.messages else ""}}
"""
    r, _ = child(code)
    assert r["status"] == fh.ERROR and "non-physical state" in r["message"], r
    assert r["largest"] < 1e6, f"|dq| reached {r['largest']} with fmi2OK"
