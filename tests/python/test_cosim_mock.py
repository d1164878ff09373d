"""The cosim master on tiny C FMUs (built here with gcc) whose closed loop is known exactly.

These exercise fmpy loading, name-based wiring, both exchange orders, parameters (Real arrays,
Booleans), phi, recording, CSV and clean-up, before the project's Rust FMUs exist.
"""

import csv
import ctypes
import math
import os
from pathlib import Path

import numpy as np
import pytest

import mockfmu
from fjrobot import cosim
from fjrobot.cosim import CosimError, expand_params, simulate_loop
from fjrobot.ssp import loop_ssp

pytestmark = pytest.mark.skipif(not mockfmu.gcc_available(), reason="gcc not available to build mock FMUs")

P = dict(q_end=[1.0, -0.5], t_f=0.5, kp=20.0, kd=5.0, ki=3.0, use_integral=True, q0=[0.1, 0.2], c=0.3)


@pytest.fixture(scope="module")
def mocks(tmp_path_factory):
    d = tmp_path_factory.mktemp("mockfmu")
    fmus = {r: mockfmu.build(r, d) for r in ("trajectory", "dafc", "mfpic", "plant")}
    for ctrl in ("dafc", "mfpic"):  # beside the controller, where simulate_loop looks for it
        mockfmu.write_ssp(loop_ssp(fmus[ctrl]), mockfmu.loop_connections(ctrl))
    return fmus


def run(mocks, order, ctrl="dafc", n_steps=100, h=0.01, p=P, **kw):
    return simulate_loop(
        mocks["trajectory"],
        mocks[ctrl],
        mocks["plant"],
        stop_time=n_steps * h,
        step=h,
        order=order,
        trajectory_params={"q_end": p["q_end"], "t_f": p["t_f"]},
        controller_params={"kp": p["kp"], "kd": p["kd"], "ki": p["ki"], "use_integral": p["use_integral"]},
        plant_params={"q0": p["q0"], "c": p["c"]},
        **kw,
    )


def test_mock_fmus_validate(mocks):
    from fmpy.validation import validate_fmu

    for path in mocks.values():
        assert validate_fmu(str(path)) == []


@pytest.mark.parametrize("order", cosim.ORDERS)
@pytest.mark.parametrize("ctrl", ["dafc", "mfpic"])
def test_loop_matches_reference(mocks, order, ctrl):
    res = run(mocks, order, ctrl)
    ref = mockfmu.reference_loop(order, 100, 0.01, mfpic=(ctrl == "mfpic"), **P)
    assert res.time.shape == (101,)
    np.testing.assert_allclose(res.time, np.arange(101) * 0.01, rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.vector("plant", "q"), ref["q"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(res.vector("plant", "v"), ref["plant_v"], rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(res.vector("controller", "v"), ref["ctrl_v"], rtol=1e-12, atol=1e-13)
    # the other order's reference does NOT match: the test distinguishes the orders
    other = "delayed" if order == "sample-hold" else "sample-hold"
    ref_other = mockfmu.reference_loop(other, 100, 0.01, mfpic=(ctrl == "mfpic"), **P)
    assert np.abs(res.vector("plant", "q") - ref_other["q"]).max() > 1e-6
    assert res.order == order


def test_sample_hold_controller_inputs_are_current_plant_outputs(mocks):
    res = run(mocks, "sample-hold")
    np.testing.assert_array_equal(res.vector("controller", "q"), res.vector("plant", "q"))
    np.testing.assert_array_equal(res.vector("controller", "dq"), res.vector("plant", "dq"))
    np.testing.assert_array_equal(res.vector("controller", "q_ref"), res.vector("trajectory", "q_ref"))
    np.testing.assert_array_equal(res.vector("plant", "v"), res.vector("controller", "v"))
    # e = q_ref - q at the same instant
    np.testing.assert_allclose(res.vector("controller", "e"), res.vector("trajectory", "q_ref") - res.vector("plant", "q"), atol=1e-15)
    assert res.info["controller_inputs_from_trajectory"] == ["q_ref[1]", "q_ref[2]", "dq_ref[1]", "dq_ref[2]"]
    assert res.info["controller_inputs_from_plant"] == ["q[1]", "q[2]", "dq[1]", "dq[2]"]


def test_delayed_plant_holds_controller_output_and_inputs_lag(mocks):
    res = run(mocks, "delayed")
    np.testing.assert_array_equal(res.vector("plant", "v"), res.vector("controller", "v"))
    # the controller inputs set at t_k are the plant outputs read at t_k
    np.testing.assert_array_equal(res.vector("controller", "q"), res.vector("plant", "q"))
    # but e read at t_{k+1} was computed from the inputs of t_k
    e = res.vector("controller", "e")
    np.testing.assert_allclose(e[1:], res.vector("trajectory", "q_ref")[:-1] - res.vector("plant", "q")[:-1], atol=1e-15)


def test_mfpic_wiring_uses_tau_s_and_dtheta_m(mocks):
    res = run(mocks, "sample-hold", "mfpic")
    assert "controller.tau_s[1]" in res and "controller.dtheta_m[2]" in res
    np.testing.assert_array_equal(res.vector("controller", "tau_s"), res.vector("plant", "tau_s"))
    np.testing.assert_array_equal(res.vector("controller", "dtheta_m"), res.vector("plant", "dtheta_m"))
    assert "controller.tau_d[1]" in res


def test_boolean_parameter_is_set(mocks):
    p = dict(P, use_integral=False)
    res = run(mocks, "sample-hold", p=p)
    ref = mockfmu.reference_loop("sample-hold", 100, 0.01, **p)
    np.testing.assert_allclose(res.vector("plant", "q"), ref["q"], rtol=1e-12, atol=1e-14)
    ref_true = mockfmu.reference_loop("sample-hold", 100, 0.01, **P)
    assert np.abs(ref["q"] - ref_true["q"]).max() > 1e-6


def test_phi_constant_and_callable(mocks):
    phi = lambda t: np.array([math.sin(7 * t), 0.5])
    res = run(mocks, "sample-hold", phi=phi)
    ref = mockfmu.reference_loop("sample-hold", 100, 0.01, phi=phi, **P)
    np.testing.assert_allclose(res.vector("plant", "q"), ref["q"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(res["plant.phi[1]"], np.sin(7 * res.time), atol=1e-15)
    res2 = run(mocks, "delayed", phi=0.25)
    ref2 = mockfmu.reference_loop("delayed", 100, 0.01, phi=lambda t: np.full(2, 0.25), **P)
    np.testing.assert_allclose(res2.vector("plant", "q"), ref2["q"], rtol=1e-12, atol=1e-14)
    with pytest.raises(CosimError, match="phi"):
        run(mocks, "sample-hold", phi=[1.0, 2.0, 3.0])


def test_yhat_matrix_and_extra_record(mocks):
    res = run(mocks, "sample-hold", record={"controller": ["kp"], "plant": ["c"]})
    Y = res.matrix("controller", "yhat")
    assert Y.shape == (101, 2, 2)
    np.testing.assert_allclose(Y[:, :, 1], 2 * Y[:, :, 0], rtol=1e-15)
    assert np.abs(Y).max() > 0
    np.testing.assert_array_equal(res["controller.kp"], 20.0)
    np.testing.assert_array_equal(res["plant.c"], 0.3)
    with pytest.raises(KeyError, match="close matches"):
        res["plant.qq[1]"]


def test_csv_roundtrip(mocks, tmp_path):
    path = tmp_path / "out.csv"
    res = run(mocks, "sample-hold", n_steps=20, csv_path=path)
    with path.open() as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[0] == "time" and len(rows) == 22
    assert header[1:] == [f"{nm}" for nm in res.names]
    col = header.index("controller.yhat[2,1]")
    data = np.array(rows[1:], dtype=float)
    np.testing.assert_array_equal(data[:, 0], res.time)
    np.testing.assert_array_equal(data[:, col], res["controller.yhat[2,1]"])  # full precision


def test_run_scenario_and_default_dir(tmp_path, monkeypatch):
    for role, fname in (("trajectory", "Trajectory.fmu"), ("dafc", "Dafc.fmu"), ("mfpic", "Mfpic.fmu"), ("plant", "Plant.fmu")):
        mockfmu.build(role, tmp_path, fname)
    for ctrl, name in (("mfpic", "Mfpic"), ("dafc", "Dafc")):
        mockfmu.write_ssp(tmp_path / f"ClosedLoop-{name}.ssp", mockfmu.loop_connections(ctrl))
    monkeypatch.setenv("FJR_FMU_DIR", str(tmp_path))
    assert cosim.default_fmu_dir() == tmp_path
    assert cosim.fmu_paths()["mfpic"] == tmp_path / "Mfpic.fmu"
    res = cosim.run_scenario("mfpic", stop_time=0.05, step=0.01)
    assert res.info["model_names"]["controller"] == "MockMfpic"
    res = cosim.run_scenario("dafc", fmu_dir=tmp_path, stop_time=0.05, step=0.01, order="delayed")
    assert res.info["model_names"]["controller"] == "MockDafc" and res.order == "delayed"
    with pytest.raises(CosimError):
        cosim.run_scenario("pid")
    monkeypatch.delenv("FJR_FMU_DIR")
    monkeypatch.chdir(tmp_path)  # not in a checkout: target/fmu of the checkout the package is in
    assert cosim.default_fmu_dir() == Path(cosim.__file__).resolve().parents[2] / "target" / "fmu"


def test_fmu_paths_take_the_version_and_the_plant_name(tmp_path):
    """The FMI version and the plant's name (docs/MODEL.md §7.1) pick the files together; a name
    given where the version goes is refused, not taken for a version."""
    p = cosim.fmu_paths(tmp_path, 3, plant="UR5")
    assert p == {"trajectory": tmp_path / "Trajectory-fmi3.fmu", "plant": tmp_path / "UR5-fmi3.fmu",
                 "dafc": tmp_path / "Dafc-fmi3.fmu", "mfpic": tmp_path / "Mfpic-fmi3.fmu"}
    assert cosim.fmu_paths(tmp_path, plant="UR5")["plant"] == tmp_path / "UR5.fmu"
    assert cosim.scenario_fmus("mfpic", tmp_path, 3, plant="UR5") == (
        tmp_path / "Trajectory-fmi3.fmu", tmp_path / "Mfpic-fmi3.fmu", tmp_path / "UR5-fmi3.fmu")
    with pytest.raises(CosimError, match="fmi_version must be 2 or 3, got 'UR5'"):
        cosim.fmu_paths(tmp_path, "UR5")

def test_expand_params():
    known = {"alpha[1]", "alpha[2]", "kp", "yhat0[1,1]", "yhat0[1,2]", "yhat0[2,1]", "yhat0[2,2]"}
    assert expand_params({"alpha": [1, 2], "kp": 3}, known) == {"alpha[1]": 1, "alpha[2]": 2, "kp": 3}
    assert expand_params({"yhat0": [[1, 2], [3, 4]]}, known)["yhat0[2,1]"] == 3
    with pytest.raises(CosimError, match="close matches"):
        expand_params({"kpp": 1}, known)
    with pytest.raises(CosimError, match="not a variable"):
        expand_params({"alpha": [1, 2, 3]}, known)


def test_setup_errors(mocks, tmp_path):
    with pytest.raises(CosimError, match="unknown variable"):
        simulate_loop(mocks["trajectory"], mocks["dafc"], mocks["plant"], stop_time=0.1, step=0.01, controller_params={"alpha": 3})
    with pytest.raises(CosimError, match="whole number"):
        simulate_loop(mocks["trajectory"], mocks["dafc"], mocks["plant"], stop_time=0.105, step=0.01)
    with pytest.raises(CosimError, match="order"):
        simulate_loop(mocks["trajectory"], mocks["dafc"], mocks["plant"], order="gauss-seidel")
    with pytest.raises(CosimError, match="not found"):
        simulate_loop(tmp_path / "nope.fmu", mocks["dafc"], mocks["plant"], stop_time=0.1, step=0.01)
    with pytest.raises(CosimError, match="causality"):
        simulate_loop(mocks["trajectory"], mocks["dafc"], mocks["plant"], stop_time=0.1, step=0.01, plant_params={"q[1]": 1.0})
    # the connections come from the SSP beside the controller: none there, a clear error
    with pytest.raises(CosimError, match="SSP not found"):
        simulate_loop(mocks["trajectory"], mocks["trajectory"], mocks["plant"], stop_time=0.1, step=0.01)
    # an SSP that does not fit the FMUs it is given: the trajectory as "controller" has q_ref[1] as an output
    ssp = loop_ssp(mocks["dafc"])
    with pytest.raises(CosimError, match="controller.q_ref\\[1\\] does not connect a Real output to a Real input"):
        simulate_loop(mocks["trajectory"], mocks["trajectory"], mocks["plant"], stop_time=0.1, step=0.01, ssp=ssp)


def _loop_with(mocks, tmp_path, conns):
    ssp = mockfmu.write_ssp(tmp_path / "loop.ssp", conns)
    return simulate_loop(mocks["trajectory"], mocks["dafc"], mocks["plant"], stop_time=0.1, step=0.01, ssp=ssp)


def test_ssp_checked_against_the_fmus(mocks, tmp_path):
    conns = mockfmu.loop_connections("dafc")
    with pytest.raises(CosimError, match="controller inputs with no connection: \\['dq\\[2\\]'\\]"):
        _loop_with(mocks, tmp_path, [c for c in conns if c[3] != "dq[2]"])
    with pytest.raises(CosimError, match="two sources"):
        _loop_with(mocks, tmp_path, conns + [("trajectory", "q_ref[1]", "controller", "q[1]")])
    with pytest.raises(CosimError, match="Real output to a Real input"):
        _loop_with(mocks, tmp_path, conns + [("plant", "v[1]", "controller", "kp")])
    with pytest.raises(CosimError, match="v\\[i\\] must all come from the controller"):
        _loop_with(mocks, tmp_path, [c for c in conns if c[2] != "plant"])
    with pytest.raises(CosimError, match="no connections"):
        _loop_with(mocks, tmp_path, [])
    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    with pytest.raises(CosimError, match="not an SSP"):
        simulate_loop(mocks["trajectory"], mocks["dafc"], mocks["plant"], stop_time=0.1, step=0.01, ssp=bad)


@pytest.mark.parametrize("engine", cosim.ENGINES)
def test_fmu_error_propagates_and_cleans_up(mocks, monkeypatch, engine):
    import fmpy
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    from fjrobot import direct

    extracted = []
    real_extract = fmpy.extract

    def spy(*a, **k):
        d = real_extract(*a, **k)
        extracted.append(str(d))
        return d

    monkeypatch.setattr(fmpy, "extract", spy)
    res = run(mocks, "sample-hold", n_steps=5, engine=engine)
    assert res.time.size == 6 and res.info["engine"] == engine
    assert len(extracted) == 3 and not any(os.path.exists(d) for d in extracted)

    # a wrong communication point: the mock's fmi2DoStep returns fmi2Error -> exception, and
    # the instances are still freed and the extracted folders removed
    extracted.clear()
    if engine == "reference":
        orig = FMU2Slave.doStep
        monkeypatch.setattr(FMU2Slave, "doStep", lambda self, t, h, *a: orig(self, t + 0.5, h, *a))
    else:  # the direct engine calls the raw function it bound
        orig_init = direct.RawFmi.__init__

        def late_clock(self, slave, fmi_version):
            orig_init(self, slave, fmi_version)
            raw = self.do_step
            self.do_step = lambda c, t, h, flag: raw(c, ctypes.c_double(t.value + 0.5), h, flag)

        monkeypatch.setattr(direct.RawFmi, "__init__", late_clock)
    with pytest.raises(FMICallException, match="fmi2DoStep"):
        simulate_loop(mocks["trajectory"], mocks["dafc"], mocks["plant"], stop_time=0.1, step=0.01, engine=engine)
    assert len(extracted) == 3 and not any(os.path.exists(d) for d in extracted)


@pytest.mark.parametrize("case", ["sample-hold", "delayed", "delayed-ns", "phi", "phi-delayed", "record", "mfpic",
                                  "zero-steps"])
def test_direct_engine_equals_the_reference_engine_bit_for_bit(mocks, case):
    """The default engine (direct.py: raw calls into one row per point) and the reference engine
    (per-FMU buffers, fmpy's wrappers) give the same names in the same order and the same bits."""
    kw: dict = {"order": "delayed" if "delayed" in case else "sample-hold"}
    if case == "delayed-ns":
        kw["time_grid"] = "ns"
    if case.startswith("phi"):
        kw["phi"] = lambda t: np.array([math.sin(7 * t), 0.5])
    if case == "record":
        kw["record"] = {"controller": ["kp"], "plant": ["c", "v[1]"], "trajectory": ["t_f"]}
    ctrl = "mfpic" if case == "mfpic" else "dafc"
    n = 0 if case == "zero-steps" else 600  # more than two blocks of direct.BLOCK
    order = kw.pop("order")
    calls: dict[str, list] = {"reference": [], "direct": []}
    ref = run(mocks, order, ctrl, n_steps=n, engine="reference", progress_every=7,
              progress=lambda t, t_end: calls["reference"].append((t, t_end)), **kw)
    new = run(mocks, order, ctrl, n_steps=n, progress_every=7, progress=lambda t, t_end: calls["direct"].append((t, t_end)),
              **kw)
    assert (ref.info["engine"], new.info["engine"]) == ("reference", "direct")
    assert calls["direct"] == calls["reference"] and len(calls["direct"]) == 1 + -(-n // 7)
    assert list(new.values) == list(ref.values)
    assert new.time.tobytes() == ref.time.tobytes()
    for name in ref.values:
        assert new[name].tobytes() == ref[name].tobytes(), name
    with pytest.raises(CosimError, match="engine"):
        run(mocks, order, ctrl, n_steps=1, engine="fast")


def test_shared_unpacking_unpacks_each_fmu_once_and_removes_it_at_the_end(mocks, monkeypatch):
    import fmpy

    extracted = []
    real_extract = fmpy.extract
    monkeypatch.setattr(fmpy, "extract", lambda *a, **k: extracted.append(str(real_extract(*a, **k))) or extracted[-1])
    with cosim.shared_unpacking():
        first = run(mocks, "sample-hold", n_steps=20)
        with cosim.shared_unpacking():  # nested: the outer block's folders
            second = run(mocks, "delayed", n_steps=20)
        third = run(mocks, "sample-hold", n_steps=20)
        assert len(extracted) == 3 and all(os.path.isdir(d) for d in extracted)
    assert not any(os.path.exists(d) for d in extracted)
    assert first["plant.q[1]"].tobytes() == third["plant.q[1]"].tobytes()
    assert second.order == "delayed"
    run(mocks, "sample-hold", n_steps=2)  # outside the block: unpacked again, removed at once
    assert len(extracted) == 6 and not any(os.path.exists(d) for d in extracted)


def test_long_run_speed(mocks):
    # 15,000 steps, the paper's run length: the master's own overhead must stay small
    res = run(mocks, "sample-hold", n_steps=15000, h=1e-3)
    assert res.time.size == 15001
    assert res.wall_time < 10.0, res.wall_time
    print(f"mock 15000-step loop: {res.wall_time:.2f} s")
