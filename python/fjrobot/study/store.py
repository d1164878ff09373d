"""The result table: one Parquet row per run, written as the runs finish, resumable.

While a study runs, finished rows go in small Parquet files `FILE.parquet.parts/part-*.parquet`
(each written to a temporary name and renamed, so a killed study leaves only whole files). At the
end they are merged with any earlier FILE.parquet into FILE.parquet, sorted by run, one row per
run (a run that came back twice, e.g. after a worker died, is kept once), and the parts are
deleted. A resumed study reads the runs already in FILE.parquet and the parts and skips them.
Every file carries the study's id (a hash of everything that defines its runs) in its metadata;
resuming a different study into the same file is refused.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import pyarrow as pa
import pyarrow.parquet as pq

from .spec import StudyError

__all__ = ["ResultStore", "table_schema", "EXECUTION_COLUMNS", "JOINT_UNITS_KEY", "read_table", "joint_units"]

ID_KEY = b"fjrobot.study_id"
# The unit of each joint's position (and so of its max_abs_e[j], rms_e[j]): "rad,rad,m,rad" for
# the SCARA, from the plant FMU's q[j]; written by the runner, read by the plots.
JOINT_UNITS_KEY = "fjrobot.joint_units"
# Columns that describe how a run was executed, not its result: they differ between two
# executions of the same study; every other column is reproducible bit for bit.
EXECUTION_COLUMNS = ("wall_time_s", "worker")


def table_schema(param_columns: Sequence[str], metric_columns: Sequence[str], study_id: str, name: str,
                 metadata: Mapping[str, str] | None = None) -> pa.Schema:
    """run, point, controller, the varied quantities, the metrics, the linear analysis, status,
    error, wall time, worker; metadata: further key -> text of the file (the plant's name, the
    joints' units)."""
    fields = [pa.field("run", pa.int64(), nullable=False), pa.field("point", pa.int64()), pa.field("controller", pa.string())]
    fields += [pa.field(c, pa.float64()) for c in param_columns]
    fields += [pa.field(c, pa.bool_() if c == "diverged" else pa.float64()) for c in metric_columns]
    fields += [pa.field("rho", pa.float64()), pa.field("rho_resolved", pa.float64()),
               pa.field("status", pa.string()), pa.field("error", pa.string()), pa.field("linear_error", pa.string()),
               pa.field("wall_time_s", pa.float64()), pa.field("worker", pa.string())]
    meta = {ID_KEY: study_id.encode(), b"fjrobot.study": name.encode()}
    meta.update({k.encode(): v.encode() for k, v in (metadata or {}).items()})
    return pa.schema(fields, metadata=meta)


def joint_units(table: pa.Table) -> list[str] | None:
    """The unit of each joint's position ("rad" or "m") the table's metadata records, or None."""
    raw = (table.schema.metadata or {}).get(JOINT_UNITS_KEY.encode())
    return raw.decode().split(",") if raw else None


def read_table(path: str | Path) -> pa.Table:
    """A finished study's table."""
    return pq.read_table(str(path))


class ResultStore:
    """Incremental writer of one study's table (see the module docstring)."""

    def __init__(self, out: str | Path, schema: pa.Schema, resume: bool, flush_rows: int = 64, flush_s: float = 5.0) -> None:
        self.out = Path(out)
        self.parts = self.out.with_name(self.out.name + ".parts")
        self.schema = schema
        self.flush_rows, self.flush_s = flush_rows, flush_s
        self.buffer: list[dict[str, Any]] = []
        self.last_flush = time.monotonic()
        self.seq = 0
        if not resume and (self.out.exists() or any(self.parts.glob("part-*.parquet"))):
            raise StudyError(f"{self.out} (or its .parts) exists: pass --resume to complete it, or remove it")
        self.done: set[int] = set()
        for path in self._existing():
            self.done.update(self._read_checked(path, columns=["run"]).column("run").to_pylist())

    def _existing(self) -> list[Path]:
        for tmp in self.parts.glob("*.tmp"):  # a write that was interrupted: never renamed
            tmp.unlink()
        files = sorted(self.parts.glob("part-*.parquet"))
        return ([self.out] if self.out.exists() else []) + files

    def _read_checked(self, path: Path, columns: list[str] | None = None) -> pa.Table:
        try:
            meta = pq.read_schema(str(path)).metadata or {}
        except Exception as e:
            raise StudyError(f"{path} is not a readable Parquet file: {e}") from None
        want = self.schema.metadata[ID_KEY]
        if meta.get(ID_KEY) != want:
            raise StudyError(f"{path} holds another study (id {meta.get(ID_KEY, b'?').decode()} != "
                             f"{want.decode()}): use another --out")
        return pq.read_table(str(path), columns=columns)

    def add(self, row: Mapping[str, Any]) -> bool:
        """Buffer a finished run; False (and dropped) if that run is already stored."""
        run = int(row["run"])
        if run in self.done:
            return False
        self.done.add(run)
        self.buffer.append(dict(row))
        if len(self.buffer) >= self.flush_rows or time.monotonic() - self.last_flush >= self.flush_s:
            self.flush()
        return True

    def flush(self) -> None:
        """Write the buffered rows as one part file."""
        self.last_flush = time.monotonic()
        if not self.buffer:
            return
        table = pa.Table.from_pylist(self.buffer, schema=self.schema)
        self.parts.mkdir(parents=True, exist_ok=True)
        self.seq += 1
        name = f"part-{time.time_ns():020d}-{os.getpid()}-{self.seq:06d}.parquet"
        tmp = self.parts / (name + ".tmp")
        pq.write_table(table, str(tmp))
        tmp.replace(self.parts / name)
        self.buffer = []

    def finish(self) -> pa.Table:
        """Merge everything into FILE.parquet (sorted by run, one row per run); delete the parts."""
        self.flush()
        tables = [self._read_checked(p) for p in self._existing()]
        table = pa.concat_tables([t.cast(self.schema) for t in tables]) if tables else self.schema.empty_table()
        table = table.sort_by("run")
        table = _first_per_run(table)
        self.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.out.with_name(self.out.name + ".tmp")
        pq.write_table(table.replace_schema_metadata(self.schema.metadata), str(tmp))
        tmp.replace(self.out)
        shutil.rmtree(self.parts, ignore_errors=True)
        return pq.read_table(str(self.out))


def _first_per_run(table: pa.Table) -> pa.Table:
    """Rows of a run-sorted table, the first of each run."""
    runs = table.column("run").to_pylist()
    keep = [i for i, r in enumerate(runs) if i == 0 or runs[i - 1] != r]
    return table.take(pa.array(keep, pa.int64())) if len(keep) != len(runs) else table


def drop_execution_columns(table: pa.Table, columns: Iterable[str] = EXECUTION_COLUMNS) -> pa.Table:
    """The reproducible part of a table."""
    return table.drop_columns([c for c in columns if c in table.column_names])
