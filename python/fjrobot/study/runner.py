"""Running a study: prepare its runs, execute them (serially, on an embedded Dask LocalCluster or
on an existing Dask cluster), store the rows as they come.

    table = run_study(load_study("studies/alpha23.toml"), out="out/studies/alpha23.parquet")

The FMUs are those of the study's fmu_dir: Trajectory, the controllers, and the plant the study
names (`plant`, paths.fmu_paths: `Plant.fmu`, the paper's SCARA, or e.g. `UR5.fmu`), all built for
one robot (checked: the same joint count). They travel to the workers as bytes inside a worker
plugin (no shared file system needed), with the plant's robot file (its `resources/robot.toml`);
each worker unpacks them once. The stability binary runs on the client (the design alpha) and on
the workers (spectral radius per run), both on that robot file: on a cluster the binary must
exist at the same path everywhere, otherwise those rows carry `linear_error` and the study goes on.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import pyarrow as pa

from ..paths import DEFAULT_PLANT, fmu_paths
from ..robot import RobotDescriptionError, fmu_robot_toml
from ..ssp import loop_ssp
from .adapter import fmu_digest
from .linear import default_stability_binary, design_alpha
from .metrics import metric_columns
from .points import RunSpec, expand_runs
from .progress import Progress
from .spec import Study, StudyError
from .store import JOINT_UNITS_KEY, ResultStore, table_schema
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


def _describe(path: Path) -> tuple[dict[str, Any], dict[str, str | None]]:
    """FMI name -> start value (as the model description writes it; None if it has none), and
    FMI name -> unit."""
    from fmpy import read_model_description

    md = read_model_description(str(path))
    return {v.name: v.start for v in md.modelVariables}, {v.name: v.unit for v in md.modelVariables}


def _v_max(kind: str, params: Mapping[str, Any], starts: Mapping[str, Any], n: int) -> list[float]:
    """The controller's voltage limit per joint (DAFC: v_max, MFPIC: v_max[j])."""
    ctrl = {**starts, **params}
    if kind == "dafc":
        return [float(ctrl["v_max"])] * n
    return [float(ctrl[f"v_max[{j}]"]) for j in range(1, n + 1)]


def _joints(names: Any, base: str) -> int:
    """How many base[i] the names hold (the joint count of an FMU)."""
    return sum(1 for nm in names if nm.startswith(f"{base}["))


def _presets(study: Study, stability: Path, nominal: list[float], robot: str | None) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    design: list[float] | None = None
    for case in study.cases:
        if case.preset == "stable":
            design = design if design is not None else design_alpha(stability, study.step, nominal, robot)
            out[case.name] = {f"alpha[{i}]": a for i, a in enumerate(design, 1)}
    return out


def _load_fmus(study: Study, kinds: list[str]) -> tuple[dict[str, bytes], dict[str, dict[str, Any]], list[str]]:
    """(role -> .fmu bytes, with "ssp-<kind>" the loops' SSPs and "robot" the plant's robot file;
    role -> FMI name -> start value; the plant's unit of q[i] per joint). StudyError if a file is
    missing, the FMUs are not built for one robot, or a DAFC study's plant has no robot file."""
    paths = fmu_paths(study.fmu_dir, plant=study.plant)
    blobs, starts, units = {}, {}, {}
    for role in ["trajectory", "plant", *kinds]:
        path = paths[role]
        if not path.is_file():
            hint = "(build them: cargo run --release -p build-fmu -- --out target/fmu)"
            if role == "plant" and study.plant != DEFAULT_PLANT:
                hint = (f"(the study's plant = {study.plant!r}; build it: cargo run --release -p build-fmu -- "
                        f"--robot FILE --out {study.fmu_dir})")
            raise StudyError(f"FMU not found: {path} {hint}")
        blobs[role] = path.read_bytes()
        starts[role], units[role] = _describe(path)
    for kind in kinds:  # the loop's wiring travels with the FMUs
        ssp = loop_ssp(paths[kind])
        if not ssp.is_file():
            raise StudyError(f"SSP not found: {ssp} (build-fmu writes it beside the FMUs)")
        blobs[f"ssp-{kind}"] = ssp.read_bytes()
    n = _joints(starts["plant"], "q")
    counts = {paths["trajectory"].name: _joints(starts["trajectory"], "q_ref"),
              **{paths[k].name: _joints(starts[k], "q_ref") for k in kinds}}
    other = {name: c for name, c in counts.items() if c != n}
    if other:
        raise StudyError(f"the plant {paths['plant'].name} has {n} joints, but "
                         + ", ".join(f"{name} has {c}" for name, c in other.items())
                         + f" (in {study.fmu_dir}): build the FMUs for the plant's robot together, "
                         "cargo run --release -p build-fmu -- --robot FILE --out DIR")
    try:
        blobs["robot"] = fmu_robot_toml(blobs["plant"]).encode("utf-8")
    except RobotDescriptionError as e:  # only the DAFC's linear analysis needs it
        if "dafc" in kinds:
            raise StudyError(f"{paths['plant']}: {e}; the DAFC's linear analysis needs it") from None
    return blobs, starts, [units["plant"].get(f"q[{j}]") or "?" for j in range(1, n + 1)]


def prepare(study: Study, stability: str | Path | None = None) -> Prepared:
    """Read the FMUs (the study's plant and its robot file), compute the presets (one stability
    analysis on that robot if a case needs the design) and every run of the study."""
    stability = Path(stability) if stability is not None else default_stability_binary()
    kinds = sorted({c.kind for c in study.cases})
    blobs, starts, units = _load_fmus(study, kinds)
    n, robot = len(units), blobs["robot"].decode("utf-8") if "robot" in blobs else None
    nominal = [float(starts["dafc"][f"alpha[{i}]"]) for i in range(1, n + 1)] if "dafc" in starts else []
    presets = _presets(study, stability, nominal, robot)
    runs = expand_runs(study, starts, presets, n)
    ident = {"study": study.name, "stop_time": study.stop_time, "threshold": study.divergence_threshold,
             "fmus": {r: fmu_digest(b) for r, b in blobs.items() if r != "robot"},  # the robot is the plant's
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
    schema = table_schema(param_cols, metric_columns(n), study_id, study.name,
                          {"fjrobot.plant": study.plant, JOINT_UNITS_KEY: ",".join(units)})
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
