"""Robot description files (TOML), shared with the Rust side.

Schema (fixed, see the project's robots/scara.toml):

    name = "..."
    gravity = [gx, gy, gz]             # m/s^2, in base frame 0
    [[joints]]
    kind = "revolute" | "prismatic"
    theta = ...   # revolute: offset added to q (theta_i = q_i + theta); prismatic: constant
    d = ...       # prismatic: offset added to q (d_i = q_i + d);  revolute: constant
    a = ...
    alpha = ...
    [joints.link]
    mass = ...
    com = [x, y, z]                    # centre of mass in frame i (standard DH)
    inertia = { xx, yy, zz, xy, xz, yz }   # about the COM, axes of frame i
    [joints.motor]
    J, B, r, K, R, L, Kb, Km, v_max

Standard DH: A_i = Rz(theta_i) . Tz(d_i) . Tx(a_i) . Rx(alpha_i).

The loader is strict: missing keys, unknown keys (typos would silently change the physics),
wrong types, non-finite values and non-PSD inertia tensors raise RobotDescriptionError.

The physical rules of each parameter (mass >= 0, K > 0, ...) are not repeated here: the Rust
parameter table declares them as `min` in the Plant FMU's model description, and
`parameter_minima` reads them from there; pass the result as `minima` to apply them.
"""

from __future__ import annotations

import io
import math
import tomllib
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "RobotDescriptionError",
    "Link",
    "Motor",
    "Joint",
    "Robot",
    "parse_robot",
    "load_robot",
    "parameter_minima",
    "fmu_robot_toml",
    "ROBOT_RESOURCE",
    "FMI_SYMBOLS",
    "dh_transform",
    "forward_kinematics",
]

JOINT_KINDS = ("revolute", "prismatic")
MOTOR_KEYS = ("J", "B", "r", "K", "R", "L", "Kb", "Km", "v_max")
INERTIA_KEYS = ("xx", "yy", "zz", "xy", "xz", "yz")
# Where build-fmu packages the robot file a plant FMU is built for (flexible-robot RESOURCE_FILE).
ROBOT_RESOURCE = "resources/robot.toml"

# The Plant FMU's name of each per-joint parameter (`K` is `K[i]`; `com[i,k]` is link.com[k-1])
# and where it sits in a [[joints]] entry.
FMI_SYMBOLS: dict[str, tuple[str, ...]] = {
    "dh_theta": ("theta",),
    "dh_d": ("d",),
    "dh_a": ("a",),
    "dh_alpha": ("alpha",),
    "m": ("link", "mass"),
    "com": ("link", "com"),
    **{f"I_{a}": ("link", "inertia", a) for a in INERTIA_KEYS},
    **{k: ("motor", k) for k in MOTOR_KEYS},
}


class RobotDescriptionError(ValueError):
    """The robot description is malformed."""


@dataclass(frozen=True)
class Link:
    mass: float
    com: np.ndarray  # (3,), frame i
    inertia: np.ndarray  # (3, 3) symmetric, about the COM, axes of frame i

    def __post_init__(self) -> None:
        self.com.setflags(write=False)
        self.inertia.setflags(write=False)


@dataclass(frozen=True)
class Motor:
    J: float
    B: float
    r: float
    K: float
    R: float
    L: float
    Kb: float
    Km: float
    v_max: float


@dataclass(frozen=True)
class Joint:
    kind: str  # "revolute" | "prismatic"
    theta: float
    d: float
    a: float
    alpha: float
    link: Link
    motor: Motor

    @property
    def revolute(self) -> bool:
        return self.kind == "revolute"

    def dh(self, q: float) -> tuple[float, float, float, float]:
        """(theta_i, d_i, a_i, alpha_i) for joint value q."""
        if self.revolute:
            return (q + self.theta, self.d, self.a, self.alpha)
        return (self.theta, q + self.d, self.a, self.alpha)


@dataclass(frozen=True)
class Robot:
    name: str
    gravity: np.ndarray  # (3,)
    joints: tuple[Joint, ...]

    def __post_init__(self) -> None:
        self.gravity.setflags(write=False)

    @property
    def n(self) -> int:
        return len(self.joints)

    def motor_param(self, key: str) -> np.ndarray:
        """One motor parameter for all joints, e.g. robot.motor_param("K") -> (n,)."""
        if key not in MOTOR_KEYS:
            raise KeyError(key)
        return np.array([getattr(j.motor, key) for j in self.joints], dtype=float)

    @property
    def masses(self) -> np.ndarray:
        return np.array([j.link.mass for j in self.joints], dtype=float)


def _err(where: str, msg: str) -> RobotDescriptionError:
    return RobotDescriptionError(f"{where}: {msg}")


def _check_keys(table: Any, where: str, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
    if not isinstance(table, dict):
        raise _err(where, f"expected a table, got {type(table).__name__}")
    missing = [k for k in required if k not in table]
    if missing:
        raise _err(where, f"missing key(s) {missing}")
    unknown = [k for k in table if k not in required and k not in optional]
    if unknown:
        raise _err(where, f"unknown key(s) {unknown}")


def _num(value: Any, where: str) -> float:
    # TOML distinguishes int and float; accept both, but not bool or strings.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(where, f"expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise _err(where, f"not finite: {value!r}")
    return x


def _vec3(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3:
        raise _err(where, f"expected an array of 3 numbers, got {value!r}")
    return np.array([_num(v, f"{where}[{k}]") for k, v in enumerate(value)], dtype=float)


def _parse_link(t: Any, where: str) -> Link:
    _check_keys(t, where, ("mass", "com", "inertia"))
    mass = _num(t["mass"], f"{where}.mass")
    com = _vec3(t["com"], f"{where}.com")
    it = t["inertia"]
    _check_keys(it, f"{where}.inertia", INERTIA_KEYS)
    v = {k: _num(it[k], f"{where}.inertia.{k}") for k in INERTIA_KEYS}
    inertia = np.array(
        [
            [v["xx"], v["xy"], v["xz"]],
            [v["xy"], v["yy"], v["yz"]],
            [v["xz"], v["yz"], v["zz"]],
        ],
        dtype=float,
    )
    # A physical inertia tensor is positive semi-definite (small tolerance for rounded tables).
    if np.linalg.eigvalsh(inertia).min() < -1e-12:
        raise _err(f"{where}.inertia", "tensor is not positive semi-definite")
    return Link(mass=mass, com=com, inertia=inertia)


# Older names of motor keys, read as the key (docs/MODEL.md §7: the voltage limit was `u_max`).
MOTOR_ALIASES = {"u_max": "v_max"}


def _parse_motor(t: Any, where: str) -> Motor:
    if isinstance(t, dict):
        for old, new in MOTOR_ALIASES.items():
            if old in t:
                if new in t:
                    raise _err(f"{where}.{old}", f"is an older name of {new}, which is given too: give one")
                t = {(new if k == old else k): v for k, v in t.items()}
    _check_keys(t, where, MOTOR_KEYS)
    vals = {k: _num(t[k], f"{where}.{k}") for k in MOTOR_KEYS}
    return Motor(**vals)


def _parse_joint(t: Any, where: str) -> Joint:
    _check_keys(t, where, ("kind", "theta", "d", "a", "alpha", "link", "motor"))
    kind = t["kind"]
    if kind not in JOINT_KINDS:
        raise _err(f"{where} kind", f"expected one of {JOINT_KINDS}, got {kind!r}")
    return Joint(
        kind=kind,
        theta=_num(t["theta"], f"{where} theta"),
        d=_num(t["d"], f"{where} d"),
        a=_num(t["a"], f"{where} a"),
        alpha=_num(t["alpha"], f"{where} alpha"),
        link=_parse_link(t["link"], f"{where} link"),
        motor=_parse_motor(t["motor"], f"{where} motor"),
    )


def parameter_minima(model_description: str | Path) -> dict[str, float]:
    """The declared `min` of every Real parameter of a Plant FMU, by FMI name (`K[2]`): from a
    `.fmu` file, a `modelDescription.xml` file or the XML text."""
    text = str(model_description)
    if not text.lstrip().startswith("<"):
        path = Path(model_description)
        if zipfile.is_zipfile(path):
            with zipfile.ZipFile(path) as z:
                text = z.read("modelDescription.xml").decode()
        else:
            text = path.read_text()
    minima = {}
    for sv in ET.fromstring(text).iter("ScalarVariable"):
        real = sv.find("Real")
        if sv.get("causality") == "parameter" and real is not None and real.get("min") is not None:
            minima[sv.get("name")] = float(real.get("min"))
    return minima


def fmu_robot_toml(fmu: str | Path | bytes) -> str:
    """The robot file a plant FMU was built for (its `resources/robot.toml`, packaged by build-fmu),
    as text; fmu: the .fmu's path or bytes. RobotDescriptionError if it has none or it is no UTF-8."""
    where = "the FMU's bytes" if isinstance(fmu, (bytes, bytearray)) else str(fmu)
    try:
        with zipfile.ZipFile(io.BytesIO(fmu) if isinstance(fmu, (bytes, bytearray)) else fmu) as z:
            return z.read(ROBOT_RESOURCE).decode("utf-8")
    except KeyError:
        raise RobotDescriptionError(f"{where} has no {ROBOT_RESOURCE} (not a plant FMU of build-fmu, or an "
                                    "older one: rebuild it)") from None
    except (OSError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise RobotDescriptionError(f"{where}: cannot read {ROBOT_RESOURCE}: {exc}") from None


_INERTIA_INDEX = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def check_minima(robot: Robot, minima: dict[str, float], source: str = "<robot>") -> None:
    """Every per-joint parameter of `robot` is at least its declared minimum (`parameter_minima`)."""
    for i, joint in enumerate(robot.joints, start=1):
        for symbol, path in FMI_SYMBOLS.items():
            name = f"{symbol}[{i}]"
            if name not in minima:
                continue
            value = joint
            for key in path:
                value = value[_INERTIA_INDEX[key]] if key in _INERTIA_INDEX else getattr(value, key)
            if value < minima[name]:
                raise _err(f"{source} joint {i} {'.'.join(path)}", f"{value} is below its minimum {minima[name]:g} (FMI {name})")


def parse_robot(doc: dict[str, Any] | str, source: str = "<robot>", minima: dict[str, float] | None = None) -> Robot:
    """Build a Robot from a parsed TOML document (dict) or TOML text; with `minima` (see
    `parameter_minima`), also check each parameter's physical rule."""
    if isinstance(doc, str):
        try:
            doc = tomllib.loads(doc)
        except tomllib.TOMLDecodeError as exc:
            raise RobotDescriptionError(f"{source}: invalid TOML: {exc}") from exc
    _check_keys(doc, source, ("name", "gravity", "joints"), ("max_internal_step",))
    step = doc.get("max_internal_step")
    if step is not None and not (isinstance(step, (int, float)) and not isinstance(step, bool) and math.isfinite(step) and step > 0):
        raise _err(f"{source}.max_internal_step", f"must be a positive number of seconds (got {step!r})")
    name = doc["name"]
    if not isinstance(name, str):
        raise _err(f"{source}.name", "expected a string")
    joints_t = doc["joints"]
    if not isinstance(joints_t, list) or not joints_t:
        raise _err(f"{source}.joints", "expected a non-empty array of tables ([[joints]])")
    joints = tuple(_parse_joint(j, f"{source} joint {k + 1}") for k, j in enumerate(joints_t))
    robot = Robot(name=name, gravity=_vec3(doc["gravity"], f"{source}.gravity"), joints=joints)
    if minima is not None:
        check_minima(robot, minima, source)
    return robot


def load_robot(path: str | Path, minima: dict[str, float] | None = None) -> Robot:
    """Load a robot description TOML file (`minima`: as for `parse_robot`)."""
    path = Path(path)
    with path.open("rb") as f:
        try:
            doc = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise RobotDescriptionError(f"{path}: invalid TOML: {exc}") from exc
    return parse_robot(doc, str(path), minima)


# ---- plain numpy DH kinematics (independent of Pinocchio; used to check its placements) ----


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """4x4 homogeneous A = Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def forward_kinematics(robot: Robot, q: Any) -> list[np.ndarray]:
    """Homogeneous transforms T_0^i of DH frames i = 1..n (list of 4x4)."""
    q = np.asarray(q, dtype=float)
    if q.shape != (robot.n,):
        raise ValueError(f"q must have shape ({robot.n},), got {q.shape}")
    T = np.eye(4)
    out = []
    for j, qi in zip(robot.joints, q):
        T = T @ dh_transform(*j.dh(float(qi)))
        out.append(T)
    return out
