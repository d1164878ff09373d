"""Every number the report prints, against values computed by hand on a synthetic result.

The signals are short and chosen so that each metric has a hand-computable value that differs
from the likely slips: RMS against mean |x|, e = q_ref - q against q - q_ref, saturation counted
over the held rows only (v_k is held over [t_k, t_k+1); the last row is not held), the first
saturation time, peaks of current and voltage with their sign, and the ratios to the paper.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fjrobot.cosim import CosimResult
from fjrobot.report.evidence import firing_strengths
from fjrobot.report.fmt import num
from fjrobot.report.metrics import joint_metrics
from fjrobot.report.paper import SCENARIOS
from fjrobot.report.runs import Run
from fjrobot.report.sections import scenario_section

H = 0.5
T = np.arange(5) * H  # 0, 0.5, 1, 1.5, 2
SIGNALS = {
    # joint 1: e = q_ref - q = 0, -0.5, 1, 0, 0
    "trajectory.q_ref[1]": [0, 1, 2, 3, 4], "plant.q[1]": [0, 1.5, 1, 3, 4],
    # joint 2: e = 0, -0.6, 0.3, 0, 0
    "trajectory.q_ref[2]": [0, 0, 0, 0, 0], "plant.q[2]": [0, 0.6, -0.3, 0, 0],
    # v_max = 10: joint 1 saturates on rows 1 and 2 (row 4 is not held), joint 2 never
    "plant.v[1]": [0, 10, -10, 5, 10], "plant.v[2]": [1, -3, 2, 0, 0],
    "plant.i_a[1]": [0, 3, -4, 0, 0], "plant.i_a[2]": [0, 0, 0, 0, 2],
}


def synthetic() -> CosimResult:
    return CosimResult(T.copy(), {k: np.asarray(v, dtype=float) for k, v in SIGNALS.items()}, "sample-hold", H)


@pytest.fixture(scope="module")
def metrics():
    return joint_metrics(synthetic(), [10.0, 10.0])


def test_tracking_error_is_q_ref_minus_q(metrics):
    m1, m2 = metrics
    assert m1["max_e_signed"] == 1.0 and m1["max_abs_e"] == 1.0 and m1["t_max_e"] == 1.0
    assert m2["max_e_signed"] == -0.6 and m2["max_abs_e"] == 0.6 and m2["t_max_e"] == 0.5
    assert m1["final_e"] == 0.0


def test_rms_is_the_root_mean_square(metrics):
    m1, m2 = metrics
    assert m1["rms_e"] == pytest.approx(math.sqrt((0.25 + 1.0) / 5))  # 0.5; mean |e| would be 0.3
    assert m2["rms_e"] == pytest.approx(0.3)  # sqrt((0.36 + 0.09) / 5); mean |e| would be 0.18
    assert m1["rms_v"] == pytest.approx(math.sqrt(65.0))  # (100 + 100 + 25 + 100) / 5
    assert m2["rms_v"] == pytest.approx(math.sqrt(2.8))
    assert m1["rms_i"] == pytest.approx(math.sqrt(5.0))  # (9 + 16) / 5
    assert m2["rms_i"] == pytest.approx(math.sqrt(0.8))


def test_peaks_keep_their_sign(metrics):
    m1, m2 = metrics
    assert (m1["peak_v_signed"], m1["peak_abs_v"]) == (10.0, 10.0)  # the first of the equal peaks
    assert (m2["peak_v_signed"], m2["peak_abs_v"]) == (-3.0, 3.0)
    assert (m1["max_i_signed"], m1["max_abs_i"], m1["t_max_i"]) == (-4.0, 4.0, 1.0)
    assert (m2["max_i_signed"], m2["max_abs_i"], m2["t_max_i"]) == (2.0, 2.0, 2.0)


def test_saturation_over_the_held_rows(metrics):
    m1, m2 = metrics
    assert m1["t_sat"] == 1.0 and m1["frac_sat"] == 0.5 and m1["first_sat"] == 0.5
    assert m2["t_sat"] == 0.0 and m2["frac_sat"] == 0.0 and m2["first_sat"] is None
    # a limit just above the peak: no saturation; tol counts |v| >= v_max - tol
    assert joint_metrics(synthetic(), [10.5, 10.0])[0]["t_sat"] == 0.0
    assert joint_metrics(synthetic(), [10.0 + 1e-10, 10.0])[0]["t_sat"] == 1.0


def test_error_envelope_in_thirds(metrics):
    # rows split as [0, 1], [2, 3], [4]
    assert metrics[0]["max_abs_e_thirds"] == [0.5, 1.0, 0.0]


def test_scenario_table_prints_the_numbers_and_the_ratio_to_the_paper(metrics):
    res = synthetic()
    m = [dict(x) for x in metrics]
    m[0]["max_abs_e"], m[0]["max_e_signed"] = 0.098, -0.098  # twice the paper's 0.049 for joint 1
    run = Run(SCENARIOS["S1"], status="ok", result=res, wall_time=1.0, metrics=m)
    res.info["n_steps"] = 4
    md = scenario_section(run, ["rad", "m"])
    rows = [r for r in md.splitlines() if r.startswith("| 1 |") or r.startswith("| 2 |")]
    c1 = [c.strip() for c in rows[0].strip("|").split("|")]
    assert c1[1:5] == ["0.098 rad", "-0.098 rad", "0.049 rad", "2×"]
    assert c1[5:8] == ["1", "0.5 rad", "-4"]  # t at max, RMS e, signed max i_a
    assert c1[8] == "0.61"  # the paper's current
    assert c1[9:12] == ["10", num(math.sqrt(65.0)), num(math.sqrt(5.0))]
    assert c1[12:] == ["1 (50.0 %)", "0.5"]
    c2 = [c.strip() for c in rows[1].strip("|").split("|")]
    assert c2[3:5] == ["-0.069 m", num(0.6 / 0.069, 3) + "×"]
    # the synthetic run is shorter than the paper's 15 s: the section says so
    assert f"This run stops at {res.time[-1]:g} s, before the paper's 15 s" in md
    assert c2[12:] == ["0 (0.0 %)", "—"]


def test_firing_strengths_from_the_adaptation_increments():
    """psi_l = delta yhat_l / sum delta yhat (law (31), sum psi = 1); NaN where nothing moved."""
    psi = np.array([[0.7, 0.2, 0.1], [0.25, 0.25, 0.5]])
    gain = np.array([2.0, -3.0])  # h alpha X^T P2 per step, any sign
    Y = np.zeros((3, 1, 3))
    Y[1, 0] = Y[0, 0] + gain[0] * psi[0]
    Y[2, 0] = Y[1, 0] + gain[1] * psi[1]
    got = firing_strengths(np.concatenate([Y, Y[-1:]]))
    np.testing.assert_allclose(got[:2, 0], psi, rtol=1e-13)
    assert np.isnan(got[2, 0]).all()
