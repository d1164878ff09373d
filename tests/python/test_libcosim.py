"""The same three FMUs coupled by libcosim (libcosimpy) and by the fmpy master agree.

libcosim exchanges values only between steps (Jacobi), like cosim.py's "delayed" order, and keeps
time in integer nanoseconds (doStep(t_k, t_k+1 - t_k) with t_k = k*h_ns/1e9). With
`time_grid="ns"` the fmpy loop uses the same clock, and the two masters agree bit for bit; with
the default float grid they differ by rounding of the time points only (checked to 1e-9 on q, v,
i_a). At t_0 libcosim evaluates the controller on the other FMUs' outputs *in initialisation
mode*: the project's FMUs compute their outputs there, so this changes nothing, which the
non-trivial start (yhat(0) != 0, q0 != 0, equilibrium start) checks; the mock FMUs do not (their
outputs are only computed after exitInitializationMode), and the mock test pins down exactly that
difference.

libcosim runs in its own process (`python -m fjrobot.libcosim --npz`), so that its FMU loader
and logger never share a process with fmpy's (FMI-NOTES).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mockfmu
from fjrobot.cosim import fmu_paths, simulate_loop
from fjrobot.libcosim import load_npz

pytest.importorskip("libcosimpy")

PATHS = fmu_paths()
REPO = Path(__file__).resolve().parents[2]
N_J = 4


def _needs(*keys):
    missing = [PATHS[k].name for k in keys if not PATHS[k].is_file()]
    return pytest.mark.skipif(bool(missing), reason=f"FMUs missing in {PATHS['plant'].parent}: {missing}")


def run_libcosim(tmp_path: Path, fmu_dir: Path, ctrl: str, stop: float, step: float = 1e-3, preset=None,
                 **params) -> tuple:
    npz = tmp_path / f"libcosim-{ctrl}-{len(list(tmp_path.iterdir()))}.npz"
    cmd = [sys.executable, "-m", "fjrobot.libcosim", "--fmu-dir", str(fmu_dir), "--controller", ctrl,
           "--stop-time", repr(stop), "--step", repr(step), "--npz", str(npz)]
    if preset:
        cmd += ["--preset", preset]
    for role in ("trajectory", "controller", "plant"):
        if params.get(role):
            cmd += [f"--{role}-params", json.dumps(params[role])]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "python"), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    return load_npz(npz), info


def run_fmpy(fmu_dir: Path, ctrl: str, stop: float, step: float = 1e-3, order="delayed", time_grid="ns", preset=None,
             **params):
    p = fmu_paths(fmu_dir)
    return simulate_loop(p["trajectory"], p[ctrl], p["plant"], stop_time=stop, step=step, order=order,
                         time_grid=time_grid, preset=preset, trajectory_params=params.get("trajectory"),
                         controller_params=params.get("controller"), plant_params=params.get("plant"))


def max_rel_diff(a, b, keys) -> dict[str, float]:
    out = {}
    for k in keys:
        scale = max(1.0, float(np.max(np.abs(a[k]))))
        out[k] = float(np.max(np.abs(a[k] - b[k]))) / scale
    return out


def common_keys(a, b):
    return [k for k in a.values if k in b.values]


# ---------------------------------------------------------------------------------------------
# the project's FMUs
# ---------------------------------------------------------------------------------------------

CASES = {
    "dafc-defaults": ("dafc", {}),
    "mfpic-defaults": ("mfpic", {}),
    # a start where v_0 depends on the initial outputs: yhat(0) != 0 and q(0) != 0
    "dafc-nontrivial-start": ("dafc", {"controller": {"yhat0": (np.arange(1, 37).reshape(4, 9) * 0.1).tolist()},
                                       "plant": {"q0": [0.1, 0.2, 0.05, 0.3]}}),
    "mfpic-equilibrium-start": ("mfpic", {"plant": {"start_at_equilibrium": True}}),
    # the SSP's stable preset (presets.py), read by both masters from the same .ssv
    "dafc-stable-preset": ("dafc", {"preset": "stable"}),
}


@_needs("trajectory", "dafc", "mfpic", "plant")
@pytest.mark.parametrize("case", list(CASES))
def test_fmpy_delayed_equals_libcosim(tmp_path, case):
    controller, params = CASES[case]
    stop = 2.0
    lc, info = run_libcosim(tmp_path, PATHS["plant"].parent, controller, stop, **params)
    assert info["input_check"] == 0.0  # libcosim's inputs == the outputs they are connected to
    fm = run_fmpy(PATHS["plant"].parent, controller, stop, **params)
    np.testing.assert_array_equal(fm.time, lc.time)
    keys = common_keys(fm, lc)
    # every recorded variable of the fmpy loop is in the libcosim result
    assert set(fm.values) <= set(lc.values)
    for base in ("q", "v", "i_a"):
        assert fm.vector("plant", base).shape == lc.vector("plant", base).shape == (fm.time.size, N_J)
    diffs = max_rel_diff(fm, lc, keys)
    worst = max(diffs, key=diffs.get)
    assert diffs[worst] <= 1e-9, f"{worst}: {diffs[worst]:.3e}"
    # and in fact bit for bit: same clock, same exchange order, same FMU binaries
    identical = [k for k in keys if np.array_equal(fm[k], lc[k])]
    assert identical == keys, sorted(set(keys) - set(identical))[:10]


@_needs("trajectory", "dafc", "plant")
def test_float_time_grid_differs_from_libcosim_only_by_rounding(tmp_path):
    """cosim.py's default grid t_k = k*h vs libcosim's k*h_ns/1e9: ulp-level time differences,
    visible (not zero) but far below 1e-9 on q, v and i_a after 2 s."""
    lc, _ = run_libcosim(tmp_path, PATHS["plant"].parent, "dafc", 2.0)
    fm = run_fmpy(PATHS["plant"].parent, "dafc", 2.0, time_grid="float")
    assert np.max(np.abs(fm.time - lc.time)) <= 4e-15
    assert not np.array_equal(fm.time, lc.time)  # the grids really differ
    keys = [f"plant.{b}[{i}]" for b in ("q", "v", "i_a") for i in range(1, N_J + 1)]
    diffs = max_rel_diff(fm, lc, keys)
    assert max(diffs.values()) <= 1e-9, diffs


# ---------------------------------------------------------------------------------------------
# mock FMUs: where libcosim's initialisation differs
# ---------------------------------------------------------------------------------------------

MOCK = dict(q_end=[1.0, -0.5], t_f=0.5, kp=20.0, kd=5.0, ki=3.0, use_integral=True, q0=[0.1, 0.0], c=0.3)


@pytest.fixture(scope="module")
def mock_dir(tmp_path_factory):
    if not mockfmu.gcc_available():
        pytest.skip("gcc not available to build mock FMUs")
    d = tmp_path_factory.mktemp("mock-fmu-dir")
    for role, name in (("trajectory", "Trajectory.fmu"), ("dafc", "Dafc.fmu"), ("plant", "Plant.fmu")):
        mockfmu.build(role, d, name)
    mockfmu.write_ssp(d / "ClosedLoop-Dafc.ssp", mockfmu.loop_connections("dafc"))
    return d


def mock_params():
    return {"trajectory": {"q_end": MOCK["q_end"], "t_f": MOCK["t_f"]},
            "controller": {"kp": MOCK["kp"], "kd": MOCK["kd"], "ki": MOCK["ki"], "use_integral": MOCK["use_integral"]},
            "plant": {"q0": MOCK["q0"], "c": MOCK["c"]}}


def mock_libcosim_reference(n_steps: int, h: float, v_init: np.ndarray) -> dict[str, np.ndarray]:
    """The mocks' Jacobi loop with libcosim's start: the plant holds v_init over [t_0, t_1),
    then v_k = the controller's output read after the step to t_k (inputs of t_k-1)."""
    p = MOCK
    q_end, q, dq, z = np.asarray(p["q_end"]), np.asarray(p["q0"], float), np.zeros(2), np.zeros(2)
    traj = lambda t: (q_end * min(max(t / p["t_f"], 0.0), 1.0), q_end / p["t_f"] if t < p["t_f"] else np.zeros(2))  # noqa: E731
    out = lambda u: p["kp"] * (u[0] - u[2]) + p["kd"] * (u[1] - u[3]) + p["ki"] * z  # noqa: E731
    u = (*traj(0.0), q.copy(), dq.copy())
    v = np.asarray(v_init, float)
    rows_q, rows_v = [q.copy()], [v.copy()]
    for k in range(n_steps):
        z = z + h * (u[0] - u[2])
        a = v - p["c"] * dq
        dq = dq + h * a
        q = q + h * dq
        v = out(u)  # state at t_k+1, inputs of t_k
        u = (*traj((k + 1) * h), q.copy(), dq.copy())
        rows_q.append(q.copy())
        rows_v.append(v.copy())
    return {"q": np.array(rows_q), "v": np.array(rows_v)}


def test_mock_libcosim_start_uses_initialisation_mode_outputs(tmp_path, mock_dir):
    """The mocks compute outputs only after exitInitializationMode (in initialisation mode they
    return their start values, 0). libcosim evaluates the controller in initialisation mode, so the
    plant holds v = 0 over [t_0, t_1); the fmpy master evaluates it after initialisation in
    dependency order: v_0 = kp (q_ref - q0) + kd dq_ref = 20 (0 - 0.1) + 5 * 2 = 8 on joint 1.
    From t_1 on both are the same Jacobi loop; the whole difference is that one held value."""
    n, h = 50, 0.01
    lc, info = run_libcosim(tmp_path, mock_dir, "dafc", n * h, step=h, **mock_params())
    fm = run_fmpy(mock_dir, "dafc", n * h, step=h, **mock_params())
    assert info["input_check"] == 0.0
    np.testing.assert_allclose(fm.vector("plant", "v")[0], [8.0, 5.0 * -1.0], atol=1e-12)
    np.testing.assert_array_equal(lc.vector("plant", "v")[0], [0.0, 0.0])
    ref_lc = mock_libcosim_reference(n, h, v_init=np.zeros(2))
    np.testing.assert_allclose(lc.vector("plant", "q"), ref_lc["q"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(lc.vector("plant", "v"), ref_lc["v"], rtol=1e-12, atol=1e-12)
    ref_fm = mock_libcosim_reference(n, h, v_init=fm.vector("plant", "v")[0])
    np.testing.assert_allclose(fm.vector("plant", "q"), ref_fm["q"], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(fm.vector("plant", "v"), ref_fm["v"], rtol=1e-12, atol=1e-12)
