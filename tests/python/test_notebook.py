"""The worked example `examples/new_robot.ipynb`, executed as a user would run it (nbclient, the
venv's own kernel): it builds the FMUs for `examples/two_link.toml` with `fjrobot build` (into a
temporary folder, `FJR_NOTEBOOK_OUT`), runs the loop with the `paper` and `stable` presets under
fmpy, plots the errors, and runs the same SSP in `fmpy.ssp.simulation.simulate_ssp`, asserting
that it agrees with the delayed exchange to rounding and not with the sample-and-hold one. Any
failing cell fails the test."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
NOTEBOOK = REPO / "examples" / "new_robot.ipynb"


def test_the_example_notebook_runs(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    if shutil.which("cargo") is None:
        pytest.skip("the notebook builds FMUs: cargo is not on PATH")
    monkeypatch.setenv("FJR_NOTEBOOK_OUT", str(tmp_path / "fmu"))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "stable        h = 1 ms" in text
    assert "simulate_ssp vs simulate_loop(order='delayed')" in text
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) == 2, "the error plot and the masters' difference"
    built = set(os.listdir(tmp_path / "fmu"))
    assert {"ClosedLoop-Dafc.ssp", "Dafc.fmu", "TwoLink.fmu", "Trajectory.fmu"} <= built  # the plant named after its robot
    assert "Mfpic.fmu" not in built and "ClosedLoop-Mfpic.ssp" not in built
