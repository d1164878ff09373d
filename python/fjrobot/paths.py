"""Where the project's files are: the Cargo workspace (for `cargo run -p stability` and
`cargo run -p build-fmu`), the FMU folder and the FMU files in it."""

from __future__ import annotations

import os
import re
from pathlib import Path


class NoWorkspaceError(RuntimeError):
    """No Cargo workspace of this project around (the package installed outside a checkout)."""


def _is_workspace(d: Path) -> bool:
    return (d / "Cargo.toml").is_file() and (d / "build-fmu").is_dir() and (d / "stability").is_dir()


def repo_root() -> Path:
    """The project's Cargo workspace: the current directory or one of its parents, else the
    checkout this package was loaded from. NoWorkspaceError if neither is one."""
    here = Path.cwd().resolve()
    for d in (here, *here.parents):
        if _is_workspace(d):
            return d
    src = Path(__file__).resolve().parents[2]
    if _is_workspace(src):
        return src
    raise NoWorkspaceError(
        f"no checkout of the project (a folder with Cargo.toml, build-fmu/ and stability/) in {here} or its "
        "parents; run from the repository"
    )


def default_fmu_dir() -> Path:
    """$FJR_FMU_DIR, else target/fmu of the workspace (repo_root), else ./target/fmu."""
    env = os.environ.get("FJR_FMU_DIR")
    if env:
        return Path(env)
    try:
        return repo_root() / "target" / "fmu"
    except NoWorkspaceError:
        return Path("target") / "fmu"


FMU_NAMES = {"trajectory": "Trajectory", "plant": "Plant", "dafc": "Dafc", "mfpic": "Mfpic"}
FMU_FILES = {k: f"{v}.fmu" for k, v in FMU_NAMES.items()}
DEFAULT_PLANT = FMU_NAMES["plant"]
MAX_PLANT_NAME = 64  # flexible-robot/src/naming.rs MAX_IDENTIFIER_LEN
_PLANT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


def plant_name_problem(name: object) -> str | None:
    """Why `name` cannot be a plant FMU's name (its model identifier, the stem of its file), or
    None: the form build-fmu gives it (flexible-robot/src/naming.rs `check_identifier`: an ASCII
    letter, then ASCII letters, digits and `_`, at most 64 characters; the C keywords and Windows
    device names it also refuses are left to it, as no such file can exist)."""
    if not isinstance(name, str):
        return f"must be a string (the plant FMU's name, e.g. \"UR5\" for UR5.fmu), got {name!r}"
    if len(name) > MAX_PLANT_NAME:
        return f"{name!r} is longer than {MAX_PLANT_NAME} characters"
    if not _PLANT_NAME.fullmatch(name):
        return (f"{name!r} is no model identifier: an ASCII letter, then ASCII letters, digits and '_' "
                "(the name build-fmu gives the plant, e.g. \"UR5\" for UR5.fmu; not a file name or path)")
    return None


def fmu_file(name: str, fmi_version: int = 2) -> str:
    """The file build-fmu writes for model `name` ("Plant"): Plant.fmu (FMI 2.0), Plant-fmi3.fmu (3.0)."""
    from .wiring import check_fmi_version

    check_fmi_version(fmi_version)
    return f"{name}.fmu" if fmi_version == 2 else f"{name}-fmi3.fmu"


def fmu_paths(fmu_dir: str | Path | None = None, fmi_version: int = 2, *, plant: str = "Plant") -> dict[str, Path]:
    """{"trajectory", "plant", "dafc", "mfpic"} -> path in fmu_dir of the FMI 2.0 or 3.0 FMU
    (existence not checked). plant: the plant FMU's name (model identifier), `Plant` for the
    paper's SCARA; a plant built with `build-fmu --robot FILE` is named after its robot (`UR5.fmu`,
    `UR5-fmi3.fmu`, docs/MODEL.md §7.1)."""
    d = Path(fmu_dir) if fmu_dir is not None else default_fmu_dir()
    names = {**FMU_NAMES, "plant": plant}
    return {k: d / fmu_file(v, fmi_version) for k, v in names.items()}
