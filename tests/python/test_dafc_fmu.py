"""The Dafc FMU alone, through fmpy's FMU2Slave with explicit set / get / doStep (docs/MODEL.md §2, §7).

Skips unless $FJR_FMU_DIR (default <repo>/target/fmu) holds Dafc.fmu. Checks:
- driven with a recorded input sequence (the paper's trajectory plus a synthetic, noisy plant
  response; 1,000 steps at h = 1 ms, errors large enough that every one of the nine rules
  dominates at some step and v saturates), v, e and yhat equal transcriptions.Dafc to 1e-12:
  this pins the sampling semantics (outputs at t_k from the inputs set at t_k, forward Euler
  at the t_k values in doStep);
- reading outputs does not advance the state (direct feedthrough only);
- P[1,1], P[1,2], P[2,2] (calculated parameters) equal scipy's solution of A^T P + P A = -Q for
  several (kp, kd, Q), in initialization mode and after it;
- a Q that is not positive definite, kp <= 0 and the like make fmi2ExitInitializationMode fail
  with a logged message naming the culprit;
- the model description declares v[i] to depend on exactly joint i's q_ref, dq_ref, q, dq;
  e[i] on q_ref[i], q[i]; yhat on nothing; P among the initial unknowns.
"""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from oracles import transcriptions as tr

FMU_DIR = Path(os.environ.get("FJR_FMU_DIR", Path(__file__).resolve().parents[2] / "target" / "fmu"))
DAFC_FMU = FMU_DIR / "Dafc.fmu"
N_J = 4
H = 1e-3
N_STEPS = 1000
TOL = 1e-12

pytestmark = pytest.mark.skipif(not DAFC_FMU.is_file(), reason=f"{DAFC_FMU} missing (run build-fmu)")


@pytest.fixture(scope="module")
def fmu():
    from fmpy import extract, read_model_description

    unzipdir = extract(str(DAFC_FMU))
    md = read_model_description(unzipdir)
    yield {"dir": unzipdir, "md": md, "vr": {v.name: v.valueReference for v in md.modelVariables}}
    shutil.rmtree(unzipdir, ignore_errors=True)


class Slave:
    """One instance, driven by hand: instantiate, set parameters in initialization mode, step."""

    def __init__(self, fmu, name="dafc"):
        from fmpy.fmi2 import FMU2Slave

        self.vr = fmu["vr"]
        md = fmu["md"]
        self.s = FMU2Slave(
            guid=md.guid,
            unzipDirectory=fmu["dir"],
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()

    def set(self, values: dict[str, float]) -> None:
        if values:
            self.s.setReal([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, names: list[str]) -> np.ndarray:
        return np.array(self.s.getReal([self.vr[k] for k in names]))

    def close(self) -> None:
        try:
            self.s.terminate()
        except Exception:
            pass
        self.s.freeInstance()


def names(base: str) -> list[str]:
    return [f"{base}[{i}]" for i in range(1, N_J + 1)]


YHAT = [f"yhat[{i},{l}]" for i in range(1, N_J + 1) for l in range(1, 10)]


def recorded_inputs(seed: int = 7):
    """The paper's trajectory over 1 s, and a synthetic plant response: q = q_ref - e with an
    oscillating error whose amplitude grows from 0 to about 1 (different per joint) plus
    measurement noise; dq independently noisy. Returns arrays of shape (N, 4)."""
    rng = np.random.default_rng(seed)
    t = np.arange(N_STEPS) * H
    traj = tr.Trajectory().run(t)
    amp = np.array([0.9, 1.2, 0.7, 1.5])
    w = 2 * np.pi * np.array([2.3, 1.9, 2.7, 2.1])
    phase = np.array([0.3, 2.0, 4.0, 5.5])
    # The envelope grows from 0: small errors first (the Z-Z rule), large ones later.
    env = (t / t[-1])[:, None]
    err = amp * env * np.sin(w * t[:, None] + phase)
    derr = amp * (env * w * np.cos(w * t[:, None] + phase) + np.sin(w * t[:, None] + phase) / t[-1])
    q = traj["q_ref"] - err + 0.01 * rng.standard_normal((N_STEPS, N_J))
    dq = traj["dq_ref"] - derr + 0.1 * rng.standard_normal((N_STEPS, N_J))
    return traj["q_ref"], traj["dq_ref"], q, dq


def oracle_with_psi(q_ref, dq_ref, q, dq, **params):
    """transcriptions.Dafc stepped by hand, keeping psi (run() does not return it)."""
    c = tr.Dafc(n=N_J, h=H, **params)
    out = {"v": [], "e": [], "yhat": [], "psi": []}
    for k in range(q_ref.shape[0]):
        o = c.outputs(q_ref[k], dq_ref[k], q[k], dq[k])
        for key in out:
            out[key].append(np.array(o[key]))
        c.do_step()
    return {key: np.array(v) for key, v in out.items()}


def drive(slave: Slave, q_ref, dq_ref, q, dq):
    """Master loop: set the inputs at t_k, read the outputs at t_k, doStep(t_k, h)."""
    vr = slave.vr
    in_vrs = [vr[n] for b in ("q_ref", "dq_ref", "q", "dq") for n in names(b)]
    out_vrs = [vr[n] for n in names("v") + names("e") + YHAT]
    state_vrs = [vr[n] for n in names("int_e") + names("de")]
    n = q_ref.shape[0]
    v, e, yhat = np.zeros((n, N_J)), np.zeros((n, N_J)), np.zeros((n, N_J, 9))
    int_e, de = np.zeros((n, N_J)), np.zeros((n, N_J))
    for k in range(n):
        slave.s.setReal(in_vrs, list(np.concatenate([q_ref[k], dq_ref[k], q[k], dq[k]])))
        o = np.array(slave.s.getReal(out_vrs))
        v[k], e[k], yhat[k] = o[:N_J], o[N_J : 2 * N_J], o[2 * N_J :].reshape(N_J, 9)
        o = np.array(slave.s.getReal(state_vrs))
        int_e[k], de[k] = o[:N_J], o[N_J:]
        slave.s.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    return {"v": v, "e": e, "yhat": yhat, "int_e": int_e, "de": de}


def assert_within(actual, expected, name, tol=TOL):
    diff = np.max(np.abs(np.asarray(actual) - np.asarray(expected)))
    assert diff <= tol, f"{name}: max |FMU - transcription| = {diff:.3e} > {tol:g}"


# ---------------------------------------------------------------------------------------------
# recorded inputs against the transcription
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        {},
        {
            "kp": 2.0,
            "kd": 1.5,
            "k1": 0.7,
            "alpha": [150.0, 320.0, 80.0, 610.0],
            "sigma": 0.45,
            "v_max": 12.0,
            "Q": [[2.0, 0.3], [0.3, 0.5]],
            "yhat0": np.linspace(-3.0, 3.0, 36).reshape(4, 9),
        },
    ],
    ids=["defaults", "all-parameters-set"],
)
def test_recorded_inputs_match_transcription(fmu, params):
    q_ref, dq_ref, q, dq = recorded_inputs()
    ref = oracle_with_psi(q_ref, dq_ref, q, dq, **params)

    # The input sequence must exercise what it claims to: every rule dominant somewhere on every
    # joint, and the voltage saturated for a while but not always.
    psi = ref["psi"]  # (N, n, 9)
    for i in range(N_J):
        dominant = set(np.argmax(psi[:, i, :], axis=1).tolist())
        assert dominant == set(range(9)), f"joint {i + 1}: rules dominant {sorted(dominant)}"
    v_max = params.get("v_max", 42.0)
    saturated = np.abs(ref["v"]) == v_max
    assert saturated.any() and not saturated.all()

    slave = Slave(fmu)
    try:
        fmi = {}
        for key in ("kp", "kd", "k1", "sigma", "v_max"):
            if key in params:
                fmi[key] = params[key]
        if "alpha" in params:
            fmi.update(dict(zip(names("alpha"), params["alpha"])))
        if "Q" in params:
            Q = params["Q"]
            fmi.update({"Q[1,1]": Q[0][0], "Q[1,2]": Q[0][1], "Q[2,2]": Q[1][1]})
        if "yhat0" in params:
            fmi.update({f"yhat0[{i + 1},{l + 1}]": params["yhat0"][i, l] for i in range(N_J) for l in range(9)})
        slave.set(fmi)
        slave.s.exitInitializationMode()
        got = drive(slave, q_ref, dq_ref, q, dq)
    finally:
        slave.close()
    assert_within(got["e"], ref["e"], "e")
    assert_within(got["v"], ref["v"], "v")
    assert_within(got["yhat"], ref["yhat"], "yhat")
    # yhat did adapt, by volts, so the comparison is not trivially about zeros.
    assert np.abs(got["yhat"]).max() > 10.0
    # de = dq_ref - dq at t_k; int_e = the forward-Euler integral of e as it stands at t_k
    # (0 at t_0, h e_0 + ... + h e_(k-1) at t_k).
    assert_within(got["de"], dq_ref - dq, "de")
    int_e = np.vstack([np.zeros(N_J), np.cumsum(H * ref["e"][:-1], axis=0)])
    assert_within(got["int_e"], int_e, "int_e")
    assert np.abs(int_e).max() > 1e-2


def test_one_step_delay_is_a_different_sequence(fmu):
    """The same inputs offered one step late (what a master that exchanges values only between
    steps does) give different outputs: the 1e-12 agreement above is specific to sampling at t_k."""
    q_ref, dq_ref, q, dq = (a[:200] for a in recorded_inputs())
    ref = oracle_with_psi(q_ref, dq_ref, q, dq)
    late = [np.vstack([np.zeros((1, N_J)), a[:-1]]) for a in (q_ref, dq_ref, q, dq)]
    slave = Slave(fmu)
    try:
        slave.s.exitInitializationMode()
        got = drive(slave, *late)
    finally:
        slave.close()
    assert np.abs(got["v"] - ref["v"]).max() > 1e-3


def test_reading_outputs_does_not_advance_state(fmu):
    slave = Slave(fmu)
    try:
        slave.s.exitInitializationMode()
        q_ref, dq_ref, q, dq = recorded_inputs()
        for k in range(50):
            slave.set(
                dict(zip(names("q_ref") + names("dq_ref") + names("q") + names("dq"),
                         np.concatenate([q_ref[k], dq_ref[k], q[k], dq[k]])))
            )
            slave.s.doStep(k * H, H)
        at_t = {**dict(zip(names("q"), [0.3, -0.2, 0.05, 1.0])), **dict(zip(names("dq"), [0.0] * 4))}
        slave.set(at_t)
        first = slave.get(names("v") + YHAT)
        for _ in range(5):
            slave.set(dict(zip(names("q"), [-2.0, 2.0, -2.0, 2.0])))
            other = slave.get(names("v") + YHAT)
            # v follows the inputs at once; yhat (state) does not move.
            assert not np.array_equal(other[:N_J], first[:N_J])
            assert np.array_equal(other[N_J:], first[N_J:])
        slave.set(at_t)
        assert np.array_equal(slave.get(names("v") + YHAT), first)
    finally:
        slave.close()


# ---------------------------------------------------------------------------------------------
# P (calculated parameters) and parameter errors
# ---------------------------------------------------------------------------------------------

P_NAMES = ["P[1,1]", "P[1,2]", "P[2,2]"]


@pytest.mark.parametrize(
    "kp,kd,Q",
    [
        (1.0, 1.0, [[1.0, 0.0], [0.0, 1.0]]),
        (2.5, 0.7, [[3.0, 0.4], [0.4, 0.5]]),
        (0.05, 8.0, [[1.0, -0.9], [-0.9, 1.0]]),
        (400.0, 40.0, [[10.0, 2.0], [2.0, 0.5]]),
        (1e-3, 1e-3, [[1e-3, 0.0], [0.0, 2.0]]),
    ],
)
def test_p_equals_scipy_lyapunov_solution(fmu, kp, kd, Q):
    A = np.array([[0.0, 1.0], [-kp, -kd]])
    Qm = np.array(Q)
    # solve_continuous_lyapunov(a, q) solves a X + X a^H = q: a = A^T, q = -Q gives (28).
    P = scipy.linalg.solve_continuous_lyapunov(A.T, -Qm)
    assert np.allclose(A.T @ P + P @ A, -Qm, rtol=0, atol=1e-9 * np.abs(P).max())
    want = np.array([P[0, 0], P[0, 1], P[1, 1]])
    slave = Slave(fmu)
    try:
        slave.set({"kp": kp, "kd": kd, "Q[1,1]": Q[0][0], "Q[1,2]": Q[0][1], "Q[2,2]": Q[1][1]})
        in_init = slave.get(P_NAMES)
        slave.s.exitInitializationMode()
        after = slave.get(P_NAMES)
    finally:
        slave.close()
    np.testing.assert_allclose(in_init, want, rtol=1e-12, atol=0)
    assert np.array_equal(in_init, after)
    np.testing.assert_allclose(in_init, tr.lyapunov_P(kp, kd, Qm)[[0, 0, 1], [0, 1, 1]], rtol=1e-12, atol=0)


def test_default_p(fmu):
    slave = Slave(fmu)
    try:
        slave.s.exitInitializationMode()
        # kp = kd = 1, Q = I: p12 = 1/2, p22 = 1, p11 = 3/2.
        assert list(slave.get(P_NAMES)) == [1.5, 0.5, 1.0]
    finally:
        slave.close()


@pytest.mark.parametrize(
    "values,says",
    [
        ({"Q[1,2]": 2.0}, "must be positive definite"),  # Q = [[1, 2], [2, 1]]: indefinite
        ({"Q[1,1]": -1.0}, "must be positive definite"),
        ({"Q[1,1]": 0.0, "Q[1,2]": 0.0}, "must be positive definite"),  # semidefinite
        ({"kp": 0.0}, "`kp`"),
        ({"kp": -1.0}, "`kp`"),
        ({"kd": -0.5}, "`kd`"),
        ({"k1": 0.0}, "`k1`"),
        ({"alpha[2]": -600.0}, "`alpha[2]`"),
        ({"v_max": 0.0}, "`v_max`"),
    ],
    ids=lambda x: str(x),
)
def test_bad_parameters_fail_exit_initialization_with_a_message(fmu, capsys, values, says):
    from fmpy.fmi1 import FMICallException

    slave = Slave(fmu)
    try:
        slave.set(values)
        capsys.readouterr()
        with pytest.raises(FMICallException):
            slave.s.exitInitializationMode()
        out = capsys.readouterr().out
    finally:
        slave.s.freeInstance()
    assert "[ERROR]" in out and "fmi2ExitInitializationMode" in out and says in out, out


# ---------------------------------------------------------------------------------------------
# model description: dependencies
# ---------------------------------------------------------------------------------------------


def test_declared_dependencies_are_decentralized(fmu):
    root = ET.parse(Path(fmu["dir"]) / "modelDescription.xml").getroot()
    variables = root.find("ModelVariables").findall("ScalarVariable")
    name_of = {k + 1: sv.get("name") for k, sv in enumerate(variables)}
    outputs = root.find("ModelStructure").find("Outputs").findall("Unknown")
    deps = {}
    for u in outputs:
        attr = u.get("dependencies")
        assert attr is not None, f"{name_of[int(u.get('index'))]}: no dependencies attribute (= all inputs)"
        deps[name_of[int(u.get("index"))]] = {name_of[int(d)] for d in attr.split()}
    expected_outputs = set(names("v") + names("e") + names("int_e") + names("de") + YHAT)
    assert set(deps) == expected_outputs
    for i in range(1, N_J + 1):
        assert deps[f"v[{i}]"] == {f"q_ref[{i}]", f"dq_ref[{i}]", f"q[{i}]", f"dq[{i}]"}
        assert deps[f"e[{i}]"] == {f"q_ref[{i}]", f"q[{i}]"}
        assert deps[f"de[{i}]"] == {f"dq_ref[{i}]", f"dq[{i}]"}
        assert deps[f"int_e[{i}]"] == set()  # a state: the integral up to the communication point
        for l in range(1, 10):
            assert deps[f"yhat[{i},{l}]"] == set()
    initial = {name_of[int(u.get("index"))] for u in root.find("ModelStructure").find("InitialUnknowns")}
    assert initial == expected_outputs | set(P_NAMES)
    by_name = {sv.get("name"): sv for sv in variables}
    for p in P_NAMES:
        assert by_name[p].get("causality") == "calculatedParameter"
        assert by_name[p].get("initial") == "calculated"
        assert by_name[p].find("Real").get("start") is None
