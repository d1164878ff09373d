"""The report's rendering beside its simulations (python/fjrobot/report/parallel.py): a CSV and
figures rendered in a worker process are the files rendered in this process (the same CSV bytes,
the same PNG pixels), also the comparison figure from the slimmed runs the report sends; with
jobs=0 everything is rendered at submit; a worker's exception reaches the caller. No FMUs
needed: the runs are synthetic."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from fjrobot.cosim import CosimResult
from fjrobot.report import figures, parallel
from fjrobot.report.metrics import joint_metrics
from fjrobot.report.paper import SCENARIOS
from fjrobot.report.runs import Run

UNITS = ["rad", "m"]


def synthetic_run(name: str, phase: float) -> Run:
    """A 2-joint run with every signal the figures of `name` draw (S2: the MFPIC's, no yhat)."""
    t = np.arange(401) * 0.005
    values: dict[str, np.ndarray] = {}
    for j in (1, 2):
        q_ref = np.sin(j * t + phase)
        values[f"trajectory.q_ref[{j}]"] = q_ref
        values[f"plant.q[{j}]"] = q_ref - 0.01 * j * np.cos(40 * t) * np.exp(-t)
        values[f"plant.v[{j}]"] = 12 * np.sin(3 * t + j)
        values[f"plant.i_a[{j}]"] = np.cos(5 * t) / j
        values[f"controller.tau_d[{j}]"] = np.tanh(t - j)
        values[f"controller.other[{j}]"] = np.full_like(t, 7.0)  # not drawn: left out of the slimmed run
    run = Run(SCENARIOS[name], status="ok", result=CosimResult(t, values, "sample-hold", 0.005))
    run.metrics = joint_metrics(run.result, [10.0, 10.0])
    return run


def pixels(path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"))


@pytest.mark.parametrize("jobs", [0, 1])
def test_files_rendered_by_the_renderer_equal_those_rendered_here(tmp_path, jobs):
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    run, other = synthetic_run("S2", 0.0), synthetic_run("S1", 0.3)
    run.files = []
    figures.figures_for(run, here, UNITS)
    expected = list(run.files)
    run.files = []
    run.result.to_csv(here / "S2.csv")
    common: list[str] = []
    figures.comparison_figure([run, other], here, UNITS, common)

    renderer = parallel.Renderer(jobs)
    try:
        figs = renderer.submit(parallel.render_figures, run, there, UNITS)
        csv = renderer.submit(parallel.render_csv, run, there)
        keep = lambda k: k.startswith(("trajectory.q_ref[", "plant.q["))  # noqa: E731 - as app._run_all sends
        slimmed = [parallel.slim(r, keep) for r in (run, other)]
        comparison = renderer.submit(parallel.render_comparison, slimmed, there, UNITS)
        (fig_files, _, _), (csv_files, _, _), (cmp_files, _, _) = figs.result(), csv.result(), comparison.result()
    finally:
        renderer.close()
    assert all("controller.other[1]" not in r.result.values for r in slimmed)
    assert fig_files == expected and len(expected) == 5
    assert csv_files == ["S2.csv"] and cmp_files == common == ["compare_errors.png"]
    assert (there / "S2.csv").read_bytes() == (here / "S2.csv").read_bytes()
    for name in expected + common:
        a, b = pixels(here / name), pixels(there / name)
        assert a.shape == b.shape and np.array_equal(a, b), name


@pytest.mark.parametrize("jobs", [0, 1])
def test_a_failure_while_rendering_reaches_the_report(tmp_path, jobs):
    renderer = parallel.Renderer(jobs)
    try:
        broken = Run(SCENARIOS["S2"], status="ok")  # no result
        with pytest.raises(AttributeError):
            renderer.submit(parallel.render_csv, broken, tmp_path).result()
    finally:
        renderer.close()
