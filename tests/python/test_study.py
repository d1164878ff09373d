"""fjrobot.study: grids and Monte Carlo studies on Dask (reproducible, resumable, failures as rows).

Short stop times (0.5 s) keep this quick; the shipped 15 s studies are in studies/. The named-plant
tests build the UR5's FMUs once (cargo, native platform) into a temporary folder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed", reason="dask[distributed] not installed (the study extra of pyproject.toml)")
pa = pytest.importorskip("pyarrow", reason="pyarrow not installed (the study extra of pyproject.toml)")
import pyarrow.parquet as pq  # noqa: E402

from fjrobot import cosim  # noqa: E402
from fjrobot.study import EXECUTION_COLUMNS, StudyError, load_study, main, parse_study, prepare, run_study  # noqa: E402
from fjrobot.study.adapter import LoopSession, RunError, scenario_paths  # noqa: E402
from fjrobot.study.linear import default_stability_binary, run_stability, spectral_radius  # noqa: E402
from fjrobot.study.store import ResultStore, joint_units, table_schema  # noqa: E402
from plant_fixtures import run_build_fmu  # noqa: E402

FMU_DIR = cosim.default_fmu_dir()
STABILITY = default_stability_binary()

needs_fmus = pytest.mark.skipif(not (FMU_DIR / "Plant.fmu").is_file(),
                                reason=f"FMUs not built in {FMU_DIR} (cargo run --release -p build-fmu -- --out target/fmu)")
needs_stability = pytest.mark.skipif(not STABILITY.is_file(),
                                     reason=f"{STABILITY} not built (cargo build --release -p stability)")


def mc_study(samples: int = 10, stop_time: float = 0.5, stable: bool = True, **extra) -> dict:
    """A Monte Carlo of `samples` plants x (DAFC, MFPIC): 2 * samples runs."""
    return {
        "name": "mc-test", "fmu_dir": str(FMU_DIR), "stop_time": stop_time, **extra,
        "controller": [{"name": "dafc", "kind": "dafc", "preset": "stable" if stable else "paper"},
                       {"name": "mfpic", "kind": "mfpic"}],
        "montecarlo": {"samples": samples, "seed": 42, "param": [
            {"name": "payload", "vars": ["plant.m[4]"], "uniform": [0.5, 1.5]},
            {"name": "stiffness", "vars": [f"plant.K[{i}]" for i in range(1, 5)], "uniform": [0.7, 1.3]},
            {"name": "resistance", "vars": [f"plant.R[{i}]" for i in range(1, 5)], "uniform": [0.9, 1.1]},
        ]},
    }


def _bits(col: pa.ChunkedArray) -> tuple:
    """A column as comparable bits: float64 by its IEEE bit pattern, nulls kept as None."""
    if pa.types.is_floating(col.type):
        arr = col.to_numpy(zero_copy_only=False).astype(np.float64)
        mask = tuple(col.is_null().to_pylist())
        return mask, arr.view(np.uint64).tobytes()
    return tuple(col.to_pylist()), b""


def assert_same_table(a: pa.Table, b: pa.Table) -> None:
    """Equal bit for bit outside the execution columns (wall time, worker)."""
    a = a.drop_columns([c for c in EXECUTION_COLUMNS if c in a.column_names])
    b = b.drop_columns([c for c in EXECUTION_COLUMNS if c in b.column_names])
    assert a.schema.equals(b.schema, check_metadata=True)
    assert a.num_rows == b.num_rows
    for name in a.column_names:
        assert _bits(a.column(name)) == _bits(b.column(name)), f"column {name} differs"


@pytest.fixture(scope="module")
def serial_mc(tmp_path_factory):
    """The reference: the 20-run study in this process, without Dask."""
    if not (FMU_DIR / "Plant.fmu").is_file() or not STABILITY.is_file():
        pytest.skip("FMUs or stability binary not built")
    out = tmp_path_factory.mktemp("serial") / "mc.parquet"
    return run_study(parse_study(mc_study()), out, serial=True, show_progress=False)


# ---------------------------------------------------------------------------------------------
# the adapter: FMUs unpacked once, reset between runs
# ---------------------------------------------------------------------------------------------


@needs_fmus
def test_session_run_after_other_parameters_equals_a_fresh_simulate_loop():
    p = scenario_paths("dafc", FMU_DIR)
    kw = dict(stop_time=0.5, step=1e-3, controller_params={"alpha": [20.0, 25.0, 18.0, 30.0]})
    fresh = cosim.simulate_loop(p["trajectory"], p["controller"], p["plant"], **kw)
    with LoopSession({r: path.read_bytes() for r, path in p.items()}) as s:
        other = s.run(stop_time=0.5, step=1e-3, controller_params={"alpha": [300.0, 10.0, 50.0, 40.0]},
                      plant_params={"m[4]": 0.9, "K[2]": 500.0})
        again = s.run(**kw)
        slaves = [slot.slave for slot in s.slots.values()]
        assert s.runs == 2 and all(sl is not None for sl in slaves)
        s.run(**kw)
        assert [slot.slave for slot in s.slots.values()] == slaves  # the same instances: reset, not re-instantiated
    assert not np.array_equal(other["plant.q[2]"], fresh["plant.q[2]"])
    assert set(again.values) == set(fresh.values)
    for k, v in fresh.values.items():
        assert np.array_equal(again.values[k], v), k


@needs_fmus
def test_session_recovers_after_an_fmu_error():
    p = scenario_paths("dafc", FMU_DIR)
    with LoopSession(p) as s:
        with pytest.raises(RunError, match="sigma"):
            s.run(stop_time=0.2, step=1e-3, controller_params={"sigma": -1.0})
        ok = s.run(stop_time=0.2, step=1e-3)
    ref = cosim.simulate_loop(p["trajectory"], p["controller"], p["plant"], stop_time=0.2, step=1e-3)
    assert np.array_equal(ok["plant.q[1]"], ref["plant.q[1]"])


# ---------------------------------------------------------------------------------------------
# the study file and its runs
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("change, words", [
    ({"controller": [{"kind": "pid"}]}, "kind must be one of"),
    ({"controller": [{"kind": "mfpic", "preset": "stable"}]}, "preset of a mfpic"),
    ({"stop_time": -1}, "stop_time"),
    ({"montecarlo": {"samples": 0, "seed": 1, "param": []}}, "samples must be a positive integer"),
    ({"grid": {"axis": [{"var": "alpha[2]", "values": [1]}]}}, "<role>.<FMI name>"),
    ({"fixed": {"controller": {"k1": 1}}}, "[fixed]: roles are"),
    ({"plnt": "UR5"}, "unknown key(s) ['plnt']"),
])
def test_bad_study_files_are_refused_with_the_reason(change, words):
    data = {**mc_study(), **change}
    if "grid" in change:
        data.pop("montecarlo")
    with pytest.raises(StudyError, match=re.escape(words)):
        parse_study(data)


@needs_fmus
def test_unknown_variable_is_refused_before_any_run(tmp_path):
    data = mc_study(stable=False)
    data["montecarlo"]["param"][0]["vars"] = ["plant.mass[4]"]
    with pytest.raises(StudyError, match="no variable 'mass\\[4\\]'"):
        prepare(parse_study(data))


def test_cli_exits_2_with_a_message_for_a_missing_study_file(tmp_path, capsys):
    assert main([str(tmp_path / "none.toml")]) == 2
    assert "study file not found" in capsys.readouterr().err


@needs_fmus
def test_monte_carlo_draws_depend_only_on_seed_and_point():
    small = prepare(parse_study(mc_study(samples=3, stable=False)))
    big = prepare(parse_study(mc_study(samples=8, stable=False)))
    assert [r.columns for r in small.runs] == [r.columns for r in big.runs[:6]]
    assert small.runs[0].columns == small.runs[1].columns  # both controllers see the same plant
    m4 = [r.params["plant"]["m[4]"] for r in big.runs]
    assert len(set(m4)) == 8
    pay = np.array([r.columns["payload"] for r in big.runs])
    assert np.all((pay >= 0.5) & (pay < 1.5))
    nominal = float(big.runs[0].params["plant"]["m[4]"]) / big.runs[0].columns["payload"]
    assert np.allclose([r.params["plant"]["m[4]"] / r.columns["payload"] for r in big.runs], nominal)


# ---------------------------------------------------------------------------------------------
# the linear analysis beside the nonlinear runs
# ---------------------------------------------------------------------------------------------


@needs_fmus
@needs_stability
def test_stable_preset_is_the_design_and_its_radius_is_the_designs():
    prep = prepare(parse_study(mc_study(samples=1)))
    report = run_stability(STABILITY, ["--no-step-sensitivity"])
    design = report["design"]["alpha"]
    assert prep.presets["dafc"] == {f"alpha[{i}]": a for i, a in enumerate(design, 1)}
    base = {k: v for k, v in mc_study().items() if k != "montecarlo"}
    one_point = prepare(parse_study(base)).runs  # no grid, no Monte Carlo: one point, both controllers
    assert [r.case for r in one_point] == ["dafc", "mfpic"] and one_point[1].linear is None
    dafc_only = {**base, "controller": base["controller"][:1]}
    grid = parse_study({**dafc_only, "grid": {"axis": [{"var": "controller.alpha[2]", "values": [1.0, 3.5],
                                                        "relative": True}]}})
    runs = prepare(grid).runs
    at_design = next(r for r in runs if r.columns["controller.alpha[2]/nominal"] == 1.0)
    assert at_design.linear["alpha"] == design == one_point[0].linear["alpha"]
    rho, resolved = spectral_radius(STABILITY, at_design.linear)
    assert rho == report["design"]["closed_loop"]["spectral_radius"]
    assert resolved == report["design"]["closed_loop"]["resolved_spectral_radius"]
    assert runs[1].linear["alpha"][1] == 3.5 * design[1]
    assert all(r.linear is None for r in prepare(parse_study(mc_study(samples=1))).runs)  # plant varied


# ---------------------------------------------------------------------------------------------
# running: serial vs Dask, killed workers, resume, failures
# ---------------------------------------------------------------------------------------------


@needs_fmus
@needs_stability
def test_two_worker_local_cluster_equals_the_serial_run_bit_for_bit(serial_mc, tmp_path):
    table = run_study(parse_study(mc_study()), tmp_path / "mc.parquet", workers=2, show_progress=False)
    assert table.num_rows == 20
    assert len(set(table.column("worker").to_pylist())) == 2
    assert set(table.column("status").to_pylist()) == {"ok"}
    assert_same_table(table, serial_mc)


@needs_fmus
@needs_stability
def test_a_killed_worker_loses_no_row_and_duplicates_none(serial_mc, tmp_path):
    killed = []

    def kill_one(k, client):
        if k == 3 and not killed:
            pids = client.run(os.getpid)
            addr, pid = sorted(pids.items())[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(addr)

    table = run_study(parse_study(mc_study()), tmp_path / "mc.parquet", workers=2, show_progress=False, on_row=kill_one)
    assert killed
    runs = table.column("run").to_pylist()
    assert runs == list(range(20))
    assert_same_table(table, serial_mc)


@needs_fmus
@needs_stability
def test_resume_after_an_interruption_runs_only_the_missing_rows(serial_mc, tmp_path):
    out = tmp_path / "mc.parquet"

    def interrupt(k, client):
        if k == 7:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(parse_study(mc_study()), out, serial=True, show_progress=False, on_row=interrupt)
    assert not out.exists() and any(out.with_name(out.name + ".parts").glob("part-*.parquet"))
    with pytest.raises(StudyError, match="--resume"):
        run_study(parse_study(mc_study()), out, serial=True, show_progress=False)
    counted = []
    table = run_study(parse_study(mc_study()), out, workers=2, resume=True, show_progress=False,
                      on_row=lambda k, c: counted.append(k))
    assert len(counted) == 13
    assert_same_table(table, serial_mc)
    again = []
    table2 = run_study(parse_study(mc_study()), out, resume=True, show_progress=False, on_row=lambda k, c: again.append(k))
    assert again == [] and table2.num_rows == 20


@needs_fmus
def test_resume_with_a_different_study_is_refused(tmp_path):
    out = tmp_path / "mc.parquet"
    run_study(parse_study(mc_study(samples=1, stable=False)), out, serial=True, show_progress=False)
    with pytest.raises(StudyError, match="holds another study"):
        run_study(parse_study(mc_study(samples=2, stable=False, stop_time=0.2)), out, resume=True,
                  serial=True, show_progress=False)


def test_store_keeps_one_row_per_run(tmp_path):
    schema = table_schema(["x"], ["max_e", "diverged"], "abc", "t")
    store = ResultStore(tmp_path / "t.parquet", schema, resume=False, flush_rows=2)
    rows = [{"run": r, "point": r, "controller": "c", "x": float(r), "status": "ok"} for r in (2, 0, 1)]
    assert [store.add(r) for r in rows] == [True, True, True]
    assert store.add({**rows[0], "x": 99.0}) is False  # a run that came back twice
    table = store.finish()
    assert table.column("run").to_pylist() == [0, 1, 2]
    assert table.column("x").to_pylist() == [0.0, 1.0, 2.0]


@needs_fmus
def test_a_failing_run_is_a_row_with_the_error_and_the_study_goes_on(tmp_path):
    data = {"name": "fail", "fmu_dir": str(FMU_DIR), "stop_time": 0.2,
            "controller": [{"name": "dafc", "kind": "dafc"}],
            "grid": {"axis": [{"var": "controller.sigma", "values": [0.3, -1.0, 0.5]}]}}
    table = run_study(parse_study(data), tmp_path / "f.parquet", serial=True, show_progress=False,
                      stability=tmp_path / "no-stability")
    status = table.column("status").to_pylist()
    assert status == ["ok", "error", "ok"]
    err = table.column("error").to_pylist()[1]
    assert "fmi2ExitInitializationMode" in err and "sigma" in err  # the FMU's own log message
    assert table.column("max_e").to_pylist()[1] is None


@needs_fmus
@needs_stability
def test_a_two_axis_grid_gives_a_heat_map_with_the_linear_boundary(tmp_path, capsys):
    study = tmp_path / "g.toml"
    study.write_text(f"""
name = "g"
fmu_dir = "{FMU_DIR}"
stop_time = 0.2
[[controller]]
kind = "dafc"
preset = "stable"
[[grid.axis]]
var = "controller.alpha[2]"
values = [0.2, 1.0, 5.0]
relative = true
[[grid.axis]]
var = "controller.alpha[3]"
values = [0.2, 1.0, 5.0]
relative = true
""")
    out = tmp_path / "g.parquet"
    assert main([str(study), "--serial", "--quiet", "--out", str(out), "--limit", "9"]) == 0
    png = tmp_path / "g-dafc-stable-map.png"
    assert png.is_file() and png.stat().st_size > 10_000
    table = pq.read_table(out)
    rho = table.column("rho_resolved").to_pylist()
    assert min(rho) < 1.0 < max(rho)  # the linear boundary crosses this grid
    assert json.loads(json.dumps(table.column_names))[:3] == ["run", "point", "controller"]


# ---------------------------------------------------------------------------------------------
# a named plant: the study's `plant`, another robot (the UR5, 6 joints), its own linear analysis
# ---------------------------------------------------------------------------------------------

REPO = Path(__file__).resolve().parents[2]
UR5_TOML = REPO / "flexible-robot" / "robots" / "ur5.toml"


@pytest.fixture(scope="module")
def ur5_dir(tmp_path_factory) -> Path:
    """Trajectory, Dafc, Mfpic, UR5.fmu and the loops' SSPs built for the UR5 into a temporary folder
    (native platform only)."""
    out = tmp_path_factory.mktemp("ur5-fmus")
    proc = run_build_fmu(out, UR5_TOML, only=None, extra=("--platforms", "native"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def ur5_grid(ur5_dir: Path) -> dict:
    """The stable design of the UR5 and alpha_6 at 5x it (above its linear window, about 20.6).
    (Parse with fmu_dir=: $FJR_FMU_DIR, the SCARA's folder, would override the file's.)"""
    return {"name": "ur5", "fmu_dir": str(ur5_dir), "plant": "UR5", "stop_time": 0.3,
            "controller": [{"kind": "dafc", "preset": "stable"}],
            "grid": {"axis": [{"var": "controller.alpha[6]", "values": [1.0, 5.0], "relative": True}]}}


@pytest.fixture(scope="module")
def ur5_serial(ur5_dir, tmp_path_factory):
    """The UR5 grid through the command (serial): its table and the folder of its plots."""
    if not STABILITY.is_file():
        pytest.skip(f"{STABILITY} not built")
    d = tmp_path_factory.mktemp("ur5-study")
    (d / "ur5.toml").write_text("\n".join([
        'name = "ur5"', f'fmu_dir = "{ur5_dir}"', 'plant = "UR5"', "stop_time = 0.3",
        "[[controller]]", 'kind = "dafc"', 'preset = "stable"',
        "[[grid.axis]]", 'var = "controller.alpha[6]"', "values = [1.0, 5.0]", "relative = true", ""]))
    assert main([str(d / "ur5.toml"), "--serial", "--quiet", "--out", str(d / "ur5.parquet"),
                 "--fmu-dir", str(ur5_dir)]) == 0
    return pq.read_table(d / "ur5.parquet"), d


def _stability_on_ur5_file(alpha: list[float]) -> dict:
    """The stability binary run directly on the repository's UR5 file at gains alpha."""
    return run_stability(STABILITY, ["--no-step-sensitivity", "--robot", str(UR5_TOML),
                                     "--alpha", ",".join(repr(a) for a in alpha)])


def test_a_study_on_a_named_plant_runs_its_robot_with_its_own_linear_analysis(ur5_dir, ur5_serial):
    from fmpy import read_model_description

    from fjrobot.presets import read_presets

    table, d = ur5_serial
    assert table.num_rows == 2 and set(table.column("status").to_pylist()) == {"ok"}
    assert table.schema.metadata[b"fjrobot.plant"] == b"UR5"
    assert joint_units(table) == ["rad"] * 6
    for metric in ("max_abs_e", "rms_e", "t_sat", "peak_abs_i"):
        assert [c for c in table.column_names if c.startswith(f"{metric}[")] == [f"{metric}[{j}]" for j in range(1, 7)]
    e = np.array([table.column(f"max_abs_e[{j}]").to_pylist() for j in range(1, 7)])
    assert np.all(np.isfinite(e)) and np.all(e > 0)
    assert e[1, 0] > 10 * e[0, 0], "the shoulder (joint 2) carries the stretched arm's gravity"
    assert (d / "ur5-line.png").is_file()
    # The design is the stability binary's on the UR5's own file, from the DAFC's nominal alpha
    # (200 each: the paper gives only the SCARA's), and it is the UR5 loop's `stable` preset.
    md = read_model_description(str(ur5_dir / "Dafc.fmu"))
    nominal = [float(v.start) for v in md.modelVariables if v.name.startswith("alpha[")]
    assert len(nominal) == 6
    direct = _stability_on_ur5_file(nominal)["design"]
    design = direct["alpha"]
    alpha6 = table.column("controller.alpha[6]").to_pylist()
    assert alpha6 == [design[5], 5.0 * design[5]]
    ssp = read_presets(ur5_dir / "ClosedLoop-Dafc.ssp")["stable"].values
    assert [ssp[f"alpha[{i}]"] for i in range(1, 7)] == design
    # Each run's spectral radius is the UR5's, bit for bit: at the design, and above joint 6's window.
    rho, resolved = table.column("rho").to_pylist(), table.column("rho_resolved").to_pylist()
    assert (rho[0], resolved[0]) == (direct["closed_loop"]["spectral_radius"],
                                     direct["closed_loop"]["resolved_spectral_radius"])
    above = _stability_on_ur5_file([*design[:5], 5.0 * design[5]])["nominal"]
    assert (rho[1], resolved[1]) == (above["spectral_radius"], above["resolved_spectral_radius"])
    assert rho[0] < 1.0 < rho[1]


def test_the_robot_file_travels_to_the_dask_workers(ur5_dir, ur5_serial, tmp_path):
    table = run_study(parse_study(ur5_grid(ur5_dir), fmu_dir=ur5_dir), tmp_path / "ur5.parquet", workers=2,
                      show_progress=False)
    assert table.column("linear_error").to_pylist() == [None, None]
    assert_same_table(table, ur5_serial[0])


def test_named_plant_variables_are_checked_against_its_own_joint_count(ur5_dir):
    data = {**ur5_grid(ur5_dir), "controller": [{"kind": "dafc"}, {"kind": "mfpic"}]}
    m6_axis = {"axis": [{"var": "plant.m[6]", "values": [0.5, 2.0], "relative": True}]}
    ok = prepare(parse_study({**data, "grid": m6_axis}, fmu_dir=ur5_dir))
    import tomllib

    m6 = tomllib.loads(UR5_TOML.read_text())["joints"][5]["link"]["mass"]
    assert [r.params["plant"]["m[6]"] for r in ok.runs[::2]] == pytest.approx([0.5 * m6, 2.0 * m6], rel=1e-12)
    assert all(r.linear is None for r in ok.runs)  # the plant is varied: not the analysed robot
    assert all(len(p["v_max"]) == 6 for p in ok.payloads)
    for var in ("plant.m[7]", "controller.alpha[7]"):
        with pytest.raises(StudyError, match=re.escape(f"no variable '{var.split('.', 1)[1]}'")):
            prepare(parse_study({**data, "grid": {"axis": [{"var": var, "values": [1.0], "relative": True}]}},
                                fmu_dir=ur5_dir))


@needs_fmus
def test_fmus_of_two_robots_in_one_folder_are_refused(ur5_dir, tmp_path):
    for name in ("Trajectory.fmu", "Dafc.fmu", "ClosedLoop-Dafc.ssp"):  # the SCARA's
        shutil.copy(FMU_DIR / name, tmp_path / name)
    shutil.copy(ur5_dir / "UR5.fmu", tmp_path / "UR5.fmu")
    data = {**ur5_grid(ur5_dir), "controller": [{"kind": "dafc"}]}
    with pytest.raises(StudyError, match="the plant UR5.fmu has 6 joints, but Trajectory.fmu has 4, Dafc.fmu has 4"):
        prepare(parse_study(data, fmu_dir=tmp_path))


@pytest.mark.parametrize("plant, words", [
    ("../UR5", "'plant' '../UR5' is no model identifier"),
    ("UR5.fmu", "'plant' 'UR5.fmu' is no model identifier"),
    ("", "'plant' '' is no model identifier"),
    ("5R", "is no model identifier"),
    (6, "'plant' must be a string"),
    ("U" * 65, "longer than 64 characters"),
])
def test_a_bad_plant_name_is_refused_with_the_reason(plant, words):
    with pytest.raises(StudyError, match=re.escape(words)):
        parse_study({**mc_study(), "plant": plant})


def test_the_plant_option_overrides_the_file_and_is_checked_as_the_option():
    assert parse_study(mc_study()).plant == "Plant"
    assert parse_study({**mc_study(), "plant": "UR5"}, plant="Puma560").plant == "Puma560"
    with pytest.raises(StudyError, match=re.escape("--plant 'a/b' is no model identifier")):
        parse_study(mc_study(), plant="a/b")


@needs_fmus
def test_a_plant_that_is_not_in_the_folder_is_refused_naming_the_key(tmp_path, capsys):
    with pytest.raises(StudyError, match=re.escape("Nope.fmu (the study's plant = 'Nope'; build it")):
        prepare(parse_study({**mc_study(stable=False), "plant": "Nope"}))
    study = tmp_path / "s.toml"
    study.write_text(f'name = "s"\nfmu_dir = "{FMU_DIR}"\nplant = "my robot"\nstop_time = 0.1\n'
                     '[[controller]]\nkind = "dafc"\n')
    assert main([str(study), "--serial", "--quiet"]) == 2
    assert "study: 'plant' 'my robot' is no model identifier" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted((REPO / "studies").glob("*.toml")), ids=lambda p: p.name)
def test_the_shipped_study_files_parse(path, monkeypatch):
    monkeypatch.delenv("FJR_FMU_DIR", raising=False)
    study = load_study(path)
    assert study.n_runs >= 9 and study.fmu_dir.parent == REPO / "target"
    assert study.plant == ("UR5" if path.stem.startswith("ur5") else "Plant")


@needs_fmus
def test_a_plant_without_its_robot_file_is_refused_for_the_linear_analysis(tmp_path):
    import zipfile

    for name in ("Trajectory.fmu", "Dafc.fmu", "Mfpic.fmu", "ClosedLoop-Dafc.ssp", "ClosedLoop-Mfpic.ssp"):
        shutil.copy(FMU_DIR / name, tmp_path / name)
    with zipfile.ZipFile(FMU_DIR / "Plant.fmu") as src, zipfile.ZipFile(tmp_path / "Plant.fmu", "w") as dst:
        for item in src.infolist():
            if item.filename != "resources/robot.toml":
                dst.writestr(item, src.read(item))
    with pytest.raises(StudyError, match=re.escape("has no resources/robot.toml")):
        prepare(parse_study(mc_study(samples=1, stable=False), fmu_dir=tmp_path))
    mfpic = {**mc_study(samples=1), "controller": [{"kind": "mfpic"}]}  # no linear analysis: no robot needed
    assert len(prepare(parse_study(mfpic, fmu_dir=tmp_path)).runs) == 1
