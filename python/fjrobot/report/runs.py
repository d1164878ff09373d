"""Running the scenarios and the diagnostic runs on fmpy (cosim.simulate_loop, sample-hold order)."""

from __future__ import annotations

import json
import math
import time as _time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..cosim import CosimResult, simulate_loop
from ..progress import Progress
from .fmt import num
from .metrics import joint_metrics, vector_or_none
from .modelvars import model_vars, start_value, voltage_limits
from .paper import STRICT_JSON, STRICT_NAME, STRICT_STEP, Scenario
from .stability import run_stability


@dataclass
class Run:
    scenario: Scenario
    status: str = "not run"  # "ok" | "failed" | "skipped"
    reason: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    result: CosimResult | None = None
    wall_time: float | None = None
    metrics: list[dict[str, Any]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


def _record_for(controller_vars: Mapping[str, Any], controller: str) -> dict[str, list[str]]:
    """The calculated parameters the report reads: the DAFC's P of eq. (28), the MFPIC's
    torque-rate bound tau_d_rate_max[i] (docs/MODEL.md §4)."""
    if controller == "dafc":
        return {"controller": [nm for nm in ("P[1,1]", "P[1,2]", "P[2,2]") if nm in controller_vars]}
    n = len([nm for nm in controller_vars if nm.startswith("tau_d[")])
    return {"controller": [f"tau_d_rate_max[{i}]" for i in range(1, n + 1)]}


def run_one(run: Run, paths: Mapping[str, Path], stop_time: float, step: float, progress: Progress,
             label: str | None = None, plant_params: Mapping[str, Any] | None = None, order: str = "sample-hold") -> None:
    sc = run.scenario
    ctrl_path = paths[sc.controller]
    missing = [str(p) for p in (paths["trajectory"], ctrl_path, paths["plant"]) if not p.is_file()]
    if missing:
        run.status, run.reason = "failed", f"FMU(s) missing: {', '.join(missing)}"
        return
    cvars = model_vars(ctrl_path)
    progress.start(label or sc.name)
    t0 = _time.perf_counter()
    try:
        res = simulate_loop(
            paths["trajectory"], ctrl_path, paths["plant"],
            stop_time=stop_time, step=step, order=order,
            controller_params=run.params or None, plant_params=plant_params,
            record=_record_for(cvars, sc.controller),
            progress=progress, progress_every=max(1, int(round(0.05 / step))),
        )
    except Exception as exc:  # noqa: BLE001 - any failure of one scenario is reported, not fatal
        run.status = "failed"
        run.reason = f"{type(exc).__name__}: {exc}"
        run.wall_time = _time.perf_counter() - t0
        progress.note(f"[{label or sc.name}] FAILED: {run.reason}")
        run.extra["traceback"] = traceback.format_exc()
        return
    run.wall_time = res.wall_time
    run.result = res
    run.status = "ok"


@dataclass
class Diagnostic:
    name: str
    base: str  # the scenario it varies
    change: str
    status: str = "not run"
    reason: str = ""
    wall_time: float | None = None
    metrics: list[dict[str, Any]] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)
    step: float | None = None  # the communication step of the run (None: the report's h)
    extra: dict[str, Any] = field(default_factory=dict)


def strict_design_diagnostic(runs: Mapping[str, Run], paths: Mapping[str, Path], plant_vars: Mapping[str, Any],
                              n: int, stop_time: float, out: Path, progress: Progress,
                              analysis: Any = None) -> Diagnostic | None:
    """S1-stable rerun at h = STRICT_STEP with the design alpha of the stability analysis run at
    that step (its JSON kept as STRICT_JSON), used only if the analysis says `strictly_stable`;
    otherwise the diagnostic is skipped with the reason. None if S1-stable was not requested.
    analysis: that analysis already started (a Future of run_stability's result), else it is run here."""
    base = runs.get("S1-stable")
    if base is None:
        return None
    n_steps = int(round(stop_time / STRICT_STEP))
    d = Diagnostic(STRICT_NAME, "S1-stable",
                   f"h = {STRICT_STEP * 1e3:g} ms ({n_steps} steps) with the design alpha of the stability analysis rerun "
                   f"with --step {STRICT_STEP:g} (`{STRICT_JSON}`), used only if strictly stable",
                   step=STRICT_STEP)
    if base.status != "ok":
        d.status, d.reason = "skipped", f"S1-stable did not run ({base.reason or base.status}); there is no 1 ms run to compare with"
        progress.note(f"[{d.name}] SKIPPED: {d.reason}")
        return d
    st2 = analysis.result() if analysis is not None else run_stability(out, n=n, note=progress.note, step=STRICT_STEP,
                                                                       name=STRICT_JSON)
    d.extra["stability"] = {
        "json": STRICT_JSON, "command": st2.command, "wall_time": st2.wall_time, "ran": st2.ran, "ok": st2.ok,
        "message": st2.message, "step": st2.step, "alpha": st2.design_alpha, "criterion": st2.design_criterion,
        "strictly_stable": st2.design_strictly_stable, "spectral_radius": st2.design_spectral_radius,
    }
    reason = None
    if not st2.ran:
        reason = f"the stability analysis at h = {STRICT_STEP * 1e3:g} ms failed ({st2.message})"
    elif st2.step is None or not math.isclose(float(st2.step), STRICT_STEP, rel_tol=1e-9):
        reason = f"the stability analysis reports step {st2.step}, not the requested {STRICT_STEP:g} s"
    elif not st2.ok:
        reason = f"the stability analysis at h = {STRICT_STEP * 1e3:g} ms gives no usable design ({st2.message})"
    elif st2.design_strictly_stable is not True:
        reason = (f"the stability analysis at h = {STRICT_STEP * 1e3:g} ms gives no strictly stable design "
                  f"(strictly_stable = {json.dumps(st2.design_strictly_stable)}, criterion \"{st2.design_criterion}\", "
                  f"spectral radius {num(st2.design_spectral_radius, 10)}); its design alpha is not used")
    if reason is not None:
        d.status, d.reason = "skipped", reason
        progress.note(f"[{d.name}] SKIPPED: {reason}")
        return d
    d.params = {"alpha": list(st2.design_alpha)}
    d.change = (f"h = {STRICT_STEP * 1e3:g} ms ({n_steps} steps) and the strictly stable design alpha = "
                + ", ".join(num(a) for a in st2.design_alpha)
                + f" (spectral radius {num(st2.design_spectral_radius, 10)}) of the stability analysis rerun with "
                f"--step {STRICT_STEP:g} (`{STRICT_JSON}`, wall time {st2.wall_time:.1f} s)")
    tmp = Run(base.scenario, params=d.params)
    run_one(tmp, paths, stop_time, STRICT_STEP, progress, label=d.name)
    d.status, d.reason, d.wall_time = tmp.status, tmp.reason, tmp.wall_time
    if tmp.status == "ok":
        cvars = model_vars(paths[base.scenario.controller])
        d.metrics = joint_metrics(tmp.result, voltage_limits(cvars, plant_vars, n, d.params))
        d.extra["n_steps"] = tmp.result.info.get("n_steps")
        d.extra["simulated"] = [float(tmp.result.time[0]), float(tmp.result.time[-1])]
    return d


def diagnostic_runs(runs: Mapping[str, Run], paths: Mapping[str, Path], hold: dict | None, plant_vars: Mapping[str, Any],
                 n: int, stop_time: float, step: float, progress: Progress) -> list[Diagnostic]:
    """Variations of the scenarios that ran, to test the explanations of the differences:
    the same run from the plant's static equilibrium (the controller holding it), and the
    stable design with the one-step-delay (Jacobi) exchange."""
    plan: list[tuple[Diagnostic, Run, dict[str, Any] | None, str]] = []
    eq_ok = hold is not None and "i_a" in hold and "tau_s" in hold
    for name, r in runs.items():
        if r.status != "ok":
            continue
        if eq_ok:
            d = Diagnostic(f"{name} from equilibrium", name,
                           "plant start_at_equilibrium = true (q = 0 held by the springs, Ia = r g/Km) and the controller "
                           "starting at the holding output: " + ("DAFC ŷ5(0) = R·Ia0 (holding voltage)" if r.scenario.controller == "dafc"
                                                                  else "MFPIC τ_d(0) = tau_s at equilibrium (holding torque)"))
            params = dict(r.params)
            if r.scenario.controller == "dafc":
                R = [float(start_value(plant_vars, f"R[{i}]", 0.0) or 0.0) for i in range(1, n + 1)]
                y0 = np.zeros((n, 9))
                y0[:, 4] = [R[j] * hold["i_a"][j] for j in range(n)]
                params["yhat0"] = y0.tolist()
            else:
                params["tau_d0"] = list(hold["tau_s"])
            d.params = params
            plan.append((d, r, {"start_at_equilibrium": True}, "sample-hold"))
        if name == "S1-stable":
            d = Diagnostic(f"{name}, delayed exchange", name, "values exchanged only between steps (Jacobi, one step of delay), "
                           "as libcosim and ecos do")
            d.params = dict(r.params)
            plan.append((d, r, None, "delayed"))
    done = []
    for d, r, plant_params, order in plan:
        tmp = Run(r.scenario, params=d.params)
        run_one(tmp, paths, stop_time, step, progress, label=d.name, plant_params=plant_params, order=order)
        d.status, d.reason, d.wall_time = tmp.status, tmp.reason, tmp.wall_time
        if tmp.status == "ok":
            cvars = model_vars(paths[r.scenario.controller])
            d.metrics = joint_metrics(tmp.result, voltage_limits(cvars, plant_vars, n, d.params))
        done.append(d)
    return done


def holding_point(paths: Mapping[str, Path]) -> dict[str, Any] | None:
    """The plant's static equilibrium at its default q0 (start_at_equilibrium): holding current
    and spring torque per joint, read at t = 0 (no step)."""
    pv = model_vars(paths["plant"]) if paths["plant"].is_file() else {}
    if "start_at_equilibrium" not in pv or not paths["dafc"].is_file():
        return None
    try:
        res = simulate_loop(paths["trajectory"], paths["dafc"], paths["plant"], stop_time=0.0, step=1e-3,
                            plant_params={"start_at_equilibrium": True})
    except Exception as exc:  # noqa: BLE001
        return {"error": f"{type(exc).__name__}: {exc}"}
    out: dict[str, Any] = {}
    for base in ("i_a", "tau_s", "theta_m", "q"):
        arr = vector_or_none(res, "plant", base)
        if arr is not None:
            out[base] = [float(x) for x in arr[0]]
    return out
