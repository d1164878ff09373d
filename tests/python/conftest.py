import os

import numpy as np
import pytest

from fjrobot.robot import load_robot
from scara_toml import SCARA_TOML

# The files the FMU tests need, in FJR_FMU_DIR (default target/fmu of the checkout).
REQUIRED_FMU_FILES = ("Trajectory.fmu", "Plant.fmu", "Dafc.fmu", "Mfpic.fmu", "ClosedLoop-Dafc.ssp", "ClosedLoop-Mfpic.ssp")


def fmus_required() -> bool:
    """In the test command (FJR_REQUIRE_FMUS=1, set by test.sh) and in CI (CI=true) missing FMUs
    fail the run; elsewhere (a developer's pytest before building) the FMU tests skip."""
    return os.environ.get("FJR_REQUIRE_FMUS") == "1" or os.environ.get("CI", "").lower() == "true"


def missing_fmu_files() -> tuple[str, list[str]]:
    from fjrobot.paths import default_fmu_dir

    d = default_fmu_dir()
    return str(d), [f for f in REQUIRED_FMU_FILES if not (d / f).is_file()]


def pytest_sessionstart(session):
    if not fmus_required():
        return
    d, missing = missing_fmu_files()
    if missing:
        pytest.exit(f"FMUs missing in FJR_FMU_DIR={d}: {missing} (build them: cargo run --release -p build-fmu "
                    "-- --out target/fmu); the test command does not skip them", returncode=1)


@pytest.fixture(scope="session")
def scara_path(tmp_path_factory):
    """The tests' own copy of the paper's SCARA, written to a tmp dir."""
    p = tmp_path_factory.mktemp("robots") / "scara.toml"
    p.write_text(SCARA_TOML)
    return p


@pytest.fixture(scope="session")
def scara(scara_path):
    return load_robot(scara_path)


@pytest.fixture(scope="session")
def scara_ref(scara):
    from oracles.refdyn import RigidBodyReference

    return RigidBodyReference(scara)


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)
