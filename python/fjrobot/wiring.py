"""What the three couplings of Trajectory -> controller -> plant share (cosim.py on fmpy,
libcosim.py, ecos.py): the model descriptions, parameter expansion and type checks, the plant's
phi input, and the step checks. The connections come from the SSP (ssp.py). Nothing here loads or
runs an FMU.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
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


FMI_VERSIONS = (2, 3)

# FMI 3.0 type names -> the FMI 2.0 names the masters use for both versions
_FMI3_TYPES = {"Float64": "Real", "Float32": "Real", "Int32": "Integer", "Int64": "Integer", "Boolean": "Boolean",
               "String": "String", "Enumeration": "Enumeration"}


def check_fmi_version(fmi_version: int | None) -> None:
    if fmi_version is not None and fmi_version not in FMI_VERSIONS:
        raise CosimError(f"fmi_version must be 2 or 3, got {fmi_version!r}")


@dataclass(frozen=True)
class Element:
    """One scalar of an FMI 3.0 variable, as the masters see it: a scalar variable is its own
    element (name "q[1]"), an array variable `v` with <Dimension start="4"/> has the elements
    "v[1]".."v[4]" (a 4x9 `yhat`: "yhat[i,l]", row-major, as FMI 3.0 serializes arrays). The
    attributes the masters read of an FMI 2.0 variable, with the FMI 2.0 type names (Float64 ->
    Real, Int32 -> Integer); `variable` is fmpy's, `offset` the element's index in it."""

    name: str
    type: str
    causality: str
    variability: str
    valueReference: int
    start: Any
    unit: Any
    declaredType: Any
    variable: Any
    offset: int
    size: int


def _dims(v: Any) -> list[int]:
    return [int(d.start) for d in v.dimensions] if getattr(v, "dimensions", None) else []


def fmi3_elements(md: Any) -> dict[str, Element]:
    """Element name -> Element for every variable of an FMI 3.0 model description (fmpy's). An
    array's start values are split per element; its dimensions must be fixed (<Dimension start>)."""
    out: dict[str, Element] = {}
    for v in md.modelVariables:
        dims = _dims(v)
        size = int(np.prod(dims)) if dims else 1
        starts = str(v.start).split() if dims and v.start is not None else None
        names = [v.name] if not dims else [f"{v.name}[{','.join(str(i + 1) for i in idx)}]" for idx in np.ndindex(*dims)]
        for k, nm in enumerate(names):
            start = v.start if not dims else (starts[k] if starts and k < len(starts) else None)
            out[nm] = Element(nm, _FMI3_TYPES.get(v.type, v.type), v.causality, v.variability, v.valueReference, start,
                              getattr(v, "unit", None), getattr(v, "declaredType", None), v, k, size)
    return out


def model_variables(md: Any) -> dict[str, Any]:
    """Name -> variable of an FMI 2.0 model description, name -> Element of an FMI 3.0 one (array
    variables expanded, see fmi3_elements): the same names under both versions."""
    if md.fmiVersion.startswith("3."):
        return fmi3_elements(md)
    return {v.name: v for v in md.modelVariables}


class ModelDesc:
    """Model description of one FMI 2.0 or 3.0 co-simulation FMU, via fmpy (names, value
    references, types, causalities, dependencies). Under FMI 3.0 the variables are its elements
    (`Element`), so both versions have the same names ("v[1]") and types ("Real").

    fmi_version: 2 or 3 (the FMU must be that version), None (either)."""

    def __init__(self, path: str | Path, role: str, fmi_version: int | None = 2) -> None:
        from fmpy import read_model_description

        check_fmi_version(fmi_version)
        self.path = Path(path)
        self.role = role
        if not self.path.is_file():
            raise CosimError(f"{role}: FMU not found: {self.path}")
        self.md = read_model_description(str(self.path))
        self.fmi_version = 3 if self.md.fmiVersion.startswith("3.") else 2
        if fmi_version is not None and self.fmi_version != fmi_version:
            raise CosimError(f"{role}: {self.path.name} is FMI {self.md.fmiVersion}, not {fmi_version}.0 "
                             f"(fmi_version={self.fmi_version} runs it)")
        if self.md.coSimulation is None:
            raise CosimError(f"{role}: {self.path.name} has no co-simulation interface")
        self.vars = model_variables(self.md)

    def names(self, causality: str, real_only: bool = True) -> list[str]:
        return [
            nm
            for nm, v in self.vars.items()
            if v.causality == causality and (not real_only or v.type == "Real")
        ]

    def real_names(self) -> list[str]:
        return [nm for nm, v in self.vars.items() if v.type == "Real"]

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
        """Outputs whose ModelStructure lists input dependencies (absent attribute: all inputs);
        under FMI 3.0 every element of such an output array."""
        out = set()
        for u in self.md.outputs:
            deps = u.dependencies
            if deps is None or any(d.causality == "input" for d in deps):
                out.update(nm for nm, v in self.vars.items() if v is u.variable or getattr(v, "variable", None) is u.variable)
        return out


def only_fmi2(paths: Mapping[str, str | Path], master: str, why: str) -> None:
    """CosimError naming the first FMU of paths (role -> path) that is not FMI 2.0, for a master
    that runs FMI 2.0 only (why: the reason, said to the user)."""
    from fmpy import read_model_description

    for role, p in paths.items():
        if Path(p).is_file():
            version = read_model_description(str(p)).fmiVersion
            if version != "2.0":
                raise CosimError(f"{master}: {role} {Path(p).name} is FMI {version}; {master} runs FMI 2.0 only: {why}")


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
