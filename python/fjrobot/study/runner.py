"""Running a study: prepare its runs, execute them (serially, on an embedded Dask LocalCluster or
on an existing Dask cluster), store the rows as they come.

    table = run_study(load_study("studies/alpha23.toml"), out="out/studies/alpha23.parquet")

The FMUs travel to the workers as bytes inside a worker plugin (no shared file system needed);
each worker unpacks them once. The stability binary runs on the client (the design alpha) and on
the workers (spectral radius per run): on a cluster it must exist at the same path everywhere,
otherwise those rows carry `linear_error` and the study goes on.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import pyarrow as pa

from ..paths import FMU_FILES
from ..ssp import loop_ssp
from .adapter import fmu_digest
from .linear import default_stability_binary, design_alpha
from .metrics import metric_columns
from .points import RunSpec, expand_runs
from .progress import Progress
from .spec import Study, StudyError
from .store import ResultStore, table_schema
from .task import RunnerState, StudyPlugin, execute, execute_local, plugin_name

__all__ = ["Prepared", "prepare", "run_study"]

OnRow = Callable[[int, Any], None]  # (rows stored in this session, dask Client or None)


@dataclass
class Prepared:
    """A study ready to run: its runs, the payloads of the tasks, the table's schema."""

    study: Study
    runs: list[RunSpec]
    payloads: list[dict[str, Any]]
    blobs: dict[str, bytes]
    schema: pa.Schema
    study_id: str
    presets: dict[str, dict[str, float]]


def _starts(path: Path) -> dict[str, Any]:
    """FMI name -> start value (as the model description writes it; None if it has none)."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    return {v.name: v.start for v in md.modelVariables}


def _v_max(kind: str, params: Mapping[str, Any], starts: Mapping[str, Any], n: int) -> list[float]:
    """The controller's voltage limit per joint (DAFC: v_max, MFPIC: v_max[j])."""
    ctrl = {**starts, **params}
    if kind == "dafc":
        return [float(ctrl["v_max"])] * n
    return [float(ctrl[f"v_max[{j}]"]) for j in range(1, n + 1)]


def _presets(study: Study, stability: Path) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    design: list[float] | None = None
    for case in study.cases:
        if case.preset == "stable":
            design = design if design is not None else design_alpha(stability, study.step)
            out[case.name] = {f"alpha[{i}]": a for i, a in enumerate(design, 1)}
    return out


def prepare(study: Study, stability: str | Path | None = None) -> Prepared:
    """Read the FMUs, compute the presets (one stability analysis if a case needs the design)
    and every run of the study."""
    stability = Path(stability) if stability is not None else default_stability_binary()
    kinds = sorted({c.kind for c in study.cases})
    blobs, starts = {}, {}
    for role in ["trajectory", "plant", *kinds]:
        path = study.fmu_dir / FMU_FILES[role]
        if not path.is_file():
            raise StudyError(f"FMU not found: {path} (build them: cargo run --release -p build-fmu -- --out target/fmu)")
        blobs[role] = path.read_bytes()
        starts[role] = _starts(path)
    for kind in kinds:  # the loop's wiring travels with the FMUs
        ssp = loop_ssp(study.fmu_dir / FMU_FILES[kind])
        if not ssp.is_file():
            raise StudyError(f"SSP not found: {ssp} (build-fmu writes it beside the FMUs)")
        blobs[f"ssp-{kind}"] = ssp.read_bytes()
    n = sum(1 for nm in starts["plant"] if nm.startswith("q0["))
    presets = _presets(study, stability)
    runs = expand_runs(study, starts, presets, n)
    ident = {"study": study.name, "stop_time": study.stop_time, "threshold": study.divergence_threshold,
             "fmus": {r: fmu_digest(b) for r, b in blobs.items()},
             "runs": [[r.run, r.case, r.kind, r.step, dict(r.params)] for r in runs]}
    study_id = hashlib.sha256(json.dumps(ident, sort_keys=True, default=repr).encode()).hexdigest()[:16]
    linear_ok = stability.is_file()
    payloads = [{
        "study_id": study_id, "run": r.run, "kind": r.kind, "params": r.params, "stop_time": study.stop_time,
        "step": r.step, "divergence_threshold": study.divergence_threshold,
        "v_max": _v_max(r.kind, r.params.get("controller", {}), starts[r.kind], n),
        "linear": r.linear, "stability": str(stability) if linear_ok else None,
    } for r in runs]
    param_cols = list(dict.fromkeys(c for r in runs for c in r.columns))
    schema = table_schema(param_cols, metric_columns(n), study_id, study.name)
    return Prepared(study, runs, payloads, blobs, schema, study_id, presets)


def _row(spec: RunSpec, result: Mapping[str, Any]) -> dict[str, Any]:
    return {"run": spec.run, "point": spec.point, "controller": spec.case, **spec.columns, **result}


def _serial(prep: Prepared, todo: list[int], store: ResultStore, progress: Progress, on_row: OnRow | None) -> None:
    state = RunnerState(prep.blobs)
    try:
        for k, i in enumerate(todo, 1):
            row = _row(prep.runs[i], execute_local(state, prep.payloads[i]))
            store.add(row)
            progress.advance(row.get("status") != "ok")
            if on_row is not None:
                on_row(k, None)
    finally:
        state.close()


def _client(workers: int | None, scheduler: str | None) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="30s"), None
        except (OSError, TimeoutError) as e:
            raise StudyError(f"cannot reach the Dask scheduler at {scheduler}: {e}") from None
    n = workers if workers is not None else (os.cpu_count() or 1)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster), cluster


def _dask(prep: Prepared, todo: list[int], store: ResultStore, progress: Progress, on_row: OnRow | None,
          workers: int | None, scheduler: str | None) -> None:
    from distributed import as_completed

    client, cluster = _client(workers, scheduler)
    try:
        client.register_plugin(StudyPlugin(prep.blobs, prep.study_id), name=plugin_name(prep.study_id))
        futures = {client.submit(execute, prep.payloads[i], key=f"fjr-{prep.study_id}-run-{prep.runs[i].run}",
                                 pure=False, retries=2): i for i in todo}
        k = 0
        for fut in as_completed(list(futures)):
            i = futures.pop(fut)
            try:
                result = fut.result()
            except Exception as e:  # e.g. KilledWorker after the retries: the run is a failure row
                result = {"status": "error", "error": f"{type(e).__name__}: {e}"[:2000]}
            fut.release()
            stored = store.add(_row(prep.runs[i], result))
            if stored:
                k += 1
                progress.advance(result.get("status") != "ok")
                if on_row is not None:
                    on_row(k, client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_study(study: Study, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              limit: int | None = None, resume: bool = False, serial: bool = False, stability: str | Path | None = None,
              show_progress: bool = True, on_row: OnRow | None = None) -> pa.Table:
    """Run (or complete, with resume) a study into the Parquet file `out`; returns the table.
    serial: in this process without Dask; else an embedded LocalCluster of `workers` processes
    (default: the CPU count), or the cluster at `scheduler` ("tcp://host:port")."""
    if limit is not None and limit < 1:
        raise StudyError(f"--limit must be a positive integer, got {limit}")
    if workers is not None and workers < 1:
        raise StudyError(f"--workers must be a positive integer, got {workers}")
    prep = prepare(study, stability)
    store = ResultStore(out, prep.schema, resume)
    wanted = range(min(limit, len(prep.runs)) if limit is not None else len(prep.runs))
    todo = [i for i in wanted if prep.runs[i].run not in store.done]
    progress = Progress(len(wanted), len(wanted) - len(todo), enabled=show_progress)
    try:
        if serial or not todo:
            _serial(prep, todo, store, progress, on_row)
        else:
            _dask(prep, todo, store, progress, on_row, workers, scheduler)
    finally:
        store.flush()  # an interrupted study keeps what it finished
        progress.close()
    return store.finish()
