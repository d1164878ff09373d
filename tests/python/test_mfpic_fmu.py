"""The Mfpic FMU alone, through fmpy's FMU2Slave with explicit set / get / doStep (docs/MODEL.md §4, §7).

Skips unless $FJR_FMU_DIR (default <repo>/target/fmu) holds Mfpic.fmu. Checks:
- driven with a recorded input sequence (1,000 steps at h = 1 ms, errors large enough to
  saturate both rule banks and vary the automatic gain, voltages into saturation), v and tau_d
  equal transcriptions.Mfpic to 1e-12;
- with |E|, |R| < 1 (banks linear) and beta = 1 (G held at G0 = 1), tau_d is the discrete PI
  u_(k+1) = u_k + h (kp e' + ki e), computed here independently of the transcription;
- the inner loop: with the motor at rest (dtheta_m = 0) and within the limit,
  v = R tau_m* / Km with tau_m* = r (tau_d + k_tau (tau_d - tau_s)); with dtheta_m it adds
  Kb dtheta_m; at the limit v saturates at +-v_max;
- |d tau_d / dt| <= G0 (kp s_r + ki s_e), reached when both banks saturate: with Table 4,
  joint 3 reaches only 6.3 N in 15 s, a quarter of its gravity load (m3 + m4) 9.81;
- v[i] depends on exactly tau_s[i] and dtheta_m[i]; tau_d on nothing;
- bad parameters make fmi2ExitInitializationMode fail with a message naming them.
"""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from oracles import transcriptions as tr

FMU_DIR = Path(os.environ.get("FJR_FMU_DIR", Path(__file__).resolve().parents[2] / "target" / "fmu"))
MFPIC_FMU = FMU_DIR / "Mfpic.fmu"
N_J = 4
H = 1e-3
N_STEPS = 1000
TOL = 1e-12
INPUTS = ("q_ref", "dq_ref", "q", "dq", "tau_s", "dtheta_m")
MOTOR = {"R": 1.6, "Km": 0.26, "Kb": 0.26, "r": 0.01, "v_max": 42.0}  # docs/MODEL.md §1, every joint

pytestmark = pytest.mark.skipif(not MFPIC_FMU.is_file(), reason=f"{MFPIC_FMU} missing (run build-fmu)")


@pytest.fixture(scope="module")
def fmu():
    from fmpy import extract, read_model_description

    unzipdir = extract(str(MFPIC_FMU))
    md = read_model_description(unzipdir)
    yield {"dir": unzipdir, "md": md, "vr": {v.name: v.valueReference for v in md.modelVariables}}
    shutil.rmtree(unzipdir, ignore_errors=True)


def names(base: str) -> list[str]:
    return [f"{base}[{i}]" for i in range(1, N_J + 1)]


class Slave:
    """One instance in initialization mode after construction; `start()` leaves it."""

    def __init__(self, fmu, params: dict[str, float] | None = None):
        from fmpy.fmi2 import FMU2Slave

        self.vr = fmu["vr"]
        md = fmu["md"]
        self.s = FMU2Slave(
            guid=md.guid,
            unzipDirectory=fmu["dir"],
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="mfpic",
        )
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.set(params or {})
        self.in_vrs = [self.vr[n] for b in INPUTS for n in names(b)]
        self.out_vrs = [self.vr[n] for n in names("v") + names("tau_d")]

    def start(self) -> "Slave":
        self.s.exitInitializationMode()
        return self

    def set(self, values: dict[str, float]) -> None:
        if values:
            self.s.setReal([self.vr[k] for k in values], [float(v) for v in values.values()])

    def get(self, names_: list[str]) -> np.ndarray:
        return np.array(self.s.getReal([self.vr[k] for k in names_]))

    def set_inputs(self, row: np.ndarray) -> None:
        self.s.setReal(self.in_vrs, list(row))

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        o = np.array(self.s.getReal(self.out_vrs))
        return o[:N_J], o[N_J:]

    def close(self) -> None:
        try:
            self.s.terminate()
        except Exception:
            pass
        self.s.freeInstance()


def drive(slave: Slave, inputs: np.ndarray):
    """inputs: (N, 6, n) in the order of INPUTS. Set at t_k, read at t_k, doStep(t_k, h)."""
    n = inputs.shape[0]
    v, tau_d = np.zeros((n, N_J)), np.zeros((n, N_J))
    for k in range(n):
        slave.set_inputs(inputs[k].reshape(-1))
        v[k], tau_d[k] = slave.outputs()
        slave.s.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    return {"v": v, "tau_d": tau_d}


def recorded_inputs(amp_scale: float = 1.0, freq_scale: float = 1.0, seed: int = 11) -> np.ndarray:
    """The paper's trajectory over 1 s and a synthetic plant response: tracking errors whose
    amplitude grows from 0 to (1.2, 2.5, 0.8, 1.6) amp_scale rad (m) at about 2 freq_scale Hz,
    so that by default both banks saturate, a spring torque of hundreds of N m and rotor
    velocities of tens of rad/s, all with noise. Shape (N, 6, n), inputs in INPUTS order."""
    rng = np.random.default_rng(seed)
    t = np.arange(N_STEPS) * H
    traj = tr.Trajectory().run(t)
    env = (t / t[-1])[:, None]
    w = 2 * np.pi * freq_scale * np.array([2.3, 1.9, 2.7, 2.1])
    ph = np.array([0.3, 2.0, 4.0, 5.5])
    amp = amp_scale * np.array([1.2, 2.5, 0.8, 1.6])
    sin, cos = np.sin(w * t[:, None] + ph), np.cos(w * t[:, None] + ph)
    err = amp * env * sin
    derr = amp * (env * w * cos + sin / t[-1])
    noise = lambda s: s * rng.standard_normal((N_STEPS, N_J))  # noqa: E731
    q = traj["q_ref"] - err + noise(0.002 * amp_scale)
    dq = traj["dq_ref"] - derr + noise(0.02 * amp_scale)
    tau_s = 600.0 * np.sin(3.0 * t[:, None] + ph) + noise(5.0)
    dtheta_m = 60.0 * np.cos(5.0 * t[:, None] - ph) + noise(1.0)
    return np.stack([traj["q_ref"], traj["dq_ref"], q, dq, tau_s, dtheta_m], axis=1)


def assert_within(actual, expected, name, tol=TOL):
    diff = np.max(np.abs(np.asarray(actual) - np.asarray(expected)))
    assert diff <= tol, f"{name}: max |FMU - reference| = {diff:.3e} > {tol:g}"


# ---------------------------------------------------------------------------------------------
# recorded inputs against the transcription
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        {},
        {
            "ki": [0.8, 2.0, 0.3, 0.1],
            "kp": [1.5, 0.2, 0.6, 0.9],
            "s_e": [0.5, 2.0, 0.2, 1.0],
            "s_r": [3.0, 0.5, 1.0, 0.25],
            "G0": 40.0,
            "beta": 0.2,
            "k_tau": 2.5,
            "r": [0.02, 0.01, 0.005, 0.01],
            "R": [1.2, 1.6, 2.0, 0.9],
            "Km": [0.3, 0.26, 0.2, 0.4],
            "Kb": [0.25, 0.3, 0.2, 0.35],
            "v_max": [30.0, 42.0, 24.0, 12.0],
            "u0": [1.0, -2.0, 0.5, 0.0],
        },
    ],
    ids=["defaults", "all-parameters-set"],
)
def test_recorded_inputs_match_transcription(fmu, params):
    inputs = recorded_inputs()
    c = tr.Mfpic(n=N_J, h=H, **params)
    ref = c.run(*(inputs[:, j, :] for j in range(len(INPUTS))))

    # The sequence exercises both banks' saturation and linear regions, and the voltage limit.
    s_e = np.asarray(params.get("s_e", 1.0))
    E = (inputs[:, 0] - inputs[:, 2]) / s_e
    assert (np.abs(E) > 1).any() and (np.abs(E) < 0.5).any()
    v_max = np.asarray(params.get("v_max", 42.0))
    sat = np.abs(ref["v"]) == v_max
    assert sat.any() and not sat.all()

    fmi: dict[str, float] = {}
    for key, value in params.items():
        fmi_name = "tau_d0" if key == "u0" else key
        if np.ndim(value) == 0:
            fmi[fmi_name] = value
        else:
            fmi.update(dict(zip(names(fmi_name), value)))
    slave = Slave(fmu, fmi).start()
    try:
        got = drive(slave, inputs)
    finally:
        slave.close()
    assert_within(got["tau_d"], ref["tau_d"], "tau_d")
    assert_within(got["v"], ref["v"], "v")
    assert np.abs(got["tau_d"]).max() > 0.1  # tau_d moved (rate-limited: <= 2 N m/s by default)


# ---------------------------------------------------------------------------------------------
# the linear region is a discrete PI (independent of the transcription)
# ---------------------------------------------------------------------------------------------


def test_linear_banks_and_constant_gain_give_the_discrete_pi(fmu):
    inputs = recorded_inputs(amp_scale=0.3, freq_scale=0.1)
    e = inputs[:, 0] - inputs[:, 2]
    de = inputs[:, 1] - inputs[:, 3]
    assert np.abs(e).max() < 1 and np.abs(de).max() < 1, "banks must stay linear"
    assert np.abs(e).max() > 0.2 and np.abs(de).max() > 0.2
    ki = np.array(tr.PAPER_KI)
    kp = np.array(tr.PAPER_KP)
    tau_d0 = np.array([0.5, -0.25, 1.0, 0.0])
    # u_(k+1) = u_k + h (kp e'_k + ki e_k): u_k = tau_d0 + h sum_(j<k) (...).
    increments = H * (kp * de + ki * e)
    want = tau_d0 + np.vstack([np.zeros((1, N_J)), np.cumsum(increments, axis=0)[:-1]])
    slave = Slave(fmu, {"beta": 1.0, "G0": 1.0, **dict(zip(names("tau_d0"), tau_d0))}).start()
    try:
        got = drive(slave, inputs)
    finally:
        slave.close()
    assert_within(got["tau_d"], want, "tau_d vs discrete PI")


def test_constant_error_ramps_tau_d_linearly(fmu):
    """e = 0.4, e' = -0.3 held: tau_d(t_k) = k h (kp (-0.3) + ki 0.4) exactly (beta = 1)."""
    slave = Slave(fmu, {"beta": 1.0}).start()
    try:
        slave.set({**dict(zip(names("q_ref"), [0.4] * 4)), **dict(zip(names("dq"), [0.3] * 4))})
        for k in range(100):
            slave.s.doStep(k * H, H)
        tau_d = slave.get(names("tau_d"))
    finally:
        slave.close()
    want = 100 * H * (np.array(tr.PAPER_KP) * -0.3 + np.array(tr.PAPER_KI) * 0.4)
    np.testing.assert_allclose(tau_d, want, rtol=1e-12, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# the inner torque loop
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("k_tau", [1.0, 0.0, 2.5])
def test_inner_loop_at_rest_within_the_limit(fmu, k_tau):
    tau_d = np.array([3.0, -12.0, 25.0, -0.7])
    tau_s = np.array([1.0, 5.0, -40.0, 0.2])
    slave = Slave(fmu, {"k_tau": k_tau, **dict(zip(names("tau_d0"), tau_d))}).start()
    try:
        slave.set({**dict(zip(names("tau_s"), tau_s)), **dict(zip(names("dtheta_m"), [0.0] * 4))})
        v, got_tau_d = slave.outputs()
        slave.set(dict(zip(names("dtheta_m"), [10.0, -20.0, 5.0, 1.0])))
        v_moving, _ = slave.outputs()
    finally:
        slave.close()
    tau_m = MOTOR["r"] * (tau_d + k_tau * (tau_d - tau_s))
    want = MOTOR["R"] * tau_m / MOTOR["Km"]
    assert np.all(np.abs(want) < MOTOR["v_max"])
    assert np.array_equal(got_tau_d, tau_d)
    np.testing.assert_allclose(v, want, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(
        v_moving, want + MOTOR["Kb"] * np.array([10.0, -20.0, 5.0, 1.0]), rtol=1e-14, atol=1e-15
    )


def test_inner_loop_saturates_at_u_max(fmu):
    v_max = np.array([42.0, 42.0, 20.0, 5.0])
    # tau_m* = 0.01 (2 tau_d - tau_s): +-(R/Km) 0.01 (2 tau_d - tau_s) far beyond the limit.
    tau_d = np.array([400.0, -400.0, 200.0, -100.0])
    slave = Slave(fmu, {**dict(zip(names("tau_d0"), tau_d)), **dict(zip(names("v_max"), v_max))}).start()
    try:
        slave.set(dict(zip(names("tau_s"), [0.0] * 4)))
        v, _ = slave.outputs()
        # Just inside the limit on joint 4: v = R 0.01 (2 tau_d) / Km.
        slave.set(dict(zip(names("tau_s"), [0.0, 0.0, 0.0, -100.0 * 2 + 5.0 * 0.26 / 1.6 / 0.01 * 0.999])))
        v_in, _ = slave.outputs()
    finally:
        slave.close()
    assert np.array_equal(v, np.sign(tau_d) * v_max)
    want4 = 1.6 * 0.01 * (2 * -100.0 - (-200.0 + 5.0 * 0.26 / 1.6 / 0.01 * 0.999)) / 0.26
    assert abs(v_in[3]) < 5.0
    np.testing.assert_allclose(v_in[3], want4, rtol=1e-12)
    assert np.array_equal(v_in[:3], np.sign(tau_d[:3]) * v_max[:3])


# ---------------------------------------------------------------------------------------------
# the rate limit of the interpretation (documented in the FMU and the README)
# ---------------------------------------------------------------------------------------------


def test_torque_command_is_rate_limited(fmu):
    """Both banks saturated and |E| >= 1 (G = G0): tau_d grows at exactly G0 (kp s_r + ki s_e)
    per second, the largest rate there is. Joint 3 of Table 4: 0.42 N/s, 6.3 N after 15 s, far
    from its gravity load (m3 + m4) 9.81 = 26.78 N."""
    slave = Slave(fmu).start()
    try:
        slave.set({**dict(zip(names("q_ref"), [5.0] * 4)), **dict(zip(names("dq_ref"), [5.0] * 4))})
        for k in range(15000):
            slave.s.doStep(k * H, H)
        tau_d = slave.get(names("tau_d"))
        rate_max = slave.get(names("tau_d_rate_max"))
    finally:
        slave.close()
    bound = np.array(tr.PAPER_KP) + np.array(tr.PAPER_KI)  # G0 = s_e = s_r = 1
    np.testing.assert_allclose(tau_d, 15.0 * bound, rtol=1e-9)
    # The FMU states the bound itself, as the calculated parameter tau_d_rate_max[i].
    np.testing.assert_allclose(rate_max, bound, rtol=1e-15)
    gravity_load_3 = (2.35 + 0.38) * 9.81
    assert tau_d[2] == pytest.approx(6.3, rel=1e-9) and tau_d[2] < 0.25 * gravity_load_3


def test_documentation_states_the_rate_limit(fmu):
    text = (Path(fmu["dir"]) / "documentation" / "index.html").read_text()
    assert "interpretation" in text.lower()
    assert "0.42 N/s" in text and "26.78 N" in text and "63.8 s" in text


# ---------------------------------------------------------------------------------------------
# model description and parameter errors
# ---------------------------------------------------------------------------------------------


def test_declared_dependencies(fmu):
    root = ET.parse(Path(fmu["dir"]) / "modelDescription.xml").getroot()
    variables = root.find("ModelVariables").findall("ScalarVariable")
    name_of = {k + 1: sv.get("name") for k, sv in enumerate(variables)}
    deps = {}
    for u in root.find("ModelStructure").find("Outputs").findall("Unknown"):
        attr = u.get("dependencies")
        assert attr is not None, f"{name_of[int(u.get('index'))]}: no dependencies attribute (= all inputs)"
        deps[name_of[int(u.get("index"))]] = {name_of[int(d)] for d in attr.split()}
    assert set(deps) == set(names("v") + names("tau_d"))
    for i in range(1, N_J + 1):
        assert deps[f"v[{i}]"] == {f"tau_s[{i}]", f"dtheta_m[{i}]"}
        assert deps[f"tau_d[{i}]"] == set()
    by_name = {sv.get("name"): sv for sv in variables}
    for base in INPUTS:
        for n in names(base):
            assert by_name[n].get("causality") == "input"
    units = {n: by_name[n].find("Real").get("unit") for n in by_name}
    assert units["tau_s[3]"] == "N" and units["tau_s[1]"] == "N.m" and units["tau_d[3]"] == "N"
    assert units["v[1]"] == "V" and units["dtheta_m[3]"] == "rad/s" and units["q[3]"] == "m"


@pytest.mark.parametrize(
    "values,says",
    [
        ({"ki[1]": -1.0}, "`ki[1]`"),
        ({"s_e[3]": 0.0}, "`s_e[3]`"),
        ({"G0": -1.0}, "`G0`"),
        ({"beta": 1.5}, "`beta`"),
        ({"R[2]": 0.0}, "`R[2]`"),
        ({"v_max[4]": 0.0}, "`v_max[4]`"),
    ],
    ids=lambda x: str(x),
)
def test_bad_parameters_fail_exit_initialization_with_a_message(fmu, capsys, values, says):
    from fmpy.fmi1 import FMICallException

    slave = Slave(fmu, values)
    try:
        capsys.readouterr()
        with pytest.raises(FMICallException):
            slave.s.exitInitializationMode()
        out = capsys.readouterr().out
    finally:
        slave.s.freeInstance()
    assert "[ERROR]" in out and "fmi2ExitInitializationMode" in out and says in out, out
