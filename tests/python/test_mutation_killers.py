"""Tests written for mutants that survived the rest of the suite (scripts/mutants.py over
tests/mutation/python_mutants.toml; README.md, "Mutation testing"). Each test names the mutant it
kills and checks the behaviour against a value computed by hand or by an independent path."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from fjrobot.cosim import CosimResult
from fjrobot.wiring import whole_steps
from fjrobot.report.evidence import yhat_evidence
from fjrobot.report.metrics import joint_metrics
from fjrobot.report.modelvars import voltage_limits
from fjrobot.report.paper import SCENARIOS
from fjrobot.report.runs import Run
from fjrobot.report.sections import scenario_section


def result(h: float, signals: dict[str, list[float]]) -> CosimResult:
    n = len(next(iter(signals.values())))
    return CosimResult(np.arange(n) * h, {k: np.asarray(v, dtype=float) for k, v in signals.items()}, "sample-hold", h)


def test_error_envelope_thirds_include_the_last_row():
    """Kills envelope-thirds-drop-last-row: 4 rows split [0, 1], [2], [3]; the only error is on
    the last row, so the last third's envelope is 1 (without the last row it would be 0)."""
    res = result(0.1, {"trajectory.q_ref[1]": [0, 0, 0, 1], "plant.q[1]": [0, 0, 0, 0],
                       "plant.v[1]": [0, 0, 0, 0]})
    assert joint_metrics(res, [42.0])[0]["max_abs_e_thirds"] == [0.0, 0.0, 1.0]


def test_scenario_header_gives_the_step_in_milliseconds():
    """Kills step-shown-in-wrong-unit: a 2 ms step reads 'h = 2 ms'."""
    res = result(2e-3, {"trajectory.q_ref[1]": [0, 0, 0], "plant.q[1]": [0, 0, 0], "plant.v[1]": [0, 0, 0]})
    res.info["n_steps"] = 2
    run = Run(SCENARIOS["S1"], status="ok", result=res, wall_time=0.5, metrics=joint_metrics(res, [42.0]))
    md = scenario_section(run, ["rad"])
    assert "h = 2 ms, 2 steps" in md


def test_fuzzy_inputs_of_the_yhat_evidence_are_eq_19():
    """Kills fuzzy-input-x1-from-de: x1 = e + k1 int_e and x2 = de + k1 e (eq. 19, docs/MODEL.md §2)
    from the DAFC's outputs, on values whose maxima differ for every slip of the formula."""
    k1 = 0.4
    e, int_e, de = [0.1, -0.2, 0.05], [1.0, 2.0, -3.0], [10.0, -20.0, 5.0]
    signals = {"controller.e[1]": e, "controller.int_e[1]": int_e, "controller.de[1]": de}
    for l in range(1, 10):
        signals[f"controller.yhat[1,{l}]"] = [0.0, 0.1 * l, 0.3 * l]
    ev = yhat_evidence(result(1e-3, signals), k1)
    j = ev["joints"][0]
    assert j["max_abs_x1"] == pytest.approx(max(abs(a + k1 * b) for a, b in zip(e, int_e)))  # 1.18
    assert j["max_abs_x2"] == pytest.approx(max(abs(d + k1 * a) for a, d in zip(e, de)))  # 20.08


def var(start):
    return SimpleNamespace(start=start)


def test_voltage_limit_precedence_parameter_then_controller_then_plant_then_42():
    """Kills voltage-limit-parameter-ignored: the limit a run's saturation is counted against is
    the v_max set for that run, else the controller's start value, else the plant's v_max[i],
    else 42 V (Table 3)."""
    cvars = {"v_max": var("42")}
    pvars = {"v_max[1]": var("30"), "v_max[2]": var("31")}
    assert voltage_limits(cvars, pvars, 2, {"v_max": 12.0}) == [12.0, 12.0]
    assert voltage_limits(cvars, pvars, 2, None) == [42.0, 42.0]
    assert voltage_limits({}, pvars, 2, None) == [30.0, 31.0]
    assert voltage_limits({}, {}, 2, None) == [42.0, 42.0]
    per_joint = {"v_max[1]": var("5"), "v_max[2]": var("6")}
    assert voltage_limits(per_joint, pvars, 2, {"v_max[2]": 7.0}) == [5.0, 7.0]


@pytest.mark.parametrize("span,h,n", [(0.3, 0.1, 3), (0.7, 0.1, 7), (15.0, 1e-3, 15000), (1.0, 0.2e-3, 5000)])
def test_whole_steps_rounds_spans_that_are_not_exact_in_binary(span, h, n):
    """Kills steps-truncated-not-rounded: 0.3 / 0.1 = 2.9999999999999996 and 0.7 / 0.1 =
    6.999999999999999 in binary; both are whole numbers of steps and must count as 3 and 7."""
    assert whole_steps(span, h) == n


def test_whole_steps_refuses_a_span_between_steps():
    assert whole_steps(0.35, 0.1) is None


def test_cli_simulate_prints_the_largest_absolute_error_and_voltage(tmp_path, monkeypatch, capsys):
    """Kills cli-prints-signed-max-error: `fjrobot simulate` prints max |e| and max |v| per joint;
    here the error's peak is negative (e = q_ref - q = -0.5) and the voltage's too (-7 V). The loop
    itself is replaced by a recorded result, so only the printing is under test."""
    import fjrobot.simulate as sim

    for name in ("Trajectory.fmu", "Dafc.fmu", "Plant.fmu"):
        (tmp_path / name).write_bytes(b"")
    res = result(1e-3, {"trajectory.q_ref[1]": [0.0, 0.1, 0.2], "plant.q[1]": [0.0, 0.0, 0.7],
                        "plant.v[1]": [1.0, -7.0, 3.0]})
    monkeypatch.setattr(sim, "simulate_loop", lambda *a, **k: res)
    rc = sim.simulate("dafc", tmp_path, stop_time=0.002, step=1e-3, order="sample-hold", controller_params={},
                      plant_params={}, csv=None, plot=None)
    assert rc == 0
    assert "joint 1: max |e| 0.5, max |v| 7 V" in capsys.readouterr().out
