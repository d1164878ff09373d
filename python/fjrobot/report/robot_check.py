"""Which robot the FMUs under test were built for, and whether it is the paper's: the report is
the paper's report (its scenarios, its numbers, its diagnostics), so it runs only on the paper's
SCARA and refuses any other plant at once, naming it. The stability analysis is run on the robot
file inside the Plant FMU (resources/robot.toml), so it always analyses the plant under test."""

from __future__ import annotations

import tomllib
import zipfile
from pathlib import Path
from typing import Any

from ..paths import NoWorkspaceError, repo_root
from ..robot import ROBOT_RESOURCE
PAPER_ROBOT = Path("flexible-robot") / "robots" / "scara.toml"
PAPER_STOP_TIME = 15.0


def _without_name(doc: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in doc.items() if k != "name"}


def plant_robot(plant_fmu: Path, out_dir: Path) -> tuple[Path, dict[str, Any]]:
    """The robot file of the plant FMU, copied to out_dir/robot.toml, and its parsed content."""
    with zipfile.ZipFile(plant_fmu) as z:
        text = z.read(ROBOT_RESOURCE)
    path = out_dir / "robot.toml"
    path.write_bytes(text)
    return path, tomllib.loads(text.decode("utf-8"))


def refusal(plant_fmu: Path, out_dir: Path) -> tuple[str | None, Path | None]:
    """(why the report cannot run on this plant, or None; the plant's robot file, if readable)."""
    if not plant_fmu.is_file():
        return None, None  # the scenarios report the missing FMU themselves
    try:
        path, robot = plant_robot(plant_fmu, out_dir)
    except (zipfile.BadZipFile, KeyError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        return f"{plant_fmu} has no readable {ROBOT_RESOURCE} ({exc}); cannot tell which robot it simulates", None
    try:
        paper = tomllib.loads((repo_root() / PAPER_ROBOT).read_text())
    except (NoWorkspaceError, OSError) as exc:
        return f"the paper's robot file {PAPER_ROBOT} is not available ({exc}); the report needs the checkout", path
    if _without_name(robot) == _without_name(paper):
        return None, path
    n = len(robot.get("joints", []))
    return (f"the plant in {plant_fmu} is built for the robot {robot.get('name', '?')!r} ({n} joints), not the "
            "paper's SCARA: `fjrobot report` reproduces the paper's scenarios and compares them with the paper's "
            "numbers, which do not apply to it. For this robot use `fjrobot simulate --preset stable` (its "
            "stability design was computed when the FMUs were built) or `cargo run --release -p stability -- "
            f"--robot {path.name} --alpha ...`."), path


def short_run_note(stop_time: float) -> str | None:
    """The note for a run shorter than the paper's 15 s (its numbers are then not compared)."""
    if stop_time >= PAPER_STOP_TIME - 1e-9:
        return None
    return (f"This run stops at {stop_time:g} s, before the paper's {PAPER_STOP_TIME:g} s: the paper's maxima are "
            f"over the whole {PAPER_STOP_TIME:g} s, so the paper columns and ratios compare a shorter run with them "
            "and say nothing about agreement.")
