"""fmu-manipulation-toolbox's checker (`fmutool -input X.fmu -check`) finds no error in the FMUs.

`-check` validates modelDescription.xml against the FMI 2.0 XSD shipped with the toolbox and runs
its semantic checks (unique names and value references, causality/variability/initial
combinations, start values, ModelStructure). Every error is logged at ERROR level and makes
fmutool exit with a non-zero code; a copy of an FMU with a duplicated variable name shows that the
test can fail. Skipped if the toolbox is not installed or the FMUs are missing.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fjrobot.cosim import fmu_paths

if importlib.util.find_spec("fmu_manipulation_toolbox") is None:
    pytest.skip("fmu-manipulation-toolbox is not installed", allow_module_level=True)

PATHS = fmu_paths()
FMUS = ["trajectory", "plant", "dafc", "mfpic"]


def fmutool(*args: str) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("fmutool")
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmutool"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=120)


def error_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if re.match(r"\s*(ERROR|CRITICAL|FATAL)\b", ln)]


@pytest.mark.parametrize("role", FMUS)
def test_fmutool_check_reports_no_error(role):
    fmu = PATHS[role]
    if not fmu.is_file():
        pytest.skip(f"FMU missing: {fmu}")
    proc = fmutool("-input", str(fmu), "-check")
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-3000:]
    assert error_lines(out) == [], out[-3000:]
    assert "This FMU seems to be compliant with FMI-2.0." in out, out[-3000:]
    assert "No semantic error against the FMI-2 standard." in out, out[-3000:]


def test_fmutool_check_fails_on_a_broken_fmu(tmp_path):
    """Negative control: Trajectory.fmu with q_ref[2] renamed to q_ref[1] (a duplicate name)."""
    src = PATHS["trajectory"]
    if not src.is_file():
        pytest.skip(f"FMU missing: {src}")
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(broken, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode("utf-8")
                assert 'name="q_ref[2]"' in text
                data = text.replace('name="q_ref[2]"', 'name="q_ref[1]"', 1).encode("utf-8")
            zout.writestr(item, data)
    proc = fmutool("-input", str(broken), "-check")
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0, out[-3000:]
    assert any("q_ref[1]" in ln for ln in error_lines(out)), out[-3000:]
