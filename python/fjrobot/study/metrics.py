"""The numbers of one closed-loop run (one Parquet row), from its CosimResult.

Per joint j (1-based): e_j = q_ref_j - q_j at the communication points t_0..t_N;
    max_abs_e[j]   max |e_j|                      (rad, or m for a prismatic joint)
    rms_e[j]       sqrt(mean e_j^2)
    t_sat[j]       time the held voltage is at the limit, |v_j| >= v_max_j - 1e-9 (s); v_k is
                   held over [t_k, t_k+1), so the last point does not count
    peak_abs_i[j]  max |Ia_j|                     (A)
and for the run: diverged = some output is not finite, or max_j max_abs_e[j] exceeds the study's
divergence_threshold.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .adapter import CosimResult

__all__ = ["metric_columns", "run_metrics", "SAT_TOL"]

SAT_TOL = 1e-9
PER_JOINT = ("max_abs_e", "rms_e", "t_sat", "peak_abs_i")


def metric_columns(n: int) -> list[str]:
    """The metric column names of an n-joint robot, in table order."""
    return [f"{m}[{j}]" for m in PER_JOINT for j in range(1, n + 1)] + ["max_e", "diverged"]


def _finite_max(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if np.all(np.isfinite(x)) else float("nan")


def run_metrics(res: CosimResult, v_max: Sequence[float], threshold: float) -> dict[str, Any]:
    """The metric columns of one run (see the module docstring)."""
    q = res.vector("plant", "q")
    e = res.vector("trajectory", "q_ref") - q
    v = res.vector("plant", "v")
    ia = res.vector("plant", "i_a")
    n = q.shape[1]
    held = slice(0, max(1, len(res.time) - 1))
    out: dict[str, Any] = {}
    for j in range(n):
        out[f"max_abs_e[{j + 1}]"] = _finite_max(e[:, j])
    for j in range(n):
        ej = e[:, j]
        out[f"rms_e[{j + 1}]"] = float(np.sqrt(np.mean(ej * ej))) if np.all(np.isfinite(ej)) else float("nan")
    for j in range(n):
        sat = np.abs(v[held, j]) >= float(v_max[j]) - SAT_TOL
        out[f"t_sat[{j + 1}]"] = float(np.count_nonzero(sat) * res.step)
    for j in range(n):
        out[f"peak_abs_i[{j + 1}]"] = _finite_max(ia[:, j])
    peaks = [out[f"max_abs_e[{j + 1}]"] for j in range(n)]
    finite = all(np.isfinite(p) for p in peaks) and all(
        np.all(np.isfinite(a)) for a in (q, v, ia))
    out["max_e"] = max(peaks) if finite else float("nan")
    out["diverged"] = bool(not finite or out["max_e"] > threshold)
    return out
