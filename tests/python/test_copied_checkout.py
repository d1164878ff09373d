"""Packaging from a copied checkout packages that checkout's code.

build-fmu finds the workspace at run time (`cargo locate-project` from the current folder), not
where it was compiled. The test copies this checkout's tracked files, changes the copy's FMU layer
(the model description's author, which also changes the library), and runs *this* checkout's
build-fmu binary inside the copy (the situation of a copied checkout whose target/ holds an older
build-fmu). The Trajectory FMU it writes must carry the copy's model description and a library
byte-identical to the one built in the copy, and different from this checkout's.

The copy's target starts from a copy of this checkout's release dependencies (the registry crates
are then fresh; the workspace crates, at another path, are rebuilt).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
if not TARGET.is_absolute():
    TARGET = REPO / TARGET
MARK = "fjr-fmi project (copied checkout)"


def test_a_copied_checkout_packages_its_own_code(tmp_path):
    build_fmu = TARGET / "release" / "build-fmu"
    assert build_fmu.is_file(), f"{build_fmu} missing: cargo build --release -p build-fmu"
    copy = tmp_path / "checkout"
    files = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
    for name in filter(None, files.decode().split("\0")):
        source = REPO / name
        if source.is_file():
            (copy / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, copy / name)
    layer = copy / "fmi-export" / "src" / "lib.rs"
    text = layer.read_text()
    author = """author: env!("CARGO_PKG_AUTHORS").replace(':', ", "),"""
    assert author in text
    layer.write_text(text.replace(author, f'author: "{MARK}".into(),'))
    target = copy / "target" / "release"
    target.mkdir(parents=True)
    for part in ("deps", "build", ".fingerprint"):
        if (TARGET / "release" / part).is_dir():
            shutil.copytree(TARGET / "release" / part, target / part, symlinks=True)
    env = {k: v for k, v in os.environ.items() if k not in ("CARGO_TARGET_DIR", "CARGO_MANIFEST_DIR")}
    out = tmp_path / "fmu"
    p = subprocess.run(
        [str(build_fmu), "--only", "Trajectory", "--platforms", "native", "--no-ssp", "--out", str(out)],
        cwd=copy, env=env, capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    with zipfile.ZipFile(out / "Trajectory.fmu") as z:
        description = z.read("modelDescription.xml").decode()
        library = z.read("binaries/linux64/Trajectory.so")
    assert f'author="{MARK}"' in description, "the model description is not the copy's"
    assert library == (target / "libfmu_trajectory.so").read_bytes(), "the library is not the copy's build"
    assert library != (TARGET / "release" / "libfmu_trajectory.so").read_bytes()
