"""`fjrobot report` on the real FMUs, short stop time: every promised file is there.

Runs the command as the project runs it (a subprocess, from the repository root) for 0.5 s of
simulated time and checks report.md (each section), the PNG figures (valid, non-empty), the CSVs
(time and every recorded variable, one row per communication point) and summary.json (keys),
for S1, S1-stable and S2, and the diagnostic runs, among them S1-stable at h = 0.2 ms with the
design of the stability analysis rerun at that step (its JSON kept as stability-h0.2ms.json, the
design used only if strictly stable); then the failure paths: a stability analysis that fails or proposes no
design skips S1-stable with a clear message and a non-zero exit status.

S1-stable needs a design alpha. The stability bin (`cargo run -p stability`) is run once; if its
design exists, the full-report test uses that JSON; otherwise (no cargo, or no design) it uses
fixtures/stability-report-h1ms.json, a JSON the bin wrote (schema stability-report/1, the only one
the report reads), and test_report_with_the_real_analysis checks the skip path on the real one.

End to end, every per-joint number of summary.json is recomputed here from the CSV the same run
wrote, and the numbers of a 2 s report are compared with those of the code before the package split
(fixtures/summary-2s-before.json).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fjrobot.cosim import fmu_paths
from fjrobot.report.fmt import num as _f
from fjrobot.report.paper import STRICT_JSON, STRICT_NAME, STRICT_STEP

REPO = Path(__file__).resolve().parents[2]
FIXTURES = Path(__file__).resolve().parent / "fixtures"
PATHS = fmu_paths()
MISSING = [PATHS[k].name for k in ("trajectory", "dafc", "mfpic", "plant") if not PATHS[k].is_file()]
pytestmark = pytest.mark.skipif(bool(MISSING), reason=f"FMUs missing in {PATHS['plant'].parent}: {MISSING}")

STOP, STEP = 0.5, 1e-3
N_J = 4
SECTIONS = ["# Paper report", "## Runs", "## Per-scenario results", "### S1 —", "### S1-stable —", "### S2 —",
            "## Stability analysis (docs/MODEL.md §6)", "## DAFC (as written, stable design) vs MFPIC", "## Diagnostic runs",
            "## Differences from the paper",
            "## Environment"]
PNG = {
    "S1": ["fig3-4_trajectories", "fig5_errors", "fig6_voltages", "fig7_currents", "fig8_yhat"],
    "S1-stable": ["fig3-4_trajectories", "fig5_errors", "fig6_voltages", "fig7_currents", "fig8_yhat"],
    "S2": ["fig3-4_trajectories", "fig10_errors", "fig11_voltages", "fig11_torque", "fig7_currents"],
}
JOINT_KEYS = {"joint", "max_abs_e", "max_e_signed", "t_max_e", "rms_e", "max_i_signed", "max_abs_i", "rms_i",
              "peak_abs_v", "peak_v_signed", "rms_v", "t_sat", "frac_sat", "first_sat", "v_max"}


def run_report(out: Path, *extra: str, scenarios: str = "S1,S1-stable,S2", timeout: float = 1800) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "python"), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "fjrobot.cli", "report", "--fmu-dir", str(PATHS["plant"].parent), "--out", str(out),
           "--stop-time", str(STOP), "--step", str(STEP), "--scenarios", scenarios, *extra]
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def real_analysis(tmp_path_factory):
    """The stability bin's own JSON (None if cargo is unavailable or the bin fails)."""
    if shutil.which("cargo") is None:
        return None
    path = tmp_path_factory.mktemp("stability") / "stability.json"
    proc = subprocess.run(["cargo", "run", "--release", "-q", "-p", "stability", "--", "--json", str(path)],
                          cwd=REPO, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0 or not path.is_file():
        return None
    return path


@pytest.fixture(scope="module")
def design_json(real_analysis, tmp_path_factory):
    """A stability JSON with a design alpha: the real one if it has a design, else a fixture."""
    if real_analysis is not None:
        doc = json.loads(real_analysis.read_text())
        if isinstance(doc.get("design"), dict) and doc["design"].get("alpha"):
            return real_analysis, "real"
    return FIXTURES / "stability-report-h1ms.json", "fixture"


@pytest.fixture(scope="module")
def full_report(design_json, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    proc = run_report(out, "--stability-json", str(design_json[0]))
    return out, proc


def read_csv_header(path: Path) -> tuple[list[str], int]:
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], len(rows) - 1


def test_full_report_exit_status_and_progress(full_report):
    out, proc = full_report
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    # a progress line per scenario with simulated time / stop time and the wall time
    for sc in ("S1", "S1-stable", "S2"):
        assert f"[{sc}] t =   {STOP:.3f} / {STOP:g} s (100.0 %), wall" in proc.stderr


def test_full_report_markdown_sections(full_report):
    out, _ = full_report
    md = (out / "report.md").read_text()
    for s in SECTIONS:
        assert s in md, s
    # a per-joint table per scenario, beside the paper's numbers
    assert md.count("| joint | max abs(e) | signed max e | paper max e |") == 3
    assert "0.049 rad" in md and "-0.069 rad" in md and "0.25 rad" in md  # the paper's values quoted
    # ... with a word that this run is shorter than the paper's 15 s: in the header and per scenario
    assert md.count(f"This run stops at {STOP:g} s, before the paper's 15 s") == 1 + 3
    # wall times reported
    assert "wall time" in md
    for sc in ("S1", "S1-stable", "S2"):
        for f in PNG[sc]:
            assert f"]({sc}_{f}.png)" in md


def test_full_report_figures(full_report):
    out, _ = full_report
    for sc, names in PNG.items():
        for f in names:
            p = out / f"{sc}_{f}.png"
            assert p.is_file(), p
            data = p.read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, (p, len(data))
    assert (out / "compare_errors.png").stat().st_size > 10_000


def test_full_report_csvs(full_report):
    out, _ = full_report
    n_rows = int(round(STOP / STEP)) + 1
    for sc, ctrl_only in (("S1", "yhat"), ("S1-stable", "yhat"), ("S2", "tau_d")):
        header, rows = read_csv_header(out / f"{sc}.csv")
        assert rows == n_rows
        assert header[0] == "time"
        for i in range(1, N_J + 1):
            for name in (f"trajectory.q_ref[{i}]", f"trajectory.dq_ref[{i}]", f"plant.q[{i}]", f"plant.dq[{i}]",
                         f"plant.i_a[{i}]", f"plant.tau_s[{i}]", f"plant.v[{i}]", f"controller.v[{i}]",
                         f"controller.q[{i}]"):
                assert name in header, (sc, name)
        if ctrl_only == "yhat":
            assert all(f"controller.yhat[{i},{l}]" in header for i in range(1, N_J + 1) for l in range(1, 10))
        else:
            assert all(f"controller.tau_d[{i}]" in header for i in range(1, N_J + 1))
            assert all(f"controller.tau_s[{i}]" in header for i in range(1, N_J + 1))


def test_full_report_summary_json(full_report, design_json):
    out, _ = full_report
    s = json.loads((out / "summary.json").read_text())
    for key in ("generated", "fmu_dir", "stop_time", "step", "order", "units", "paper", "stability", "scenarios",
                "differences", "failed", "exit_code", "wall_time", "holding_point", "diagnostics"):
        assert key in s, key
    assert s["exit_code"] == 0 and s["failed"] == []
    assert s["units"] == ["rad", "rad", "m", "rad"]
    st = s["stability"]
    assert st["ok"] and st["design_alpha"] and len(st["design_alpha"]) == N_J
    for sc in ("S1", "S1-stable", "S2"):
        d = s["scenarios"][sc]
        assert d["status"] == "ok" and d["wall_time"] > 0
        assert d["csv"] == f"{sc}.csv" and len(d["figures"]) >= 5
        assert len(d["joints"]) == N_J
        for j in d["joints"]:
            assert JOINT_KEYS <= set(j), JOINT_KEYS - set(j)
            assert j["max_abs_e"] == pytest.approx(abs(j["max_e_signed"]))
            assert 0.0 <= j["t_sat"] <= STOP
    assert s["scenarios"]["S1-stable"]["params"] == {"alpha": st["design_alpha"]}
    assert s["scenarios"]["S1"]["params"] == {}
    diag = {d["name"]: d for d in s["diagnostics"]}
    for name in ("S1 from equilibrium", "S1-stable from equilibrium", "S2 from equilibrium", "S1-stable, delayed exchange"):
        assert diag[name]["status"] == "ok" and len(diag[name]["joints"]) == N_J, name
        assert diag[name]["step"] == STEP, name
    assert STRICT_NAME in diag  # checked in test_full_report_strict_design_diagnostic
    assert s["holding_point"]["i_a"][2] < 0  # motor 3 holds links 3-4 against gravity (docs/MODEL.md §1 sign)
    topics = [d["topic"] for d in s["differences"]]
    assert any(t.startswith("S1 as written") for t in topics)
    assert any(t.startswith("S2") for t in topics)
    assert any("ŷ" in t for t in topics)


def test_full_report_strict_design_diagnostic(full_report, real_analysis):
    """S1-stable at h = 0.2 ms: the second analysis's JSON is kept, its design is used iff strictly
    stable, the run covers the whole stop time at that step, and its row and sentence are in report.md."""
    out, _ = full_report
    s = json.loads((out / "summary.json").read_text())
    md = (out / "report.md").read_text()
    d = {x["name"]: x for x in s["diagnostics"]}[STRICT_NAME]
    assert d["base"] == "S1-stable" and d["step"] == STRICT_STEP
    row = next(line for line in md.splitlines() if line.startswith(f"| {STRICT_NAME} |"))
    stable_text = next(x["text"] for x in s["differences"] if x["topic"] == "S1 with a stable design")
    if real_analysis is None:  # no cargo: the report must say why the diagnostic did not run
        assert d["status"] == "skipped" and d["reason"] and d["joints"] == []
        assert f"skipped: {d['reason']}" in row.replace("\\|", "|")
        assert d["reason"] in stable_text
        return
    path = out / STRICT_JSON
    assert path.is_file(), path
    doc = json.loads(path.read_text())
    assert doc["schema"] == "stability-report/1" and doc["step"] == pytest.approx(STRICT_STEP, rel=1e-12)
    design = doc["design"]
    sx = d["extra"]["stability"]
    assert sx["json"] == STRICT_JSON and sx["command"][-2:] == ["--step", repr(STRICT_STEP)]
    assert sx["strictly_stable"] is design["strictly_stable"]
    if not design["strictly_stable"]:
        assert d["status"] == "skipped" and "no strictly stable design" in d["reason"] and d["joints"] == []
        assert d["reason"] in stable_text
        return
    assert d["status"] == "ok", d["reason"]
    assert d["params"] == {"alpha": design["alpha"]} and sx["alpha"] == design["alpha"]
    rho = design["closed_loop"]["spectral_radius"]
    assert sx["spectral_radius"] == rho and rho < 1
    assert d["extra"]["n_steps"] == int(round(STOP / STRICT_STEP))
    assert d["extra"]["simulated"] == [0.0, pytest.approx(STOP)]
    assert d["wall_time"] > 0 and len(d["joints"]) == N_J
    for j in d["joints"]:
        assert JOINT_KEYS <= set(j), JOINT_KEYS - set(j)
        assert j["max_abs_e"] == pytest.approx(abs(j["max_e_signed"]))
        assert 0.0 <= j["t_sat"] <= STOP
    units = s["units"]
    cells = [c.strip() for c in row.strip("|").split(" | ")]
    assert cells[2] == ", ".join(f"{_f(j['max_abs_e'])} {units[j['joint'] - 1]}" for j in d["joints"])
    assert cells[3] == ", ".join(_f(j["max_abs_e"]) for j in s["scenarios"]["S1-stable"]["joints"])
    assert cells[4] == ", ".join(_f(j["max_i_signed"]) for j in d["joints"])
    assert cells[5] == ", ".join(_f(j["t_sat"]) for j in d["joints"])
    assert cells[6] == _f(d["wall_time"], 4)
    assert f"spectral radius {_f(rho, 10)}" in cells[1]
    # the generated sentence, with the numbers of both runs
    assert f"At h = {STRICT_STEP * 1e3:g} ms the analysis rerun" in stable_text
    assert f"spectral radius {_f(rho, 10)} < 1" in stable_text
    base = s["scenarios"]["S1-stable"]["joints"]
    ratios = ", ".join(f"×{a['max_abs_e'] / b['max_abs_e']:.3g}" for a, b in zip(d["joints"], base))
    assert f"({ratios} those of S1-stable at {STEP * 1e3:g} ms)" in stable_text


def test_report_stability_failure_skips_s1_stable(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text("{ not json")
    out = tmp_path / "out"
    proc = run_report(out, "--stability-json", str(bad))
    assert proc.returncode != 0
    s = json.loads((out / "summary.json").read_text())
    assert s["scenarios"]["S1-stable"]["status"] == "skipped"
    assert s["scenarios"]["S1"]["status"] == "ok" and s["scenarios"]["S2"]["status"] == "ok"
    assert s["failed"] == ["S1-stable"] and s["exit_code"] == proc.returncode
    md = (out / "report.md").read_text()
    assert "The stability analysis failed" in md
    assert "S1-stable" in md and "Not run (skipped)" in md
    assert (out / "S1.csv").is_file() and (out / "S2.csv").is_file() and not (out / "S1-stable.csv").exists()
    strict = {d["name"]: d for d in s["diagnostics"]}[STRICT_NAME]
    assert strict["status"] == "skipped" and "S1-stable did not run" in strict["reason"]
    assert not (out / STRICT_JSON).exists()  # no second analysis without a 1 ms run to compare with


def test_report_with_the_real_analysis(real_analysis, tmp_path):
    """The report runs the stability bin itself; S1-stable runs iff the analysis has a design."""
    if real_analysis is None:
        pytest.skip("the stability bin is not available")
    out = tmp_path / "out"
    proc = run_report(out, scenarios="S1-stable")
    s = json.loads((out / "summary.json").read_text())
    st = s["stability"]
    assert st["ran"], st["message"]
    assert st["paper_spectral_radius"] is not None and st["paper_modes"]
    assert (out / "stability.json").is_file()
    if st["ok"]:
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert s["scenarios"]["S1-stable"]["status"] == "ok"
    else:
        assert proc.returncode != 0
        assert s["scenarios"]["S1-stable"]["status"] == "skipped"
        assert "No stable design" in (out / "report.md").read_text()


# ---------------------------------------------------------------------------------------------
# end to end: summary.json against the CSV of the same run, and against the numbers before the split
# ---------------------------------------------------------------------------------------------


def read_csv_columns(path: Path) -> dict[str, "np.ndarray"]:
    import numpy as np

    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, j] for j, name in enumerate(rows[0])}


def metrics_from_csv(cols: dict, j: int, v_max: float) -> dict[str, float]:
    """The report's per-joint numbers, recomputed here from the CSV columns (this test's own code)."""
    import numpy as np

    t = cols["time"]
    e = cols[f"trajectory.q_ref[{j}]"] - cols[f"plant.q[{j}]"]
    v = cols[f"plant.v[{j}]"]
    i = cols[f"plant.i_a[{j}]"]
    held = np.abs(v[:-1]) >= v_max - 1e-9
    k = int(np.argmax(np.abs(e)))
    ki = int(np.argmax(np.abs(i)))
    return {
        "max_abs_e": abs(e[k]), "max_e_signed": e[k], "t_max_e": t[k], "rms_e": float(np.sqrt(np.sum(e * e) / e.size)),
        "peak_abs_v": float(np.max(np.abs(v))), "rms_v": float(np.sqrt(np.sum(v * v) / v.size)),
        "max_i_signed": i[ki], "max_abs_i": abs(i[ki]), "t_max_i": t[ki], "rms_i": float(np.sqrt(np.sum(i * i) / i.size)),
        "t_sat": float(held.sum()) * (t[1] - t[0]),
        "first_sat": float(t[:-1][held][0]) if held.any() else None,
    }


@pytest.mark.parametrize("sc", ["S1", "S1-stable", "S2"])
def test_summary_numbers_match_the_csv_of_the_same_run(full_report, sc):
    out, _ = full_report
    s = json.loads((out / "summary.json").read_text())
    cols = read_csv_columns(out / f"{sc}.csv")
    for jm in s["scenarios"][sc]["joints"]:
        want = metrics_from_csv(cols, jm["joint"], jm["v_max"])
        for key, value in want.items():
            if value is None:
                assert jm[key] is None, (sc, jm["joint"], key)
            else:
                assert jm[key] == pytest.approx(value, rel=1e-12, abs=1e-15), (sc, jm["joint"], key)


@pytest.fixture(scope="module")
def report_2s(tmp_path_factory):
    """A 2 s report with the stability JSON the fixture numbers were made with."""
    out = tmp_path_factory.mktemp("report-2s")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "python"), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "fjrobot.cli", "report", "--fmu-dir", str(PATHS["plant"].parent), "--out", str(out),
           "--stop-time", "2", "--stability-json", str(FIXTURES / "stability-report-h1ms.json")]
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=1800)
    return json.loads((out / "summary.json").read_text()), proc


# psi_5 is now recovered from the DAFC's own adaptation increments over the steps where it moved
# (fjrobot.report.evidence.firing_strengths) instead of the test oracle's membership functions
# at every row: the same quantity, sampled one row differently, within 1e-3.
PSI_KEYS = {"psi5_min", "psi5_mean", "psi5_frac_above_0_9"}


OLD_INTEGRATOR_ERROR = 1e-5


def assert_same_numbers(before, after, path=""):
    if isinstance(before, dict):
        for k, v in before.items():
            assert k in after, f"{path}/{k} missing"
            if k in PSI_KEYS:
                assert after[k] == pytest.approx(v, abs=1e-3), f"{path}/{k}"
            elif k != "wall_time":
                assert_same_numbers(v, after[k], f"{path}/{k}")
    elif isinstance(before, list):
        assert len(before) == len(after), path
        for i, (a, b) in enumerate(zip(before, after)):
            assert_same_numbers(a, b, f"{path}[{i}]")
    elif isinstance(before, float):
        # The fixture predates the modal exponential integrator (flexible-robot/INTEGRATOR.md), whose
        # error is 19x smaller than the old one's (5.8e-7 relative to RK4 at 1 us on the plant-only
        # scenario). The largest change it made here is 1.2e-6 relative (S1's peak current of
        # joint 2, a run in voltage saturation, where the sensitivity is larger): every number must
        # agree to 1e-5, not to the last bit.
        assert after == pytest.approx(before, rel=OLD_INTEGRATOR_ERROR, abs=1e-15), path
    else:
        assert after == before, path


def test_report_numbers_unchanged_by_the_package_split(report_2s):
    """summary.json of a 2 s run against fixtures/summary-2s-before.json, made with the code
    before the split (commit 7f994c1, `python -m fjrobot.report --stop-time 2`): every metric of
    every scenario and diagnostic run, the holding point and the evidence. The diagnostic at
    h = 0.2 ms reruns the stability analysis live; its numbers are compared only if its design is
    the fixture's."""
    after, proc = report_2s
    assert proc.returncode == 0, proc.stderr[-3000:]
    before = json.loads((FIXTURES / "summary-2s-before.json").read_text())
    assert_same_numbers(before["holding_point"], after["holding_point"], "holding_point")
    assert_same_numbers(before["stability"], {k: after["stability"][k] for k in before["stability"]}, "stability")
    for name, sc in before["scenarios"].items():
        assert_same_numbers(sc, {k: after["scenarios"][name][k] for k in sc}, name)
    diags = {d["name"]: d for d in after["diagnostics"]}
    for d in before["diagnostics"]:
        got = diags[d["name"]]
        if d["name"] == STRICT_NAME and got["params"] != d["params"]:
            continue  # the live analysis at 0.2 ms designs another alpha: a change of the analysis
        assert_same_numbers(d, {k: got[k] for k in d}, d["name"])


def test_report_refuses_a_plant_that_is_not_the_papers_robot_at_once(tmp_path):
    """A plant built for another robot (examples/two_link.toml): the paper report does not apply;
    it exits 2 at once with a message naming the robot, before any analysis or run."""
    import time

    if shutil.which("cargo") is None:
        pytest.skip("cargo is not on PATH")
    fmu = tmp_path / "fmu"
    build = subprocess.run(["cargo", "run", "--release", "-q", "-p", "build-fmu", "--", "--robot",
                            str(REPO / "examples" / "two_link.toml"), "--name", "Plant", "--out", str(fmu),
                            "--only", "Plant"],
                           cwd=REPO, capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stderr[-2000:]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "fjrobot.cli", "report", "--fmu-dir", str(fmu), "--out",
                           str(tmp_path / "report")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "built for the robot 'TwoLink' (2 joints), not the paper's SCARA" in proc.stderr
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "report" / "report.md").exists()
