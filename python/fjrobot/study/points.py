"""A study's runs: every point of the parameter space (grid cell or Monte Carlo sample) with
every controller case, each with the absolute FMI start values it sets.

Run numbering: run = point * len(cases) + case index (so `--limit N` runs the first N, and every
case sees the same points). Monte Carlo draws of point p come from
numpy.random.default_rng([seed, p]) only: a run's values do not depend on which worker runs it,
in which order, or on how many runs there are.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from .spec import Case, Study, StudyError

__all__ = ["RunSpec", "expand_runs", "LINEAR_VARS"]

# Controller start values the linear analysis takes (stability CLI options); anything else of the
# DAFC (sigma, v_max, yhat0) does not enter the linearisation about zero error (docs/MODEL.md §6).
LINEAR_VARS = {"kp": "kp", "kd": "kd", "k1": "k1", "Q[1,1]": "q11", "Q[1,2]": "q12", "Q[2,2]": "q22"}
PLANT_VARS_NOT_IN_LINEARISATION = {"start_at_equilibrium"}


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run."""

    run: int
    point: int
    case: str
    kind: str
    step: float
    columns: Mapping[str, float]  # the varied quantities (axis values, random factors, absolute values)
    params: Mapping[str, Mapping[str, Any]]  # role -> FMI name -> start value
    linear: Mapping[str, Any] | None = field(default=None)  # stability CLI inputs, if it applies


def _nominal(var: str, case_params: Mapping[str, Mapping[str, Any]], starts: Mapping[str, Mapping[str, Any]]) -> float:
    role, name = var.split(".", 1)
    if name in case_params.get(role, {}):
        return float(case_params[role][name])
    try:
        start = starts[role][name]
    except KeyError:
        raise StudyError(f"{var!r}: the {role} FMU has no variable {name!r}") from None
    if start is None:
        raise StudyError(f"{var!r} has no start value to scale")
    return float(start)


def _point_values(study: Study, p: int, grid: list[tuple[float, ...]]) -> list[tuple[str, float, bool]]:
    """[(var, value, relative)] of point p (relative: value is a factor of the nominal)."""
    if study.mc_params:
        rng = np.random.default_rng([study.seed, p])
        out = []
        for mp in study.mc_params:
            f = mp.draw(rng)
            out += [(var, f, True) for var in mp.vars]
        return out
    return [(a.var, v, a.relative) for a, v in zip(study.axes, grid[p])] if study.axes else []


def _linear_inputs(kind: str, params: Mapping[str, Mapping[str, Any]], starts: Mapping[str, Mapping[str, Any]],
                   step: float, n: int) -> dict[str, Any] | None:
    """The stability CLI's inputs for this run, or None if the analysis does not describe it
    (not a DAFC, or the plant differs from the robot description the analysis linearises)."""
    if kind != "dafc":
        return None
    if any(nm not in PLANT_VARS_NOT_IN_LINEARISATION for nm in params.get("plant", {})):
        return None
    ctrl = {**{k: v for k, v in starts["controller"].items() if v is not None}, **params.get("controller", {})}
    try:
        out: dict[str, Any] = {"alpha": [float(ctrl[f"alpha[{i}]"]) for i in range(1, n + 1)], "step": step}
        out.update({opt: float(ctrl[nm]) for nm, opt in LINEAR_VARS.items()})
    except KeyError:
        return None
    return out


def expand_runs(study: Study, starts: Mapping[str, Mapping[str, Mapping[str, Any]]],
                presets: Mapping[str, Mapping[str, float]], n_joints: int) -> list[RunSpec]:
    """Every run of the study, in run order. starts: controller kind ("dafc", "mfpic", and
    "trajectory", "plant") -> FMI name -> start value from the model descriptions; presets: case
    name -> controller start values of its preset (e.g. the stable design's alpha[i])."""
    grid = list(itertools.product(*(a.values for a in study.axes))) if study.axes else []
    runs = []
    for p in range(study.n_points):
        values = _point_values(study, p, grid)
        for c_i, case in enumerate(study.cases):
            runs.append(_one_run(study, p * len(study.cases) + c_i, p, case, values, starts, presets, n_joints))
    return runs


def _one_run(study: Study, run: int, p: int, case: Case, values: list[tuple[str, float, bool]],
             starts: Mapping[str, Mapping[str, Mapping[str, Any]]], presets: Mapping[str, Mapping[str, float]],
             n_joints: int) -> RunSpec:
    role_starts = {"trajectory": starts["trajectory"], "plant": starts["plant"], "controller": starts[case.kind]}
    params: dict[str, dict[str, Any]] = {role: dict(study.fixed.get(role, {})) for role in ("trajectory", "controller", "plant")}
    params["controller"].update(presets.get(case.name, {}))
    params["controller"].update(case.params)
    step = study.step
    columns: dict[str, float] = {}
    by_param = {var: mp.name for mp in study.mc_params for var in mp.vars}
    for var, v, rel in values:
        if var == "step":
            step = v
            columns["step"] = v
            continue
        role, name = var.split(".", 1)
        if var in by_param:
            columns[by_param[var]] = v
        elif rel:
            columns[f"{var}/nominal"] = v
        absolute = v * _nominal(var, params, role_starts) if rel else v
        if name not in role_starts[role]:
            raise StudyError(f"{var!r}: the {case.kind if role == 'controller' else role} FMU has no variable {name!r}")
        params[role][name] = absolute
        columns[var] = absolute
    linear = _linear_inputs(case.kind, params, role_starts, step, n_joints)
    return RunSpec(run, p, case.name, case.kind, step, columns, {r: d for r, d in params.items() if d}, linear)
