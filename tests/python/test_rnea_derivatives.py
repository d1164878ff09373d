"""The Rust RNEA derivatives (flexible-robot `RneaDerivatives`, forward-mode differentiation of the
Newton-Euler recursion) against Pinocchio's `computeRNEADerivatives` (Carpentier & Mansard, RSS
2018: an independent algorithm in spatial algebra) on the shipped robots.

The Rust side is the example `rnea_derivatives` (stdin: q q' q'' per line; stdout: tau, dtau/dq,
dtau/dq' row-major). Pinocchio's model is oracles.refdyn.build_model, the one test_refdyn.py checks
against closed forms. Skips when cargo is not installed.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from fjrobot.robot import load_robot
from oracles.refdyn import build_model

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "flexible-robot" / "robots"
STATES = 25


def rust_derivatives(robot_file: Path, states: np.ndarray, n: int):
    if shutil.which("cargo") is None:
        pytest.skip("cargo is not installed")
    cmd = ["cargo", "run", "--release", "-q", "-p", "flexible-robot", "--example", "rnea_derivatives", "--",
           str(robot_file)]
    lines = "\n".join(" ".join(repr(float(x)) for x in row) for row in states) + "\n"
    proc = subprocess.run(cmd, cwd=ROOT, input=lines, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = np.array([[float(x) for x in line.split()] for line in proc.stdout.splitlines()])
    assert out.shape == (len(states), n + 2 * n * n)
    return out[:, :n], out[:, n:n + n * n].reshape(-1, n, n), out[:, n + n * n:].reshape(-1, n, n)


@pytest.mark.parametrize("name", ["scara", "puma560", "chain12", "ur5"])
def test_rnea_derivatives_match_pinocchio(name):
    path = ROBOTS / f"{name}.toml"
    robot = load_robot(path)
    n = robot.n
    model = build_model(robot)
    data = model.createData()
    rng = np.random.default_rng(20261224)
    states = np.hstack([rng.uniform(-2, 2, (STATES, n)), rng.uniform(-1.5, 1.5, (STATES, n)),
                        rng.uniform(-3, 3, (STATES, n))])
    tau, dtau_dq, dtau_dv = rust_derivatives(path, states, n)
    worst = 0.0
    for k, row in enumerate(states):
        q, v, a = row[:n], row[n:2 * n], row[2 * n:]
        ref_tau = np.array(pin.rnea(model, data, q, v, a))
        pin.computeRNEADerivatives(model, data, q, v, a)
        ref_q, ref_v = np.array(data.dtau_dq), np.array(data.dtau_dv)
        np.testing.assert_allclose(tau[k], ref_tau, rtol=1e-12, atol=1e-12 * np.abs(ref_tau).max())
        # Relative to the pair's scale (with gravity dtau/dq' can be far smaller than dtau/dq).
        scale = max(np.abs(ref_q).max(), np.abs(ref_v).max())
        diff = max(np.abs(dtau_dq[k] - ref_q).max(), np.abs(dtau_dv[k] - ref_v).max())
        worst = max(worst, diff / scale)
    print(f"{name}: largest relative difference to Pinocchio's computeRNEADerivatives: {worst:.2e}")
    assert worst < 1e-12, worst
