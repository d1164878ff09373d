"""The venv made by scripts/setup-python.sh has exactly the pinned packages, and they load."""

import importlib
import importlib.metadata as md
import re
from pathlib import Path

import pytest

REQ = Path(__file__).resolve().parents[2] / "requirements.txt"


def pins():
    out = []
    for line in REQ.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([A-Za-z0-9_.+\-]+)", line)
            assert m, f"not an exact pin: {line!r}"
            out.append(m.groups())
    return out


def test_requirements_are_exact_pins_without_duplicates():
    names = [re.sub(r"[-_.]+", "-", n).lower() for n, _ in pins()]
    assert len(names) == len(set(names))
    assert {"fmpy", "numpy", "scipy", "pin", "scikit-fuzzy", "libcosimpy", "ecospy", "pytest", "matplotlib"} <= set(names)


@pytest.mark.parametrize("name,version", pins(), ids=[n for n, _ in pins()])
def test_installed_version_matches_pin(name, version):
    assert md.version(name) == version


@pytest.mark.parametrize("module", ["fmpy", "numpy", "scipy", "pinocchio", "skfuzzy", "libcosimpy.CosimExecution", "ecospy", "matplotlib"])
def test_imports(module):
    # ecospy's native library needs Debian's libtbb12 (installed by the setup script)
    importlib.import_module(module)
