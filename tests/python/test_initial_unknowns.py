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
