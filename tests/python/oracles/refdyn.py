"""Independent reference for the rigid-body dynamics D(q), C(q,dq)dq, g(q), built on Pinocchio.

DH -> Pinocchio mapping
-----------------------
Standard DH: A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i). Rz(.) and Tz(.) commute with each other
and with both joint motions (rotation about z, translation along z), so for either joint kind

    A_i = [Rz(theta_c) Tz(d_c)] . M_i(q_i) . [Tx(a_i) Rx(alpha_i)]
          `---- pre_i -------'              `----- post_i ------'

where M_i is Rz(q_i) (revolute) or Tz(q_i) (prismatic) and (theta_c, d_c) are the table's constant
entries / offsets. Pinocchio joint i is a JointModelRZ or JointModelPZ whose placement in its parent
joint's frame is post_{i-1} . pre_i (post_0 = identity, parent of joint 1 = the universe = DH frame 0).
The joint's moving frame is then DH frame i-1 moved by pre_i and M_i, and DH frame i is that frame
times post_i. Link i's inertia (mass, COM and tensor about the COM, both in DH frame i) is appended to
joint i with body placement post_i, so Pinocchio sees exactly the DH body frame. An operational frame
"dh_i" is also added at post_i so tests can compare Pinocchio's kinematics with the plain DH product.

Motor rotor inertias are not included (docs/MODEL.md §1: the rotors are separate states of the plant).
Gravity is the description's gravity vector, in base frame 0 (Pinocchio's world frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from fjrobot.robot import Robot

__all__ = ["RigidBodyReference", "build_model"]


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _pre(theta_c: float, d_c: float) -> pin.SE3:
    """Rz(theta_c) Tz(d_c)."""
    return pin.SE3(_rz(theta_c), np.array([0.0, 0.0, d_c]))


def _post(a: float, alpha: float) -> pin.SE3:
    """Tx(a) Rx(alpha)."""
    return pin.SE3(_rx(alpha), np.array([a, 0.0, 0.0]))


def build_model(robot: Robot) -> pin.Model:
    """A Pinocchio model of the rigid chain described by `robot` (see module docstring)."""
    model = pin.Model()
    model.name = robot.name or "robot"
    parent = 0
    prev_post = pin.SE3.Identity()
    for i, j in enumerate(robot.joints, start=1):
        placement = prev_post * _pre(j.theta, j.d)
        jm = pin.JointModelRZ() if j.revolute else pin.JointModelPZ()
        jid = model.addJoint(parent, jm, placement, f"joint{i}")
        post = _post(j.a, j.alpha)
        inertia = pin.Inertia(j.link.mass, np.array(j.link.com), np.array(j.link.inertia))
        model.appendBodyToJoint(jid, inertia, post)
        model.addFrame(pin.Frame(f"dh{i}", jid, parent, post, pin.FrameType.OP_FRAME))
        parent = jid
        prev_post = post
    model.gravity = pin.Motion(np.array(robot.gravity, dtype=float), np.zeros(3))
    return model


class RigidBodyReference:
    """D(q), C(q,dq)dq + g(q), g(q) and the flexible-joint plant equations of docs/MODEL.md §1 via Pinocchio."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.model = build_model(robot)
        self.data = self.model.createData()
        self.n = robot.n
        if self.model.nq != self.n or self.model.nv != self.n:
            raise AssertionError("Pinocchio model size does not match the robot")
        self.K = robot.motor_param("K")
        self.r = robot.motor_param("r")
        self.J = robot.motor_param("J")
        self.B = robot.motor_param("B")
        self.R = robot.motor_param("R")
        self.L = robot.motor_param("L")
        self.Kb = robot.motor_param("Kb")
        self.Km = robot.motor_param("Km")

    def _vec(self, x: Any, name: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n,):
            raise ValueError(f"{name} must have shape ({self.n},), got {x.shape}")
        return x

    # ---- rigid chain --------------------------------------------------------------------
    def mass_matrix(self, q: Any) -> np.ndarray:
        """D(q), symmetric n x n."""
        q = self._vec(q, "q")
        M = np.array(pin.crba(self.model, self.data, q), copy=True)
        # crba fills the upper triangle only.
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear(self, q: Any, dq: Any) -> np.ndarray:
        """C(q,dq) dq + g(q)."""
        q = self._vec(q, "q")
        dq = self._vec(dq, "dq")
        return np.array(pin.nonLinearEffects(self.model, self.data, q, dq), copy=True)

    def gravity(self, q: Any) -> np.ndarray:
        """g(q) (the generalized force that holds the chain still: D q'' + C q' + g = tau)."""
        q = self._vec(q, "q")
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q), copy=True)

    def coriolis(self, q: Any, dq: Any) -> np.ndarray:
        """C(q,dq) dq alone."""
        return self.nonlinear(q, dq) - self.gravity(q)

    def inverse_dynamics(self, q: Any, dq: Any, ddq: Any) -> np.ndarray:
        """tau = D ddq + C dq + g (RNEA)."""
        q, dq, ddq = self._vec(q, "q"), self._vec(dq, "dq"), self._vec(ddq, "ddq")
        return np.array(pin.rnea(self.model, self.data, q, dq, ddq), copy=True)

    def forward_dynamics(self, q: Any, dq: Any, tau: Any) -> np.ndarray:
        """ddq = D^-1 (tau - C dq - g), solved with a dense linear solve."""
        q, dq, tau = self._vec(q, "q"), self._vec(dq, "dq"), self._vec(tau, "tau")
        return np.linalg.solve(self.mass_matrix(q), tau - self.nonlinear(q, dq))

    def frame_placements(self, q: Any) -> list[np.ndarray]:
        """4x4 transforms of the DH frames 1..n computed by Pinocchio (for checking the mapping)."""
        q = self._vec(q, "q")
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        out = []
        for i in range(1, self.n + 1):
            fid = self.model.getFrameId(f"dh{i}")
            out.append(np.array(self.data.oMf[fid].homogeneous, copy=True))
        return out

    # ---- flexible-joint plant of docs/MODEL.md §1 -------------------------------------------------
    def spring_torque(self, q: Any, theta_m: Any) -> np.ndarray:
        """tau_s = K (r theta_m - q)."""
        return self.K * (self.r * self._vec(theta_m, "theta_m") - self._vec(q, "q"))

    def flexible_ddq(self, q: Any, dq: Any, theta_m: Any) -> np.ndarray:
        """ddq = D^-1 (K (r theta_m - q) - C dq - g), eq. (1)."""
        return self.forward_dynamics(q, dq, self.spring_torque(q, theta_m))

    def state_derivative(self, x: Any, v: Any, phi: Any = None) -> np.ndarray:
        """dx/dt of the 5n-state model (6): x = (q, dq, theta_m, dtheta_m, i_a), inputs v, phi."""
        n = self.n
        x = np.asarray(x, dtype=float)
        if x.shape != (5 * n,):
            raise ValueError(f"x must have shape ({5 * n},), got {x.shape}")
        q, dq, th, dth, ia = (x[k * n : (k + 1) * n] for k in range(5))
        v = self._vec(v, "v")
        phi = np.zeros(n) if phi is None else self._vec(phi, "phi")
        tau_s = self.spring_torque(q, th)
        ddq = self.forward_dynamics(q, dq, tau_s)
        ddth = (self.Km * ia - self.B * dth - self.r * tau_s) / self.J
        dia = (v - phi - self.R * ia - self.Kb * dth) / self.L
        return np.concatenate([dq, ddq, dth, ddth, dia])

    def equilibrium_state(self, q0: Any) -> np.ndarray:
        """Static equilibrium at q0 (docs/MODEL.md §1): theta_m = (q0 + g/K)/r, i_a = r g / Km, rest."""
        q0 = self._vec(q0, "q0")
        g = self.gravity(q0)
        th = (q0 + g / self.K) / self.r
        ia = self.r * g / self.Km
        z = np.zeros(self.n)
        return np.concatenate([q0, z, th, z, ia])

    def equilibrium_voltage(self, q0: Any) -> np.ndarray:
        """The constant voltage that holds the equilibrium state: v = R i_a (phi = 0)."""
        return self.R * self.equilibrium_state(q0)[4 * self.n :]
