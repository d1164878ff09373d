"""What the three couplings of Trajectory -> controller -> plant share (cosim.py on fmpy,
libcosim.py, ecos.py): the model descriptions, parameter expansion and type checks, the plant's
phi input, and the step checks. The connections come from the SSP (ssp.py). Nothing here loads or
runs an FMU.
"""

from __future__ import annotations

import difflib
import math
import re
from functools import cached_property
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

ROLES = ("trajectory", "controller", "plant")

INDEX_RE = re.compile(r"^(?P<base>[^\[\]]+)\[(?P<idx>\d+(?:,\d+)*)\]$")

Connection = tuple[str, str, str, str]  # (src role, src name, dst role, dst name)


class CosimError(RuntimeError):
    """Wrong set-up of a co-simulation (unknown variable, missing connection, bad step...)."""


# ---------------------------------------------------------------------------------------------
# model descriptions
# ---------------------------------------------------------------------------------------------


class ModelDesc:
    """Model description of one FMI 2.0 co-simulation FMU, via fmpy (names, value references,
    types, causalities, dependencies)."""

    def __init__(self, path: str | Path, role: str) -> None:
        from fmpy import read_model_description

        self.path = Path(path)
        self.role = role
        if not self.path.is_file():
            raise CosimError(f"{role}: FMU not found: {self.path}")
        self.md = read_model_description(str(self.path))
        if self.md.fmiVersion != "2.0":
            raise CosimError(f"{role}: {self.path.name} is FMI {self.md.fmiVersion}, not 2.0")
        if self.md.coSimulation is None:
            raise CosimError(f"{role}: {self.path.name} has no co-simulation interface")
        self.vars = {v.name: v for v in self.md.modelVariables}

    def names(self, causality: str, real_only: bool = True) -> list[str]:
        return [
            v.name
            for v in self.md.modelVariables
            if v.causality == causality and (not real_only or v.type == "Real")
        ]

    def real_names(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.type == "Real"]

    def var(self, name: str) -> Any:
        try:
            return self.vars[name]
        except KeyError:
            close = difflib.get_close_matches(name, list(self.vars), n=5)
            raise CosimError(f"{self.role}: no variable {name!r} in {self.path.name}; close: {close}") from None

    def vr(self, name: str) -> int:
        return self.var(name).valueReference

    @cached_property
    def feedthrough(self) -> set[str]:
        """Outputs whose ModelStructure lists input dependencies (absent attribute: all inputs)."""
        out = set()
        for u in self.md.outputs:
            deps = u.dependencies
            if deps is None or any(d.causality == "input" for d in deps):
                out.add(u.variable.name)
        return out


def indexed_names(names: Iterable[str], base: str) -> list[str]:
    """Names base[i] sorted by i."""
    found = []
    for nm in names:
        m = INDEX_RE.match(nm)
        if m and m.group("base") == base and "," not in m.group("idx"):
            found.append((int(m.group("idx")), nm))
    return [nm for _, nm in sorted(found)]


# ---------------------------------------------------------------------------------------------
# phi
# ---------------------------------------------------------------------------------------------


def phi_function(phi: Any, plant_phi: Sequence[str]) -> Callable[[float], np.ndarray] | None:
    """None if phi is None, else t -> the values of the plant's inputs plant_phi: phi is a
    function of t, or a constant (n values, or a scalar for all)."""
    if phi is None:
        return None
    n = len(plant_phi)
    if callable(phi):

        def f(t: float) -> np.ndarray:
            out = np.asarray(phi(t), dtype=float).reshape(-1)
            if out.size != n:
                raise CosimError(f"phi(t) must return {n} values, got {out.size}")
            return out

    else:
        const = np.asarray(phi, dtype=float).reshape(-1)
        if const.size == 1 and n != 1:
            const = np.full(n, float(const[0]))
        if const.size != n:
            raise CosimError(f"phi must have {n} values, got {const.size}")
        f = lambda t: const  # noqa: E731
    if not plant_phi:
        raise CosimError("phi given but the plant has no inputs phi[i]")
    return f


# ---------------------------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------------------------


def expand_params(params: Mapping[str, Any] | None, known: Iterable[str]) -> dict[str, Any]:
    """Expand array shorthands into FMI structured names.

    A name that is a variable is kept as is. Otherwise an array value is expanded with 1-based
    indices: {"alpha": [1, 2]} -> {"alpha[1]": 1, "alpha[2]": 2}; {"yhat0": 4x9} -> "yhat0[i,l]".
    Every resulting name must be a variable (unknown names raise CosimError).
    """
    known = set(known)
    out: dict[str, Any] = {}
    for name, value in (params or {}).items():
        if name in known:
            out[name] = value
            continue
        arr = np.asarray(value, dtype=object)
        if arr.ndim == 0:
            close = difflib.get_close_matches(name, sorted(known), n=5)
            raise CosimError(f"unknown variable {name!r}; close matches: {close}")
        for idx in np.ndindex(arr.shape):
            full = f"{name}[{','.join(str(i + 1) for i in idx)}]"
            if full not in known:
                raise CosimError(f"{name!r} expands to {full!r}, which is not a variable")
            out[full] = arr[idx]
    return out


def settable_values(desc: ModelDesc, params: Mapping[str, Any] | None) -> list[tuple[Any, Any]]:
    """[(variable, value as the Python type of its FMI type)] for params (array shorthands
    expanded, see expand_params). CosimError for a variable that cannot be set (not a parameter
    or input, or a constant) and for a value that does not fit the type (Integer and Enumeration:
    whole numbers, not bool; Boolean: bool or 0/1)."""
    out = []
    for nm, value in expand_params(params, desc.vars).items():
        v = desc.var(nm)
        if v.causality not in ("parameter", "input"):
            raise CosimError(f"{desc.role}: {nm!r} has causality {v.causality!r}; cannot be set")
        if v.variability == "constant":
            raise CosimError(f"{desc.role}: {nm!r} is a constant")
        t = v.type
        if t == "Real":
            value = float(value)
        elif t in ("Integer", "Enumeration"):
            if isinstance(value, bool) or int(value) != value:
                raise CosimError(f"{desc.role}: {nm!r} is {t}; got {value!r}")
            value = int(value)
        elif t == "Boolean":
            if not isinstance(value, (bool, np.bool_)) and value not in (0, 1):
                raise CosimError(f"{desc.role}: {nm!r} is Boolean; got {value!r}")
            value = bool(value)
        elif t == "String":
            value = str(value)
        else:
            raise CosimError(f"{desc.role}: {nm!r} has unsupported type {t}")
        out.append((v, value))
    return out


# ---------------------------------------------------------------------------------------------
# steps
# ---------------------------------------------------------------------------------------------


def positive_step(step: float) -> float:
    """step as a float; CosimError unless it is positive and finite."""
    h = float(step)
    if not (h > 0.0 and math.isfinite(h)):
        raise CosimError(f"step must be positive and finite, got {step!r}")
    return h


def whole_steps(span: float, h: float) -> int | None:
    """The number of steps h in span (rounded), or None if span is not a whole number of steps
    (to 1e-9, relative for |span| > 1). May be negative or 0: the caller checks the range."""
    n = int(round(span / h))
    if abs(n * h - span) > 1e-9 * max(1.0, abs(span)):
        return None
    return n
