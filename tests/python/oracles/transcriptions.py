"""Direct transcriptions of docs/MODEL.md §2 (DAFC), §3 (trajectory) and §4 (MFPIC) as test oracles.

Written for obviousness, not speed: scalar Python loops, one joint at a time, the equations in the
order docs/MODEL.md states them. Each controller is a class with

    outputs(...)  -> dict      outputs at communication point t_k from the inputs set at t_k and
                               the state as it stands at t_k (direct feedthrough; no state change)
    do_step()                  advance the state from t_k to t_k + h with the t_k values
                               (forward Euler), as fmi2DoStep(t_k, h) does
    run(...)      -> dict      feed a recorded input sequence (arrays of shape (N, n)); returns
                               arrays of shape (N, n) (yhat: (N, n, 9)), row k = outputs at t_k

so it reproduces, number for number, what an FMU must output when given the same inputs.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import scipy.linalg

__all__ = [
    "mu_P",
    "mu_N",
    "mu_Z",
    "psi",
    "rule_index",
    "lyapunov_P",
    "Dafc",
    "tri_N",
    "tri_Z",
    "tri_P",
    "fuzzy_bank",
    "Mfpic",
    "Trajectory",
    "PAPER_ALPHA",
    "PAPER_KI",
    "PAPER_KP",
    "PAPER_Q_END",
]

PAPER_ALPHA = (200.0, 600.0, 500.0, 400.0)
PAPER_KI = (1.5, 1.5, 0.02, 0.04)
PAPER_KP = (0.5, 0.25, 0.4, 0.05)
PAPER_Q_END = (math.pi / 2, math.pi / 2, 0.1 * math.pi, math.pi / 2)
# Table 3, all motors.
PAPER_MOTOR = {"R": 1.6, "Kb": 0.26, "Km": 0.26, "r": 0.01, "v_max": 42.0}


def _per_joint(value: Any, n: int, name: str) -> list[float]:
    """Broadcast a scalar to n joints, or check a sequence has n entries."""
    if np.isscalar(value):
        return [float(value)] * n
    vals = [float(v) for v in value]
    if len(vals) != n:
        raise ValueError(f"{name}: expected {n} values, got {len(vals)}")
    return vals


def _sat(x: float, limit: float) -> float:
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


def _rows(arr: Any, n: int, name: str) -> np.ndarray:
    a = np.asarray(arr, dtype=float)
    if a.ndim != 2 or a.shape[1] != n:
        raise ValueError(f"{name}: expected shape (N, {n}), got {a.shape}")
    return a


# =============================================================================================
# §2 DAFC
# =============================================================================================


def mu_P(x: float) -> float:
    """Eq. (18): S-shaped spline from 0 (x <= 0) to 1 (x >= 1)."""
    if x <= 0.0:
        return 0.0
    if x <= 0.5:
        return 2.0 * x * x
    if x <= 1.0:
        return 1.0 - 2.0 * (x - 1.0) ** 2
    return 1.0


def mu_N(x: float) -> float:
    """Eq. (18): mirror of mu_P, 1 for x <= -1 falling to 0 at x = 0."""
    if x <= -1.0:
        return 1.0
    if x <= -0.5:
        return 1.0 - 2.0 * (x + 1.0) ** 2
    if x <= 0.0:
        return 2.0 * x * x
    return 0.0


def mu_Z(x: float, sigma: float = 0.3) -> float:
    """Eq. (18): Gaussian exp(-x^2 / (2 sigma^2))."""
    return math.exp(-(x * x) / (2.0 * sigma * sigma))


def rule_index(a: int, b: int) -> int:
    """1-based rule number l = 3(a-1) + b for x1 in set a, x2 in set b (1 = N, 2 = Z, 3 = P)."""
    if a not in (1, 2, 3) or b not in (1, 2, 3):
        raise ValueError("sets are numbered 1 (N), 2 (Z), 3 (P)")
    return 3 * (a - 1) + b


def psi(x1: float, x2: float, sigma: float = 0.3) -> np.ndarray:
    """Eq. (21): normalised firing strengths psi_1..psi_9 (returned 0-based: psi[l-1])."""
    m1 = {1: mu_N(x1), 2: mu_Z(x1, sigma), 3: mu_P(x1)}
    m2 = {1: mu_N(x2), 2: mu_Z(x2, sigma), 3: mu_P(x2)}
    w = np.zeros(9)
    for a in (1, 2, 3):
        for b in (1, 2, 3):
            w[rule_index(a, b) - 1] = m1[a] * m2[b]
    total = 0.0
    for l in range(9):
        total += w[l]
    # total > 0 everywhere: mu_Z > 0 for finite x, so the Z-Z rule always fires.
    return w / total


def lyapunov_P(kp: float, kd: float, Q: Any) -> np.ndarray:
    """Solve A^T P + P A = -Q, A = [[0, 1], [-kp, -kd]] (eq. 28); error unless P > 0.

    scipy.linalg.solve_continuous_lyapunov(a, q) solves a X + X a^H = q, so a = A^T, q = -Q.
    """
    A = np.array([[0.0, 1.0], [-float(kp), -float(kd)]])
    Q = np.asarray(Q, dtype=float)
    if Q.shape != (2, 2) or not np.allclose(Q, Q.T, rtol=0, atol=0):
        raise ValueError(f"Q must be a symmetric 2x2 matrix, got {Q!r}")
    with np.errstate(all="ignore"):
        P = scipy.linalg.solve_continuous_lyapunov(A.T, -Q)
    if not np.all(np.isfinite(P)):
        raise ValueError(f"Lyapunov equation has no solution for kp={kp}, kd={kd}")
    P = 0.5 * (P + P.T)
    resid = A.T @ P + P @ A + Q
    if np.max(np.abs(resid)) > 1e-9 * max(1.0, np.max(np.abs(Q)), np.max(np.abs(P))):
        raise ValueError(f"Lyapunov equation is singular for kp={kp}, kd={kd}")
    if np.linalg.eigvalsh(P).min() <= 0.0:
        raise ValueError(f"P is not positive definite for kp={kp}, kd={kd}, Q={Q.tolist()}: {P.tolist()}")
    return P


class Dafc:
    """n independent DAFC joint controllers, docs/MODEL.md §2, sampled at step h."""

    def __init__(
        self,
        n: int = 4,
        h: float = 1e-3,
        *,
        kp: float = 1.0,
        kd: float = 1.0,
        k1: float = 0.4,
        alpha: float | Sequence[float] = PAPER_ALPHA,
        sigma: float = 0.3,
        v_max: float = 42.0,
        Q: Any = ((1.0, 0.0), (0.0, 1.0)),
        yhat0: Any = None,
    ) -> None:
        self.n = n
        self.h = float(h)
        self.k1 = float(k1)
        self.alpha = _per_joint(alpha, n, "alpha")
        self.sigma = float(sigma)
        self.v_max = float(v_max)
        self.P = lyapunov_P(kp, kd, Q)
        self.P2 = (float(self.P[0, 1]), float(self.P[1, 1]))  # second column of P
        if yhat0 is None:
            self.yhat = [[0.0] * 9 for _ in range(n)]
        else:
            y0 = np.asarray(yhat0, dtype=float)
            if y0.shape != (n, 9):
                raise ValueError(f"yhat0 must have shape ({n}, 9)")
            self.yhat = [list(map(float, row)) for row in y0]
        self.int_e = [0.0] * n
        self._last: list[tuple[float, float, float, np.ndarray]] | None = None

    def outputs(self, q_ref: Sequence[float], dq_ref: Sequence[float], q: Sequence[float], dq: Sequence[float]) -> dict[str, np.ndarray]:
        v = np.zeros(self.n)
        e_out = np.zeros(self.n)
        x1_out = np.zeros(self.n)
        x2_out = np.zeros(self.n)
        psi_out = np.zeros((self.n, 9))
        yhat_out = np.zeros((self.n, 9))
        last = []
        for i in range(self.n):
            e = float(q_ref[i]) - float(q[i])
            de = float(dq_ref[i]) - float(dq[i])
            x1 = e + self.k1 * self.int_e[i]  # (14)
            x2 = de + self.k1 * e  # (15)
            p = psi(x1, x2, self.sigma)  # (21)
            u = 0.0
            for l in range(9):
                u += self.yhat[i][l] * p[l]  # (20)
            v[i] = _sat(u, self.v_max)  # Assumption 3
            e_out[i], x1_out[i], x2_out[i] = e, x1, x2
            psi_out[i] = p
            yhat_out[i] = self.yhat[i]
            last.append((e, x1, x2, p))
        self._last = last
        return {"v": v, "e": e_out, "yhat": yhat_out, "x1": x1_out, "x2": x2_out, "psi": psi_out}

    def do_step(self) -> None:
        if self._last is None:
            raise RuntimeError("do_step before outputs: set the inputs at t_k first")
        for i, (e, x1, x2, p) in enumerate(self._last):
            s = x1 * self.P2[0] + x2 * self.P2[1]  # X^T P2
            for l in range(9):
                self.yhat[i][l] += self.h * self.alpha[i] * s * p[l]  # (31), forward Euler
            self.int_e[i] += self.h * e
        self._last = None

    def run(self, q_ref: Any, dq_ref: Any, q: Any, dq: Any) -> dict[str, np.ndarray]:
        """Row k of each input = values set at t_k. Returns outputs at every t_k."""
        q_ref, dq_ref = _rows(q_ref, self.n, "q_ref"), _rows(dq_ref, self.n, "dq_ref")
        q, dq = _rows(q, self.n, "q"), _rows(dq, self.n, "dq")
        N = q_ref.shape[0]
        if not (dq_ref.shape[0] == q.shape[0] == dq.shape[0] == N):
            raise ValueError("inputs differ in length")
        out = {"v": np.zeros((N, self.n)), "e": np.zeros((N, self.n)), "yhat": np.zeros((N, self.n, 9))}
        for k in range(N):
            o = self.outputs(q_ref[k], dq_ref[k], q[k], dq[k])
            for key in out:
                out[key][k] = o[key]
            self.do_step()
        return out


# =============================================================================================
# §4 MFPIC (the project's stated interpretation of Tang, Chen and Lu 2001)
# =============================================================================================


def tri_N(x: float) -> float:
    """1 for x <= -1, falling linearly to 0 at x = 0."""
    if x <= -1.0:
        return 1.0
    if x < 0.0:
        return -x
    return 0.0


def tri_Z(x: float) -> float:
    """triangle(-1, 0, 1)."""
    if x <= -1.0 or x >= 1.0:
        return 0.0
    if x <= 0.0:
        return x + 1.0
    return 1.0 - x


def tri_P(x: float) -> float:
    """Mirror of tri_N."""
    if x >= 1.0:
        return 1.0
    if x > 0.0:
        return x
    return 0.0


def fuzzy_bank(x: float) -> float:
    """Three rules IF x is N/Z/P THEN F = -1/0/+1, singleton consequents, weighted average."""
    wn, wz, wp = tri_N(x), tri_Z(x), tri_P(x)
    return (wn * -1.0 + wz * 0.0 + wp * 1.0) / (wn + wz + wp)


class Mfpic:
    """n MFPIC joint controllers with inner torque loop, docs/MODEL.md §4, sampled at step h."""

    def __init__(
        self,
        n: int = 4,
        h: float = 1e-3,
        *,
        ki: float | Sequence[float] = PAPER_KI,
        kp: float | Sequence[float] = PAPER_KP,
        s_e: float | Sequence[float] = 1.0,
        s_r: float | Sequence[float] = 1.0,
        G0: float = 1.0,
        beta: float = 0.5,
        k_tau: float = 1.0,
        r: float | Sequence[float] = PAPER_MOTOR["r"],
        R: float | Sequence[float] = PAPER_MOTOR["R"],
        Km: float | Sequence[float] = PAPER_MOTOR["Km"],
        Kb: float | Sequence[float] = PAPER_MOTOR["Kb"],
        v_max: float | Sequence[float] = PAPER_MOTOR["v_max"],
        u0: float | Sequence[float] = 0.0,
    ) -> None:
        self.n = n
        self.h = float(h)
        self.ki = _per_joint(ki, n, "ki")
        self.kp = _per_joint(kp, n, "kp")
        self.s_e = _per_joint(s_e, n, "s_e")
        self.s_r = _per_joint(s_r, n, "s_r")
        self.G0 = float(G0)
        self.beta = float(beta)
        self.k_tau = float(k_tau)
        self.r = _per_joint(r, n, "r")
        self.R = _per_joint(R, n, "R")
        self.Km = _per_joint(Km, n, "Km")
        self.Kb = _per_joint(Kb, n, "Kb")
        self.v_max = _per_joint(v_max, n, "v_max")
        self.u = _per_joint(u0, n, "u0")
        self._last: list[tuple[float, float]] | None = None

    def outputs(
        self,
        q_ref: Sequence[float],
        dq_ref: Sequence[float],
        q: Sequence[float],
        dq: Sequence[float],
        tau_s: Sequence[float],
        dtheta_m: Sequence[float],
    ) -> dict[str, np.ndarray]:
        v = np.zeros(self.n)
        tau_d = np.zeros(self.n)
        last = []
        for i in range(self.n):
            e = float(q_ref[i]) - float(q[i])
            de = float(dq_ref[i]) - float(dq[i])
            E = e / self.s_e[i]
            Rr = de / self.s_r[i]
            td = self.u[i]  # tau_d,k = u_k
            tm = self.r[i] * (td + self.k_tau * (td - float(tau_s[i])))  # motor torque command
            vv = self.R[i] * tm / self.Km[i] + self.Kb[i] * float(dtheta_m[i])
            v[i] = _sat(vv, self.v_max[i])
            tau_d[i] = td
            last.append((E, Rr))
        self._last = last
        return {"v": v, "tau_d": tau_d}

    def do_step(self) -> None:
        if self._last is None:
            raise RuntimeError("do_step before outputs: set the inputs at t_k first")
        for i, (E, Rr) in enumerate(self._last):
            FE = fuzzy_bank(E)
            FR = fuzzy_bank(Rr)
            G = self.G0 * (self.beta + (1.0 - self.beta) * min(abs(E), 1.0))
            self.u[i] = self.u[i] + self.h * G * (self.kp[i] * self.s_r[i] * FR + self.ki[i] * self.s_e[i] * FE)
        self._last = None

    def run(self, q_ref: Any, dq_ref: Any, q: Any, dq: Any, tau_s: Any, dtheta_m: Any) -> dict[str, np.ndarray]:
        arrs = [
            _rows(a, self.n, nm)
            for a, nm in ((q_ref, "q_ref"), (dq_ref, "dq_ref"), (q, "q"), (dq, "dq"), (tau_s, "tau_s"), (dtheta_m, "dtheta_m"))
        ]
        N = arrs[0].shape[0]
        if any(a.shape[0] != N for a in arrs):
            raise ValueError("inputs differ in length")
        out = {"v": np.zeros((N, self.n)), "tau_d": np.zeros((N, self.n))}
        for k in range(N):
            o = self.outputs(*(a[k] for a in arrs))
            out["v"][k] = o["v"]
            out["tau_d"][k] = o["tau_d"]
            self.do_step()
        return out


# =============================================================================================
# §3 trajectory
# =============================================================================================


class Trajectory:
    """Rest-to-rest cubic q_ref = q_start + (q_end - q_start)(3 tau^2 - 2 tau^3), tau = clamp(t/t_f).

    dq_ref and ddq_ref are the derivatives of q_ref. Convention at the ends (the paper leaves it open; docs/MODEL.md §3):
    the cubic's derivatives on the closed interval 0 <= t <= t_f, zero outside it; so
    ddq_ref(0) = 6 dq / t_f^2 and ddq_ref(t_f) = -6 dq / t_f^2 (one-sided limits from inside).
    """

    def __init__(self, q_start: Any = (0.0, 0.0, 0.0, 0.0), q_end: Any = PAPER_Q_END, t_f: float = 15.0) -> None:
        self.q_start = [float(x) for x in q_start]
        self.q_end = [float(x) for x in q_end]
        if len(self.q_start) != len(self.q_end):
            raise ValueError("q_start and q_end differ in length")
        self.n = len(self.q_start)
        self.t_f = float(t_f)
        if not (self.t_f > 0.0 and math.isfinite(self.t_f)):
            raise ValueError("t_f must be positive and finite")

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tau = min(max(t / self.t_f, 0.0), 1.0)
        inside = 0.0 <= t <= self.t_f
        q = np.zeros(self.n)
        dq = np.zeros(self.n)
        ddq = np.zeros(self.n)
        for i in range(self.n):
            delta = self.q_end[i] - self.q_start[i]
            q[i] = self.q_start[i] + delta * (3.0 * tau**2 - 2.0 * tau**3)
            if inside:
                dq[i] = delta * (6.0 * tau - 6.0 * tau**2) / self.t_f
                ddq[i] = delta * (6.0 - 12.0 * tau) / self.t_f**2
        return q, dq, ddq

    def run(self, times: Sequence[float]) -> dict[str, np.ndarray]:
        times = np.asarray(times, dtype=float)
        out = {k: np.zeros((times.size, self.n)) for k in ("q_ref", "dq_ref", "ddq_ref")}
        for k, t in enumerate(times):
            out["q_ref"][k], out["dq_ref"][k], out["ddq_ref"][k] = self.at(float(t))
        return out
