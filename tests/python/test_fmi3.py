"""The FMI 3.0 co-simulation FMUs (<Name>-fmi3.fmu, built by `build-fmu --fmi both`).

Skips unless $FJR_FMU_DIR (default <repo>/target/fmu) holds them. Checks:
- fmpy's validator accepts every FMI 3.0 FMU and fmpy.simulate_fmu runs each alone with its
  default experiment (shortened to 1 s);
- per-joint vectors are array variables where their elements agree (e.g. the DAFC's `v`), and the
  FMI 3.0 value references are unique with `time` the independent variable;
- `fjrobot simulate --fmi 3` (fjrobot.cosim on fmpy.fmi3.FMU3Slave) runs the 15 s closed loop
  Trajectory -> DAFC -> Plant, and Trajectory -> MFPIC -> Plant, and every value it records is
  bit-identical to `--fmi 2`; libcosim and ecos refuse FMI 3.0 FMUs, naming them;
- a bad-call battery over the FMI 3.0 entry points with the classes of cases of the FMI 2.0
  battery: illegal sequences, NULL pointers, bad value references, array-size mismatches,
  non-finite values, corrupt and foreign FMU states, refused instantiations. Each case asserts
  fmi3Error (NULL for instantiation) and a logged message naming the reason.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import struct

import numpy as np
import pytest

from fjrobot.cosim import default_fmu_dir, fmu_paths, simulate_loop

FMU_DIR = default_fmu_dir()
MODELS = ["Trajectory", "Plant", "Dafc", "Mfpic"]
FMI3 = {m: FMU_DIR / f"{m}-fmi3.fmu" for m in MODELS}
ERROR = 3


def _present(*models):
    missing = [FMI3[m].name for m in models if not FMI3[m].is_file()]
    return pytest.mark.skipif(bool(missing), reason=f"FMI 3.0 FMUs missing in {FMU_DIR}: {missing}")


class Fmu3:
    """One FMI 3.0 FMU, extracted, with its variables expanded to element names."""

    def __init__(self, path, instance_name="x"):
        from fmpy import extract, read_model_description

        self.path = path
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.instance_name = instance_name
        self.messages: list[tuple[int, str]] = []
        self.slave = None
        # element name -> (variable, offset); variables by name
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.elements = {}
        for v in self.md.modelVariables:
            dims = [int(d.start) for d in v.dimensions] if v.dimensions else []
            if not dims:
                self.elements[v.name] = (v, 0)
            elif len(dims) == 1:
                for i in range(dims[0]):
                    self.elements[f"{v.name}[{i + 1}]"] = (v, i)
            else:
                for i in range(dims[0]):
                    for j in range(dims[1]):
                        self.elements[f"{v.name}[{i + 1},{j + 1}]"] = (v, i * dims[1] + j)

    def size(self, v):
        return int(np.prod([int(d.start) for d in v.dimensions])) if v.dimensions else 1

    def instantiate(self, **kw):
        from fmpy.fmi3 import FMU3Slave

        def log(env, status, category, message):
            self.messages.append((status, message.decode("utf-8", "replace")))

        self.slave = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.instance_name,
        )
        self.slave.instantiate(logMessage=log, **kw)
        return self.slave

    def element_names(self, causality):
        return [n for n, (v, _) in self.elements.items() if v.causality == causality and v.type == "Float64"]

    def close(self):
        if self.slave is not None:
            try:
                self.slave.freeInstance()
            except Exception:
                pass
        shutil.rmtree(self.dir, ignore_errors=True)


class Io:
    """Get or set a list of element names with one fmi3Get/SetFloat64 call (whole arrays)."""

    def __init__(self, fmu: Fmu3, names):
        self.fmu = fmu
        variables = []
        for n in names:
            v, _ = fmu.elements[n]
            if v not in variables:
                variables.append(v)
        starts, at = {}, 0
        for v in variables:
            starts[v.name] = at
            at += fmu.size(v)
        self.n = at
        self.vr = (ctypes.c_uint32 * max(len(variables), 1))(*[v.valueReference for v in variables])
        self.nvr = len(variables)
        self.buf = (ctypes.c_double * max(self.n, 1))()
        self.all = np.ctypeslib.as_array(self.buf)[: self.n]
        self.pick = np.array([starts[fmu.elements[n][0].name] + fmu.elements[n][1] for n in names], dtype=np.intp)

    def get(self):
        self.fmu.slave.fmi3GetFloat64(self.fmu.slave.component, self.vr, self.nvr, self.buf, self.n)
        return self.all[self.pick]

    def set(self, values):
        self.all[self.pick] = values
        self.fmu.slave.fmi3SetFloat64(self.fmu.slave.component, self.vr, self.nvr, self.buf, self.n)


# ---------------------------------------------------------------------------------------------
# fmpy accepts and runs them
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validates_and_simulates_each_fmi3_fmu(model):
    import fmpy
    from fmpy.validation import validate_fmu

    path = FMI3[model]
    if not path.is_file():
        pytest.skip(f"{path} missing")
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None and md.modelExchange is None
    assert not md.coSimulation.hasEventMode
    vrs = [v.valueReference for v in md.modelVariables]
    assert len(set(vrs)) == len(vrs)
    assert [v.name for v in md.modelVariables if v.causality == "independent"] == ["time"]
    stop = min(1.0, float(md.defaultExperiment.stopTime))
    r = fmpy.simulate_fmu(str(path), stop_time=stop)
    assert len(r) > 1 and math.isclose(float(r["time"][-1]), stop)
    assert all(np.all(np.isfinite(r[n])) for n in r.dtype.names)


@_present("Dafc", "Plant")
def test_vectors_are_arrays_where_their_elements_agree():
    from fmpy import read_model_description

    dafc = {v.name: v for v in read_model_description(str(FMI3["Dafc"])).modelVariables}
    assert dafc["v"].type == "Float64" and [int(d.start) for d in dafc["v"].dimensions] == [4]
    assert [int(d.start) for d in dafc["yhat"].dimensions] == [4, 9]
    # The SCARA's joint 3 is prismatic: q has the units rad and m, so it stays four scalars.
    plant = {v.name: v for v in read_model_description(str(FMI3["Plant"])).modelVariables}
    assert "q[3]" in plant and plant["q[3]"].unit == "m" and plant["q[1]"].unit == "rad"


# ---------------------------------------------------------------------------------------------
# the closed loop, FMI 3.0 against FMI 2.0
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("controller", ["dafc", "mfpic"])
def test_fjrobot_simulate_fmi3_equals_fmi2_bit_for_bit(controller, tmp_path, capsys):
    """`fjrobot simulate --fmi 3` (fmpy's FMU3Slave, arrays read and written whole) against
    `--fmi 2` over 15 s: the CSVs (every recorded variable, 17 significant digits, so every bit)
    and the printed maxima are the same (both on the direct engine: raw fmi3* and fmi2* calls)."""
    from fjrobot.cli import main

    paths2, paths3 = fmu_paths(), fmu_paths(fmi_version=3)
    if not all(p[k].is_file() for p in (paths2, paths3) for k in ("trajectory", controller, "plant")):
        pytest.skip("FMUs missing")
    printed = {}
    for version in (2, 3):
        assert main(["simulate", "--controller", controller, "--stop-time", "15", "--fmi", str(version),
                     "--csv", str(tmp_path / f"fmi{version}.csv")]) == 0
        printed[version] = capsys.readouterr().out
    fmi2, fmi3 = (tmp_path / "fmi2.csv").read_text(), (tmp_path / "fmi3.csv").read_text()
    assert fmi2.splitlines()[0] == fmi3.splitlines()[0] and len(fmi3.splitlines()) == 15001 + 1
    assert fmi3 == fmi2
    assert printed[3] == printed[2] and "joint 4" in printed[3]
    res = simulate_loop(*[paths3[k] for k in ("trajectory", controller, "plant")], stop_time=0.1)
    assert res.info["fmi_version"] == 3 and np.abs(res["plant.q[1]"]).max() > 0, "the version is the FMUs'"
    # Both loops step on the direct engine (raw fmi3* / fmi2* calls); test_cosim.py compares
    # each with the reference engine over the same 15 s.
    assert res.info["engine"] == "direct"
    res2 = simulate_loop(*[paths2[k] for k in ("trajectory", controller, "plant")], stop_time=0.1)
    assert res2.info["engine"] == "direct"


# ---------------------------------------------------------------------------------------------
# the direct engine under FMI 3.0 (cosim's direct.py on fmi3GetFloat64/SetFloat64/DoStep)
# ---------------------------------------------------------------------------------------------


def _loop3(controller="dafc", n_steps=600, **kw):
    paths = fmu_paths(fmi_version=3)
    if not all(paths[k].is_file() for k in ("trajectory", controller, "plant")):
        pytest.skip("FMI 3.0 FMUs missing")
    return simulate_loop(*[paths[k] for k in ("trajectory", controller, "plant")], stop_time=n_steps * 1e-3,
                         step=1e-3, fmi_version=3, **kw)


def _same_bits(a, b):
    assert list(a.values) == list(b.values) and a.time.tobytes() == b.time.tobytes()
    for name in a.values:
        assert a[name].tobytes() == b[name].tobytes(), name


@pytest.mark.parametrize("case", ["sample-hold", "delayed", "delayed-ns", "phi", "phi-constant", "record", "mfpic",
                                  "mfpic-delayed", "zero-steps"])
def test_the_fmi3_direct_engine_equals_the_reference_engine_bit_for_bit(case):
    """600 steps (more than two blocks of direct.BLOCK) on the direct engine and on the
    reference engine: the same names, progress calls and bits; phi given goes through the
    direct engine's one-call-at-a-time exchange; `record` adds elements of arrays that are not
    read otherwise (alpha[2], yhat0[2,3]: the whole array is read, one element recorded)."""
    kw: dict = {"order": "delayed" if "delayed" in case else "sample-hold"}
    if case == "delayed-ns":
        kw["time_grid"] = "ns"
    if case == "phi":
        kw["phi"] = lambda t: np.array([math.sin(7 * t), 0.5, 0.0, -0.25])
    if case == "phi-constant":
        kw["phi"] = [0.1, 0.0, 0.2, 0.0]
    if case == "record":
        kw["record"] = {"controller": ["alpha[2]", "yhat0[2,3]", "kp"], "plant": ["m[2]"], "trajectory": ["t_f"]}
    controller = "mfpic" if case.startswith("mfpic") else "dafc"
    n = 0 if case == "zero-steps" else 600
    calls: dict[str, list] = {"reference": [], "direct": []}
    res = {e: _loop3(controller, n, engine=e, progress_every=7, progress=lambda t, end, e=e: calls[e].append(t), **kw)
           for e in ("reference", "direct")}
    assert {e: r.info["engine"] for e, r in res.items()} == {"reference": "reference", "direct": "direct"}
    assert calls["direct"] == calls["reference"] and len(calls["direct"]) == 1 + -(-n // 7)
    _same_bits(res["direct"], res["reference"])
    if case == "record":
        assert {"controller.alpha[2]", "controller.yhat0[2,3]", "plant.m[2]"} <= set(res["direct"].values)


@pytest.mark.parametrize("phi", [None, [0.0] * 4], ids=["block", "one-call-at-a-time"])
@pytest.mark.parametrize("function", ["fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64"])
def test_a_failing_fmi3_call_in_the_direct_engine_raises_naming_the_function(monkeypatch, function, phi):
    """The plant's 10th call of `function` is made wrong (doStep from a communication point 0.5 s
    late, get/set with nValues one too many): the FMU answers fmi3Error, the direct engine raises
    fmpy's FMICallException naming the function, at once (the step it happened in)."""
    from fmpy.fmi1 import FMICallException

    from fjrobot import direct

    orig_init, calls = direct.RawFmi.__init__, []

    def wrong(f, do_step):
        def call(*args):
            calls.append(args)
            if len(calls) != 10:
                return f(*args)
            if do_step:
                return f(args[0], ctypes.c_double(args[1].value + 0.5), *args[2:])
            return f(*args[:4], ctypes.c_size_t(args[4].value + 1))
        return call

    def init(self, slave, fmi_version):
        orig_init(self, slave, fmi_version)
        if slave.instanceName == "plant":
            which = {"fmi3DoStep": "do_step", "fmi3GetFloat64": "get", "fmi3SetFloat64": "set"}[function]
            setattr(self, which, wrong(getattr(self, which), which == "do_step"))

    monkeypatch.setattr(direct.RawFmi, "__init__", init)
    with pytest.raises(FMICallException, match=f"{function} failed with status 3"):
        _loop3(n_steps=50, phi=phi)
    assert len(calls) == 10


@pytest.mark.parametrize("engine", ["direct", "reference"])
@pytest.mark.parametrize("flag", ["terminateSimulation", "earlyReturn"])
def test_an_fmi3_step_that_ends_early_or_asks_to_terminate_is_not_ignored(monkeypatch, flag, engine):
    """fmi3DoStep's out flags: the controller's 5th doStep reports terminateSimulation or
    earlyReturn (set here after the FMU's own call); both engines raise StepEnded naming the FMU,
    the flag and the step, rather than step on."""
    from fmpy.fmi3 import FMU3Slave

    from fjrobot import direct

    n = []
    if engine == "direct":
        orig_init = direct.RawFmi.__init__

        def init(self, slave, fmi_version):
            orig_init(self, slave, fmi_version)
            if slave.instanceName == "controller":
                f = self.do_step

                def do_step(c, t, h, no_set, event, terminate, early, last):
                    st = f(c, t, h, no_set, event, terminate, early, last)
                    n.append(t)
                    if len(n) == 5:
                        raised = terminate if flag == "terminateSimulation" else early
                        ctypes.c_bool.from_address(raised.value).value = True
                        ctypes.c_double.from_address(last.value).value = t.value + 1e-4
                    return st
                self.do_step = do_step

        monkeypatch.setattr(direct.RawFmi, "__init__", init)
    else:
        orig = FMU3Slave.doStep

        def do_step(self, t, h, *a):
            out = orig(self, t, h, *a)
            if self.instanceName == "controller":
                n.append(t)
                if len(n) == 5:
                    return (out[0], flag == "terminateSimulation", flag == "earlyReturn", t + 1e-4)
            return out

        monkeypatch.setattr(FMU3Slave, "doStep", do_step)
    with pytest.raises(direct.StepEnded, match=rf"controller: fmi3DoStep\(t = 0.004, h = 0.001\) returned {flag}") as e:
        _loop3(n_steps=20, engine=engine)
    assert len(n) == 5
    assert ("lastSuccessfulTime = 0.004" in str(e.value)) == (flag == "earlyReturn")


@pytest.mark.parametrize("controller,swapped", [("dafc", "v"), ("mfpic", "dtheta_m")])
def test_an_fmi3_loop_the_row_cannot_hold_steps_on_the_reference_engine(tmp_path, controller, swapped):
    """Elements 1 and 2 of an array input wired crosswise (the plant's v[1], v[2] from the
    controller's v[2], v[1]; the MFPIC's dtheta_m[1], dtheta_m[2] from the plant's dtheta_m[2],
    dtheta_m[1]): under FMI 3.0 one array no longer feeds the other in order, so
    direct.supports refuses and the loop steps on the reference engine; its bits are those of the
    FMI 2.0 loop with the same wiring on the direct engine (scalars, any order), and not those of
    the loop wired straight."""
    import mockfmu
    from fjrobot.ssp import loop_ssp, read_connections

    paths2, paths3 = fmu_paths(), fmu_paths(fmi_version=3)
    if not all(p[k].is_file() for p in (paths2, paths3) for k in ("trajectory", controller, "plant")):
        pytest.skip("FMUs missing")
    swap = {f"{swapped}[1]": f"{swapped}[2]", f"{swapped}[2]": f"{swapped}[1]"}
    conns = [(a, swap.get(b, b), c, d) for a, b, c, d in read_connections(loop_ssp(paths2[controller]))]
    ssp = mockfmu.write_ssp(tmp_path / "swapped.ssp", conns)
    res = {v: simulate_loop(*[p[k] for k in ("trajectory", controller, "plant")], stop_time=0.1, ssp=ssp)
           for v, p in ((2, paths2), (3, paths3))}
    assert (res[2].info["engine"], res[3].info["engine"]) == ("direct", "reference")
    _same_bits(res[3], res[2])
    straight = simulate_loop(*[paths3[k] for k in ("trajectory", controller, "plant")], stop_time=0.1)
    assert straight.info["engine"] == "direct" and straight["plant.q[1]"].tobytes() != res[3]["plant.q[1]"].tobytes()


def test_a_master_that_runs_fmi2_only_refuses_fmi3_fmus_by_name():
    """libcosimpy 0.0.6 crashes loading an FMI 3.0 FMU and ecos 0.7.2 reads an array as one
    scalar: both refuse before loading, naming the FMU; simulate_loop refuses mixed versions."""
    from fjrobot.ecos import simulate_loop_ecos
    from fjrobot.libcosim import simulate_loop_libcosim
    from fjrobot.wiring import CosimError

    p3, p2 = fmu_paths(fmi_version=3), fmu_paths()
    if not (p3["trajectory"].is_file() and p2["dafc"].is_file()):
        pytest.skip("FMUs missing")
    for master in (simulate_loop_libcosim, simulate_loop_ecos):
        with pytest.raises(CosimError, match="Trajectory-fmi3.fmu is FMI 3.0; .* runs FMI 2.0 only"):
            master(p3["trajectory"], p2["dafc"], p2["plant"], stop_time=0.01)
    with pytest.raises(CosimError, match="one FMI version"):
        simulate_loop(p3["trajectory"], p2["dafc"], p2["plant"], stop_time=0.01)
    with pytest.raises(CosimError, match="is FMI 2.0, not 3.0"):
        simulate_loop(p2["trajectory"], p2["dafc"], p2["plant"], stop_time=0.01, fmi_version=3)


# ---------------------------------------------------------------------------------------------
# the bad-call battery
# ---------------------------------------------------------------------------------------------


def _status(call):
    from fmpy.fmi1 import FMICallException

    try:
        call()
        return 0
    except FMICallException as e:
        return e.status


def _running(model):
    f = Fmu3(FMI3[model])
    f.instantiate()
    f.slave.enterInitializationMode(startTime=0.0, stopTime=10.0)
    f.slave.exitInitializationMode()
    return f


def _array_input(f):
    """A settable Float64 variable (set before initialization), an array if there is one: an input
    (DAFC: q_ref) or a parameter (Trajectory, which has no inputs)."""
    settable = [v for v in f.md.modelVariables if v.causality in ("input", "parameter") and v.type == "Float64"]
    arrays = [v for v in settable if v.dimensions]
    return (arrays or settable)[0]


def _output(f):
    return next(v for v in f.md.modelVariables if v.causality == "output" and v.type == "Float64")


U32 = ctypes.c_uint32
F64 = ctypes.c_double


def _get(f, vrs, n_values, values=None):
    vr = (U32 * max(len(vrs), 1))(*vrs)
    buf = values if values is not None else (F64 * max(n_values, 1))()
    return _status(lambda: f.slave.fmi3GetFloat64(f.slave.component, vr, len(vrs), buf, n_values))


def _set(f, vrs, vals, n_values=None):
    vr = (U32 * max(len(vrs), 1))(*vrs)
    buf = (F64 * max(len(vals), 1))(*vals)
    return _status(lambda: f.slave.fmi3SetFloat64(f.slave.component, vr, len(vrs), buf,
                                                   len(vals) if n_values is None else n_values))


def _cases():
    def illegal_do_step(f):
        return _status(lambda: f.slave.doStep(0.0, 1e-3)), "Illegal call sequence"

    def illegal_exit(f):
        return _status(lambda: f.slave.exitInitializationMode()), "Illegal call sequence"

    def get_before_init(f):
        return _get(f, [_output(f).valueReference], f.size(_output(f))), "Illegal call sequence"

    def enter_step_mode(f):
        return _status(lambda: f.slave.fmi3EnterStepMode(f.slave.component)), "enters Step Mode directly"

    def enter_event_mode(f):
        return _status(lambda: f.slave.fmi3EnterEventMode(f.slave.component)), "no event mode"

    def null_values(f):
        o = _output(f)
        vr = (U32 * 1)(o.valueReference)
        return _status(lambda: f.slave.fmi3GetFloat64(f.slave.component, vr, 1, None, f.size(o))), "NULL"

    def null_out_arguments(f):
        return _status(lambda: f.slave.fmi3DoStep(f.slave.component, 0.0, 1e-3, True, None, None, None, None)), "NULL"

    def null_fmu_state(f):
        return _status(lambda: f.slave.fmi3GetFMUState(f.slave.component, None)), "NULL"

    def unknown_vr(f):
        return _get(f, [10**6], 1), "no variable with value reference"

    def wrong_type(f):
        o = _output(f)
        vr = (U32 * 1)(o.valueReference)
        buf = (ctypes.c_int32 * f.size(o))()
        return _status(lambda: f.slave.fmi3GetInt32(f.slave.component, vr, 1, buf, f.size(o))), "not Int32"

    def time_is_not_settable(f):
        return _set(f, [0], [1.0]), "independent variable"

    def too_few_values(f):
        v = _array_input(f)
        return _set(f, [v.valueReference], [0.0] * f.size(v), n_values=f.size(v) - 1 if f.size(v) > 1 else 0), "nValues"

    def too_many_values(f):
        o = _output(f)
        return _get(f, [o.valueReference], f.size(o) + 1), "nValues"

    def nan_input(f):
        v = _array_input(f)
        return _set(f, [v.valueReference], [math.nan] * f.size(v)), "not finite"

    def inf_input(f):
        v = _array_input(f)
        return _set(f, [v.valueReference], [math.inf] * f.size(v)), "not finite"

    def set_output(f):
        o = _output(f)
        return _set(f, [o.valueReference], [0.0] * f.size(o)), "output"

    def corrupt_state(f):
        s = f.slave.getFMUState()
        data = bytearray(f.slave.serializeFMUState(s))
        data[len(data) // 2] ^= 0xFF
        return _status(lambda: f.slave.deserializeFMUState(bytes(data))), "FMU state"

    def truncated_state(f):
        s = f.slave.getFMUState()
        data = bytes(f.slave.serializeFMUState(s))[:-9]
        return _status(lambda: f.slave.deserializeFMUState(data)), "truncated"

    def foreign_state(f):
        other = _running(f.md.coSimulation.modelIdentifier)
        try:
            s = other.slave.getFMUState()
            return _status(lambda: f.slave.setFMUState(s)), "not made by this instance"
        finally:
            other.close()

    def bad_step(f):
        return _status(lambda: f.slave.doStep(0.0, -1e-3)), "step size"

    def wrong_time(f):
        return _status(lambda: f.slave.doStep(5.0, 1e-3)), "communication point"

    def model_exchange_function(f):
        return _status(lambda: f.slave.fmi3SetTime(f.slave.component, 0.0)), "model exchange"

    fresh = [illegal_do_step, illegal_exit, get_before_init, too_few_values, nan_input, inf_input]
    running = [enter_step_mode, enter_event_mode, null_values, null_out_arguments, null_fmu_state, unknown_vr,
               wrong_type, time_is_not_settable, too_many_values, set_output,
               corrupt_state, truncated_state, foreign_state, bad_step, wrong_time, model_exchange_function]
    return [(c.__name__, c, False) for c in fresh] + [(c.__name__, c, True) for c in running]


CASES = _cases()


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name,case,running", CASES, ids=[c[0] for c in CASES])
def test_bad_calls_are_errors_with_a_reason(model, name, case, running):
    if not FMI3[model].is_file():
        pytest.skip(f"{FMI3[model]} missing")
    if running:
        f = _running(model)
    else:
        f = Fmu3(FMI3[model])
        f.instantiate()
    try:
        status, reason = case(f)
        assert status == ERROR, f"{name}: status {status}"
        logged = [m for s, m in f.messages if s >= ERROR]
        assert any(reason in m for m in logged), f"{name}: no logged reason containing {reason!r}: {logged}"
        assert all(m.startswith("fmi3") for m in logged), logged
        assert not any("fmi2" in m for _, m in f.messages), f"{name}: an FMI 2.0 name in {f.messages}"
    finally:
        f.close()


@pytest.mark.parametrize("model, element", [("Dafc", "yhat[2,5]"), ("Mfpic", "tau_d[3]")])
def test_a_controller_state_holding_nan_is_refused_naming_it(model, element):
    """The crafted controller state of the FMI 2.0 battery (tests/python/test_fmi_hardening.py)
    through fmi3DeserializeFMUState: the controller's own copy of `element` (its last occurrence
    in the payload; the output itself stays finite) set to NaN, the checksum written again."""
    from fmi_fuzz import payload_offset, with_checksum

    if not FMI3[model].is_file():
        pytest.skip(f"{FMI3[model]} missing")
    f = _running(model)
    try:
        inputs = Io(f, [n for n in f.element_names("input") if n.startswith("q_ref[")])
        inputs.set([0.3, -0.2, 0.1, 0.4][: len(inputs.pick)])
        for k in range(5):
            f.slave.doStep(k * 1e-3, 1e-3)
        (x,) = Io(f, [element]).get()
        data = bytes(f.slave.serializeFMUState(f.slave.getFMUState()))
        start, old = payload_offset(data), struct.pack("<d", x)
        assert x != 0 and data.count(old, start) >= 2, "in the values and in the controller"
        body = bytearray(data[:-8])
        k = bytes(body).rindex(old, start)
        body[k:k + 8] = struct.pack("<d", math.nan)
        assert _status(lambda: f.slave.deserializeFMUState(with_checksum(bytes(body)))) == ERROR
        logged = [m for s, m in f.messages if s >= ERROR]
        assert any(f"`{element}` must be finite" in m and "refused" in m for m in logged), logged
    finally:
        f.close()


@pytest.mark.parametrize("model", MODELS)
def test_refused_instantiations_return_null_and_say_why(model):
    from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

    if not FMI3[model].is_file():
        pytest.skip(f"{FMI3[model]} missing")
    f = Fmu3(FMI3[model])
    try:
        seen = []
        log = fmi3LogMessageCallback(lambda env, status, cat, msg: seen.append(msg.decode()))
        s = FMU3Slave(guid=f.md.guid, unzipDirectory=f.dir, modelIdentifier=model, instanceName="x")
        res = str(f.dir) + "/resources/"
        for token, event_mode, why in [(b"{wrong}", False, "instantiation token"), (f.md.guid.encode(), True, "event mode"),
                                       (None, False, "token is NULL")]:
            c = s.fmi3InstantiateCoSimulation(b"x", token, res.encode(), False, False, event_mode, False, None, 0, None, log, fmi3IntermediateUpdateCallback())
            assert not c, why
            assert any(why in m for m in seen), (why, seen)
            assert not any("fmi2" in m for m in seen), seen
        c = s.fmi3InstantiateModelExchange(b"x", f.md.guid.encode(), res.encode(), False, False, None, log)
        assert not c and "co-simulation only" in seen[-1]
        ok = s.fmi3InstantiateCoSimulation(b"x", f.md.guid.encode(), res.encode(), False, False, False, False, None, 0, None, log, fmi3IntermediateUpdateCallback())
        assert ok, "the same call with the right token works"
        s.fmi3FreeInstance(ok)
    finally:
        f.close()


@pytest.mark.parametrize("model", MODELS)
def test_the_event_log_names_the_fmi3_functions_called(model):
    """With logging on, what the shared instance core logs of a life cycle (initialization,
    steps, reset, terminate) names the FMI 3.0 function that was called, never an FMI 2.0 one."""
    if not FMI3[model].is_file():
        pytest.skip(f"{FMI3[model]} missing")
    f = Fmu3(FMI3[model])
    try:
        f.instantiate(loggingOn=True)
        f.slave.enterInitializationMode(startTime=0.0, stopTime=1.0)
        f.slave.exitInitializationMode()
        f.slave.doStep(0.0, 1e-3)
        f.slave.reset()
        f.slave.enterInitializationMode(startTime=0.0)
        f.slave.exitInitializationMode()
        f.slave.terminate()
        said = [m for _, m in f.messages]
        assert any(m.startswith("fmi3ExitInitializationMode") for m in said), said
        assert any(m.startswith("fmi3Reset") for m in said) and any(m.startswith("fmi3Terminate") for m in said), said
        assert not any("fmi2" in m for m in said), said
    finally:
        f.close()


@pytest.mark.parametrize("model", MODELS)
def test_fmu_state_replays_bit_identically_and_reset_restarts(model):
    if not FMI3[model].is_file():
        pytest.skip(f"{FMI3[model]} missing")
    f = _running(model)
    try:
        outs = [v.valueReference for v in f.md.modelVariables if v.causality == "output"]
        n = sum(f.size(v) for v in f.md.modelVariables if v.causality == "output")
        for k in range(5):
            f.slave.doStep(k * 1e-3, 1e-3)
        state = f.slave.getFMUState()
        data = f.slave.serializeFMUState(state)
        for k in range(5, 10):
            f.slave.doStep(k * 1e-3, 1e-3)
        first = f.slave.getFloat64(outs, n)
        f.slave.setFMUState(f.slave.deserializeFMUState(data))
        for k in range(5, 10):
            f.slave.doStep(k * 1e-3, 1e-3)
        assert f.slave.getFloat64(outs, n) == first
        f.slave.reset()
        f.slave.enterInitializationMode(startTime=0.0)
        f.slave.exitInitializationMode()
        assert f.slave.getFloat64([0], 1) == [0.0]
    finally:
        f.close()


# ---------------------------------------------------------------------------------------------
# the call-sequence fuzzer over the FMI 3.0 entry points
# ---------------------------------------------------------------------------------------------


@_present(*MODELS)
def test_a_short_fmi3_fuzzing_run_finds_nothing(tmp_path):
    """About 20 s of random FMI 3.0 call sequences (tests/python/fmi3_fuzz.py) on the four FMUs in
    one process: no crash, hang, panic, bad status, non-finite value with fmi3OK or stderr output."""
    import os

    import fmi3_fuzz

    folders = [fmi3_fuzz.extract(FMI3[m], tmp_path / m) for m in MODELS]
    stats = fmi3_fuzz.fuzz(folders, float(os.environ.get("FJR_FUZZ_SECONDS", "20")), seed=3)
    assert stats["sequences"] > 0 and stats["calls"] > 1000, stats
    found = {k: stats[k] for k in ("crashes", "hangs", "nonfinite_ok", "panic", "bad_status", "stderr")}
    assert not any(found.values()) and not stats["findings"], stats


@pytest.mark.parametrize("model", MODELS)
def test_an_fmu_state_of_the_fmi2_fmu_restores_in_the_fmi3_fmu(model):
    """The two standards share the instance core and its versioned state format: a state
    serialized by <Name>.fmu after 20 steps, restored in <Name>-fmi3.fmu, continues bit for bit as
    the FMI 2.0 instance does."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmi2_path = FMU_DIR / f"{model}.fmu"
    if not (fmi2_path.is_file() and FMI3[model].is_file()):
        pytest.skip("FMUs missing")
    md2 = read_model_description(str(fmi2_path))
    d2 = extract(str(fmi2_path))
    f3 = _running(model)
    try:
        s2 = FMU2Slave(guid=md2.guid, unzipDirectory=d2, modelIdentifier=model, instanceName="x")
        s2.instantiate()
        s2.setupExperiment(startTime=0.0, stopTime=10.0)
        s2.enterInitializationMode()
        s2.exitInitializationMode()
        for k in range(20):
            s2.doStep(k * 1e-3, 1e-3)
        data = s2.serializeFMUstate(s2.getFMUstate())
        f3.slave.setFMUState(f3.slave.deserializeFMUState(data))
        for k in range(20, 30):
            s2.doStep(k * 1e-3, 1e-3)
            f3.slave.doStep(k * 1e-3, 1e-3)
        names = [n for n in f3.element_names("output")]
        out2 = s2.getReal([next(v for v in md2.modelVariables if v.name == n).valueReference for n in names])
        out3 = Io(f3, names).get()
        assert [x.hex() for x in out2] == [float(x).hex() for x in out3]
        assert math.isclose(f3.slave.getFloat64([0], 1)[0], 0.03)
        s2.terminate()
        s2.freeInstance()
    finally:
        f3.close()
        shutil.rmtree(d2, ignore_errors=True)
