"""The same three FMUs coupled by ecos (ecospy) and by the fmpy master agree.

ecos exchanges values only between steps (Jacobi), like cosim.py's "delayed" order, but keeps its
clock as an accumulated double (t_k+1 = t_k + h) and calls doStep(t_k, h): for h = 1 ms its time
points differ from cosim.py's k*h by rounding (~1e-13 s after 2 s). So:

- h = 1 ms: q, dq, v, i_a and the other recorded values agree to 1e-9 (they differ by ~1e-12).
  The link accelerations ddq[i] are left out of that check: the time rounding, amplified by the
  stiff, almost undamped joint-4 link mode, shows there as ~1e-8 (relative to max(1, |ddq|)),
  exactly as between cosim.py's float and ns grids (see libcosim.py). That it is the clock and
  nothing else is the next point.
- h = 2**-10 s: the accumulated sum is exact, both masters hand the FMUs the same doubles, and
  every recorded value is identical bit for bit, from default and from non-trivial starts (ecos
  evaluates the controller at t_0 on outputs read in initialisation mode; the project's FMUs
  compute their outputs there, so v_0 is the same).
- The only recorded quantity with a different meaning is the DAFC's unconnected direct-feedthrough
  output e[i]: ecos's get_real returns it as read *after* the new inputs were set, cosim.py
  "delayed" as read before, so ecos's row k is cosim.py's row k+1 (exactly, on the exact grid).
  The v the plant got is recorded from the plant's input (ecos's own get_real of controller v is
  the re-read after the sets, not the passed-on value), see ecos.py.

ecos runs in its own process (`python -m fjrobot.ecos --npz`): it loads the FMUs with its own
logger, which must not share a process with fmpy's (FMI-NOTES). Skipped if ecospy or its native
library (libtbb12) does not load, or if the FMUs are missing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fjrobot.cosim import fmu_paths, simulate_loop
from fjrobot.ecos import load_npz

PATHS = fmu_paths()
FMU_DIR = PATHS["plant"].parent
REPO = Path(__file__).resolve().parents[2]
N_J = 4
H_EXACT = 2.0**-10  # a step whose multiples are exact sums: ecos's clock == k*h

_missing = [PATHS[k].name for k in ("trajectory", "dafc", "mfpic", "plant") if not PATHS[k].is_file()]
pytestmark = pytest.mark.skipif(bool(_missing), reason=f"FMUs missing in {FMU_DIR}: {_missing}")


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "python"), os.environ.get("PYTHONPATH", "")]))


@pytest.fixture(scope="module")
def ecos_ok():
    """Probe ecospy in a child process (importing it loads libecosc.so, which needs libtbb.so.12)."""
    proc = subprocess.run([sys.executable, "-m", "fjrobot.ecos", "--check"], capture_output=True, text=True,
                          env=_env(), timeout=120)
    if proc.returncode != 0:
        pytest.skip(f"ecospy probe failed: {proc.stderr.strip()[-500:]}")
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    if not info["ok"]:
        pytest.skip(info["detail"])
    return info["detail"]


def run_ecos(tmp_path: Path, ctrl: str, stop: float, step: float = 1e-3, record_every: int = 1,
             check: bool = True, **params):
    npz = tmp_path / f"ecos-{ctrl}-{len(list(tmp_path.iterdir()))}.npz"
    cmd = [sys.executable, "-m", "fjrobot.ecos", "--fmu-dir", str(FMU_DIR), "--controller", ctrl,
           "--stop-time", repr(stop), "--step", repr(step), "--record-every", str(record_every), "--npz", str(npz)]
    for role in ("trajectory", "controller", "plant"):
        if params.get(role):
            cmd += [f"--{role}-params", json.dumps(params[role])]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=300)
    if not check:
        return proc
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    return load_npz(npz), info


def run_fmpy(ctrl: str, stop: float, step: float = 1e-3, **params):
    p = fmu_paths(FMU_DIR)
    return simulate_loop(p["trajectory"], p[ctrl], p["plant"], stop_time=stop, step=step, order="delayed",
                         time_grid="float", trajectory_params=params.get("trajectory"),
                         controller_params=params.get("controller"), plant_params=params.get("plant"))


def rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b))) / max(1.0, float(np.max(np.abs(a))))


def accumulated_clock(n: int, h: float) -> np.ndarray:
    t = np.empty(n + 1)
    t[0] = 0.0
    for k in range(n):
        t[k + 1] = t[k] + h
    return t


def e_keys(res) -> list[str]:
    """The DAFC's direct-feedthrough outputs that no connection passes on: e = q_ref - q and
    de = dq_ref - dq (ecos reads them after the inputs are set, fmpy's Jacobi order before)."""
    return [k for k in res.values if k.startswith(("controller.e[", "controller.de["))]


# ---------------------------------------------------------------------------------------------
# h = 1 ms: equal to 1e-9 (the clocks differ by rounding)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("controller", ["dafc", "mfpic"])
def test_ecos_matches_fmpy_delayed_1ms(tmp_path, ecos_ok, controller):
    stop, h = 2.0, 1e-3
    ec, info = run_ecos(tmp_path, controller, stop, h)
    fm = run_fmpy(controller, stop, h)
    assert info["input_check"] == 0.0  # every connected input == the output it came from
    assert info["time_grid"] == "accumulated"
    # ecos's clock: t_k+1 = t_k + h, ~1e-13 s off k*h after 2 s, not the same doubles
    np.testing.assert_array_equal(ec.time, accumulated_clock(2000, h))
    assert 0.0 < np.max(np.abs(ec.time - fm.time)) <= 2e-13
    assert set(ec.values) == set(fm.values)  # same keys as the fmpy loop records
    for base in ("q", "v", "i_a"):
        assert ec.vector("plant", base).shape == fm.vector("plant", base).shape == (fm.time.size, N_J)
    feedthrough = set(e_keys(fm))
    assert sorted(feedthrough) == sorted(info["read_after_inputs"])
    checked = [k for k in fm.values if k not in feedthrough and not k.startswith("plant.ddq[")]
    diffs = {k: rel_diff(fm[k], ec[k]) for k in checked}
    worst = max(diffs, key=diffs.get)
    assert diffs[worst] <= 1e-9, f"{worst}: {diffs[worst]:.3e}"
    for base in ("q", "dq", "v", "i_a"):
        for i in range(1, N_J + 1):
            assert diffs[f"plant.{base}[{i}]"] <= 1e-11
    # e: ecos's row k (read after the inputs of t_k were set) is the fmpy loop's row k+1
    for k in feedthrough:
        assert ec[k][0] == fm[k][0]
        assert rel_diff(fm[k][1:], ec[k][:-1]) <= 1e-9, k


# ---------------------------------------------------------------------------------------------
# h = 2**-10 s: the same clock, and then bit for bit
# ---------------------------------------------------------------------------------------------

CASES = {
    "dafc-defaults": ("dafc", {}),
    "mfpic-defaults": ("mfpic", {}),
    # a start where v_0 depends on the initial outputs: yhat(0) != 0 and q(0) != 0
    "dafc-nontrivial-start": ("dafc", {"controller": {"yhat0": (np.arange(1, 37).reshape(4, 9) * 0.1).tolist()},
                                       "plant": {"q0": [0.1, 0.2, 0.05, 0.3]}}),
    "mfpic-equilibrium-start": ("mfpic", {"plant": {"start_at_equilibrium": True}}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_ecos_equals_fmpy_delayed_bit_for_bit_on_exact_grid(tmp_path, ecos_ok, case):
    controller, params = CASES[case]
    stop = 2.0
    ec, info = run_ecos(tmp_path, controller, stop, H_EXACT, **params)
    fm = run_fmpy(controller, stop, H_EXACT, **params)
    assert info["input_check"] == 0.0
    np.testing.assert_array_equal(ec.time, fm.time)
    np.testing.assert_array_equal(ec.time, H_EXACT * np.arange(2049))
    assert set(ec.values) == set(fm.values)
    feedthrough = set(e_keys(fm))
    different = sorted(k for k in fm.values if k not in feedthrough and not np.array_equal(fm[k], ec[k]))
    assert different == [], different[:10]
    for k in feedthrough:  # the one-row shift, exactly
        np.testing.assert_array_equal(ec[k][:-1], fm[k][1:])
        assert ec[k][0] == fm[k][0]
    if case == "dafc-nontrivial-start":
        # the parameters reached the FMUs, and the start is not the trivial v_0 = 0
        np.testing.assert_array_equal(ec.vector("plant", "q")[0], [0.1, 0.2, 0.05, 0.3])
        assert np.all(ec.vector("plant", "v")[0] != 0.0)
    if case == "mfpic-equilibrium-start":
        # the Boolean reached the plant: the prismatic joint 3 starts loaded by gravity (tau_s, i_a,
        # theta_m != 0, zero in the default start), and the MFPIC's v_0 is not 0
        for base in ("tau_s", "i_a", "theta_m", "v"):
            assert ec.vector("plant", base)[0, 2] != 0.0, base


# ---------------------------------------------------------------------------------------------
# the wrapper itself
# ---------------------------------------------------------------------------------------------


def test_record_every_subsamples_the_same_run(tmp_path, ecos_ok):
    """record_every=150 over 500 steps: rows at steps 0, 150, 300, 450 and 500, identical to the
    full recording (the steps in between run inside ecos)."""
    full, _ = run_ecos(tmp_path, "dafc", 0.5, 1e-3)
    sub, info = run_ecos(tmp_path, "dafc", 0.5, 1e-3, record_every=150)
    assert info["record_every"] == 150
    rows = [0, 150, 300, 450, 500]
    np.testing.assert_array_equal(sub.time, full.time[rows])
    assert set(sub.values) == set(full.values)
    for k in full.values:
        np.testing.assert_array_equal(sub[k], full[k][rows], err_msg=k)


def test_fmu_error_status_is_not_swallowed(tmp_path, ecos_ok):
    """ecos ignores FMI statuses: with the plant's integration_method = 7 (out of range,
    fmi2SetInteger -> fmi2Error) its init() returns True and the loop runs on with a plant in the
    Error state. ecos.py reads ecos's debug log and raises instead."""
    proc = run_ecos(tmp_path, "dafc", 0.01, 1e-3, check=False, plant={"integration_method": 7})
    assert proc.returncode != 0
    assert "CosimError" in proc.stderr and "fmi2Error fmi2SetInteger" in proc.stderr, proc.stderr[-2000:]
    assert "integration_method" in proc.stderr


def test_unknown_parameter_is_an_error(tmp_path, ecos_ok):
    """ecos only logs a warning for a parameter-set entry that names no variable; ecos.py checks
    the names against the model description first."""
    proc = run_ecos(tmp_path, "dafc", 0.01, 1e-3, check=False, controller={"alhpa": [1, 2, 3, 4]})
    assert proc.returncode != 0
    assert "alhpa" in proc.stderr and "CosimError" in proc.stderr
