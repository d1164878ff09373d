"""Independent cross-check of the Rust stability analysis (crate `stability`, docs/MODEL.md §6).

The closed-loop sampled-data matrix is rebuilt here from scratch: the plant's Jacobian by central
differences of the Python/Pinocchio reference dynamics (oracles.refdyn, not the Rust plant), its
zero-order-hold discretisation with scipy.linalg.expm, and each joint's DAFC from docs/MODEL.md §2 linearised
about zero error with P from oracles.transcriptions.lyapunov_P. The spectral radius must agree with
the Rust JSON to 1e-6 relative, for the paper's gains and for the project's stable design.

Skips when cargo is not installed.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from oracles.refdyn import RigidBodyReference
from oracles.transcriptions import lyapunov_P

ROOT = Path(__file__).resolve().parents[2]
H = 1e-3
KP, KD, K1 = 1.0, 1.0, 0.4
PAPER_ALPHA = [200.0, 600.0, 500.0, 400.0]


@pytest.fixture(scope="module")
def rust_report(tmp_path_factory, scara_path):
    if shutil.which("cargo") is None:
        pytest.skip("cargo is not installed")
    out = tmp_path_factory.mktemp("stability") / "report.json"
    # The same robot file for both sides: the tests' own SCARA copy.
    cmd = ["cargo", "run", "--release", "-q", "-p", "stability", "--",
           "--robot", str(scara_path), "--json", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text())


def jacobians(ref: RigidBodyReference, x0: np.ndarray, v0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A = df/dx, B = df/dv by central differences (step 1e-6 max(1, |.|))."""
    nx, nv = x0.size, v0.size
    A = np.zeros((nx, nx))
    B = np.zeros((nx, nv))
    for j in range(nx):
        d = 1e-6 * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += d
        xm[j] -= d
        A[:, j] = (ref.state_derivative(xp, v0) - ref.state_derivative(xm, v0)) / (2 * d)
    for j in range(nv):
        d = 1e-6 * max(1.0, abs(v0[j]))
        vp, vm = v0.copy(), v0.copy()
        vp[j] += d
        vm[j] -= d
        B[:, j] = (ref.state_derivative(x0, vp) - ref.state_derivative(x0, vm)) / (2 * d)
    return A, B


def zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """exp([[A, B], [0, 0]] h) = [[Ad, Bd], [0, I]]."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = scipy.linalg.expm(M)
    return E[:n, :n], E[:n, n:]


def closed_loop(Ad: np.ndarray, Bd: np.ndarray, alpha, h: float, P: np.ndarray) -> np.ndarray:
    """z_{k+1} = Phi z_k, z = (plant x (5n), then per joint (int_e_j, yhat5_j)), from docs/MODEL.md §2:

    e = -dq_j, e' = -ddq_j (q_ref = q0, dq_ref = 0); x1 = e + k1 int_e; x2 = e' + k1 e;
    int_e <- int_e + h e;  yhat5 <- yhat5 + h alpha (P12 x1 + P22 x2)  (31), psi5 = 1;
    v_j = yhat5_j, held over the step (ZOH).
    """
    n = len(alpha)
    nx = 5 * n
    p12, p22 = P[0, 1], P[1, 1]
    Phi = np.zeros((nx + 2 * n, nx + 2 * n))
    Phi[:nx, :nx] = Ad
    for j, a in enumerate(alpha):
        ie, y5 = nx + 2 * j, nx + 2 * j + 1
        q, dq = j, n + j
        Phi[:nx, y5] = Bd[:, j]
        # int_e row: int_e + h e, e = -q.
        Phi[ie, ie] = 1.0
        Phi[ie, q] = -h
        # yhat5 row: h alpha (P12 (e + k1 int_e) + P22 (e' + k1 e)).
        Phi[y5, y5] = 1.0
        Phi[y5, ie] = h * a * p12 * K1
        Phi[y5, q] = -h * a * (p12 + p22 * K1)
        Phi[y5, dq] = -h * a * p22
    return Phi


@pytest.fixture(scope="module")
def plant(scara):
    ref = RigidBodyReference(scara)
    q0 = np.zeros(ref.n)
    x0 = ref.equilibrium_state(q0)
    v0 = ref.equilibrium_voltage(q0)
    assert np.max(np.abs(ref.state_derivative(x0, v0))) < 1e-9
    A, B = jacobians(ref, x0, v0)
    Ad, Bd = zoh(A, B, H)
    return A, Ad, Bd


def spectral_radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def test_rust_report_uses_the_paper_gains(rust_report):
    g = rust_report["gains"]
    assert (g["kp"], g["kd"], g["k1"]) == (KP, KD, K1)
    assert (g["q"]["m11"], g["q"]["m12"], g["q"]["m22"]) == (1.0, 0.0, 1.0)
    assert g["alpha_nominal"] == PAPER_ALPHA
    assert rust_report["step"] == H
    P = lyapunov_P(KP, KD, np.eye(2))
    np.testing.assert_allclose([g["p"]["m11"], g["p"]["m12"], g["p"]["m22"]],
                               [P[0, 0], P[0, 1], P[1, 1]], rtol=1e-14)


def test_paper_gain_spectral_radius_matches(rust_report, plant):
    _, Ad, Bd = plant
    P = lyapunov_P(KP, KD, np.eye(2))
    rho = spectral_radius(closed_loop(Ad, Bd, PAPER_ALPHA, H, P))
    rust = rust_report["nominal"]["spectral_radius"]
    assert rho == pytest.approx(rust, rel=1e-6)
    assert rho > 1.0  # the paper's gains do not stabilise the linearised loop
    assert rust_report["nominal"]["stable"] is False


def test_design_spectral_radius_matches(rust_report, plant):
    A, Ad, Bd = plant
    design = rust_report["design"]
    assert design is not None, rust_report.get("design_error")
    P = lyapunov_P(KP, KD, np.eye(2))
    Phi = closed_loop(Ad, Bd, design["alpha"], H, P)
    lam = np.linalg.eigvals(Phi)
    rust = design["closed_loop"]
    assert spectral_radius(Phi) == pytest.approx(rust["spectral_radius"], rel=1e-6)
    assert (spectral_radius(Phi) < 1.0) == design["strictly_stable"]
    # Unresolved resonances from the Python plant itself: open-loop modes with zeta < 0.01 and
    # wn h > 1. Remove each one's closed-loop continuation (the eigenvalue nearest e^{+-sh}); every
    # other mode must decay, with the radius Rust reports.
    s = np.linalg.eigvals(A)
    wn = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(wn > 0, -s.real / wn, 1.0)
    resonant = s[(s.imag > 0) & (zeta < 0.01) & (wn * H > 1.0)]
    assert len(resonant) == len(rust_report["unresolved_resonances"])
    rest = list(lam)
    for sr in resonant:
        for target in (np.exp(sr * H), np.exp(np.conj(sr) * H)):
            k = int(np.argmin([abs(x - target) for x in rest]))
            rest.pop(k)
    resolved = float(np.max(np.abs(rest)))
    assert resolved == pytest.approx(rust["resolved_spectral_radius"], rel=1e-6)
    assert resolved < 1.0
