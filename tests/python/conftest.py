import numpy as np
import pytest

from fjrobot.robot import load_robot
from scara_toml import SCARA_TOML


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
