"""The fjrobot package as a maintainer and a user meet it: its size rules, that product code imports
no test oracle, the `fjrobot` command's help (fast, no heavy import), and that the test command
fails, not skips, when the FMUs are missing."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PKG = REPO / "python" / "fjrobot"
SOURCES = sorted(PKG.rglob("*.py"))
ORACLES = {"oracles", "transcriptions", "refdyn", "pinocchio", "skfuzzy", "scipy"}


def test_the_package_has_its_modules():
    names = {str(p.relative_to(PKG)) for p in SOURCES}
    assert {"cli.py", "cosim.py", "libcosim.py", "ecos.py", "ssp.py", "wiring.py", "report/app.py",
            "report/metrics.py", "report/stability.py"} <= names
    assert not (PKG / "transcriptions.py").exists() and not (PKG / "refdyn.py").exists()


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(PKG)) for p in SOURCES])
def test_no_file_over_600_lines_no_function_over_80(path):
    text = path.read_text()
    assert text.count("\n") <= 600, f"{path.name}: {text.count(chr(10))} lines"
    long = [(n.name, n.end_lineno - n.lineno + 1) for n in ast.walk(ast.parse(text))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > 80]
    assert not long, long


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(PKG)) for p in SOURCES])
def test_product_code_imports_no_test_oracle(path):
    for n in ast.walk(ast.parse(path.read_text())):
        mods = []
        if isinstance(n, ast.Import):
            mods = [a.name for a in n.names]
        elif isinstance(n, ast.ImportFrom):
            mods = [n.module or ""] + [a.name for a in n.names]
        hit = [m for m in mods if set(m.split(".")) & ORACLES]
        assert not hit, (path.name, hit)


def _fjrobot(*args: str, env: dict | None = None) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "fjrobot.cli", *args], capture_output=True, text=True, timeout=60,
                          env=env or dict(os.environ, PYTHONPATH=str(REPO / "python")))
    return proc, time.perf_counter() - t0


@pytest.mark.parametrize("sub", [(), ("simulate",), ("report",), ("build",)])
def test_help_answers_at_once_without_heavy_imports(sub):
    probe = ("import sys, runpy; sys.argv = ['fjrobot', *sys.argv[1:], '--help']\n"
             "try:\n    runpy.run_module('fjrobot.cli', run_name='__main__')\nexcept SystemExit:\n    pass\n"
             "print('HEAVY', sorted(m for m in ('numpy', 'fmpy', 'matplotlib') if m in sys.modules))")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", probe, *sub], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ, PYTHONPATH=str(REPO / "python")))
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr
    assert "usage: fjrobot" in proc.stdout
    assert "HEAVY []" in proc.stdout
    assert wall < 2.0, wall


def test_sweep_help_is_the_study_commands():
    """`fjrobot sweep --help` (an option as the first word after the subcommand) answers with the
    study command's options, exit 0; a missing study file is its error, exit 2."""
    proc, _ = _fjrobot("sweep", "--help")
    assert proc.returncode == 0, proc.stderr
    assert "usage: fjrobot sweep" in proc.stdout and "--plant" in proc.stdout
    proc, _ = _fjrobot("sweep", "--serial", "no-such-study.toml")
    assert proc.returncode == 2 and "no-such-study.toml" in proc.stderr, proc.stderr


def test_report_help_shows_fmu_dir_as_optional_with_its_default():
    proc, _ = _fjrobot("report", "--help")
    usage = proc.stdout.split("\n\n")[0]
    assert "[--fmu-dir FMU_DIR]" in usage
    assert "default: $FJR_FMU_DIR" in proc.stdout


def test_console_script_is_declared():
    import tomllib

    doc = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert doc["project"]["scripts"] == {"fjrobot": "fjrobot.cli:main"}


def test_simulate_with_missing_fmus_fails_with_a_message(tmp_path):
    proc, _ = _fjrobot("simulate", "--fmu-dir", str(tmp_path), "--stop-time", "0.01")
    assert proc.returncode == 1 and "FMU(s) missing" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("fmu_dir", ["empty", "nonexistent"])
def test_missing_fmus_fail_the_test_command(tmp_path, fmu_dir):
    """FJR_REQUIRE_FMUS=1 (test.sh) or CI=true: an empty or wrong FJR_FMU_DIR fails the run."""
    d = tmp_path / fmu_dir
    if fmu_dir == "empty":
        d.mkdir()
    for flag in ({"FJR_REQUIRE_FMUS": "1"}, {"CI": "true"}):
        env = {k: v for k, v in os.environ.items() if k not in ("FJR_REQUIRE_FMUS", "CI")}
        env.update(flag, FJR_FMU_DIR=str(d))
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                               str(REPO / "tests" / "python" / "test_report_metrics.py")],
                              cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
        assert proc.returncode != 0, proc.stdout[-1000:]
        assert "FMUs missing in FJR_FMU_DIR=" in proc.stdout + proc.stderr
