"""The workspace's dependency rules, read from `cargo metadata` (the crates' own manifests).

An FMU crate (`fmu-*`) is a leaf: it is compiled to a cdylib exporting the fmi2*/fmi3* symbols,
so a crate that linked two of them would define every symbol twice, and a crate that linked one
would carry an FMU's exports into a library that is not that FMU. Everything the FMU crates share
lives in `fmi-export`, `flexible-robot`, `controllers` or `modelDescription`; a master that runs
the FMUs (`fmi-host`, the benches) loads the built libraries through their C ABI instead.
"""

import json
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def fmu_crate_dependents(metadata: dict) -> list[str]:
    """Every (crate, dependency, kind) of the workspace where a crate depends on an `fmu-*` crate,
    for normal, dev and build dependencies alike."""
    members = {p["name"] for p in metadata["packages"]}
    found = []
    for package in metadata["packages"]:
        for dep in package["dependencies"]:
            if dep["name"].startswith("fmu-") and dep["name"] in members:
                found.append(f"{package['name']} -> {dep['name']} ({dep.get('kind') or 'normal'})")
    return found


@pytest.fixture(scope="module")
def metadata() -> dict:
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.fail("cargo is not on PATH; the layout rules are read from `cargo metadata`")
    out = subprocess.run([cargo, "metadata", "--format-version", "1", "--no-deps", "--offline"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout)


def test_no_crate_depends_on_an_fmu_crate(metadata):
    assert any(p["name"].startswith("fmu-") for p in metadata["packages"]), "no fmu-* crate found"
    assert fmu_crate_dependents(metadata) == []


def test_the_rule_sees_dev_dependencies():
    """The check itself: a bench crate with a dev-dependency on an FMU crate is reported."""
    crafted = {"packages": [
        {"name": "fmu-plant", "dependencies": [{"name": "fmi-export", "kind": None}]},
        {"name": "fmi-host", "dependencies": [{"name": "fmu-plant", "kind": "dev"}]},
    ]}
    assert fmu_crate_dependents(crafted) == ["fmi-host -> fmu-plant (dev)"]
