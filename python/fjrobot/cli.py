"""The `fjrobot` command: `fjrobot simulate`, `fjrobot report`, `fjrobot build`, `fjrobot sweep`.

Only argparse and the standard library are imported here: numpy, fmpy and matplotlib are loaded by
the subcommand that runs, so `fjrobot --help` and `fjrobot SUBCOMMAND --help` answer at once.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Sequence

from . import paths
from .report.paper import DEFAULT_SCENARIOS, SCENARIOS, STRICT_STEP

FMU_DIR_HELP = ("folder with Trajectory.fmu, Plant.fmu, Dafc.fmu, Mfpic.fmu (default: $FJR_FMU_DIR, else "
                "target/fmu of the checkout); with --fmi 3 their -fmi3.fmu")


def _fmu_dir(arg: str | None) -> Path:
    return Path(arg) if arg else paths.default_fmu_dir()


def _add_fmi(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                    help="FMI version of the FMUs: 2 (Plant.fmu, ...; default) or 3 (Plant-fmi3.fmu, ...)")


def _add_report(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("report", help="the paper's scenarios through fmpy -> report.md, figures, CSVs, summary.json",
                        description="Run the paper's scenarios (S1 as written, S1 with the stability analysis's design, "
                                    "S2 with the MFPIC) through fmpy and write the report.")
    ap.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
    ap.add_argument("--out", default="out/report", help="output folder (default out/report)")
    ap.add_argument("--stop-time", type=float, default=15.0, help="simulated time in s (default 15)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step h in s (default 0.001)")
    ap.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS),
                    help="comma-separated subset of " + ", ".join(SCENARIOS) + " (default: all)")
    ap.add_argument("--stability-json", default=None,
                    help="use this stability-analysis JSON (schema stability-report/1) instead of running the stability bin")
    ap.add_argument("--no-stability", action="store_true", help="do not run the stability analysis (S1-stable needs it)")
    _add_fmi(ap)
    ap.add_argument("--no-diagnostics", action="store_true",
                    help="skip the diagnostic runs (equilibrium start, delayed exchange, the strictly stable design at "
                         f"h = {STRICT_STEP * 1e3:g} ms with its second stability analysis) behind 'Differences from the paper'")
    ap.add_argument("--jobs", type=int, default=None,
                    help="worker processes rendering the figures and CSVs while the scenarios simulate "
                         "(default: the cores, at most 2; 0: render in the main process)")
    ap.set_defaults(func=_report)


def _report(a: argparse.Namespace) -> int:
    from .report.app import run_report

    a.fmu_dir = str(_fmu_dir(a.fmu_dir))
    return run_report(a)


def _param(text: str) -> tuple[str, object]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name, json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(f"{name}: the value {value!r} is not JSON (a number, true/false or a list)") from None


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("simulate", help="one closed loop Trajectory -> controller -> Plant on fmpy",
                        description="Simulate the closed loop Trajectory -> DAFC or MFPIC -> Plant on fmpy "
                                    "(exact sample-and-hold coupling unless --order delayed).")
    ap.add_argument("--controller", choices=("dafc", "mfpic"), default="dafc", help="the controller FMU (default dafc)")
    ap.add_argument("--fmu-dir", default=None, help=FMU_DIR_HELP)
    ap.add_argument("--plant", default="Plant", metavar="NAME",
                    help="the plant FMU's name, NAME.fmu (NAME-fmi3.fmu with --fmi 3) in the FMU folder (default Plant; a plant built with "
                         "--robot is named after its robot, e.g. UR5)")
    ap.add_argument("--preset", default=None, metavar="NAME",
                    help="a named parameter set of the loop's SSP: paper (the defaults), stable (the stability "
                         "analysis's alpha for the robot built), stable-0.2ms (its strictly stable design at h = 0.2 ms, "
                         "run at that step); --param overrides single values")
    ap.add_argument("--stop-time", type=float, default=15.0, help="simulated time in s (default 15)")
    ap.add_argument("--step", type=float, default=None,
                    help="communication step h in s (default: the preset's, else 0.001)")
    ap.add_argument("--order", choices=("sample-hold", "delayed"), default="sample-hold",
                    help="exchange order: sample-hold (no delay, default) or delayed (one step, as libcosim)")
    ap.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                    help="a controller parameter, JSON value; arrays expand: --param 'alpha=[16.8,16.9,16.6,31.5]'")
    ap.add_argument("--plant-param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                    help="a plant parameter, e.g. --plant-param start_at_equilibrium=true")
    ap.add_argument("--csv", default=None, help="write every recorded variable here")
    ap.add_argument("--plot", default=None, help="write a PNG of the tracking errors e = q_ref - q here")
    _add_fmi(ap)
    ap.set_defaults(func=_simulate)


def _simulate(a: argparse.Namespace) -> int:
    from .simulate import simulate

    return simulate(a.controller, _fmu_dir(a.fmu_dir), stop_time=a.stop_time, step=a.step, order=a.order,
                    controller_params=dict(a.param), plant_params=dict(a.plant_param), csv=a.csv, plot=a.plot,
                    preset=a.preset, fmi_version=a.fmi, plant=a.plant)


def _add_build(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("build", help="build the FMUs and SSPs (cargo run --release -p build-fmu)",
                        description="Build the FMUs and the closed-loop SSPs with the project's build-fmu "
                                    "(needs the checkout and cargo). Options after -- go to build-fmu as they are.")
    ap.add_argument("--out", default=None, help="output folder (default target/fmu of the checkout)")
    ap.add_argument("--robot", default=None, help="robot description TOML for the plant (default the paper's SCARA)")
    ap.add_argument("--name", default=None,
                    help="the plant FMU's name (default Plant for the SCARA, else the robot file's name: UR5.fmu)")
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="build only this FMU (Trajectory, Plant, Dafc, Mfpic; repeat for several: build-fmu's --only)")
    ap.add_argument("--no-ssp", action="store_true", help="do not write the closed-loop SSP packages")
    ap.add_argument("extra", nargs="*", help="further build-fmu options, after --")
    ap.set_defaults(func=_build)


def _build(a: argparse.Namespace) -> int:
    try:
        root = paths.repo_root()
    except paths.NoWorkspaceError as exc:
        print(f"fjrobot build: {exc}", file=sys.stderr)
        return 2
    out = Path(a.out).resolve() if a.out else root / "target" / "fmu"
    cmd = ["cargo", "run", "--release", "--quiet", "-p", "build-fmu", "--", "--out", str(out)]
    if a.robot:
        cmd += ["--robot", str(Path(a.robot).resolve())]
    if a.name:
        cmd += ["--name", a.name]
    for name in a.only:
        cmd += ["--only", name]
    if a.no_ssp:
        cmd.append("--no-ssp")
    cmd += a.extra
    print("fjrobot build: " + " ".join(cmd), file=sys.stderr)
    try:
        return subprocess.run(cmd, cwd=root).returncode
    except FileNotFoundError:
        print("fjrobot build: cargo not found (install Rust: https://rustup.rs)", file=sys.stderr)
        return 2


def _add_sweep(sub: argparse._SubParsersAction) -> None:
    ap = sub.add_parser("sweep", help="a parameter study (grid or Monte Carlo) on Dask -> Parquet and plots",
                        description="Run the study of a STUDY.toml on Dask; every option is `fjrobot sweep --help`'s.",
                        add_help=False)
    ap.add_argument("args", nargs=argparse.REMAINDER, help="STUDY.toml and the study's options")
    ap.set_defaults(func=_sweep)


def _sweep(a: argparse.Namespace) -> int:
    from .study.cli import main as study_main

    return study_main(a.args)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="fjrobot", description="Flexible-joint robot FMUs: simulate the closed loop, "
                                 "write the paper report, build the FMUs.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="{simulate,report,build,sweep}")
    _add_simulate(sub)
    _add_report(sub)
    _add_build(sub)
    _add_sweep(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["sweep"]:
        # Everything after `sweep` is the study command's, options first included (`sweep
        # --help`): argparse's REMAINDER does not take an option as its first word.
        from .study.cli import main as study_main

        return study_main(argv[1:])
    a = parser().parse_args(argv)
    return int(a.func(a))


if __name__ == "__main__":
    raise SystemExit(main())
