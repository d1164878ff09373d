"""`fjrobot report`: run the scenarios, the stability analysis and the diagnostic runs, and write
report.md, summary.json, the CSVs and the figures.

The simulations run one after the other in this process (each FMU unpacked once for all of
them); the stability analyses run from the start in the background, and each scenario's CSV and
figures are rendered in worker processes while the next scenario simulates (parallel.py,
`--jobs`)."""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import platform
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..cosim import fmu_paths, shared_unpacking
from ..progress import Progress
from .differences import differences
from .evidence import mfpic_evidence, start_evidence, yhat_evidence
from .fmt import jsonable, num, table
from .metrics import joint_metrics
from .modelvars import joint_units, model_vars, start_value, voltage_limits
from .paper import PAPER, SCENARIOS, STRICT_JSON, STRICT_STEP
from .parallel import Background, Renderer, default_jobs, render_comparison, render_csv, render_figures, slim
from .robot_check import refusal, short_run_note
from .runs import Diagnostic, Run, diagnostic_runs, holding_point, run_one, strict_design_diagnostic
from .sections import comparison_section, diagnostics_section, scenario_section, stability_section
from .stability import StabilityInfo, run_stability


@dataclass
class Job:
    """One report: its options, the FMUs, and what it found."""

    args: argparse.Namespace
    out: Path
    fmu_dir: Path
    paths: dict[str, Path]
    progress: Progress
    plant_vars: dict[str, Any]
    units: list[str]
    st: StabilityInfo | None = None
    runs: dict[str, Run] = field(default_factory=dict)
    diags: list[Diagnostic] = field(default_factory=list)
    hold: dict | None = None
    common_files: list[str] = field(default_factory=list)
    diffs: list[dict[str, Any]] = field(default_factory=list)
    wall0: float = field(default_factory=_time.perf_counter)
    robot_file: Path | None = None
    renderer: Renderer | None = None
    background: Background | None = None
    pending_st: Any = None  # Future of the stability analysis (job.st once collected)
    pending_strict: Any = None  # Future of the second analysis, at h = STRICT_STEP
    renders: list[tuple[Run, Any, Any]] = field(default_factory=list)  # (run, Futures of its CSV and its figures)
    timing: dict[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.units)

    @property
    def note(self) -> Callable[[str], None]:
        return self.progress.note


def _start_stability(job: Job, requested: list[str]) -> None:
    """Start the analyses in the background: the one of S1-stable's design and, when the
    diagnostics will want it, the second at h = STRICT_STEP (strict_design_diagnostic)."""
    a = job.args
    (job.out / STRICT_JSON).unlink(missing_ok=True)  # only this report's second analysis may be in the folder
    if not a.no_stability and ("S1-stable" in requested or "S1" in requested or a.stability_json):
        job.pending_st = job.background.submit(run_stability, job.out, Path(a.stability_json) if a.stability_json else None,
                                               n=job.n, note=job.note, robot=job.robot_file)
    if "S1-stable" in requested and not a.no_diagnostics:
        job.pending_strict = job.background.submit(run_stability, job.out, n=job.n, note=job.note, step=STRICT_STEP,
                                                   name=STRICT_JSON)


def _stability(job: Job) -> None:
    """Collect the analysis started by _start_stability (waits for it once)."""
    if job.pending_st is None:
        return
    st, job.pending_st = job.pending_st.result(), None
    job.timing["stability"] = st.wall_time
    job.note(f"== stability analysis: {'ok' if st.ok else ('no stable design' if st.ran else 'FAILED')}"
             + (f" (paper rho {st.paper_spectral_radius})" if st.ran else "")
             + (f", design alpha {st.design_alpha}" if st.ok else f": {st.message}"))
    job.st = st


def _skip_reason(st: StabilityInfo | None) -> str | None:
    """Why S1-stable cannot run, or None if the analysis gave a design."""
    if st is None:
        return "the stability analysis was not run (--no-stability); there is no design alpha to use"
    if not st.ran:
        return f"the stability analysis failed ({st.message}); there is no design alpha to use"
    if not st.ok:
        return f"{st.message}; S1-stable needs a stable design alpha"
    return None


def _evidence(job: Job, run: Run) -> None:
    cvars = model_vars(job.paths[run.scenario.controller])
    run.metrics = joint_metrics(run.result, voltage_limits(cvars, job.plant_vars, job.n, run.params))
    run.extra["start"] = start_evidence(run.result, job.n)
    if run.scenario.controller == "dafc":
        run.extra["yhat"] = yhat_evidence(run.result, float(start_value(cvars, "k1", 0.4) or 0.4))
        P = {nm: float(run.result[f"controller.{nm}"][0]) for nm in ("P[1,1]", "P[1,2]", "P[2,2]")
             if f"controller.{nm}" in run.result}
        if P:
            run.extra["P"] = P
    else:
        run.extra["mfpic"] = mfpic_evidence(run.result, cvars, job.n)


def _scenario(job: Job, name: str) -> None:
    run = job.runs[name] = Run(SCENARIOS[name])
    if name == "S1-stable":
        _stability(job)
        reason = _skip_reason(job.st)
        if reason is not None:
            run.status, run.reason = "skipped", reason
            job.note(f"[{name}] SKIPPED: {reason}")
            return
        run.params = {"alpha": list(job.st.design_alpha)}
    job.note(f"== {run.scenario.title}")
    run_one(run, job.paths, job.args.stop_time, job.args.step, job.progress)
    if run.status != "ok":
        return
    _evidence(job, run)
    figs = job.renderer.submit(render_figures, run, job.out, job.units)  # the longer task first
    job.renders.append((run, job.renderer.submit(render_csv, run, job.out), figs))


def _collect_renders(job: Job, comparison: Any) -> None:
    """Wait for the CSVs and figures rendered in the workers; their files join the runs'."""
    render = job.timing.setdefault("render", {})  # wall and CPU s of each task, in the worker
    for run, csv, figs in job.renders:
        (csv_files, t_csv, c_csv), (fig_files, t_fig, c_fig) = csv.result(), figs.result()
        run.files.extend(csv_files + fig_files)
        render[run.scenario.name] = {"csv": [t_csv, c_csv], "figures": [t_fig, c_fig]}
        job.note(f"[{run.scenario.name}] wrote {job.out / csv_files[0]} ({t_csv:.1f} s) and {len(fig_files)} figures "
                 f"({t_fig:.1f} s)")
    if comparison is not None:
        files, t, c = comparison.result()
        job.common_files.extend(files)
        render["comparison"] = {"figures": [t, c]}


def _diagnostics(job: Job) -> None:
    a = job.args
    job.hold = holding_point(job.paths)
    if a.no_diagnostics:
        return
    job.note("== diagnostic runs (variations that test the explanations)")
    job.diags = diagnostic_runs(job.runs, job.paths, job.hold, job.plant_vars, job.n, a.stop_time, a.step, job.progress)
    strict = strict_design_diagnostic(job.runs, job.paths, job.plant_vars, job.n, a.stop_time, job.out, job.progress,
                                      analysis=job.pending_strict)
    if strict is not None:
        job.diags.append(strict)
    if job.pending_strict is not None and (strict is None or "stability" not in strict.extra):
        job.pending_strict.result()  # started, not used (S1-stable did not run): as if never run
        (job.out / STRICT_JSON).unlink(missing_ok=True)


def _failed(job: Job) -> list[str]:
    return [nm for nm, r in job.runs.items() if r.status != "ok"]


def _fmi(args: argparse.Namespace) -> int:
    """The FMI version the report runs (`fjrobot report --fmi 2|3`)."""
    return int(getattr(args, "fmi", 2))


def _markdown(job: Job, now: str, exit_code: int) -> str:
    a, st, failed = job.args, job.st, _failed(job)
    md = [
        "# Paper report: Decentralized Direct Adaptive Fuzzy Control for Flexible-Joint Robots", "",
        f"Generated {now} by `fjrobot report` from the FMI {_fmi(a)}.0 FMUs in `{job.fmu_dir}` "
        f"(stop time {a.stop_time:g} s, h = {a.step * 1e3:g} ms). Every number below was computed by this run; "
        "the paper's values are quoted beside them from its section 4.", "",
        *([f"**{short_run_note(a.stop_time)}**", ""] if short_run_note(a.stop_time) else []),
        "## Runs", "",
        table(["scenario", "controller", "status", "wall time (s)", "note"],
              [[nm, r.scenario.controller.upper(), r.status, num(r.wall_time, 4), r.reason or ""]
               for nm, r in job.runs.items()]), "",
    ]
    if st is not None:
        md += [f"Stability analysis: {'ok, design alpha found' if st.ok else ('ran, no stable design' if st.ran else 'failed')}"
               + ("" if st.ok else f" ({st.message})") + f", wall time {st.wall_time:.1f} s.", ""]
    if failed:
        md += [f"**Scenario(s) not run: {', '.join(failed)}. The report command exits with status {exit_code}.**", ""]
    md += ["## Per-scenario results", ""]
    for r in job.runs.values():
        md += [scenario_section(r, job.units), ""]
    md += [stability_section(st, job.n), "", comparison_section(job.runs, job.units), ""]
    if job.common_files:
        md += [f"![errors of all scenarios]({job.common_files[0]})", ""]
    md += [diagnostics_section(job.diags, job.runs, job.units), ""]
    md += ["## Differences from the paper", "",
           "Each item is generated from the numbers of the runs above and of the stability analysis.", ""]
    for d in job.diffs:
        tag = "" if d["reproduced"] is None else (" — reproduced" if d["reproduced"] else " — **not reproduced**")
        md += [f"### {d['topic']}{tag}", "", d["text"], ""]
    md += ["## Environment", "",
           f"Python {platform.python_version()} on {platform.platform()}; total wall time of the report "
           f"{_time.perf_counter() - job.wall0:.1f} s.", ""]
    return "\n".join(md)


def _scenario_summary(r: Run) -> dict[str, Any]:
    return {
        "status": r.status, "reason": r.reason, "controller": r.scenario.controller, "title": r.scenario.title,
        "params": r.params, "wall_time": r.wall_time, "joints": r.metrics, "files": r.files,
        "csv": next((f for f in r.files if f.endswith(".csv")), None),
        "figures": [f for f in r.files if f.endswith(".png")],
        "evidence": {k: v for k, v in r.extra.items() if k != "traceback"},
    }


def _summary(job: Job, now: str, exit_code: int) -> dict[str, Any]:
    a = job.args
    return {
        "generated": now, "fmu_dir": str(job.fmu_dir), "fmi_version": _fmi(a), "stop_time": a.stop_time, "step": a.step,
        "order": "sample-hold", "units": job.units, "paper": PAPER,
        "stability": job.st.to_json() if job.st is not None else None,
        "scenarios": {nm: _scenario_summary(r) for nm, r in job.runs.items()},
        "holding_point": job.hold,
        "diagnostics": [{"name": d.name, "base": d.base, "change": d.change, "status": d.status, "reason": d.reason,
                         "wall_time": d.wall_time, "params": d.params, "step": d.step if d.step is not None else a.step,
                         "extra": d.extra, "joints": d.metrics} for d in job.diags],
        "comparison_figure": job.common_files, "differences": job.diffs,
        "failed": _failed(job), "exit_code": exit_code, "wall_time": _time.perf_counter() - job.wall0,
        "timing": job.timing,
    }


def _cpu() -> dict[str, float]:
    """CPU s so far of this process and of its finished children (workers, stability bins);
    empty where the resource module is missing (Windows)."""
    try:
        import resource
    except ImportError:
        return {}
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"main": me.ru_utime + me.ru_stime, "children": kids.ru_utime + kids.ru_stime}


def _run_all(job: Job, requested: list[str]) -> None:
    """Every simulation, analysis and rendering of the report, done when this returns."""
    t0 = _time.perf_counter()
    _start_stability(job, requested)
    with shared_unpacking():
        for name in requested:  # the report's order of the runs
            job.runs[name] = Run(SCENARIOS[name])
        # S1-stable waits for the stability analysis (its design alpha): the others simulate first
        for name in sorted(requested, key=lambda nm: nm == "S1-stable"):
            _scenario(job, name)
        ok = [slim(r, lambda k: k.startswith(("trajectory.q_ref[", "plant.q["))) for r in job.runs.values() if r.status == "ok"]
        comparison = job.renderer.submit(render_comparison, ok, job.out, job.units) if len(ok) >= 2 else None
        t_sim = _time.perf_counter()
        _diagnostics(job)
        job.timing["diagnostics"] = _time.perf_counter() - t_sim
    _stability(job)
    t_wait = _time.perf_counter()
    _collect_renders(job, comparison)
    job.timing["waited_for_rendering"] = _time.perf_counter() - t_wait
    job.timing["simulations_and_rendering"] = _time.perf_counter() - t0
    job.timing["jobs"] = job.renderer.jobs


def run_report(args: argparse.Namespace) -> int:
    """The whole report for parsed options (see fjrobot.cli); returns the exit status: 0 only if
    every requested scenario ran, 2 for an unknown scenario name."""
    requested = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    unknown = [s for s in requested if s not in SCENARIOS]
    if unknown:
        print(f"fjrobot report: unknown scenario(s) {unknown}; known: {list(SCENARIOS)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths = fmu_paths(args.fmu_dir, _fmi(args))
    why, robot_file = refusal(paths["plant"], out)
    if why is not None:
        print(f"fjrobot report: {why}", file=sys.stderr)
        return 2
    plant_vars = model_vars(paths["plant"]) if paths["plant"].is_file() else {}
    n = len([nm for nm in plant_vars if nm.startswith("q[")]) or 4
    job = Job(args, out, Path(args.fmu_dir), paths, Progress(), plant_vars, joint_units(plant_vars, n),
              robot_file=robot_file)
    job.renderer = Renderer(getattr(args, "jobs", None) if getattr(args, "jobs", None) is not None else default_jobs())
    job.background = Background()
    try:
        _run_all(job, requested)
    finally:
        job.renderer.close()
        job.background.close()
    job.timing["cpu"] = _cpu()
    job.diffs = differences(job.runs, job.st, job.units, job.hold, plant_vars, args.stop_time, job.diags)
    failed = _failed(job)
    exit_code = 1 if failed else 0
    now = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    (out / "report.md").write_text(_markdown(job, now, exit_code))
    (out / "summary.json").write_text(json.dumps(jsonable(_summary(job, now, exit_code)), indent=1))
    job.note(f"== wrote {out / 'report.md'} and {out / 'summary.json'}; total wall time {_time.perf_counter() - job.wall0:.1f} s")
    if failed:
        job.note(f"== scenario(s) not run: {', '.join(failed)} -> exit status {exit_code}")
    return exit_code
