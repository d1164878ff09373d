"""What the report does beside its simulations: the figures and CSVs of each scenario rendered in
worker processes (`Renderer`) while the main process simulates the next scenario, and the
stability analyses (subprocesses of the `stability` bin) run in the background from the start
(`Background`). The content is the same as rendering in the main process: the same functions
(figures.figures_for, figures.comparison_figure, CosimResult.to_csv) on the same data.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import sys
import time as _time
from pathlib import Path
from typing import Any, Callable, Sequence

from ..cosim import CosimResult
from .runs import Run

__all__ = ["Renderer", "Background", "default_jobs", "render_figures", "render_csv", "render_comparison", "slim"]


def default_jobs() -> int:
    """Worker processes for the figures: the machine's cores, at most 2 (the report has ~16
    figures; more workers mostly add start-up cost)."""
    return max(1, min(2, os.cpu_count() or 1))


Timed = tuple[list[str], float, float]  # (file names in order, wall s, CPU s of the process doing it)


def _timed(fn: Callable[[], list[str]]) -> Timed:
    t0, c0 = _time.perf_counter(), _time.process_time()
    files = fn()
    return files, _time.perf_counter() - t0, _time.process_time() - c0


def render_figures(run: Run, out: Path, units: Sequence[str]) -> Timed:
    """The scenario's figures (in a worker)."""
    from .figures import figures_for

    def go() -> list[str]:
        run.files = []
        figures_for(run, out, units)
        return run.files

    return _timed(go)


def render_csv(run: Run, out: Path) -> Timed:
    """The scenario's CSV, every recorded variable (in a worker)."""
    csv = out / f"{run.scenario.name}.csv"
    return _timed(lambda: [run.result.to_csv(csv).name])


def render_comparison(runs: Sequence[Run], out: Path, units: Sequence[str]) -> Timed:
    """The comparison figure of all scenarios (in a worker)."""
    from .figures import comparison_figure

    def go() -> list[str]:
        files: list[str] = []
        comparison_figure(list(runs), out, units, files)
        return files

    return _timed(go)


def slim(run: Run, keep: Callable[[str], bool]) -> Run:
    """A copy of run whose result holds only the recorded variables `keep` accepts (less to send
    to a worker)."""
    res = run.result
    if res is None:
        return run
    values = {k: v for k, v in res.values.items() if keep(k)}
    small = CosimResult(time=res.time, values=values, order=res.order, step=res.step, wall_time=res.wall_time)
    return Run(run.scenario, status=run.status, reason=run.reason, params=run.params, result=small,
               wall_time=run.wall_time, metrics=run.metrics)


def _warm() -> None:
    from .figures import pyplot

    pyplot()


class _Done(cf.Future):
    def __init__(self, fn: Callable[..., Any], *args: Any) -> None:
        super().__init__()
        try:
            self.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - re-raised by .result(), as a worker's would be
            self.set_exception(exc)


class Renderer:
    """jobs worker processes (0: render in this process, at submit time). Create it before any
    FMU is loaded: on Linux the workers are forked from this process with matplotlib already
    imported; elsewhere they are spawned."""

    def __init__(self, jobs: int) -> None:
        self.jobs = max(0, int(jobs))
        self.pool: cf.ProcessPoolExecutor | None = None
        if self.jobs:
            _warm()  # imported once here, inherited by forked workers
            ctx = mp.get_context("fork") if sys.platform.startswith("linux") else mp.get_context("spawn")
            self.pool = cf.ProcessPoolExecutor(self.jobs, mp_context=ctx, initializer=_warm)
            for f in [self.pool.submit(_warm) for _ in range(self.jobs)]:  # start every worker now
                f.result()

    def submit(self, fn: Callable[..., Any], *args: Any) -> cf.Future:
        return self.pool.submit(fn, *args) if self.pool is not None else _Done(fn, *args)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


class Background:
    """Functions run in threads from the start (the stability analyses: each waits on its
    subprocess, so the thread itself needs no CPU)."""

    def __init__(self) -> None:
        self.pool = cf.ThreadPoolExecutor(max_workers=2, thread_name_prefix="fjrobot-report")

    def submit(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> cf.Future:
        return self.pool.submit(fn, *args, **kwargs)

    def close(self) -> None:
        self.pool.shutdown(wait=True)
