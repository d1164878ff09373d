"""Pinocchio reference vs closed forms (pendulum, planar 2-link, prismatic) and the SCARA."""

import math

import numpy as np
import pytest

from oracles.refdyn import RigidBodyReference, build_model
from fjrobot.robot import forward_kinematics, parse_robot

MOTOR = "[joints.motor]\nJ = 0.0002\nB = 0.001\nr = 0.01\nK = 750.0\nR = 1.6\nL = 0.001\nKb = 0.26\nKm = 0.26\nu_max = 42.0\n"


def joint_toml(kind, theta, d, a, alpha, mass, com, I):
    theta, d, a, alpha, mass = (float(x) for x in (theta, d, a, alpha, mass))
    com = [float(x) for x in com]
    xx, yy, zz, xy, xz, yz = (float(x) for x in I)
    return (
        f'[[joints]]\nkind = "{kind}"\ntheta = {theta!r}\nd = {d!r}\na = {a!r}\nalpha = {alpha!r}\n'
        f"[joints.link]\nmass = {mass!r}\ncom = [{com[0]!r}, {com[1]!r}, {com[2]!r}]\n"
        f"inertia = {{ xx = {xx!r}, yy = {yy!r}, zz = {zz!r}, xy = {xy!r}, xz = {xz!r}, yz = {yz!r} }}\n"
        + MOTOR
    )


def robot_toml(gravity, joints):
    gravity = [float(x) for x in gravity]
    return f'name = "test robot"\ngravity = [{gravity[0]!r}, {gravity[1]!r}, {gravity[2]!r}]\n' + "".join(joints)


def random_inertia(rng):
    # a valid (PSD) tensor with non-zero products of inertia
    A = rng.normal(size=(3, 3))
    M = A @ A.T * 0.05 + np.eye(3) * 0.01
    return (M[0, 0], M[1, 1], M[2, 2], M[0, 1], M[0, 2], M[1, 2]), M


# ---------------------------------------------------------------------------------------------
# 1 link revolute pendulum: gravity in the x-y plane, arbitrary a, alpha, theta offset, COM
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", range(6))
def test_pendulum_against_closed_form(case, rng):
    rng = np.random.default_rng(case)
    a, alpha, theta0, d = rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi), rng.uniform(-1, 1), rng.uniform(-1, 1)
    m = rng.uniform(0.5, 5)
    c = rng.uniform(-0.5, 0.5, 3)
    Ivals, I = random_inertia(rng)
    gx, gy, gz = rng.uniform(-10, 10, 3)  # gz does no work on a vertical-axis pendulum
    robot = parse_robot(robot_toml((gx, gy, gz), [joint_toml("revolute", theta0, d, a, alpha, m, c, Ivals)]))
    ref = RigidBodyReference(robot)
    # COM in frame 0: Rz(th) [a + cx, cy ca - cz sa, cy sa + cz ca], th = q + theta0
    u = a + c[0]
    w = c[1] * math.cos(alpha) - c[2] * math.sin(alpha)
    s_, c_ = math.sin(alpha), math.cos(alpha)
    # inertia about the joint axis z0, expressed through frame-1 axes: n = Rx(alpha)^T e_z
    nvec = np.array([0.0, s_, c_])
    D = nvec @ I @ nvec + m * (u * u + w * w)
    for q in rng.uniform(-4, 4, 5):
        th = q + theta0
        # V = -m g . p;  g(q) = dV/dq
        dpx = -u * math.sin(th) - w * math.cos(th)
        dpy = u * math.cos(th) - w * math.sin(th)
        g_expected = -m * (gx * dpx + gy * dpy)
        assert ref.gravity([q])[0] == pytest.approx(g_expected, rel=1e-12, abs=1e-12)
        assert ref.mass_matrix([q])[0, 0] == pytest.approx(D, rel=1e-12)
        dq = rng.uniform(-3, 3)
        # one dof with constant D: no Coriolis/centrifugal term
        assert ref.nonlinear([q], [dq])[0] == pytest.approx(g_expected, rel=1e-12, abs=1e-12)


def test_pendulum_simple_numbers():
    # mass 2 at 1 m along x1 (a = 1, COM at the frame origin), gravity +9.81 along x0:
    # g(q) = m g l sin q,  D = I_zz + m l^2
    robot = parse_robot(
        robot_toml((9.81, 0.0, 0.0), [joint_toml("revolute", 0.0, 0.0, 1.0, 0.0, 2.0, (0.0, 0.0, 0.0), (0.1, 0.1, 0.1, 0, 0, 0))])
    )
    ref = RigidBodyReference(robot)
    assert ref.gravity([0.3])[0] == pytest.approx(2 * 9.81 * math.sin(0.3), rel=1e-13)
    assert ref.mass_matrix([0.3])[0, 0] == pytest.approx(2.1, rel=1e-13)
    assert ref.gravity([0.0])[0] == pytest.approx(0.0, abs=1e-13)


# ---------------------------------------------------------------------------------------------
# 2 link planar arm (Spong, Hutchinson & Vidyasagar, Robot Modeling and Control, sec. 7.4.2)
# ---------------------------------------------------------------------------------------------


def test_planar_two_link_against_textbook(rng):
    a1, a2 = 0.7, 0.5
    lc1, lc2 = 0.3, 0.2  # COM distance from the joint axis
    m1, m2 = 3.0, 2.0
    I1v, _ = random_inertia(rng)
    I2v, _ = random_inertia(rng)
    I1, I2 = I1v[2], I2v[2]  # only Izz matters for a planar arm with parallel z axes
    g0 = 9.81
    robot = parse_robot(
        robot_toml(
            (0.0, -g0, 0.0),  # gravity along -y0, arm in the x0-y0 plane
            [
                joint_toml("revolute", 0.0, 0.0, a1, 0.0, m1, (lc1 - a1, 0.0, 0.0), I1v),
                joint_toml("revolute", 0.0, 0.0, a2, 0.0, m2, (lc2 - a2, 0.0, 0.0), I2v),
            ],
        )
    )
    ref = RigidBodyReference(robot)
    for _ in range(20):
        q1, q2 = rng.uniform(-math.pi, math.pi, 2)
        dq1, dq2 = rng.uniform(-3, 3, 2)
        d11 = m1 * lc1**2 + m2 * (a1**2 + lc2**2 + 2 * a1 * lc2 * math.cos(q2)) + I1 + I2
        d12 = m2 * (lc2**2 + a1 * lc2 * math.cos(q2)) + I2
        d22 = m2 * lc2**2 + I2
        h = -m2 * a1 * lc2 * math.sin(q2)
        C = np.array([[h * dq2, h * dq2 + h * dq1], [-h * dq1, 0.0]])
        g1 = (m1 * lc1 + m2 * a1) * g0 * math.cos(q1) + m2 * lc2 * g0 * math.cos(q1 + q2)
        g2 = m2 * lc2 * g0 * math.cos(q1 + q2)
        q, dq = np.array([q1, q2]), np.array([dq1, dq2])
        np.testing.assert_allclose(ref.mass_matrix(q), [[d11, d12], [d12, d22]], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ref.gravity(q), [g1, g2], rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(ref.nonlinear(q, dq), C @ dq + [g1, g2], rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(ref.coriolis(q, dq), C @ dq, rtol=1e-10, atol=1e-11)


# ---------------------------------------------------------------------------------------------
# prismatic joints
# ---------------------------------------------------------------------------------------------


def test_prismatic_vertical_is_m_g():
    m = 2.5
    robot = parse_robot(
        robot_toml((0.3, -0.2, -9.81), [joint_toml("prismatic", 0.7, 0.1, 0.2, 0.4, m, (0.1, 0.2, 0.3), (0.1, 0.1, 0.1, 0, 0, 0))])
    )
    ref = RigidBodyReference(robot)
    for q in (-0.3, 0.0, 0.25):
        assert ref.gravity([q])[0] == pytest.approx(m * 9.81, rel=1e-13)  # pushes up against -z gravity
        assert ref.mass_matrix([q])[0, 0] == pytest.approx(m, rel=1e-13)
        assert ref.nonlinear([q], [1.3])[0] == pytest.approx(m * 9.81, rel=1e-13)


def test_prismatic_on_a_twisted_revolute():
    # joint 1 revolute with alpha = pi/2: z1 = Rz(q1) Rx(pi/2) e_z = (sin q1, -cos q1, 0).
    # A prismatic joint 2 along z1 under gravity (0, -g, 0): g_2 = -m2 g0 . z1 = -m2 g cos q1
    m1, m2, g = 1.0, 1.7, 9.81
    robot = parse_robot(
        robot_toml(
            (0.0, -g, 0.0),
            [
                joint_toml("revolute", 0.0, 0.0, 0.0, math.pi / 2, m1, (0.0, 0.0, 0.0), (0.01, 0.01, 0.01, 0, 0, 0)),
                joint_toml("prismatic", 0.0, 0.0, 0.0, 0.0, m2, (0.0, 0.0, 0.0), (0.01, 0.01, 0.01, 0, 0, 0)),
            ],
        )
    )
    ref = RigidBodyReference(robot)
    for q1, d2 in ((0.0, 0.3), (0.7, 0.5), (2.0, -0.2)):
        gv = ref.gravity([q1, d2])
        assert gv[1] == pytest.approx(-m2 * g * math.cos(q1), rel=1e-12, abs=1e-12)
        # joint 1: COM of body 2 at d2 z1; V = -m2 g0 . p = m2 g (-d2 cos q1) -> dV/dq1 = m2 g d2 sin q1
        assert gv[0] == pytest.approx(m2 * g * d2 * math.sin(q1), rel=1e-12, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# DH mapping: Pinocchio frames == plain numpy DH product
# ---------------------------------------------------------------------------------------------


def test_pinocchio_frames_match_dh_product(scara, scara_ref, rng):
    for _ in range(10):
        q = rng.uniform(-3, 3, 4)
        for T_pin, T_dh in zip(scara_ref.frame_placements(q), forward_kinematics(scara, q)):
            np.testing.assert_allclose(T_pin, T_dh, atol=1e-13)


def test_model_sizes_and_joint_types(scara):
    model = build_model(scara)
    assert model.nq == 4 and model.njoints == 5
    assert [model.joints[i].shortname() for i in range(1, 5)] == ["JointModelRZ", "JointModelRZ", "JointModelPZ", "JointModelRZ"]


# ---------------------------------------------------------------------------------------------
# the SCARA
# ---------------------------------------------------------------------------------------------


def test_scara_gravity_on_joint_3(scara_ref, rng):
    m3, m4 = 2.35, 0.38
    for _ in range(10):
        q = rng.uniform(-3, 3, 4)
        g = scara_ref.gravity(q)
        # docs/MODEL.md §1: alpha2 = pi, z2 points down, g3 = -(m3 + m4) 9.81 N; vertical axes for 1, 2, 4
        assert g[2] == pytest.approx(-(m3 + m4) * 9.81, rel=1e-12)
        np.testing.assert_allclose(g[[0, 1, 3]], 0.0, atol=1e-12)


def _kinetic_energy_from_dh(robot, q, dq, eps=1e-6):
    """T = sum 1/2 m v_c^2 + 1/2 w^T R I R^T w from central finite differences of the DH chain."""
    Tp = forward_kinematics(robot, q + eps * dq)
    Tm = forward_kinematics(robot, q - eps * dq)
    T0 = forward_kinematics(robot, q)
    E = 0.0
    for j, A0, Ap, Am in zip(robot.joints, T0, Tp, Tm):
        c = np.append(j.link.com, 1.0)
        v = ((Ap @ c) - (Am @ c))[:3] / (2 * eps)
        R0 = A0[:3, :3]
        dR = (Ap[:3, :3] - Am[:3, :3]) / (2 * eps)
        W = dR @ R0.T  # skew(omega)
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        Iw = R0 @ j.link.inertia @ R0.T
        E += 0.5 * j.link.mass * v @ v + 0.5 * w @ Iw @ w
    return E


def test_scara_mass_matrix_against_kinetic_energy(scara, scara_ref, rng):
    for _ in range(10):
        q = rng.uniform(-3, 3, 4)
        D = scara_ref.mass_matrix(q)
        np.testing.assert_allclose(D, D.T, atol=0)
        assert np.linalg.eigvalsh(D).min() > 0
        for _ in range(4):
            dq = rng.uniform(-2, 2, 4)
            assert 0.5 * dq @ D @ dq == pytest.approx(_kinetic_energy_from_dh(scara, q, dq), rel=1e-7)


def test_scara_coriolis_power_balance(scara_ref, rng):
    # dq^T C(q,dq) dq = 1/2 dq^T dD/dt dq for the full Coriolis/centrifugal vector
    for _ in range(10):
        q = rng.uniform(-3, 3, 4)
        dq = rng.uniform(-2, 2, 4)
        eps = 1e-6
        dD = (scara_ref.mass_matrix(q + eps * dq) - scara_ref.mass_matrix(q - eps * dq)) / (2 * eps)
        cdq = scara_ref.coriolis(q, dq)
        assert dq @ cdq == pytest.approx(0.5 * dq @ dD @ dq, rel=1e-6, abs=1e-9)
        # and the SCARA's C dq vanishes at rest and is quadratic in dq
        np.testing.assert_allclose(scara_ref.coriolis(q, 2 * dq), 4 * cdq, rtol=1e-10, atol=1e-12)


def test_scara_coriolis_from_christoffel_symbols(scara_ref, rng):
    q = rng.uniform(-3, 3, 4)
    dq = rng.uniform(-2, 2, 4)
    n, eps = 4, 1e-6
    dD = np.zeros((n, n, n))  # dD[:, :, k] = dD/dq_k
    for k in range(n):
        e = np.zeros(n)
        e[k] = eps
        dD[:, :, k] = (scara_ref.mass_matrix(q + e) - scara_ref.mass_matrix(q - e)) / (2 * eps)
    cdq = np.zeros(n)
    for k in range(n):
        for i in range(n):
            for j in range(n):
                cdq[k] += 0.5 * (dD[k, j, i] + dD[k, i, j] - dD[i, j, k]) * dq[i] * dq[j]
    np.testing.assert_allclose(scara_ref.coriolis(q, dq), cdq, rtol=1e-6, atol=1e-8)


def test_forward_dynamics_matches_aba_and_rnea(scara_ref, rng):
    import pinocchio as pin

    for _ in range(5):
        q, dq, tau = rng.uniform(-2, 2, 4), rng.uniform(-2, 2, 4), rng.uniform(-5, 5, 4)
        ddq = scara_ref.forward_dynamics(q, dq, tau)
        np.testing.assert_allclose(ddq, pin.aba(scara_ref.model, scara_ref.data, q, dq, tau), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(scara_ref.inverse_dynamics(q, dq, ddq), tau, rtol=1e-9, atol=1e-9)


def test_flexible_ddq_and_state_derivative(scara_ref, rng):
    n = 4
    q, dq = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    th, dth, ia = rng.uniform(-100, 100, n), rng.uniform(-50, 50, n), rng.uniform(-2, 2, n)
    v, phi = rng.uniform(-40, 40, n), rng.uniform(-1, 1, n)
    K, r = 750.0, 0.01
    tau_s = K * (r * th - q)
    np.testing.assert_allclose(scara_ref.spring_torque(q, th), tau_s)
    D = scara_ref.mass_matrix(q)
    ddq = scara_ref.flexible_ddq(q, dq, th)
    np.testing.assert_allclose(D @ ddq + scara_ref.nonlinear(q, dq), tau_s, rtol=1e-10, atol=1e-9)
    xd = scara_ref.state_derivative(np.concatenate([q, dq, th, dth, ia]), v, phi)
    np.testing.assert_allclose(xd[:n], dq)
    np.testing.assert_allclose(xd[n : 2 * n], ddq)
    np.testing.assert_allclose(xd[2 * n : 3 * n], dth)
    np.testing.assert_allclose(xd[3 * n : 4 * n], (0.26 * ia - 0.001 * dth - r * tau_s) / 0.0002)
    np.testing.assert_allclose(xd[4 * n :], (v - phi - 1.6 * ia - 0.26 * dth) / 0.001)


def test_equilibrium_start_is_an_equilibrium(scara_ref, rng):
    for q0 in (np.zeros(4), rng.uniform(-1, 1, 4)):
        x0 = scara_ref.equilibrium_state(q0)
        v0 = scara_ref.equilibrium_voltage(q0)
        np.testing.assert_allclose(scara_ref.state_derivative(x0, v0), 0.0, atol=1e-9)
        # joint 3 holds the vertical links: negative current (docs/MODEL.md §1)
        assert x0[16 + 2] == pytest.approx(0.01 * -(2.35 + 0.38) * 9.81 / 0.26, rel=1e-12)
        assert x0[16 + 2] < 0


# ---------------------------------------------------------------------------------------------
# every robot description shipped with the Rust crate: same schema, consistent Pinocchio model
# ---------------------------------------------------------------------------------------------

from pathlib import Path  # noqa: E402

ROBOTS_DIR = Path(__file__).resolve().parents[2] / "flexible-robot" / "robots"
SHIPPED = sorted(ROBOTS_DIR.glob("*.toml")) if ROBOTS_DIR.is_dir() else []


@pytest.mark.skipif(not SHIPPED, reason=f"no robot descriptions in {ROBOTS_DIR}")
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_robot_loads_and_pinocchio_agrees_with_dh(path):
    from fjrobot.robot import load_robot

    robot = load_robot(path)
    ref = RigidBodyReference(robot)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.uniform(-1, 1, robot.n)
        for T_pin, T_dh in zip(ref.frame_placements(q), forward_kinematics(robot, q)):
            np.testing.assert_allclose(T_pin, T_dh, atol=1e-12)
        D = ref.mass_matrix(q)
        assert np.linalg.eigvalsh(D).min() > 0
        dq = rng.uniform(-1, 1, robot.n)
        assert 0.5 * dq @ D @ dq == pytest.approx(_kinetic_energy_from_dh(robot, q, dq), rel=1e-6)
        # gravity is the gradient of the potential V = -sum m_i g . p_ci
        eps = 1e-6

        def V(qq):
            return -sum(j.link.mass * robot.gravity @ (T @ np.append(j.link.com, 1.0))[:3]
                        for j, T in zip(robot.joints, forward_kinematics(robot, qq)))

        grad = np.array([(V(q + eps * e) - V(q - eps * e)) / (2 * eps) for e in np.eye(robot.n)])
        np.testing.assert_allclose(ref.gravity(q), grad, rtol=1e-6, atol=1e-6)
