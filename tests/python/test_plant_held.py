"""The plant started held, in one run of `fmpy.simulate_fmu` (the recipe in README.md, "The plant
alone, held"): instantiate the plant, set `start_at_equilibrium = true` in initialization mode,
leave it, read the calculated parameter `v_hold[i]` (R r g(q0)/Km, docs/MODEL.md §1) and hand
that same instance to `simulate_fmu(..., fmu_instance=..., initialize=False)` with the constant
input v = v_hold. Checked: the plant stays at q0 (independent reference: the plant run without
the hold falls under gravity, so the test can fail).
"""

from __future__ import annotations

import numpy as np
import pytest

from fjrobot.cosim import default_fmu_dir

PLANT = default_fmu_dir() / "Plant.fmu"


def simulate_plant_held(plant_fmu: str, stop_time: float, step: float = 1e-3, hold: bool = True):
    """The README's recipe, verbatim: one simulate_fmu run of the plant held at q0 = 0."""
    from fmpy import extract, read_model_description, simulate_fmu
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(plant_fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = sum(1 for v in md.modelVariables if v.name.startswith("v_hold["))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(plant_fmu),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=stop_time)
    fmu.enterInitializationMode()
    fmu.setBoolean([vr["start_at_equilibrium"]], [True])
    fmu.exitInitializationMode()
    v_hold = fmu.getReal([vr[f"v_hold[{i}]"] for i in range(1, n + 1)]) if hold else [0.0] * n
    signals = np.array([(0.0, *v_hold), (stop_time, *v_hold)],
                       dtype=[("time", float)] + [(f"v[{i}]", float) for i in range(1, n + 1)])
    result = simulate_fmu(plant_fmu, fmu_instance=fmu, initialize=False, start_time=0.0, stop_time=stop_time,
                          step_size=step, output_interval=step, input=signals,
                          output=[f"q[{i}]" for i in range(1, n + 1)])
    fmu.freeInstance()
    return result, v_hold


def test_the_plant_starts_held_in_one_simulate_fmu_run():
    if not PLANT.is_file():
        pytest.skip(f"{PLANT} missing (cargo run --release -p build-fmu)")
    held, v_hold = simulate_plant_held(str(PLANT), stop_time=2.0)
    q = np.column_stack([held[name] for name in held.dtype.names if name.startswith("q[")])
    assert held["time"][-1] == pytest.approx(2.0)
    assert np.abs(q).max() < 1e-6, f"held plant moved by {np.abs(q).max()}"
    assert max(abs(v) for v in v_hold) > 1.0, "the SCARA needs a holding voltage on joint 3"
    # without the hold (v = 0) the same start falls: the check above can fail
    fell, _ = simulate_plant_held(str(PLANT), stop_time=2.0, hold=False)
    q_fell = np.column_stack([fell[name] for name in fell.dtype.names if name.startswith("q[")])
    assert np.abs(q_fell).max() > 1e-2
