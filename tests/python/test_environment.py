"""The venv made by scripts/setup.sh has exactly the pinned packages, and they load.

pyproject.toml pins the direct dependencies exactly; scripts/constraints.txt pins every package
(direct and transitive) and agrees with pyproject.toml."""

import ctypes.util
import importlib
import importlib.metadata as md
import re
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CONSTRAINTS = REPO / "scripts" / "constraints.txt"
PIN = re.compile(r"([A-Za-z0-9_.\-]+)(?:\[[A-Za-z0-9_,\-]+\])?==([A-Za-z0-9_.+\-]+)")  # extras allowed


def norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins():
    out = []
    for line in CONSTRAINTS.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            m = PIN.fullmatch(line)
            assert m, f"not an exact pin: {line!r}"
            out.append(m.groups())
    return out


def direct_pins():
    doc = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    reqs = list(doc["dependencies"]) + [r for extra in doc["optional-dependencies"].values() for r in extra]
    out = {}
    for r in reqs:
        m = PIN.fullmatch(r.strip())
        assert m, f"pyproject.toml: not an exact pin: {r!r}"
        out[norm(m.group(1))] = m.group(2)
    return out


def test_constraints_are_exact_pins_without_duplicates():
    names = [norm(n) for n, _ in pins()]
    assert len(names) == len(set(names))
    assert {"fmpy", "numpy", "scipy", "pin", "scikit-fuzzy", "libcosimpy", "ecospy", "pytest", "matplotlib"} <= set(names)


def test_pyproject_pins_agree_with_the_constraints():
    locked = {norm(n): v for n, v in pins()}
    for name, version in direct_pins().items():
        assert locked.get(name) == version, name


@pytest.mark.parametrize("name,version", pins(), ids=[n for n, _ in pins()])
def test_installed_version_matches_pin(name, version):
    assert md.version(name) == version


@pytest.mark.parametrize("module", ["fmpy", "numpy", "scipy", "pinocchio", "skfuzzy", "libcosimpy.CosimExecution", "matplotlib"])
def test_imports(module):
    importlib.import_module(module)


def test_ecospy_imports_where_libtbb_is_installed():
    # ecospy's native library needs Debian's libtbb12, installed by scripts/setup.sh test only as root
    if ctypes.util.find_library("tbb") is None:
        pytest.skip("libtbb12 is not installed (scripts/setup.sh installs it only as root): the ecos master cannot load")
    importlib.import_module("ecospy")


def test_fjrobot_is_installed_with_its_command():
    dist = md.distribution("fjrobot")
    assert any(ep.name == "fjrobot" and ep.value == "fjrobot.cli:main" for ep in dist.entry_points)
