"""transcriptions of docs/MODEL.md: membership functions vs scikit-fuzzy, psi, P, sampling semantics, MFPIC, trajectory."""

import math

import numpy as np
import pytest
import skfuzzy

from oracles import transcriptions as tr

XS = np.concatenate([np.linspace(-3, 3, 6001), [-1, -0.5, 0, 0.5, 1, -1e-9, 1e-9, 0.4999999, 0.5000001]])


# ---------------------------------------------------------------------------------------------
# DAFC membership functions, eq. (18)
# ---------------------------------------------------------------------------------------------


def test_mu_P_is_skfuzzy_smf():
    np.testing.assert_allclose([tr.mu_P(x) for x in XS], skfuzzy.smf(XS, 0.0, 1.0), rtol=0, atol=1e-15)


def test_mu_N_is_skfuzzy_zmf():
    np.testing.assert_allclose([tr.mu_N(x) for x in XS], skfuzzy.zmf(XS, -1.0, 0.0), rtol=0, atol=1e-15)


@pytest.mark.parametrize("sigma", [0.3, 0.1, 1.7])
def test_mu_Z_is_skfuzzy_gaussmf(sigma):
    np.testing.assert_allclose([tr.mu_Z(x, sigma) for x in XS], skfuzzy.gaussmf(XS, 0.0, sigma), rtol=1e-15, atol=0)


def test_membership_values_by_hand():
    assert tr.mu_P(0.25) == 0.125 and tr.mu_P(0.75) == 1 - 2 * 0.0625 and tr.mu_P(0.5) == 0.5
    assert tr.mu_N(-0.25) == 0.125 and tr.mu_N(-0.75) == 1 - 2 * 0.0625 and tr.mu_N(-2) == 1.0
    assert tr.mu_Z(0.3, 0.3) == pytest.approx(math.exp(-0.5))
    # N and P are mirror images, and continuous at the knots
    for x in np.linspace(-2, 2, 101):
        assert tr.mu_N(-x) == pytest.approx(tr.mu_P(x), abs=1e-15)


def test_psi_sums_to_one_and_is_positive(rng):
    pts = np.concatenate([rng.uniform(-3, 3, (2000, 2)), rng.normal(0, 0.3, (500, 2)), [[0, 0], [1e3, -1e3], [5, 5]]])
    for x1, x2 in pts:
        p = tr.psi(x1, x2, 0.3)
        assert p.shape == (9,)
        assert p.sum() == pytest.approx(1.0, abs=1e-14)
        assert (p >= 0).all()


def test_psi_rule_ordering():
    assert [tr.rule_index(a, b) for a in (1, 2, 3) for b in (1, 2, 3)] == list(range(1, 10))
    assert tr.rule_index(2, 2) == 5
    # at the origin only the Z-Z rule fires
    p = tr.psi(0.0, 0.0)
    assert p[4] == 1.0 and p.sum() == 1.0
    # x1 >= 1 (fully P) and x2 <= -1 (fully N): mu_Z small but nonzero, so P-N (l = 7) dominates
    p = tr.psi(2.0, -2.0, 0.3)
    assert np.argmax(p) == tr.rule_index(3, 1) - 1 == 6
    # x1 in N only with x2 = 0: rules l = 1..3 (x1 N) and 4..6 (x1 Z)
    p = tr.psi(-0.75, 0.0, 0.3)
    w = np.array([tr.mu_N(-0.75), tr.mu_Z(-0.75), 0.0])[:, None] * np.array([0.0, 1.0, 0.0])[None, :]
    np.testing.assert_allclose(p, (w / w.sum()).reshape(-1), atol=1e-15)
    # product form: psi_l = mu_a(x1) mu_b(x2) / sum
    x1, x2 = 0.37, -0.61
    m1 = [tr.mu_N(x1), tr.mu_Z(x1), tr.mu_P(x1)]
    m2 = [tr.mu_N(x2), tr.mu_Z(x2), tr.mu_P(x2)]
    W = np.outer(m1, m2)
    np.testing.assert_allclose(tr.psi(x1, x2), (W / W.sum()).reshape(-1), rtol=1e-14)
    np.testing.assert_allclose(W / W.sum(), tr.psi(x1, x2).reshape(3, 3), rtol=1e-14)


# ---------------------------------------------------------------------------------------------
# Lyapunov equation (28)
# ---------------------------------------------------------------------------------------------


def test_lyapunov_P_default_closed_form():
    # A = [[0,1],[-1,-1]], Q = I: P = [[1.5, 0.5], [0.5, 1]] (solved by hand)
    np.testing.assert_allclose(tr.lyapunov_P(1, 1, np.eye(2)), [[1.5, 0.5], [0.5, 1.0]], atol=1e-14)


@pytest.mark.parametrize("kp,kd,Q", [(1, 1, [[2, 0.3], [0.3, 0.5]]), (4, 0.5, [[1, 0], [0, 1]]), (0.2, 3, [[10, 0], [0, 0.1]])])
def test_lyapunov_P_residual_and_convention(kp, kd, Q):
    A = np.array([[0, 1], [-kp, -kd]], float)
    Q = np.array(Q, float)
    P = tr.lyapunov_P(kp, kd, Q)
    np.testing.assert_allclose(A.T @ P + P @ A, -Q, atol=1e-12)
    np.testing.assert_allclose(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    # the *other* convention (A P + P A^T = -Q) gives a different matrix in general
    from scipy.linalg import solve_continuous_lyapunov

    P_wrong = solve_continuous_lyapunov(A, -Q)
    assert not np.allclose(P_wrong, P)


def test_lyapunov_P_rejects_non_positive_definite():
    with pytest.raises(ValueError, match="positive definite"):
        tr.lyapunov_P(1, 1, -np.eye(2))
    with pytest.raises(ValueError):
        tr.lyapunov_P(-1, 1, np.eye(2))  # A not Hurwitz
    with pytest.raises(ValueError, match="symmetric"):
        tr.lyapunov_P(1, 1, [[1, 0.1], [0, 1]])


# ---------------------------------------------------------------------------------------------
# DAFC sampling semantics
# ---------------------------------------------------------------------------------------------


def test_dafc_first_steps_by_hand():
    h, k1, alpha = 1e-3, 0.4, 200.0
    c = tr.Dafc(n=1, h=h, alpha=[alpha])
    P2 = (0.5, 1.0)
    # t0: yhat = 0 -> v = 0, e and the psi of the t0 inputs
    o0 = c.outputs([0.1], [0.2], [0.0], [0.0])
    e0, de0 = 0.1, 0.2
    x1, x2 = e0, de0 + k1 * e0
    assert o0["v"][0] == 0.0 and o0["e"][0] == e0
    np.testing.assert_array_equal(o0["yhat"][0], np.zeros(9))
    p0 = tr.psi(x1, x2)
    c.do_step()
    yhat1 = h * alpha * (x1 * P2[0] + x2 * P2[1]) * p0
    int_e1 = h * e0
    # t1: new inputs; output uses yhat1 and int_e1
    o1 = c.outputs([0.15], [0.1], [0.01], [0.05])
    e1, de1 = 0.14, 0.05
    x1b, x2b = e1 + k1 * int_e1, de1 + k1 * e1
    p1 = tr.psi(x1b, x2b)
    np.testing.assert_allclose(o1["yhat"][0], yhat1, rtol=1e-15)
    assert o1["v"][0] == pytest.approx(yhat1 @ p1, rel=1e-14, abs=0)
    assert o1["x1"][0] == pytest.approx(x1b, rel=1e-15, abs=0) and o1["x2"][0] == pytest.approx(x2b, rel=1e-15, abs=0)
    # outputs() has no side effect on the state: calling it twice gives the same
    o1b = c.outputs([0.15], [0.1], [0.01], [0.05])
    assert o1b["v"][0] == o1["v"][0]


def test_dafc_integral_of_error():
    # constant error e: after k steps, x1 = e + k1 k h e and x2 = de + k1 e
    h, k1, e, de = 1e-3, 0.4, 0.3, -0.2
    c = tr.Dafc(n=1, h=h, k1=k1, alpha=[0.0])
    for k in range(50):
        o = c.outputs([e], [de], [0.0], [0.0])
        assert o["x1"][0] == pytest.approx(e + k1 * k * h * e, rel=1e-13, abs=0)
        assert o["x2"][0] == pytest.approx(de + k1 * e, rel=1e-15, abs=0)
        c.do_step()


def test_dafc_run_equals_manual_loop(rng):
    N, n = 300, 4
    ins = [rng.normal(0, 0.3, (N, n)) for _ in range(4)]
    a = tr.Dafc(n=n, h=1e-3, alpha=[50, 60, 70, 80], k1=0.3, Q=[[2, 0.1], [0.1, 1]])
    out = a.run(*ins)
    b = tr.Dafc(n=n, h=1e-3, alpha=[50, 60, 70, 80], k1=0.3, Q=[[2, 0.1], [0.1, 1]])
    for k in range(N):
        o = b.outputs(*(x[k] for x in ins))
        np.testing.assert_array_equal(out["v"][k], o["v"])
        np.testing.assert_array_equal(out["yhat"][k], o["yhat"])
        b.do_step()
    assert np.abs(out["v"]).max() > 0


def test_dafc_saturates_and_yhat0():
    y0 = np.full((2, 9), 100.0)
    c = tr.Dafc(n=2, alpha=[1, 1], yhat0=y0, v_max=42.0)
    o = c.outputs([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    np.testing.assert_array_equal(o["v"], [42.0, 42.0])
    c = tr.Dafc(n=2, alpha=[1, 1], yhat0=-y0, v_max=5.0)
    np.testing.assert_array_equal(c.outputs([0, 0], [0, 0], [0, 0], [0, 0])["v"], [-5.0, -5.0])
    c = tr.Dafc(n=1, alpha=[1], yhat0=np.full((1, 9), 3.0))
    assert c.outputs([0.7], [-0.2], [0.0], [0.0])["v"][0] == pytest.approx(3.0, rel=1e-15)  # sum psi = 1


def test_dafc_do_step_requires_outputs_first():
    c = tr.Dafc(n=1, alpha=[1])
    with pytest.raises(RuntimeError):
        c.do_step()


def test_dafc_near_zero_is_linear_z_z_rule():
    # near zero only the Z-Z rule fires: v ~ yhat_5, and yhat_5' ~ alpha X^T P2
    c = tr.Dafc(n=1, h=1e-3, alpha=[400])
    c.outputs([1e-6], [0.0], [0.0], [0.0])
    c.do_step()
    o = c.outputs([1e-6], [0.0], [0.0], [0.0])
    X = np.array([1e-6, 0.4e-6])
    assert o["yhat"][0][4] == pytest.approx(1e-3 * 400 * X @ [0.5, 1.0], rel=1e-9)
    assert abs(o["yhat"][0][[0, 1, 2, 3, 5, 6, 7, 8]]).max() < 1e-10 * abs(o["yhat"][0][4])


# ---------------------------------------------------------------------------------------------
# MFPIC
# ---------------------------------------------------------------------------------------------


def test_mfpic_triangles_vs_skfuzzy():
    xs = np.linspace(-3, 3, 6001)
    np.testing.assert_allclose([tr.tri_Z(x) for x in xs], skfuzzy.trimf(xs, [-1, 0, 1]), atol=1e-15)
    np.testing.assert_allclose([tr.tri_N(x) for x in xs], skfuzzy.trapmf(xs, [-1e9, -1e9, -1, 0]), atol=1e-15)
    np.testing.assert_allclose([tr.tri_P(x) for x in xs], skfuzzy.trapmf(xs, [0, 1, 1e9, 1e9]), atol=1e-15)
    for x in xs:
        assert tr.tri_N(x) + tr.tri_Z(x) + tr.tri_P(x) == pytest.approx(1.0, abs=1e-15)
        # weighted average of singletons -1/0/+1 over these sets is clip(x, -1, 1)
        assert tr.fuzzy_bank(x) == pytest.approx(min(max(x, -1.0), 1.0), abs=1e-15)


def test_mfpic_by_hand():
    h = 1e-3
    c = tr.Mfpic(n=1, h=h, ki=[1.5], kp=[0.5])
    o = c.outputs([0.3], [0.5], [0.0], [0.0], [2.0], [10.0])
    # u0 = 0: tau_d = 0, tau_m* = r (0 + 1 (0 - 2)) = -0.02, v = R tau_m*/Km + Kb dtheta_m
    assert o["tau_d"][0] == 0.0
    assert o["v"][0] == pytest.approx(1.6 * -0.02 / 0.26 + 0.26 * 10.0, rel=1e-14)
    c.do_step()
    G = 1.0 * (0.5 + 0.5 * 0.3)
    u1 = h * G * (0.5 * 1.0 * 0.5 + 1.5 * 1.0 * 0.3)
    o = c.outputs([0.0], [0.0], [0.0], [0.0], [0.0], [0.0])
    assert o["tau_d"][0] == pytest.approx(u1, rel=1e-14)
    assert o["v"][0] == pytest.approx(1.6 * 0.01 * 2 * u1 / 0.26, rel=1e-13)
    # saturation and |E| > 1 (G = G0)
    c2 = tr.Mfpic(n=1, h=h, ki=[1.0], kp=[1.0], u0=[1e4])
    assert c2.outputs([0], [0], [0], [0], [0], [0])["v"][0] == 42.0
    c3 = tr.Mfpic(n=1, h=h, ki=[2.0], kp=[0.0], G0=3.0, beta=0.2)
    c3.outputs([5.0], [0], [0], [0], [0], [0])
    c3.do_step()
    assert c3.outputs([0], [0], [0], [0], [0], [0])["tau_d"][0] == pytest.approx(h * 3.0 * 2.0 * 1.0, rel=1e-14)


def test_mfpic_scaling_factors():
    c = tr.Mfpic(n=1, h=1.0, ki=[1.0], kp=[1.0], s_e=[2.0], s_r=[4.0], beta=1.0)
    c.outputs([1.0], [2.0], [0.0], [0.0], [0.0], [0.0])  # E = 0.5, R = 0.5
    c.do_step()
    assert c.u[0] == pytest.approx(4.0 * 0.5 + 2.0 * 0.5)


def test_mfpic_run_shapes(rng):
    N = 50
    ins = [rng.normal(size=(N, 4)) for _ in range(6)]
    out = tr.Mfpic().run(*ins)
    assert out["v"].shape == (N, 4) and out["tau_d"].shape == (N, 4)
    assert out["tau_d"][0].tolist() == [0.0] * 4 and np.abs(out["tau_d"][-1]).max() > 0
    assert np.abs(out["v"]).max() <= 42.0


# ---------------------------------------------------------------------------------------------
# trajectory
# ---------------------------------------------------------------------------------------------


def test_trajectory_reproduces_paper_41_42():
    tj = tr.Trajectory()
    for t in np.linspace(0, 15, 151):
        q, dq, ddq = tj.at(t)
        q41 = math.pi / 150 * t**2 - math.pi / 3375 * t**3
        q42 = math.pi / 750 * t**2 - math.pi / 16875 * t**3
        np.testing.assert_allclose(q, [q41, q41, q42, q41], rtol=1e-13, atol=1e-15)
        dq41 = 2 * math.pi / 150 * t - 3 * math.pi / 3375 * t**2
        dq42 = 2 * math.pi / 750 * t - 3 * math.pi / 16875 * t**2
        np.testing.assert_allclose(dq, [dq41, dq41, dq42, dq41], rtol=1e-12, atol=1e-15)
        ddq41 = 2 * math.pi / 150 - 6 * math.pi / 3375 * t
        ddq42 = 2 * math.pi / 750 - 6 * math.pi / 16875 * t
        np.testing.assert_allclose(ddq, [ddq41, ddq41, ddq42, ddq41], rtol=1e-12, atol=1e-14)


def test_trajectory_ends_and_outside():
    tj = tr.Trajectory(q_start=[0.1, -0.2], q_end=[1.1, 0.3], t_f=2.0)
    q, dq, ddq = tj.at(2.0)
    np.testing.assert_allclose(q, [1.1, 0.3], rtol=1e-15)
    np.testing.assert_allclose(dq, 0.0, atol=1e-15)
    np.testing.assert_allclose(ddq, [-6 * 1.0 / 4, -6 * 0.5 / 4])  # one-sided at t_f (stated convention)
    q, dq, ddq = tj.at(5.0)
    np.testing.assert_allclose(q, [1.1, 0.3])
    assert dq.tolist() == [0.0, 0.0] and ddq.tolist() == [0.0, 0.0]
    q, dq, ddq = tj.at(-1.0)
    np.testing.assert_allclose(q, [0.1, -0.2])
    assert dq.tolist() == [0.0, 0.0] and ddq.tolist() == [0.0, 0.0]
    # derivatives are consistent with finite differences inside
    t, eps = 0.7, 1e-6
    np.testing.assert_allclose((tj.at(t + eps)[0] - tj.at(t - eps)[0]) / (2 * eps), tj.at(t)[1], rtol=1e-8)
    np.testing.assert_allclose((tj.at(t + eps)[1] - tj.at(t - eps)[1]) / (2 * eps), tj.at(t)[2], rtol=1e-7)
    out = tj.run([0.0, 1.0, 2.0])
    assert out["q_ref"].shape == (3, 2)
    with pytest.raises(ValueError):
        tr.Trajectory(t_f=0.0)
