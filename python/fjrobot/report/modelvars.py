"""What the report reads from the FMUs' model descriptions: start values, units, voltage limits."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping


def model_vars(path: Path) -> dict[str, Any]:
    from fmpy import read_model_description

    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def start_value(vars_: Mapping[str, Any], name: str, default: float | None = None) -> float | None:
    v = vars_.get(name)
    if v is None or v.start is None:
        return default
    try:
        return float(v.start)
    except (TypeError, ValueError):
        if str(v.start).lower() in ("true", "false"):
            return float(str(v.start).lower() == "true")
        return default


def start_vector(vars_: Mapping[str, Any], base: str, n: int) -> list[float | None]:
    return [start_value(vars_, f"{base}[{i}]") for i in range(1, n + 1)]


def joint_units(plant_vars: Mapping[str, Any], n: int) -> list[str]:
    out = []
    for i in range(1, n + 1):
        v = plant_vars.get(f"q[{i}]")
        u = None
        if v is not None:
            u = getattr(v, "unit", None) or getattr(v, "declaredType", None) and getattr(v.declaredType, "unit", None)
        if not u:
            u = "m" if (n == 4 and i == 3) else "rad"
        out.append(str(u))
    return out


def torque_unit(q_unit: str) -> str:
    return "N" if q_unit == "m" else "N·m"


def voltage_limits(controller_vars: Mapping[str, Any], plant_vars: Mapping[str, Any], n: int,
               params: Mapping[str, Any] | None) -> list[float]:
    """Saturation limit per joint: the controller's v_max / v_max[i] (as set or default), else
    the plant's v_max[i], else 42 V (Table 3)."""
    params = dict(params or {})
    out = []
    for i in range(1, n + 1):
        val = None
        for name in ("v_max", f"v_max[{i}]", "v_max", f"v_max[{i}]"):
            if name in params:
                val = float(params[name])
            elif name in controller_vars:
                val = start_value(controller_vars, name)
            if val is not None:
                break
        if val is None:
            val = start_value(plant_vars, f"v_max[{i}]", 42.0)
        out.append(float(val))
    return out
