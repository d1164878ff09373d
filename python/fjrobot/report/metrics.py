"""Per-joint numbers of one run: the tracking error e = q_ref - q, its signed and absolute maximum
and RMS, peak and RMS voltage and current, time in saturation and the first saturation time."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..cosim import CosimResult


def signed_peak(x: np.ndarray) -> tuple[float, int]:
    k = int(np.argmax(np.abs(x)))
    return float(x[k]), k


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def vector_or_none(res: CosimResult, role: str, base: str) -> np.ndarray | None:
    try:
        return res.vector(role, base)
    except KeyError:
        return None


def joint_metrics(res: CosimResult, v_max: Sequence[float], tol: float = 1e-9) -> list[dict[str, Any]]:
    """Per-joint numbers of one run. e = q_ref - q (trajectory and plant outputs at t_k);
    v = the voltage the plant held over [t_k, t_k+1); saturation: |v| >= v_max - tol."""
    t = res.time
    h = res.step
    q = res.vector("plant", "q")
    q_ref = res.vector("trajectory", "q_ref")
    e = q_ref - q
    v = res.vector("plant", "v")
    ia = vector_or_none(res, "plant", "i_a")
    n = q.shape[1]
    out = []
    held = slice(0, max(1, len(t) - 1))  # v_k is held over [t_k, t_k+1); the last row is not held
    for j in range(n):
        m: dict[str, Any] = {"joint": j + 1}
        ej = e[:, j]
        m["max_e_signed"], k = signed_peak(ej)
        m["max_abs_e"] = abs(m["max_e_signed"])
        m["t_max_e"] = float(t[k])
        m["rms_e"] = rms(ej)
        m["final_e"] = float(ej[-1])
        vj = v[:, j]
        m["peak_v_signed"], k = signed_peak(vj)
        m["peak_abs_v"] = abs(m["peak_v_signed"])
        m["rms_v"] = rms(vj)
        vm = float(v_max[j])
        sat = np.abs(vj[held]) >= vm - tol
        m["v_max"] = vm
        m["t_sat"] = float(np.count_nonzero(sat) * h)
        m["frac_sat"] = float(np.count_nonzero(sat) / sat.size)
        m["first_sat"] = float(t[held][np.argmax(sat)]) if sat.any() else None
        if ia is not None:
            ij = ia[:, j]
            m["max_i_signed"], k = signed_peak(ij)
            m["max_abs_i"] = abs(m["max_i_signed"])
            m["t_max_i"] = float(t[k])
            m["rms_i"] = rms(ij)
        else:
            m["max_i_signed"] = m["max_abs_i"] = m["t_max_i"] = m["rms_i"] = None
        # error envelope in thirds of the run (growth = instability / growing oscillation)
        thirds = np.array_split(np.arange(len(t)), 3)
        m["max_abs_e_thirds"] = [float(np.max(np.abs(ej[idx]))) if idx.size else None for idx in thirds]
        out.append(m)
    return out
