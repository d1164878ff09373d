"""Numbers behind the "Differences from the paper" explanations, from the FMUs' outputs."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..cosim import CosimResult
from .metrics import signed_peak, vector_or_none
from .modelvars import start_value


def firing_strengths(Y: np.ndarray) -> np.ndarray:
    """psi_l(t_k) of each joint, (N-1, n, m), recovered from the DAFC's own outputs: law (31)
    moves every centre by yhat_l(t_k+1) - yhat_l(t_k) = h alpha X^T P2 psi_l(t_k) and the psi_l sum
    to 1 (eq. 21), so psi_l = delta yhat_l / sum_m delta yhat_m. NaN where no centre moved
    (X^T P2 = 0, e.g. at zero error)."""
    d = np.diff(Y, axis=0)
    total = d.sum(axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total != 0.0, d / np.where(total != 0.0, total, 1.0), np.nan)


def _yhat_joint(j: int, yj: np.ndarray, psi5: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> dict[str, Any]:
    final = yj[-1]
    y5 = final[4]
    return {
        "joint": j + 1,
        "final": [float(x) for x in final],
        "final_yhat5": float(y5),
        "max_abs_final_other": float(np.max(np.abs(np.delete(final, 4)))),
        "max_spread_final": float(np.max(np.abs(final - y5))),
        "max_spread_over_run": float(np.max(np.abs(yj - yj[:, [4]]))),
        "max_abs_yhat5": float(np.max(np.abs(yj[:, 4]))),
        "max_abs_other_over_run": float(np.max(np.abs(np.delete(yj, 4, axis=1)))),
        "psi5_min": float(psi5.min()) if psi5.size else None,
        "psi5_mean": float(psi5.mean()) if psi5.size else None,
        "psi5_frac_above_0_9": float(np.mean(psi5 > 0.9)) if psi5.size else None,
        "max_abs_x1": float(np.max(np.abs(x1))),
        "max_abs_x2": float(np.max(np.abs(x2))),
    }


def yhat_evidence(res: CosimResult, k1: float) -> dict[str, Any] | None:
    """How the 9 centres of each joint's DAFC compare (Fig. 8), and how much the Z-Z rule fires
    (psi_5 from firing_strengths, over the steps where the adaptation moved). The fuzzy inputs
    x1 = e + k1 int_e, x2 = de + k1 e (eq. 19) from the DAFC's outputs e, int_e, de."""
    try:
        Y = res.matrix("controller", "yhat")  # (N, n, 9)
    except KeyError:
        return None
    n = Y.shape[1]
    if Y.shape[2] < 5:
        return None  # not the 9-rule DAFC (e.g. a test double)
    e = res.vector("controller", "e")
    x1 = e + k1 * res.vector("controller", "int_e")
    x2 = res.vector("controller", "de") + k1 * e
    psi = firing_strengths(Y)
    stride = max(1, Y.shape[0] // 3000)
    joints = []
    for j in range(n):
        psi5 = psi[::stride, j, 4]
        joints.append(_yhat_joint(j, Y[:, j, :], psi5[np.isfinite(psi5)], x1[:, j], x2[:, j]))
    return {"joints": joints, "psi_sample_stride": stride}


def mfpic_evidence(res: CosimResult, cvars: Mapping[str, Any], n: int) -> dict[str, Any]:
    """Observed torque-command rate against the MFPIC's own bound |dtau_d/dt| <= tau_d_rate_max[i]
    = G0 (kp s_r + ki s_e) (a calculated parameter of the FMU, recorded at t_0)."""
    out: dict[str, Any] = {}
    tau = vector_or_none(res, "controller", "tau_d")
    for key in ("G0", "beta"):
        out[key] = start_value(cvars, key)
    for key in ("kp", "ki", "s_e", "s_r"):
        out[key] = [start_value(cvars, f"{key}[{i}]") for i in range(1, n + 1)]
    if tau is None:
        return out
    bound = res.vector("controller", "tau_d_rate_max")[0]
    rate = np.abs(np.diff(tau, axis=0)) / res.step
    T = res.time[-1] - res.time[0]
    out["joints"] = [{
        "joint": j + 1,
        "rate_bound": float(bound[j]),
        "max_rate_observed": float(rate[:, j].max()) if rate.size else 0.0,
        "max_abs_tau_d": float(np.max(np.abs(tau[:, j]))),
        "max_tau_d_signed": signed_peak(tau[:, j])[0],
        "max_reachable_tau_d": float(bound[j]) * T,
        "final_tau_d": float(tau[-1, j]),
    } for j in range(n)]
    out["duration"] = float(T)
    return out


def start_evidence(res: CosimResult, n: int, window: float = 0.5) -> dict[str, Any]:
    """What happens at t = 0: accelerations, initial fall, time until the error first turns."""
    out: dict[str, Any] = {}
    ddq = vector_or_none(res, "plant", "ddq")
    q = res.vector("plant", "q")
    e = res.vector("trajectory", "q_ref") - q
    t = res.time
    w = t <= t[0] + window
    out["window"] = window
    out["ddq0"] = [float(x) for x in ddq[0]] if ddq is not None else None
    out["ddq_at_1"] = [float(x) for x in ddq[1]] if ddq is not None and len(t) > 1 else None
    out["max_abs_e_window"] = [float(np.max(np.abs(e[w, j]))) for j in range(n)]
    out["e_signed_peak_window"] = [signed_peak(e[w, j])[0] for j in range(n)]
    out["t_peak_window"] = [float(t[w][np.argmax(np.abs(e[w, j]))]) for j in range(n)]
    tau_s = vector_or_none(res, "plant", "tau_s")
    if tau_s is not None:
        out["tau_s_end"] = [float(x) for x in tau_s[-1]]
    return out
