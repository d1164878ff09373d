"""Where the project's files are: the Cargo workspace (for `cargo run -p stability` and
`cargo run -p build-fmu`) and the FMU folder."""

from __future__ import annotations

import os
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
