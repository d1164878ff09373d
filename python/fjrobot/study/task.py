"""What runs on a worker: one closed-loop run -> one row (failures included).

A `RunnerState` holds the FMUs' bytes, the plant's robot file (for the spectral radius of each
run, on that robot) and, per controller kind, a `LoopSession` (each FMU unpacked once, instances
reset between runs). On Dask it lives in a worker plugin (`StudyPlugin`), which
the scheduler also installs on workers that join or restart later; the serial runner uses one in
the client's process. `execute(payload)` is the task.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Mapping

from distributed.diagnostics.plugin import WorkerPlugin

from .adapter import LoopSession
from .linear import spectral_radius
from .metrics import run_metrics

__all__ = ["RunnerState", "StudyPlugin", "PLUGIN_NAME", "plugin_name", "execute", "execute_local"]

PLUGIN_NAME = "fjrobot-study"
ERROR_LIMIT = 2000  # characters of an error message kept in the table


class RunnerState:
    """The FMUs of one study on one process. blobs: "trajectory", "plant", "dafc", "mfpic" ->
    .fmu bytes (only the controllers the study uses), "ssp-<kind>" -> the loops' SSPs, "robot" ->
    the plant's robot file (UTF-8; the linear analysis' --robot)."""

    def __init__(self, blobs: Mapping[str, bytes], workdir: str | Path | None = None) -> None:
        self.blobs = dict(blobs)
        self.robot = self.blobs["robot"].decode("utf-8") if self.blobs.get("robot") is not None else None
        self.workdir = workdir
        self.sessions: dict[str, LoopSession] = {}
        self.lock = threading.Lock()
        self.label = f"{socket.gethostname()}:{os.getpid()}"

    def session(self, kind: str) -> LoopSession:
        if kind not in self.sessions:
            fmus = {"trajectory": self.blobs["trajectory"], "controller": self.blobs[kind], "plant": self.blobs["plant"],
                    "ssp": self.blobs.get(f"ssp-{kind}")}
            self.sessions[kind] = LoopSession(fmus, self.workdir)
        return self.sessions[kind]

    def close(self) -> None:
        for s in self.sessions.values():
            s.close()
        self.sessions = {}


def plugin_name(study_id: str) -> str:
    """The plugin's name on the cluster: one per study, so studies can share a cluster."""
    return f"{PLUGIN_NAME}-{study_id}"


class StudyPlugin(WorkerPlugin):
    """Dask worker plugin carrying a study's FMUs; sessions are opened on first use."""

    def __init__(self, blobs: Mapping[str, bytes], study_id: str) -> None:
        self.blobs = dict(blobs)
        self.study_id = study_id
        self.name = plugin_name(study_id)
        self.state: RunnerState | None = None

    def setup(self, worker: Any) -> None:
        workdir = Path(worker.local_directory) / f"fjr-study-{self.study_id}"
        workdir.mkdir(parents=True, exist_ok=True)
        self.state = RunnerState(self.blobs, workdir)
        self.state.label = str(worker.address)

    def teardown(self, worker: Any) -> None:
        if self.state is not None:
            self.state.close()


def _error_text(e: BaseException) -> str:
    tb = traceback.extract_tb(e.__traceback__)
    where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
    return f"{type(e).__name__}: {e}{where}"[:ERROR_LIMIT]


def _run(state: RunnerState, payload: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"status": "ok", "error": None}
    wall0 = time.perf_counter()
    try:
        with state.lock:
            res = state.session(payload["kind"]).run(
                stop_time=payload["stop_time"], step=payload["step"],
                trajectory_params=payload["params"].get("trajectory"),
                controller_params=payload["params"].get("controller"),
                plant_params=payload["params"].get("plant"),
            )
        row.update(run_metrics(res, payload["v_max"], payload["divergence_threshold"]))
    except Exception as e:  # the FMU or the master failed: the row says why, the study goes on
        row.update(status="error", error=_error_text(e))
    if payload.get("linear") is not None and payload.get("stability") is not None:
        try:
            row["rho"], row["rho_resolved"] = spectral_radius(payload["stability"], payload["linear"], state.robot)
        except Exception as e:
            row["linear_error"] = _error_text(e)
    row["wall_time_s"] = time.perf_counter() - wall0
    row["worker"] = state.label
    row["run"] = payload["run"]
    return row


def execute(payload: Mapping[str, Any]) -> dict[str, Any]:
    """The Dask task: one run on this worker's StudyPlugin state."""
    from distributed import get_worker

    worker = get_worker()
    plugin = worker.plugins.get(plugin_name(payload["study_id"]))
    if plugin is None or plugin.state is None:
        raise RuntimeError(f"worker {worker.address} has no FMUs of study {payload['study_id']} (plugin missing)")
    return _run(plugin.state, payload)


def execute_local(state: RunnerState, payload: Mapping[str, Any]) -> dict[str, Any]:
    """The same run in this process (serial runner)."""
    return _run(state, payload)
