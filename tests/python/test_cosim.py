"""The project's FMUs in the closed loop, checked against the independent Python oracles.

Skips unless $FJR_FMU_DIR (default <repo>/target/fmu) holds Trajectory.fmu, Dafc.fmu and
Plant.fmu; the MFPIC tests also need Mfpic.fmu. Checks:
- model descriptions validate (fmpy) and carry the docs/MODEL.md §7 names;
- trajectory outputs == transcriptions.Trajectory;
- controller outputs == transcriptions.Dafc / Mfpic fed with the inputs the master recorded,
  in both exchange orders (the delayed order with its one-step-delay semantics);
- plant outputs: tau_s = K(r theta_m - q), ddq == Pinocchio's D^-1(tau_s - C dq - g), and one
  communication step of the plant == a tight stiff integration (scipy Radau) of the model of docs/MODEL.md
  with the voltage held;
- the full 15 s paper scenario S1 runs (marked slow).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from oracles import transcriptions as tr
from fjrobot.cosim import fmu_paths, simulate_loop

PATHS = fmu_paths()


def _needs(*keys):
    missing = [PATHS[k].name for k in keys if not PATHS[k].is_file()]
    return pytest.mark.skipif(bool(missing), reason=f"FMUs missing in {PATHS['plant'].parent}: {missing}")


needs_loop = _needs("trajectory", "dafc", "plant")
needs_mfpic = _needs("trajectory", "mfpic", "plant")
needs_trajectory = _needs("trajectory")

N_J = 4
H = 1e-3


def idx(base, n=N_J):
    return [f"{base}[{i}]" for i in range(1, n + 1)]


def run(controller="dafc", stop=1.0, order="sample-hold", **kw):
    return simulate_loop(PATHS["trajectory"], PATHS[controller], PATHS["plant"], stop_time=stop, step=H, order=order, **kw)


@pytest.fixture(scope="module")
def dafc_sh():
    return run("dafc", 1.5, "sample-hold")


@pytest.fixture(scope="module")
def dafc_delayed():
    return run("dafc", 1.5, "delayed")


def inputs_of(res, names):
    return [res.vector("controller", b) for b in names]


def dafc_oracle(res, order, **params):
    q_ref, dq_ref, q, dq = inputs_of(res, ("q_ref", "dq_ref", "q", "dq"))
    c = tr.Dafc(n=N_J, h=res.step, **params)
    if order == "sample-hold":
        return c.run(q_ref, dq_ref, q, dq)
    # delayed: outputs read at t_{k+1} come from the state at t_{k+1} and the inputs of t_k
    N = q.shape[0]
    out = {"v": np.zeros((N, N_J)), "e": np.zeros((N, N_J)), "yhat": np.zeros((N, N_J, 9))}
    o = c.outputs(q_ref[0], dq_ref[0], q[0], dq[0])
    for key in out:
        out[key][0] = o[key]
    for k in range(N - 1):
        c.outputs(q_ref[k], dq_ref[k], q[k], dq[k])
        c.do_step()
        o = c.outputs(q_ref[k], dq_ref[k], q[k], dq[k])
        for key in out:
            out[key][k + 1] = o[key]
    return out


def assert_close_scaled(actual, expected, rtol=1e-9, name=""):
    scale = max(1.0, float(np.abs(expected).max()))
    err = float(np.abs(actual - expected).max())
    assert err <= rtol * scale, f"{name}: max |diff| {err:.3e} > {rtol:.0e} * {scale:.3e}"


# ---------------------------------------------------------------------------------------------
# model descriptions
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["trajectory", "dafc", "plant", "mfpic"])
def test_model_description_validates_and_has_spec_names(key):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    path = PATHS[key]
    if not path.is_file():
        pytest.skip(f"{path} missing")
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    by = {v.name: v for v in md.modelVariables}

    def has(names, causality):
        for nm in names:
            assert nm in by, f"{path.name}: no variable {nm}"
            assert by[nm].causality == causality, f"{path.name}: {nm} is {by[nm].causality}, not {causality}"

    if key == "trajectory":
        has(idx("q_ref") + idx("dq_ref") + idx("ddq_ref"), "output")
        has(idx("q_start") + idx("q_end") + ["t_f"], "parameter")
    elif key == "dafc":
        has(idx("q_ref") + idx("dq_ref") + idx("q") + idx("dq"), "input")
        has(idx("v") + idx("e") + [f"yhat[{i},{l}]" for i in range(1, 5) for l in range(1, 10)], "output")
        has(["kp", "kd", "k1", "sigma", "v_max", "Q[1,1]", "Q[1,2]", "Q[2,2]"] + idx("alpha"), "parameter")
        has([f"yhat0[{i},{l}]" for i in range(1, 5) for l in range(1, 10)], "parameter")
    elif key == "mfpic":
        has(idx("q_ref") + idx("dq_ref") + idx("q") + idx("dq") + idx("tau_s") + idx("dtheta_m"), "input")
        has(idx("v") + idx("tau_d"), "output")
    else:
        has(idx("v") + idx("phi"), "input")
        has(sum((idx(b) for b in ("q", "dq", "theta_m", "dtheta_m", "i_a", "tau_s", "ddq")), []), "output")
        has(sum((idx(b) for b in ("K", "r", "J", "B", "R", "L", "Kb", "Km")), []), "parameter")
        has(sum((idx(b) for b in ("q0", "dq0", "theta_m0", "dtheta_m0", "i_a0")), []), "parameter")


# ---------------------------------------------------------------------------------------------
# trajectory and DAFC against the transcriptions
# ---------------------------------------------------------------------------------------------


@needs_trajectory
@pytest.mark.parametrize("t_f,q_start,q_end", [(None, None, None), (2.0, [0.1, -0.2, 0.0, 1.0], [1.0, 0.5, 0.25, -1.0])])
def test_trajectory_fmu_alone_matches_transcription(t_f, q_start, q_end):
    from fmpy import simulate_fmu

    start = {}
    if t_f is not None:
        start = {"t_f": t_f, **{f"q_start[{i + 1}]": x for i, x in enumerate(q_start)}, **{f"q_end[{i + 1}]": x for i, x in enumerate(q_end)}}
    out = simulate_fmu(str(PATHS["trajectory"]), stop_time=16.0, output_interval=0.01, start_values=start)
    oracle = tr.Trajectory() if t_f is None else tr.Trajectory(q_start, q_end, t_f)
    ref = oracle.run(out["time"])
    for key in ("q_ref", "dq_ref", "ddq_ref"):
        got = np.column_stack([out[f"{key}[{i}]"] for i in range(1, N_J + 1)])
        np.testing.assert_allclose(got, ref[key], rtol=1e-12, atol=1e-14, err_msg=key)


@needs_loop
def test_trajectory_outputs_match_transcription(dafc_sh):
    ref = tr.Trajectory().run(dafc_sh.time)
    for key in ("q_ref", "dq_ref", "ddq_ref"):
        np.testing.assert_allclose(dafc_sh.vector("trajectory", key), ref[key], rtol=1e-12, atol=1e-14, err_msg=key)


@needs_loop
def test_dafc_sample_hold_matches_transcription(dafc_sh):
    ref = dafc_oracle(dafc_sh, "sample-hold")
    assert_close_scaled(dafc_sh.vector("controller", "v"), ref["v"], name="v")
    assert_close_scaled(dafc_sh.vector("controller", "e"), ref["e"], name="e")
    assert_close_scaled(dafc_sh.matrix("controller", "yhat"), ref["yhat"], name="yhat")
    # the loop did something: the controller moved the robot along the trajectory
    assert np.abs(ref["v"]).max() > 1e-3
    # sample-and-hold: the plant holds exactly the v the controller output at the same t_k
    np.testing.assert_array_equal(dafc_sh.vector("plant", "v"), dafc_sh.vector("controller", "v"))
    np.testing.assert_array_equal(dafc_sh.vector("controller", "q"), dafc_sh.vector("plant", "q"))


@needs_loop
def test_dafc_delayed_matches_transcription_and_differs_slightly(dafc_sh, dafc_delayed):
    ref = dafc_oracle(dafc_delayed, "delayed")
    assert_close_scaled(dafc_delayed.vector("controller", "v"), ref["v"], name="v")
    assert_close_scaled(dafc_delayed.matrix("controller", "yhat"), ref["yhat"], name="yhat")
    dq = np.abs(dafc_delayed.vector("plant", "q") - dafc_sh.vector("plant", "q")).max()
    assert dq > 0.0
    print(f"max |q_delayed - q_sample_hold| over 1.5 s: {dq:.3e}")


@needs_loop
def test_dafc_non_default_parameters():
    params = dict(k1=0.5, kp=2.0, kd=1.5, alpha=[100.0, 300.0, 250.0, 200.0], sigma=0.4, v_max=30.0)
    Q = [[2.0, 0.2], [0.2, 1.0]]
    yhat0 = np.tile(np.linspace(-0.1, 0.1, 9), (4, 1))
    res = run(
        "dafc",
        0.5,
        controller_params=dict(params, **{"Q[1,1]": 2.0, "Q[1,2]": 0.2, "Q[2,2]": 1.0, "yhat0": yhat0}),
        trajectory_params={"q_end": [1.0, -0.5, 0.2, 2.0], "q_start": [0.1, 0.0, 0.0, 0.0], "t_f": 2.0},
    )
    np.testing.assert_allclose(
        res.vector("trajectory", "q_ref"),
        tr.Trajectory([0.1, 0, 0, 0], [1.0, -0.5, 0.2, 2.0], 2.0).run(res.time)["q_ref"],
        rtol=1e-12,
        atol=1e-14,
    )
    ref = dafc_oracle(res, "sample-hold", Q=Q, yhat0=yhat0, **params)
    assert_close_scaled(res.vector("controller", "v"), ref["v"], name="v")
    assert_close_scaled(res.matrix("controller", "yhat"), ref["yhat"], name="yhat")
    # and the parameters mattered: the default oracle does not reproduce this run
    default = dafc_oracle(res, "sample-hold")
    assert np.abs(default["v"] - ref["v"]).max() > 1e-6


# ---------------------------------------------------------------------------------------------
# plant against the Pinocchio reference
# ---------------------------------------------------------------------------------------------


def plant_state(res, k):
    return np.concatenate([res.vector("plant", b)[k] for b in ("q", "dq", "theta_m", "dtheta_m", "i_a")])


@needs_loop
def test_plant_outputs_consistent_with_reference(dafc_sh, scara_ref):
    res = dafc_sh
    q, th = res.vector("plant", "q"), res.vector("plant", "theta_m")
    np.testing.assert_allclose(res.vector("plant", "tau_s"), 750.0 * (0.01 * th - q), rtol=1e-12, atol=1e-9)
    ddq = res.vector("plant", "ddq")
    dq = res.vector("plant", "dq")
    for k in np.linspace(0, res.time.size - 1, 16).astype(int):
        expected = scara_ref.flexible_ddq(q[k], dq[k], th[k])
        assert_close_scaled(ddq[k], expected, rtol=1e-8, name=f"ddq at t={res.time[k]}")
    # at t0 everything is at rest and v0 = 0: link 3 falls freely along z2 (down): ddq3 = +9.81
    assert ddq[0][2] == pytest.approx(9.81, rel=1e-9)
    np.testing.assert_allclose(ddq[0][[0, 1, 3]], 0.0, atol=1e-9)


@needs_loop
def test_plant_step_matches_stiff_reference_integration(dafc_sh, scara_ref):
    from scipy.integrate import solve_ivp

    res = dafc_sh
    v = res.vector("plant", "v")
    states = np.array([plant_state(res, k) for k in range(res.time.size)])
    scale = np.maximum(np.abs(states).max(axis=0), 1e-6)
    for k in [0, 1, 2, 10, 100, 500, 1000, 1400]:
        x0 = states[k]
        sol = solve_ivp(
            lambda t, x: scara_ref.state_derivative(x, v[k]),
            (0.0, H),
            x0,
            method="Radau",
            rtol=1e-11,
            atol=1e-13 * scale,
        )
        assert sol.success
        err = np.abs(sol.y[:, -1] - states[k + 1]) / scale
        assert err.max() < 1e-6, f"step {k}: worst state {int(err.argmax())}, rel err {err.max():.2e}"


# ---------------------------------------------------------------------------------------------
# MFPIC
# ---------------------------------------------------------------------------------------------


@needs_mfpic
@pytest.mark.parametrize("order", ["sample-hold", "delayed"])
def test_mfpic_matches_transcription(order):
    res = run("mfpic", 1.0, order)
    ins = inputs_of(res, ("q_ref", "dq_ref", "q", "dq", "tau_s", "dtheta_m"))
    np.testing.assert_array_equal(res.vector("controller", "tau_s"), res.vector("plant", "tau_s"))
    c = tr.Mfpic(n=N_J, h=H)
    if order == "sample-hold":
        ref = c.run(*ins)
    else:
        N = ins[0].shape[0]
        ref = {"v": np.zeros((N, N_J)), "tau_d": np.zeros((N, N_J))}
        o = c.outputs(*(a[0] for a in ins))
        ref["v"][0], ref["tau_d"][0] = o["v"], o["tau_d"]
        for k in range(N - 1):
            c.outputs(*(a[k] for a in ins))
            c.do_step()
            o = c.outputs(*(a[k] for a in ins))
            ref["v"][k + 1], ref["tau_d"][k + 1] = o["v"], o["tau_d"]
    assert_close_scaled(res.vector("controller", "v"), ref["v"], name="v")
    assert_close_scaled(res.vector("controller", "tau_d"), ref["tau_d"], name="tau_d")
    assert np.abs(ref["tau_d"]).max() > 0


def _has(role_fmu, name):
    from fmpy import read_model_description

    return PATHS[role_fmu].is_file() and any(v.name == name for v in read_model_description(str(PATHS[role_fmu])).modelVariables)


@needs_loop
def test_dafc_int_e_and_de_outputs_are_the_report_s_fuzzy_inputs(dafc_sh):
    """The report's x1 = e + k1 int_e, x2 = de + k1 e (eq. 19) come from the DAFC outputs int_e
    (the forward-Euler integral of e at t_k) and de = dq_ref - dq."""
    if not _has("dafc", "int_e[1]"):
        pytest.skip("the DAFC FMU has no outputs int_e[i], de[i] yet (added by the redesign-layer branch)")
    q_ref, dq_ref, q, dq = inputs_of(dafc_sh, ("q_ref", "dq_ref", "q", "dq"))
    e = q_ref - q
    int_e = np.vstack([np.zeros((1, N_J)), np.cumsum(H * e[:-1], axis=0)])
    assert_close_scaled(dafc_sh.vector("controller", "int_e"), int_e, rtol=1e-12, name="int_e")
    assert_close_scaled(dafc_sh.vector("controller", "de"), dq_ref - dq, rtol=1e-12, name="de")


@needs_mfpic
def test_mfpic_rate_bound_is_a_calculated_parameter_the_run_respects():
    """tau_d_rate_max[i] = G0 (kp s_r + ki s_e), and |dtau_d/dt| never exceeds it."""
    if not _has("mfpic", "tau_d_rate_max[1]"):
        pytest.skip("the MFPIC FMU has no tau_d_rate_max[i] yet (added by the redesign-layer branch)")
    from fmpy import read_model_description

    md = {v.name: v for v in read_model_description(str(PATHS["mfpic"])).modelVariables}
    start = lambda nm: float(md[nm].start)  # noqa: E731
    kp = [1.5 * start(f"kp[{i}]") for i in range(1, N_J + 1)]
    res = run("mfpic", 1.0, "sample-hold", controller_params={"kp": kp, "G0": 0.8},
              record={"controller": [f"tau_d_rate_max[{i}]" for i in range(1, N_J + 1)]})
    bound = res.vector("controller", "tau_d_rate_max")[0]
    want = [0.8 * (kp[j] * start(f"s_r[{j + 1}]") + start(f"ki[{j + 1}]") * start(f"s_e[{j + 1}]")) for j in range(N_J)]
    np.testing.assert_allclose(bound, want, rtol=1e-14)
    rate = np.abs(np.diff(res.vector("controller", "tau_d"), axis=0)) / H
    assert np.all(rate <= bound * (1 + 1e-12))


# ---------------------------------------------------------------------------------------------
# the paper scenario S1, 15 s
# ---------------------------------------------------------------------------------------------


@needs_loop
@pytest.mark.slow
def test_paper_scenario_s1_runs(tmp_path):
    res = run("dafc", 15.0, "sample-hold", csv_path=tmp_path / "s1.csv")
    assert res.time.size == 15001 and res.time[-1] == pytest.approx(15.0)
    for key, arr in res.values.items():
        assert np.all(np.isfinite(arr)), key
    ref = dafc_oracle(res, "sample-hold")
    assert_close_scaled(res.vector("controller", "v"), ref["v"], rtol=1e-8, name="v")
    e = res.vector("controller", "e")
    ia = res.vector("plant", "i_a")
    k = np.abs(e).argmax(axis=0)
    kc = np.abs(ia).argmax(axis=0)
    print(f"S1 wall time {res.wall_time:.1f} s")
    print("max errors   ", [f"{e[k[i], i]:+.4g}" for i in range(N_J)], " paper: 0.049, -0.069, 0.007, 0.005")
    print("max currents ", [f"{ia[kc[i], i]:+.4g}" for i in range(N_J)], " paper: 0.61, 0.53, -3.7, 0.003")
    assert (tmp_path / "s1.csv").stat().st_size > 0


@needs_loop
@pytest.mark.slow
def test_stable_design_matches_a_fine_step_reference_of_the_same_loop():
    """S1 with the stability analysis's design alpha (fixtures/stability-report-h1ms.json, the
    bin's own output), 15 s, against an independent integration of the same sampled loop: the
    plant with the other integrator (classic RK4 instead of ETDRK4) at 1/16 of the default internal
    step. The controller is exact sample-and-hold in both, so they differ only by the plant's
    integration error: RK4's global error scales as h^4, so the reference is 16^4 times more
    accurate than RK4 at the default step, and on a loop that does not amplify errors (the stable
    design) the coarse run's own error stays at its per-step level (measured ~5e-12 rad over 15 s).
    A tolerance of 1e-9 (rad, m) / 1e-7 V leaves room for that and for rounding, and fails for
    any error in the loop's coupling or timing."""
    design = json.loads((Path(__file__).parent / "fixtures" / "stability-report-h1ms.json").read_text())["design"]
    alpha = {"alpha": design["alpha"]}
    coarse = run("dafc", 15.0, "sample-hold", controller_params=alpha)
    fine = run("dafc", 15.0, "sample-hold", controller_params=alpha,
               plant_params={"max_internal_step": 0.5e-3 / 16, "integration_method": 2})
    e = coarse.vector("trajectory", "q_ref") - coarse.vector("plant", "q")
    assert np.abs(e).max() < 0.1  # the stable design tracks (S1 as written: 0.37 rad, 1.2 rad, 0.13 m)
    assert np.abs(coarse.vector("plant", "v")).max() < 42.0  # and never saturates
    np.testing.assert_allclose(coarse.vector("plant", "q"), fine.vector("plant", "q"), rtol=0, atol=1e-9)
    np.testing.assert_allclose(coarse.vector("plant", "dq"), fine.vector("plant", "dq"), rtol=0, atol=1e-7)
    np.testing.assert_allclose(coarse.vector("plant", "v"), fine.vector("plant", "v"), rtol=0, atol=1e-7)


@needs_trajectory
def test_trajectory_fmu_gives_eqs_41_42_at_mid_time():
    """Eqs. (41)-(42) at t = t_f/2 = 7.5 s: half way, pi/4 rad and 0.05 pi m, at the peak velocity."""
    from fmpy import simulate_fmu

    out = simulate_fmu(str(PATHS["trajectory"]), stop_time=7.5, output_interval=0.5, validate=True)
    assert out["time"][-1] == 7.5
    expected = [np.pi / 4, np.pi / 4, 0.05 * np.pi, np.pi / 4]
    for i, q in enumerate(expected, start=1):
        assert abs(out[f"q_ref[{i}]"][-1] - q) <= 1e-12
        assert abs(out[f"dq_ref[{i}]"][-1] - 1.5 * 2 * q / 15.0) <= 1e-12
        assert abs(out[f"ddq_ref[{i}]"][-1]) <= 1e-12


def _run_in_child(controller, order):
    """The closed loop in a fresh Python process; returns every recorded array."""
    import json
    import subprocess
    import sys

    code = (
        "import sys, json, numpy as np; sys.path.insert(0, sys.argv[1]);"
        "from fjrobot.cosim import fmu_paths, simulate_loop; p = fmu_paths();"
        f"r = simulate_loop(p['trajectory'], p['{controller}'], p['plant'], stop_time=1.0, step=1e-3, order='{order}');"
        "print(json.dumps({k: np.asarray(v).tobytes().hex() for k, v in r.values.items()}))"
    )
    import fjrobot

    python_dir = str(Path(fjrobot.__file__).resolve().parents[1])
    out = subprocess.run([sys.executable, "-c", code, python_dir], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@needs_loop
@needs_mfpic
@pytest.mark.parametrize("controller,order", [("dafc", "sample-hold"), ("dafc", "delayed"), ("mfpic", "sample-hold")])
def test_closed_loop_is_deterministic_across_runs_and_processes(controller, order):
    """Two runs in this process and one in another give the same bits for every variable."""
    first, second = run(controller, 1.0, order), run(controller, 1.0, order)
    assert first.values.keys() == second.values.keys()
    for name in first.values:
        assert np.array_equal(first.values[name].view(np.uint64), second.values[name].view(np.uint64)), name
    other = _run_in_child(controller, order)
    assert other.keys() == first.values.keys()
    for name, hexed in other.items():
        assert np.asarray(first.values[name]).tobytes().hex() == hexed, name


@needs_loop
@needs_mfpic
@pytest.mark.parametrize("controller,order,params", [
    ("dafc", "sample-hold", {}), ("dafc", "sample-hold", {"alpha": [16.8, 16.9, 16.6, 31.5]}),
    ("dafc", "delayed", {}), ("mfpic", "sample-hold", {}), ("mfpic", "delayed", {})])
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_direct_engine_gives_the_reference_engine_s_15_s_loop_bit_for_bit(controller, order, params, fmi_version):
    """The default engine (cosim's direct.py: raw FMI calls into one preallocated row per
    communication point) against the reference engine (per-FMU buffers through fmpy's wrappers,
    the loop as it was before): the paper's 15 s loop, every recorded variable, the same bits.
    Under FMI 3.0 (fmi3GetFloat64 / fmi3SetFloat64 of whole arrays, fmi3DoStep) both engines
    give, besides, the bits of the FMI 2.0 loop on the direct engine."""
    paths = fmu_paths(fmi_version=fmi_version)
    if not all(paths[k].is_file() for k in ("trajectory", controller, "plant")):
        pytest.skip(f"FMI {fmi_version}.0 FMUs missing")
    fmus = [paths[k] for k in ("trajectory", controller, "plant")]
    kw = dict(stop_time=15.0, step=H, order=order, controller_params=params or None)
    ref = simulate_loop(*fmus, engine="reference", **kw)
    new = simulate_loop(*fmus, **kw)
    assert (ref.info["engine"], new.info["engine"]) == ("reference", "direct")
    assert new.info["fmi_version"] == fmi_version
    assert list(new.values) == list(ref.values) and new.time.size == 15001
    for name in ref.values:
        assert new[name].tobytes() == ref[name].tobytes(), name
    if fmi_version == 3:
        fmi2 = run(controller, 15.0, order, controller_params=params or None)
        assert fmi2.info["engine"] == "direct" and list(fmi2.values) == list(new.values)
        for name in fmi2.values:
            assert new[name].tobytes() == fmi2[name].tobytes(), name
