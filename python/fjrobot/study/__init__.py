"""Studies beyond one run: parameter grids and Monte Carlo robustness of the closed loop, on Dask.

    python -m fjrobot.study studies/alpha23.toml --workers 2 --out out/studies/alpha23.parquet
    python -m fjrobot.study studies/ur5-alpha6.toml   # another robot's plant: plant = "UR5"

The plant is the FMU the study names (`plant`, default `Plant`, the paper's SCARA), with the
trajectory and controllers built for the same robot; the linear analysis runs on that plant's own
robot file. Modules: spec (the study file), points (its runs), adapter (the fmpy master, FMUs unpacked once
and reset between runs), metrics (one row's numbers), linear (the stability binary), task (what
a worker runs), store (the incremental, resumable Parquet table), runner (serial, LocalCluster or
a cluster by address), progress, plots, cli (`main`).
"""

from .cli import main
from .runner import prepare, run_study
from .spec import Study, StudyError, load_study, parse_study
from .store import EXECUTION_COLUMNS, read_table

__all__ = ["main", "prepare", "run_study", "Study", "StudyError", "load_study", "parse_study",
           "EXECUTION_COLUMNS", "read_table"]
