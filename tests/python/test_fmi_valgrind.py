"""Leaks over the life cycle of each FMU, under valgrind's memcheck: any definitely or
indirectly lost byte (or any invalid read or write) fails. The driver is a small C program
(tests/c/lifecycle.c: no Python interpreter in the way) that runs instantiate ... free cycles with
FMU states left for fmi2FreeInstance to free, ending from StepComplete/Terminated and from Error.

valgrind and a C compiler are needed; where they are missing the test is skipped, except under the
test command (./test.sh) and in CI (`CI` or `FJR_REQUIRE_VALGRIND` set), where it fails.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import fmu_harness as fh  # noqa: E402

NAMES = ["Trajectory", "Plant", "Dafc", "Mfpic"]
DRIVER = HERE.parent / "c" / "lifecycle.c"
CYCLES = 6


def _need(tool):
    path = shutil.which(tool)
    if path:
        return path
    message = f"`{tool}` is not installed (Debian: apt-get install {'valgrind' if tool == 'valgrind' else 'gcc'})"
    if os.environ.get("CI") or os.environ.get("FJR_REQUIRE_VALGRIND"):
        pytest.fail(message + ": the leak check cannot run")
    pytest.skip(message)


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    cc = _need("cc")
    out = tmp_path_factory.mktemp("lifecycle") / "lifecycle"
    subprocess.run([cc, "-O1", "-g", "-o", str(out), str(DRIVER), "-ldl"], check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def extracted(tmp_path_factory):
    fmu_dir = fh.fmu_dir_from_env()
    tmp = tmp_path_factory.mktemp("valgrind-fmus")
    found = {p.stem: p for p in fmu_dir.glob("*.fmu")} if fmu_dir.is_dir() else {}
    missing = [n for n in NAMES if n not in found]
    if missing:
        pytest.fail(f"FMUs {missing} missing in {fmu_dir}")
    return {n: fh.extract(found[n], tmp / n) for n in NAMES}


def lost_bytes(summary: str, kind: str) -> int:
    m = re.search(rf"{kind} lost: ([\d,]+) bytes", summary)
    return int(m.group(1).replace(",", "")) if m else 0


@pytest.mark.parametrize("name", NAMES)
def test_life_cycles_lose_no_byte_under_memcheck(driver, extracted, name):
    valgrind = _need("valgrind")
    d = extracted[name]
    info = fh.read_model_info(d)
    resources = (d / "resources").resolve()
    uri = resources.as_uri() if resources.is_dir() else ""
    cmd = [valgrind, "--tool=memcheck", "--leak-check=full", "--show-leak-kinds=definite,indirect",
           "--errors-for-leak-kinds=definite,indirect", "--error-exitcode=97",
           str(driver), str(fh.binary_path(d, info)), info.guid, uri, str(CYCLES)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    report = p.stderr
    definite, indirect = lost_bytes(report, "definitely"), lost_bytes(report, "indirectly")
    assert "ERROR SUMMARY" in report, f"valgrind did not run:\n{report[-2000:]}"
    assert p.returncode == 0 and definite == 0 and indirect == 0, (
        f"exit {p.returncode}; definitely lost {definite} B, indirectly lost {indirect} B over {CYCLES} cycles\n"
        + report[-4000:]
    )
