"""InitialUnknowns with their real dependencies (FMI 2.0 §2.2.8), read by fmpy from the packaged
model descriptions: every initial unknown lists its dependencies (an empty list where none, never
the attribute left out, which means "every known, inputs included" and made OMSimulator report
an algebraic loop through the Plant); each dependency is a known at initialization (an input or a
variable with an exact/approx start value); the Plant's depend on no input; a controller's or the
trajectory's outputs of joint i depend on joint i's inputs only. Missing FMUs fail."""

from __future__ import annotations

import re

import pytest

import fmu_harness as H

MODELS = ["Trajectory", "Plant", "Dafc", "Mfpic"]


def description(model: str):
    from fmpy import read_model_description

    path = H.fmu_dir_from_env() / f"{model}.fmu"
    assert path.is_file(), f"{path} missing: build the FMUs first"
    return read_model_description(str(path))


def joint(name: str) -> int | None:
    m = re.search(r"\[(\d+)(?:,\d+)?\]$", name)
    return int(m.group(1)) if m else None


@pytest.mark.parametrize("model", MODELS)
def test_every_initial_unknown_declares_knowns_only(model):
    md = description(model)
    assert md.initialUnknowns, f"{model}: no InitialUnknowns"
    for unknown in md.initialUnknowns:
        v = unknown.variable
        assert unknown.dependencies is not None, f"{model}: {v.name} has no dependencies attribute"
        for d in unknown.dependencies:
            known = d.causality == "input" or (d.causality == "parameter" and d.initial in (None, "exact", "approx"))
            assert known, f"{model}: {v.name} depends on {d.name} ({d.causality}, initial {d.initial})"
        inputs = [d for d in unknown.dependencies if d.causality == "input"]
        if model == "Plant":
            assert not inputs, f"Plant {v.name} depends on inputs {[d.name for d in inputs]}"
        for d in inputs:
            assert joint(d.name) == joint(v.name), f"{model}: {v.name} depends on {d.name}"


def test_the_plant_starts_from_its_parameters():
    md = description("Plant")
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert {"q0[1]", "start_at_equilibrium", "K[1]"} <= deps["q[1]"]
    assert "q0[2]" in deps["v_hold[1]"] and "start_at_equilibrium" not in deps["v_hold[1]"]


def test_controller_outputs_name_their_own_joint():
    md = description("Dafc")
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert {"q_ref[2]", "q[2]", "dq_ref[2]", "dq[2]", "yhat0[2,1]"} <= deps["v[2]"]
    assert deps["e[1]"] == {"q_ref[1]", "q[1]"}
    assert deps["int_e[1]"] == set()


def _unknowns_by_name(md) -> list[tuple[list[str], set[str] | None]]:
    """Each initial unknown as (its element names, the element names of its dependencies): FMI
    3.0 arrays expanded, an FMI 2.0 scalar is its own element."""
    from fjrobot.wiring import model_variables

    elements: dict[int, list[str]] = {}
    for name, v in model_variables(md).items():
        elements.setdefault(id(getattr(v, "variable", v)), []).append(name)
    return [(elements[id(u.variable)],
             None if u.dependencies is None else {n for d in u.dependencies for n in elements[id(d)]})
            for u in md.initialUnknowns]


@pytest.mark.parametrize("model", MODELS)
def test_fmi3_initial_unknowns_are_the_fmi2_ones_by_name(model):
    """The FMI 3.0 description's InitialUnknowns and their dependencies come from the derivation
    FMI 2.0's do (model_description::ModelDescription::dependencies). Compared by name (the value
    references differ): the same unknowns, and an FMI 3.0 array's dependencies are the union of
    those of its elements under FMI 2.0."""
    from fmpy import read_model_description

    path3 = H.fmu_dir_from_env() / f"{model}-fmi3.fmu"
    assert path3.is_file(), f"{path3} missing: build the FMUs first"
    fmi2 = {names[0]: deps for names, deps in _unknowns_by_name(description(model))}
    fmi3 = _unknowns_by_name(read_model_description(str(path3)))
    assert sorted(n for names, _ in fmi3 for n in names) == sorted(fmi2)
    for names, deps in fmi3:
        assert deps is not None, f"{names[0]}: no dependencies attribute"
        assert deps == set().union(*(fmi2[n] for n in names)), names
    assert any(deps for _, deps in fmi3), "some initial unknown depends on a known"
