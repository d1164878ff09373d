"""Plant FMUs for tests/python/test_plant_fmu.py: building them with build-fmu, and a thin fmpy
wrapper that sets parameters in initialization mode and reads outputs by their docs/MODEL.md §7 names.

Fixtures (session scope, import them into the test module):
- `scara_plant`: $FJR_FMU_DIR/Plant.fmu (default <repo>/target/fmu) if it holds the shipped SCARA
  description, else built into a tmp dir;
- `puma_plant`, `chain12_plant`: built once per session into tmp dirs with
  `cargo run -q --release -p build-fmu -- --out DIR --only Plant --robot FILE`.
Each is a `PlantFmu` carrying the FMU path and the `Robot` of the very description it was built
from. Building is skipped (pytest.skip, with the reason) if cargo is not available.

build-fmu stages the FMU in the shared <repo>/target/fmu-stage/Plant before zipping it, so two
concurrent builds (another colleague, another pytest) could mix their robot.toml files. Every
build is therefore checked: the FMU's resources/robot.toml must be byte-identical to the file
asked for, else it is rebuilt once, then the fixture fails.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from fjrobot.robot import Robot, load_robot, parse_robot

REPO = Path(__file__).resolve().parents[2]
ROBOTS_DIR = REPO / "flexible-robot" / "robots"
SCARA_TOML = ROBOTS_DIR / "scara.toml"
PUMA_TOML = ROBOTS_DIR / "puma560.toml"
CHAIN12_TOML = ROBOTS_DIR / "chain12.toml"
BUILD_TIMEOUT = 900  # s; a cold release build of the workspace takes a few minutes


def cargo() -> str | None:
    """The cargo executable, or None."""
    found = shutil.which("cargo")
    if found:
        return found
    home = Path.home() / ".cargo" / "bin" / "cargo"
    return str(home) if home.is_file() else None


def fmu_dir() -> Path:
    env = os.environ.get("FJR_FMU_DIR")
    return Path(env) if env else REPO / "target" / "fmu"


def run_build_fmu(out: Path, robot: Path | None = None, only: str | None = "Plant",
                  extra: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """Runs build-fmu (from the workspace root; `only` None: every FMU; `extra`: further options)
    and returns the finished process (not checked)."""
    exe = cargo()
    if exe is None:
        pytest.skip("cargo is not available: cannot build the plant FMU with build-fmu")
    cmd = [exe, "run", "-q", "--release", "-p", "build-fmu", "--", "--out", str(out), *extra]
    if only is not None:
        cmd += ["--only", only]
    if robot is not None:
        cmd += ["--robot", str(robot)]
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=BUILD_TIMEOUT)


def embedded_robot_toml(fmu: Path) -> str | None:
    """resources/robot.toml inside an FMU (None if absent)."""
    with zipfile.ZipFile(fmu) as z:
        try:
            return z.read("resources/robot.toml").decode()
        except KeyError:
            return None


def built_plant(out: Path) -> Path:
    """The one FMI 2.0 plant FMU in `out` (named after its robot, docs/MODEL.md §7.1)."""
    plants = [f for f in out.glob("*.fmu") if not f.name.endswith("-fmi3.fmu")]
    assert len(plants) == 1, f"expected one plant FMU in {out}, found {plants}"
    return plants[0]


def build_plant_fmu(robot_toml: Path, out: Path) -> Path:
    """Builds the plant FMU for `robot_toml` into `out` (named after the robot: `TwoLink.fmu`),
    checked to embed exactly that description."""
    out.mkdir(parents=True, exist_ok=True)
    wanted = robot_toml.read_text()
    for _attempt in range(2):
        proc = run_build_fmu(out, robot_toml)
        if proc.returncode != 0:
            pytest.fail(f"build-fmu --robot {robot_toml} failed ({proc.returncode}):\n{proc.stderr}")
        fmu = built_plant(out)
        if embedded_robot_toml(fmu) == wanted:
            return fmu
    pytest.fail(f"the plant FMU in {out} does not embed {robot_toml} (concurrent build-fmu runs?)")


class PlantFmu:
    """One plant FMU, extracted once; `instance(...)` gives initialized co-simulation slaves."""

    def __init__(self, path: Path, robot: Robot, extract_dir: Path) -> None:
        self.path = Path(path)
        self.robot = robot
        self.n = robot.n
        self.md = read_model_description(str(self.path), validate=True)
        self.dir = extract(str(self.path), unzipdir=str(extract_dir))
        self.vars = {v.name: v for v in self.md.modelVariables}
        if f"q[{self.n}]" not in self.vars or f"q[{self.n + 1}]" in self.vars:
            raise AssertionError(f"{self.path} is not a {self.n}-joint plant")

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def names(self, base: str, count: int | None = None) -> list[str]:
        return [f"{base}[{i + 1}]" for i in range(self.n if count is None else count)]

    def start(self, name: str):
        return self.vars[name].start

    def instance(self, params: dict | None = None, start_time: float = 0.0) -> "PlantInstance":
        """Instantiated, parameters (and inputs) of `params` set in initialization mode, out of
        initialization mode. Keys are FMI names ("K[1]", "start_at_equilibrium") or vector bases
        ("q0", "v") with an n-vector value."""
        return PlantInstance(self, params or {}, start_time)


# fmi2CallbackLogger is variadic. On x86_64 SysV / aarch64 Linux the variadic pointer argument
# travels like a named one, so a logger with one extra char* receives the argument of the FMU's
# "%s" format (the project's FMUs log every message with format "%s"; see fmu_harness.py).
_LOGGER = ctypes.CFUNCTYPE(
    None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p
)


class PlantInstance:
    """An instantiated plant, initialized with `params`; `messages` collects what it logs as
    (status, category, text). If initialization fails, the slave is freed and the exception
    propagates with the messages attached (`exc.fmu_messages`)."""

    def __init__(self, fmu: PlantFmu, params: dict, start_time: float) -> None:
        self.fmu = fmu
        self.time = start_time
        self.messages: list[tuple[int, str, str]] = []

        def log(_env, _instance, status, category, fmt, arg):
            fmt = (fmt or b"").decode(errors="replace")
            text = (arg or b"").decode(errors="replace") if fmt == "%s" else fmt
            self.messages.append((status, (category or b"").decode(errors="replace"), text))

        self._log = _LOGGER(log)  # kept alive as long as the instance
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = ctypes.cast(self._log, fmi2CallbackLoggerTYPE)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(
            guid=fmu.md.guid,
            unzipDirectory=fmu.dir,
            modelIdentifier=fmu.md.coSimulation.modelIdentifier,
            instanceName="plant",
        )
        self.slave.instantiate(callbacks=self._callbacks)
        try:
            self.slave.setupExperiment(startTime=start_time)
            self.slave.enterInitializationMode()
            self.set(params)
            self.slave.exitInitializationMode()
        except Exception as exc:
            exc.fmu_messages = list(self.messages)
            self.slave.freeInstance()
            raise

    def set(self, values: dict) -> None:
        reals, bools, ints = {}, {}, {}
        for key, value in values.items():
            if key in self.fmu.vars:
                items = [(key, value)]
            else:
                arr = np.asarray(value, dtype=float)
                if arr.shape != (self.fmu.n,):
                    raise KeyError(f"{key}: neither a variable nor an n-vector base")
                items = list(zip(self.fmu.names(key), arr))
            for name, x in items:
                kind = self.fmu.vars[name].type
                {"Real": reals, "Boolean": bools, "Integer": ints}[kind][self.fmu.vr(name)] = x
        if reals:
            self.slave.setReal(list(reals), [float(x) for x in reals.values()])
        if bools:
            self.slave.setBoolean(list(bools), [bool(x) for x in bools.values()])
        if ints:
            self.slave.setInteger(list(ints), [int(x) for x in ints.values()])

    def get(self, base: str) -> np.ndarray:
        """An n-vector output (or parameter) by its base name, e.g. get("ddq")."""
        return np.array(self.slave.getReal([self.fmu.vr(n) for n in self.fmu.names(base)]))

    def state(self) -> np.ndarray:
        """x = (q, dq, theta_m, dtheta_m, i_a) as the outputs report it (5n)."""
        return np.concatenate([self.get(b) for b in ("q", "dq", "theta_m", "dtheta_m", "i_a")])

    def step(self, h: float) -> None:
        # fmpy raises FMICallException on a status other than OK/warning.
        self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        self.time += h

    def close(self) -> None:
        try:
            self.slave.terminate()
        finally:
            self.slave.freeInstance()

    def __enter__(self) -> "PlantInstance":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _plant(tmp_path_factory, toml: Path, label: str) -> PlantFmu:
    fmu = build_plant_fmu(toml, tmp_path_factory.mktemp(f"plant-{label}"))
    return PlantFmu(fmu, load_robot(toml), tmp_path_factory.mktemp(f"plant-{label}-x"))


@pytest.fixture(scope="session")
def scara_plant(tmp_path_factory) -> PlantFmu:
    shipped = fmu_dir() / "Plant.fmu"
    if shipped.is_file():
        text = embedded_robot_toml(shipped)
        if text is not None and text == SCARA_TOML.read_text():
            return PlantFmu(shipped, parse_robot(text, str(shipped)), tmp_path_factory.mktemp("plant-scara-x"))
    return _plant(tmp_path_factory, SCARA_TOML, "scara")


@pytest.fixture(scope="session")
def puma_plant(tmp_path_factory) -> PlantFmu:
    return _plant(tmp_path_factory, PUMA_TOML, "puma560")


@pytest.fixture(scope="session")
def chain12_plant(tmp_path_factory) -> PlantFmu:
    return _plant(tmp_path_factory, CHAIN12_TOML, "chain12")
