"""The named parameter sets (`paper`, `stable`, `stable-0.2ms`) that build-fmu ships inside the
closed-loop SSPs (build-fmu/src/presets.rs), as the Python API, the command and ecos read them.

Checked against: SSP 1.0's own XSD (fmpy ships it) for every .ssv; the FMUs' model descriptions
for `paper` (every Real parameter at its start value); the stability bin run here on the same
robot for `stable` and `stable-0.2ms` (the numbers are computed at build time, not pasted: the
test recomputes them); a 15 s run of `fjrobot simulate --preset stable` (CSV, PNG, and no
voltage at the DAFC's limit v_max); ecos's own SSP parameter sets.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fjrobot.cosim import CosimError, default_fmu_dir
from fjrobot.presets import get_preset, read_presets, resolve

REPO = Path(__file__).resolve().parents[2]
FMU_DIR = default_fmu_dir()
DAFC_SSP = FMU_DIR / "ClosedLoop-Dafc.ssp"
MFPIC_SSP = FMU_DIR / "ClosedLoop-Mfpic.ssp"


def _need(*paths: Path) -> None:
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        pytest.skip(f"missing in {FMU_DIR}: {missing} (cargo run --release -p build-fmu)")


def _md(path: Path):
    from fmpy import read_model_description

    return read_model_description(str(path))


def test_every_ssv_is_valid_ssp_1_0_parameter_values():
    _need(DAFC_SSP, MFPIC_SSP)
    lxml = pytest.importorskip("lxml.etree")
    import fmpy

    schema_dir = Path(fmpy.__file__).parent / "ssp" / "schema"
    schema = lxml.XMLSchema(lxml.parse(str(schema_dir / "SystemStructureParameterValues.xsd")))
    for ssp in (DAFC_SSP, MFPIC_SSP):
        with zipfile.ZipFile(ssp) as z:
            ssvs = [n for n in z.namelist() if n.endswith(".ssv")]
            assert ssvs, ssp
            for name in ssvs:
                doc = lxml.fromstring(z.read(name))
                assert schema.validate(doc), (ssp.name, name, schema.error_log)


def test_the_dafc_loop_has_the_three_presets_bound_in_order_and_the_mfpic_loop_paper():
    _need(DAFC_SSP, MFPIC_SSP)
    assert list(read_presets(DAFC_SSP)) == ["paper", "stable", "stable-0.2ms"]
    assert list(read_presets(MFPIC_SSP)) == ["paper"]
    for ssp in (DAFC_SSP, MFPIC_SSP):
        assert {p.component for p in read_presets(ssp).values()} == {"controller"}


@pytest.mark.parametrize("ssp,fmu", [(DAFC_SSP, "Dafc.fmu"), (MFPIC_SSP, "Mfpic.fmu")])
def test_paper_is_every_real_parameter_at_its_default(ssp, fmu):
    _need(ssp, FMU_DIR / fmu)
    md = _md(FMU_DIR / fmu)
    want = {v.name: float(v.start) for v in md.modelVariables
            if v.causality == "parameter" and v.type == "Real" and v.start is not None}
    paper = get_preset(ssp, "paper")
    assert paper.values == want
    assert paper.step == float(md.defaultExperiment.stepSize)


def _robot_file(tmp_path: Path) -> Path:
    with zipfile.ZipFile(FMU_DIR / "Plant.fmu") as z:
        p = tmp_path / "robot.toml"
        p.write_bytes(z.read("resources/robot.toml"))
    return p


@pytest.mark.parametrize("name,step", [("stable", 1e-3), ("stable-0.2ms", 2e-4)])
def test_stable_presets_are_the_stability_analysis_of_the_robot_built(name, step, tmp_path):
    _need(DAFC_SSP, FMU_DIR / "Plant.fmu")
    paper, preset = get_preset(DAFC_SSP, "paper"), get_preset(DAFC_SSP, name)
    alpha_names = sorted((k for k in paper.values if k.startswith("alpha[")), key=lambda k: int(k[6:-1]))
    nominal = [paper.values[k] for k in alpha_names]
    out = tmp_path / "stability.json"
    cmd = ["cargo", "run", "--release", "-q", "-p", "stability", "--", "--json", str(out), "--step", repr(step),
           "--alpha", ",".join(repr(a) for a in nominal), "--no-step-sensitivity",
           "--robot", str(_robot_file(tmp_path))]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    design = json.loads(out.read_text())["design"]["alpha"]
    assert [preset.values[k] for k in alpha_names] == design
    assert preset.step == step
    # everything but alpha is the paper's
    assert {k: v for k, v in preset.values.items() if k not in alpha_names} == \
        {k: v for k, v in paper.values.items() if k not in alpha_names}
    assert preset.values != paper.values


def test_resolve_puts_explicit_parameters_over_the_preset_and_takes_its_step():
    _need(DAFC_SSP)
    params, step = resolve(DAFC_SSP, "stable-0.2ms", {"alpha[1]": 5.0, "kp": 2.0}, None)
    assert params["alpha[1]"] == 5.0 and params["kp"] == 2.0 and step == 2e-4
    _, step = resolve(DAFC_SSP, "stable-0.2ms", None, 1e-3)
    assert step == 1e-3
    assert resolve(DAFC_SSP, None, None, None) == (None, 1e-3)
    with pytest.raises(CosimError, match="no preset 'fast'; it has: paper, stable, stable-0.2ms"):
        get_preset(DAFC_SSP, "fast")


def test_cli_simulate_with_the_stable_preset_writes_csv_and_png_without_saturation(tmp_path):
    _need(DAFC_SSP, FMU_DIR / "Trajectory.fmu", FMU_DIR / "Plant.fmu", FMU_DIR / "Dafc.fmu")
    out_csv, out_png = tmp_path / "out.csv", tmp_path / "out.png"
    proc = subprocess.run([sys.executable, "-m", "fjrobot.cli", "simulate", "--controller", "dafc", "--preset",
                           "stable", "--stop-time", "15", "--plot", str(out_png), "--csv", str(out_csv),
                           "--fmu-dir", str(FMU_DIR)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(out_csv) as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    assert data[-1, header.index("time")] == pytest.approx(15.0)
    v_max = get_preset(DAFC_SSP, "stable").values["v_max"]
    v = data[:, [j for j, h in enumerate(header) if h.startswith("plant.v[")]]
    assert v.shape[1] >= 1
    assert np.abs(v).max() < 0.5 * v_max, "the stable design must not drive the voltages to the limit"


def test_cli_names_an_unknown_preset():
    _need(DAFC_SSP)
    proc = subprocess.run([sys.executable, "-m", "fjrobot.cli", "simulate", "--preset", "fast", "--stop-time", "0.01",
                           "--fmu-dir", str(FMU_DIR)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert "no preset 'fast'" in proc.stderr


_ECOS_CHILD = """
import sys, json
from ecospy import EcosLib, EcosSimulation
EcosLib.set_log_level("warn")
sim = EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3)
assert sim.init(0.0, sys.argv[2]), EcosLib.get_last_error()
print(json.dumps([sim.get_real(f"controller::alpha[{i}]") for i in range(1, int(sys.argv[3]) + 1)]))
sim.terminate(); sim.free()
"""


@pytest.mark.parametrize("name", ["paper", "stable"])
def test_ecos_applies_the_ssp_parameter_set_of_that_name(name):
    _need(DAFC_SSP)
    check = subprocess.run([sys.executable, "-c", "import ecospy"], capture_output=True, text=True)
    if check.returncode != 0:
        pytest.skip(f"ecospy does not load (needs Debian's libtbb12): {check.stderr.strip()[-300:]}")
    preset = get_preset(DAFC_SSP, name)
    n = sum(1 for k in preset.values if k.startswith("alpha["))
    proc = subprocess.run([sys.executable, "-c", _ECOS_CHILD, str(DAFC_SSP), name, str(n)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got == [preset.values[f"alpha[{i}]"] for i in range(1, n + 1)]
