"""`main(argv)`: the study command (python -m fjrobot.study, fjrobot sweep)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from .spec import StudyError, load_study

__all__ = ["main", "parser"]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fjrobot sweep",
        description="Run a parameter grid or Monte Carlo study of the closed loop on Dask "
        "(embedded LocalCluster by default); one Parquet row per run, resumable, with plots.")
    p.add_argument("study", type=Path, help="study file (TOML, see studies/README.md)")
    p.add_argument("--out", type=Path, help="result table (default: out/studies/<name>.parquet)")
    p.add_argument("--workers", type=int, help="local cluster size (default: the CPU count)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this existing Dask cluster")
    p.add_argument("--limit", type=int, metavar="N", help="run only the first N runs")
    p.add_argument("--resume", action="store_true", help="complete an existing table: skip the runs it has")
    p.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    p.add_argument("--fmu-dir", type=Path, help="directory of the FMUs (overrides $FJR_FMU_DIR and the file)")
    p.add_argument("--plant", metavar="NAME",
                   help="the plant FMU's name, NAME.fmu in the FMU folder (overrides the file's `plant`; default "
                        "Plant, the paper's SCARA; a plant built with --robot is named after its robot, e.g. UR5)")
    p.add_argument("--stability", type=Path, help="the stability binary (default: target/release/stability)")
    p.add_argument("--plots", type=Path, metavar="DIR", help="where the plots go (default: beside --out)")
    p.add_argument("--no-plots", action="store_true", help="no plots at the end")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the study command; returns the exit status (0: done, 2: bad input, 1: failed)."""
    args = parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.scheduler is not None and (args.workers is not None or args.serial):
        print("fjrobot sweep: error: --scheduler excludes --workers and --serial", file=sys.stderr)
        return 2
    try:
        from .runner import run_study

        study = load_study(args.study, args.fmu_dir, args.plant)
        out = args.out if args.out is not None else Path("out") / "studies" / f"{study.name}.parquet"
        table = run_study(study, out, workers=args.workers, scheduler=args.scheduler, limit=args.limit,
                          resume=args.resume, serial=args.serial, stability=args.stability,
                          show_progress=not args.quiet)
    except StudyError as e:
        print(f"fjrobot sweep: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nfjrobot sweep: interrupted; the finished runs are kept, complete with --resume", file=sys.stderr)
        return 130
    n_fail = sum(1 for s in table.column("status").to_pylist() if s != "ok")
    print(f"{out}: {table.num_rows} runs ({n_fail} failed)")
    if not args.no_plots:
        from .plots import study_plots

        for path in study_plots(table, study, args.plots if args.plots is not None else out.parent):
            print(f"plot: {path}")
    return 0
