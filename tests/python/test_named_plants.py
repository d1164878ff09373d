"""Named plants (docs/MODEL.md §7.1): `build-fmu --robot flexible-robot/robots/ur5.toml` gives
`UR5.fmu` with `modelIdentifier="UR5"` (FMI 2.0 and 3.0, every binary named `UR5.<ext>`), and it
loads beside the SCARA's `Plant.fmu` in one fmpy process, each giving its own robot's dynamics:
its joint count, its holding voltage, its fall under gravity, bit for bit what it gives alone.

And the plant's input default (docs/MODEL.md §1.3): the inputs `v[i]` start at the holding voltage
of q0 = 0, so `fmpy.simulate_fmu` of the plant started at its equilibrium, with no input at all,
holds it.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from fjrobot.cosim import default_fmu_dir
from plant_fixtures import run_build_fmu

REPO = Path(__file__).resolve().parents[2]
PLANT = default_fmu_dir() / "Plant.fmu"
UR5_TOML = REPO / "flexible-robot" / "robots" / "ur5.toml"


@pytest.fixture(scope="module")
def ur5_dir(tmp_path_factory) -> Path:
    """UR5.fmu and UR5-fmi3.fmu built into a temporary folder, for every platform build-fmu builds
    by default (as the test command's build)."""
    out = tmp_path_factory.mktemp("ur5")
    proc = run_build_fmu(out, UR5_TOML)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # build-fmu's step check: the UR5 file's 1/30 ms converges on its accuracy scenario
    assert "build-fmu: UR5: default internal step 1/30 ms converged" in proc.stderr, proc.stderr[-3000:]
    return out


def test_a_plant_whose_default_step_is_not_converged_is_built_with_a_warning_and_a_step(tmp_path):
    """The UR5 without its file's max_internal_step runs at the 1 ms default, which is not
    converged (1.0e-2 on halving): build-fmu still builds it, and says so, with a step it has
    checked to converge."""
    robot = tmp_path / "ur5.toml"
    robot.write_text("".join(line for line in UR5_TOML.read_text().splitlines(keepends=True)
                             if not line.startswith("max_internal_step")))
    proc = run_build_fmu(tmp_path / "out", robot, extra=("--platforms", "native", "--no-ssp", "--fmi", "2"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "out" / "UR5.fmu").is_file()
    warning = [line for line in proc.stderr.splitlines() if line.startswith("build-fmu: warning: UR5:")]
    assert len(warning) == 1, proc.stderr[-3000:]
    assert "the default internal step 1 ms is not converged" in warning[0]
    assert "halving it changes i_a[4]" in warning[0]
    assert "1/30 ms converges" in warning[0] and "max_internal_step = 3.3333333333333335e-5" in warning[0]


def _need_plant():
    if not PLANT.is_file():
        pytest.skip(f"{PLANT} missing (cargo run --release -p build-fmu)")


def test_the_ur5_plant_is_named_ur5_in_every_place(ur5_dir):
    from fmpy import read_model_description

    assert sorted(p.name for p in ur5_dir.glob("*.fmu")) == ["UR5-fmi3.fmu", "UR5.fmu"]
    for name in ("UR5.fmu", "UR5-fmi3.fmu"):
        md = read_model_description(str(ur5_dir / name))
        assert md.coSimulation.modelIdentifier == "UR5", name
        assert md.modelName == "UR5"
        with zipfile.ZipFile(ur5_dir / name) as z:
            binaries = [n for n in z.namelist() if n.startswith("binaries/") and not n.endswith("/")]
            assert binaries, name
            assert all(Path(n).stem == "UR5" for n in binaries), binaries
            assert z.read("resources/model_identifier.txt").decode().strip() == "UR5"
            assert z.read("resources/robot.toml").decode() == UR5_TOML.read_text()
            # The one packager's per-version parts (FMI 2.0 §2.3, FMI 3.0 §2.5), named plant or not.
            icon = "terminalsAndIcons/icon.png" if name.endswith("-fmi3.fmu") else "model.png"
            assert icon in z.namelist(), (name, z.namelist())
            assert "<title>UR5</title>" in z.read("documentation/index.html").decode()
    n = sum(1 for v in read_model_description(str(ur5_dir / "UR5.fmu")).modelVariables if v.name.startswith("q["))
    assert n == 6


class Slave:
    """One initialized FMI 2.0 plant instance of fmpy, in this process."""

    def __init__(self, path: Path, name: str, params: dict[str, object] | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.n = sum(1 for v in md.modelVariables if v.name.startswith("q["))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in (params or {}).items():
            if isinstance(value, bool):
                self.fmu.setBoolean([self.vr[key]], [value])
            else:
                self.fmu.setReal([self.vr[key]], [value])
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def get(self, base: str) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[f"{base}[{i}]"] for i in range(1, self.n + 1)]))

    def step(self, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def _run(slaves: list[Slave], steps: int, h: float = 1e-3) -> list[np.ndarray]:
    """Steps the slaves in turn (interleaved), recording q of each after every step."""
    q: list[list[np.ndarray]] = [[] for _ in slaves]
    for _ in range(steps):
        for k, s in enumerate(slaves):
            s.step(h)
            q[k].append(s.get("q"))
    return [np.array(x) for x in q]


def test_the_ur5_and_the_scara_plant_run_side_by_side_each_with_its_own_robot(ur5_dir):
    _need_plant()
    ur5_path = ur5_dir / "UR5.fmu"
    steps = 300
    # Each alone first: the reference for the side-by-side run.
    alone = []
    for path in (PLANT, ur5_path):
        s = Slave(path, "alone")
        alone.append(_run([s], steps)[0])
        s.free()
    scara, ur5 = Slave(PLANT, "scara"), Slave(ur5_path, "ur5")
    # Both loaded at once, from libraries of the same code under two names.
    assert (scara.n, ur5.n) == (4, 6)
    both = _run([scara, ur5], steps)
    for k in range(2):
        assert np.array_equal(both[k], alone[k]), "a plant ran differently beside the other"
    # From the zero state (the default start; no constant voltage holds it, docs/MODEL.md §1.3)
    # each moves where its own gravity loads it: the springs take up the load.
    q_scara, q_ur5 = both
    assert np.abs(q_scara[:, 2]).max() > 1e-3, "SCARA joint 3 (prismatic, vertical) carries links 3, 4"
    assert np.abs(q_scara[:, [0, 1, 3]]).max() < 1e-9, "SCARA joints 1, 2, 4 carry no gravity"
    assert np.abs(q_ur5[:, 1]).max() > 1e-3, "UR5 shoulder (joint 2) carries the stretched arm"
    # Their holding voltages are their own robots': the SCARA's R r g3/Km on joint 3
    # (docs/MODEL.md §1.3), and a UR5 shoulder load of tens of N.m.
    hold_scara, hold_ur5 = scara.get("v_hold"), ur5.get("v_hold")
    import tomllib

    joints = tomllib.loads((REPO / "flexible-robot" / "robots" / "scara.toml").read_text())["joints"]
    g3 = -(joints[2]["link"]["mass"] + joints[3]["link"]["mass"]) * 9.81  # the load of joint 3
    m3 = joints[2]["motor"]
    assert hold_scara[2] == pytest.approx(m3["R"] * m3["r"] * g3 / m3["Km"], rel=1e-12)
    shoulder_torque = hold_ur5[1] * 0.12 / (0.5 / 101)  # g2 = v Km / (R r)
    assert 20 < abs(shoulder_torque) < 100, hold_ur5
    scara.free()
    ur5.free()


def _simulate_held(path: Path, stop_time: float = 2.0):
    """`fmpy.simulate_fmu` of the plant with no input: only start_at_equilibrium set."""
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(path))
    n = sum(1 for v in md.modelVariables if v.name.startswith("q["))
    result = simulate_fmu(str(path), start_time=0.0, stop_time=stop_time, step_size=1e-3, output_interval=1e-3,
                          start_values={"start_at_equilibrium": True}, output=[f"q[{i}]" for i in range(1, n + 1)])
    return np.column_stack([result[f"q[{i}]"] for i in range(1, n + 1)]), result["time"]


# The equilibrium is exact in exact arithmetic; in floating point theta_m(0) = (q0 + g/K)/r and the
# holding voltage R r g/Km leave residual forces of the order of the rounding of g (1e-16 relative),
# which in 2 s move q by less than 1e-12 (measured: the SCARA stays at exactly 0). The bound 1e-9
# rad (m) leaves room for platform differences while a plant not held moves by 1e-2 (the fall of
# the zero state, test above and tests/python/test_plant_held.py).
HELD = 1e-9


def test_plain_simulate_fmu_holds_the_scara_plant_at_its_equilibrium():
    _need_plant()
    from fmpy import read_model_description

    md = read_model_description(str(PLANT))
    starts = {v.name: float(v.start) for v in md.modelVariables if v.name.startswith("v[")}
    # the holding voltage: joint 3 carries links 3 and 4; the others none (up to sin(pi) = 1.2e-16)
    assert starts["v[3]"] < -1.0 and max(abs(starts[f"v[{i}]"]) for i in (1, 2, 4)) < 1e-20, starts
    q, t = _simulate_held(PLANT)
    assert t[-1] == pytest.approx(2.0)
    assert np.abs(q).max() < HELD, np.abs(q).max()


def test_plain_simulate_fmu_holds_the_ur5_plant_at_its_equilibrium(ur5_dir):
    q, t = _simulate_held(ur5_dir / "UR5.fmu")
    assert t[-1] == pytest.approx(2.0)
    assert np.abs(q).max() < HELD, np.abs(q).max()


def test_the_fmi3_ur5_and_plant_run_side_by_side(ur5_dir):
    """UR5-fmi3.fmu beside Plant-fmi3.fmu in one process: each instantiates against its own token,
    steps, and its outputs are what it gives alone."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    plant3 = PLANT.with_name("Plant-fmi3.fmu")
    if not plant3.is_file():
        pytest.skip(f"{plant3} missing")

    def open_(path: Path, name: str):
        md = read_model_description(str(path))
        slave = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        slave.instantiate()
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        outs = [v for v in md.modelVariables if v.causality == "output"]
        size = sum(int(v.dimensions[0].start) if v.dimensions else 1 for v in outs)
        return md, slave, [v.valueReference for v in outs], size

    def run(slaves, steps=50):
        got = [[] for _ in slaves]
        for k in range(steps):
            for j, (_, slave, vrs, size) in enumerate(slaves):
                slave.doStep(k * 1e-3, 1e-3)
                got[j].append(slave.getFloat64(vrs, size))
        return [np.array(g) for g in got]

    alone = []
    for path in (plant3, ur5_dir / "UR5-fmi3.fmu"):
        s = open_(path, "alone")
        alone.append(run([s])[0])
        s[1].terminate()
        s[1].freeInstance()
    pair = [open_(plant3, "scara"), open_(ur5_dir / "UR5-fmi3.fmu", "ur5")]
    assert pair[1][0].coSimulation.modelIdentifier == "UR5"
    both = run(pair)
    for k in range(2):
        assert np.array_equal(both[k], alone[k])
    assert both[0].shape[1] != both[1].shape[1]  # 4 joints and 6
    for _, slave, _, _ in pair:
        slave.terminate()
        slave.freeInstance()


def test_simulate_finds_the_named_plant_of_either_version(ur5_dir, capsys):
    """`fjrobot simulate --plant UR5 --fmi 2|3` looks for UR5.fmu / UR5-fmi3.fmu beside the other
    FMUs of that version: in a folder with the plant only, the others are what it reports missing."""
    from fjrobot.cli import main
    from fjrobot.cosim import fmu_file

    for version in (2, 3):
        assert main(["simulate", "--fmu-dir", str(ur5_dir), "--plant", "UR5", "--fmi", str(version),
                     "--stop-time", "0.01"]) == 1
        err = capsys.readouterr().err
        assert "FMU(s) missing: " in err, err
        missing = err.split("FMU(s) missing: ")[1].split(" (build")[0].split(", ")
        assert sorted(Path(m).name for m in missing) == [fmu_file("Dafc", version), fmu_file("Trajectory", version)]
