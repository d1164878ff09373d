"""The study file (TOML): which FMUs, which controllers, what varies, the stop time.

    name = "alpha23"                 # names the default output out/studies/<name>.parquet
    fmu_dir = "../target/fmu"        # relative to the study file (--fmu-dir overrides)
    plant = "Plant"                  # the plant FMU's name: <fmu_dir>/<plant>.fmu (--plant overrides);
                                     # "Plant" (default) is the paper's SCARA, a plant built with
                                     # `build-fmu --robot FILE` is named after its robot ("UR5")
    stop_time = 15.0                 # s
    step = 1e-3                      # communication step h (s)
    divergence_threshold = 1.0       # max |e| (rad or m) above which a run counts as diverged
    [fixed]                          # start values of every run (optional)
    plant = { start_at_equilibrium = false }

    [[controller]]                   # one or more cases; every point runs with each
    name = "dafc-stable"             # the `controller` column
    kind = "dafc"                    # "dafc" or "mfpic"
    preset = "stable"                # dafc: "paper" (the FMU's start values) or "stable" (the
                                     # design alpha of the stability analysis, docs/MODEL.md §6)
    params = { k1 = 0.4 }            # fixed controller start values (optional)

    [[grid.axis]]                    # a grid: the cartesian product of its axes
    var = "controller.alpha[2]"      # <role>.<FMI name>, or "step"
    logspace = [0.2, 5.0, 13]        # or linspace = [lo, hi, n], or values = [...]
    relative = true                  # values are factors of the nominal value (preset or start)

    [montecarlo]                     # or a Monte Carlo (not both)
    samples = 500
    seed = 20261216
    [[montecarlo.param]]
    name = "payload"                 # the column (a factor of the nominal value)
    vars = ["plant.m[4]"]            # every var gets the same draw
    uniform = [0.5, 1.5]             # or normal = [mean, sd]

Every parameter is an FMI start value set in initialization mode; names are those of the FMUs'
modelDescription.xml. The plant's robot sets the joint count n (the `alpha[i]`, `m[i]`, ... of
its FMUs, i = 1..n) and is the robot of the linear analysis (its `resources/robot.toml`); the
trajectory and controller FMUs in fmu_dir must be built for the same robot (build-fmu builds the
four together).
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..paths import DEFAULT_PLANT, plant_name_problem

__all__ = ["StudyError", "Axis", "Case", "McParam", "Study", "load_study", "parse_study"]

ROLES = ("trajectory", "controller", "plant")
KINDS = ("dafc", "mfpic")
PRESETS = {"dafc": ("paper", "stable"), "mfpic": ("paper",)}


class StudyError(ValueError):
    """A study file or option that cannot be run (the message names the problem)."""


@dataclass(frozen=True)
class Case:
    """One controller configuration: every point of the study runs with each case."""

    name: str
    kind: str
    preset: str = "paper"
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Axis:
    """One grid axis: `var` takes `values` (factors of the nominal value if `relative`)."""

    var: str
    values: tuple[float, ...]
    relative: bool = False

    @property
    def column(self) -> str:
        return f"{self.var}/nominal" if self.relative else self.var


@dataclass(frozen=True)
class McParam:
    """One random factor, drawn once per sample and applied to every var of `vars`."""

    name: str
    vars: tuple[str, ...]
    dist: str  # "uniform" or "normal"
    args: tuple[float, float]

    def draw(self, rng: np.random.Generator) -> float:
        a, b = self.args
        return float(rng.uniform(a, b) if self.dist == "uniform" else rng.normal(a, b))


@dataclass(frozen=True)
class Study:
    name: str
    source: Path | None
    fmu_dir: Path
    stop_time: float
    step: float
    cases: tuple[Case, ...]
    axes: tuple[Axis, ...] = ()
    mc_params: tuple[McParam, ...] = ()
    samples: int = 0
    seed: int = 0
    divergence_threshold: float = 1.0
    fixed: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)  # role -> name -> value
    plant: str = DEFAULT_PLANT  # the plant FMU's name (model identifier): <fmu_dir>/<plant>.fmu

    @property
    def kind(self) -> str:
        return "montecarlo" if self.mc_params else "grid"

    @property
    def n_points(self) -> int:
        """Points of the parameter space (a grid's cells or the Monte Carlo samples)."""
        if self.mc_params:
            return self.samples
        return math.prod(len(a.values) for a in self.axes) if self.axes else 1

    @property
    def n_runs(self) -> int:
        return self.n_points * len(self.cases)


def _table(d: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    v = d.get(key, {})
    if not isinstance(v, Mapping):
        raise StudyError(f"{where}: {key!r} must be a table")
    return v


def _number(d: Mapping[str, Any], key: str, default: float | None, where: str, positive: bool = True) -> float:
    if key not in d:
        if default is None:
            raise StudyError(f"{where}: {key!r} is required")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
        raise StudyError(f"{where}: {key!r} must be a {'positive ' if positive else ''}finite number, got {v!r}")
    return float(v)


def _check_var(var: Any, where: str, allow_step: bool = False) -> str:
    if allow_step and var == "step":
        return var
    if not isinstance(var, str) or "." not in var or var.split(".", 1)[0] not in ROLES:
        raise StudyError(f"{where}: {var!r} must be '<role>.<FMI name>' with role one of {ROLES}"
                         + (" (or 'step')" if allow_step else ""))
    return var


def _axis_values(a: Mapping[str, Any], where: str) -> tuple[float, ...]:
    given = [k for k in ("values", "linspace", "logspace") if k in a]
    if len(given) != 1:
        raise StudyError(f"{where}: give exactly one of values, linspace, logspace")
    spec = a[given[0]]
    if given[0] == "values":
        if not isinstance(spec, list) or not spec:
            raise StudyError(f"{where}: values must be a non-empty list")
        vals = spec
    else:
        if not (isinstance(spec, list) and len(spec) == 3 and isinstance(spec[2], int) and spec[2] >= 1):
            raise StudyError(f"{where}: {given[0]} must be [low, high, count] with count a positive integer")
        lo, hi, n = spec
        if given[0] == "logspace":
            if not (lo > 0 and hi > 0):
                raise StudyError(f"{where}: logspace bounds must be positive")
            vals = np.geomspace(float(lo), float(hi), n).tolist()
        else:
            vals = np.linspace(float(lo), float(hi), n).tolist()
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise StudyError(f"{where}: axis value {v!r} is not a finite number")
        out.append(float(v))
    return tuple(out)


def _parse_cases(raw: Any) -> tuple[Case, ...]:
    if not isinstance(raw, list) or not raw:
        raise StudyError("the study needs at least one [[controller]] table")
    cases = []
    for i, c in enumerate(raw, 1):
        where = f"[[controller]] #{i}"
        kind = c.get("kind")
        if kind not in KINDS:
            raise StudyError(f"{where}: kind must be one of {KINDS}, got {kind!r}")
        preset = c.get("preset", "paper")
        if preset not in PRESETS[kind]:
            raise StudyError(f"{where}: preset of a {kind} must be one of {PRESETS[kind]}, got {preset!r}")
        name = str(c.get("name", kind if preset == "paper" else f"{kind}-{preset}"))
        cases.append(Case(name, kind, preset, dict(_table(c, "params", where))))
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise StudyError(f"controller names must be distinct, got {names}")
    return tuple(cases)


def _parse_axes(grid: Mapping[str, Any]) -> tuple[Axis, ...]:
    raw = grid.get("axis", [])
    if not isinstance(raw, list):
        raise StudyError("[[grid.axis]] must be an array of tables")
    axes = []
    for i, a in enumerate(raw, 1):
        where = f"[[grid.axis]] #{i}"
        var = _check_var(a.get("var"), where, allow_step=True)
        rel = bool(a.get("relative", False))
        if var == "step" and rel:
            raise StudyError(f"{where}: the step axis takes absolute values (s)")
        axes.append(Axis(var, _axis_values(a, where), rel))
    if len({a.var for a in axes}) != len(axes):
        raise StudyError("a grid varies each var on one axis only")
    return tuple(axes)


def _parse_mc(mc: Mapping[str, Any]) -> tuple[tuple[McParam, ...], int, int]:
    samples = mc.get("samples")
    seed = mc.get("seed")
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
        raise StudyError(f"[montecarlo]: samples must be a positive integer, got {samples!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise StudyError(f"[montecarlo]: seed must be a non-negative integer, got {seed!r}")
    params = []
    for i, p in enumerate(mc.get("param", []), 1):
        where = f"[[montecarlo.param]] #{i}"
        vars_ = p.get("vars")
        if not isinstance(vars_, list) or not vars_:
            raise StudyError(f"{where}: vars must be a non-empty list")
        vars_ = tuple(_check_var(v, where) for v in vars_)
        dists = [d for d in ("uniform", "normal") if d in p]
        if len(dists) != 1:
            raise StudyError(f"{where}: give exactly one of uniform = [low, high], normal = [mean, sd]")
        args = p[dists[0]]
        if not (isinstance(args, list) and len(args) == 2 and all(isinstance(x, (int, float)) for x in args)):
            raise StudyError(f"{where}: {dists[0]} must be two numbers")
        a, b = float(args[0]), float(args[1])
        if (dists[0] == "uniform" and not a < b) or (dists[0] == "normal" and not b > 0):
            raise StudyError(f"{where}: {dists[0]} = {args} is empty")
        params.append(McParam(str(p.get("name", vars_[0])), vars_, dists[0], (a, b)))
    if not params:
        raise StudyError("[montecarlo] needs at least one [[montecarlo.param]]")
    if len({p.name for p in params}) != len(params):
        raise StudyError("[[montecarlo.param]] names must be distinct")
    return tuple(params), samples, seed


def _plant(data: Mapping[str, Any], plant: str | None) -> str:
    where = "--plant" if plant is not None else "study: 'plant'"
    name = plant if plant is not None else data.get("plant", DEFAULT_PLANT)
    problem = plant_name_problem(name)
    if problem is not None:
        raise StudyError(f"{where} {problem}")
    return name


# The study file's top-level keys (a misspelt one would otherwise be ignored without a word).
STUDY_KEYS = ("name", "fmu_dir", "plant", "stop_time", "step", "divergence_threshold", "controller", "grid",
              "montecarlo", "fixed")


def parse_study(data: Mapping[str, Any], source: Path | None = None, fmu_dir: str | Path | None = None,
                plant: str | None = None) -> Study:
    """A Study from the parsed TOML (see the module docstring). fmu_dir and plant override the file's."""
    unknown_keys = sorted(set(data) - set(STUDY_KEYS))
    if unknown_keys:
        raise StudyError(f"study: unknown key(s) {unknown_keys}; the keys are {', '.join(STUDY_KEYS)}")
    base = source.parent if source is not None else Path.cwd()
    name = data.get("name", source.stem if source is not None else None)
    if not isinstance(name, str) or not name:
        raise StudyError("the study needs a name")
    if fmu_dir is None:
        fmu_dir = os.environ.get("FJR_FMU_DIR") or data.get("fmu_dir")
    if fmu_dir is None:
        raise StudyError("no fmu_dir in the study file, no --fmu-dir and no $FJR_FMU_DIR")
    fmu_dir = Path(fmu_dir) if Path(fmu_dir).is_absolute() else base / fmu_dir
    grid, mc = _table(data, "grid", "study"), _table(data, "montecarlo", "study")
    if grid and mc:
        raise StudyError("a study is a [grid] or a [montecarlo], not both")
    axes = _parse_axes(grid) if grid else ()
    mc_params, samples, seed = _parse_mc(mc) if mc else ((), 0, 0)
    fixed_t = _table(data, "fixed", "study")
    unknown = set(fixed_t) - {"trajectory", "plant"}
    if unknown:
        raise StudyError(f"[fixed]: roles are trajectory and plant (controller values go in [[controller]] params), "
                         f"got {sorted(unknown)}")
    fixed = {role: dict(_table(fixed_t, role, "[fixed]")) for role in fixed_t}
    study = Study(
        name=name, source=source, fmu_dir=fmu_dir.resolve(),
        stop_time=_number(data, "stop_time", None, "study"), step=_number(data, "step", 1e-3, "study"),
        cases=_parse_cases(data.get("controller")), axes=axes, mc_params=mc_params, samples=samples,
        seed=seed, divergence_threshold=_number(data, "divergence_threshold", 1.0, "study"), fixed=fixed,
        plant=_plant(data, plant),
    )
    return study


def load_study(path: str | Path, fmu_dir: str | Path | None = None, plant: str | None = None) -> Study:
    """Read and check a study file (fmu_dir, plant: as for parse_study)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyError(f"study file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{path}: not valid TOML: {e}") from None
    return parse_study(data, path.resolve(), fmu_dir, plant)
