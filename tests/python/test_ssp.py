"""The closed-loop SSP packages build-fmu writes next to the FMUs (ClosedLoop-Dafc.ssp,
ClosedLoop-Mfpic.ssp): their structure, and the loop they describe run by libcosim's and ecos's
SSP loaders against the fmpy master.

Structure (no co-simulation master needed): a zip with SystemStructure.ssd at the root and
exactly the three FMUs under resources/, byte-identical to the .fmu files beside the .ssp; the
.ssd in the SSP 1.0 namespaces, three Components (type application/x-fmu-sharedlibrary, source
resources/X.fmu), Connectors only for what the Connections use (kind and ssc:Real agreeing with
each FMU's model description), the Connections of the loop derived here independently from the
model descriptions (controller input X <- trajectory output X, else plant output X; plant v[i] <-
controller v[i]), n per signal, and a DefaultExperiment 0..15 s whose OSP annotation
(osp:FixedStepAlgorithm) carries the FMUs' stepSize.

libcosim: `CosimExecution.from_ssp_file(ssp)` *without* a step argument, so the step is the one
the annotation gives (libcosim's SSP loader takes the algorithm only from there); the slaves are
named by the SSP's element names (trajectory, controller, plant) and their indices come in
libcosim's own order (it keeps the components in a hash map), so they are looked up by name.
Run 1 s and compared with `simulate_loop(..., order="delayed", time_grid="ns")`: the same Jacobi
exchange and the same integer-nanosecond clock as libcosim (see fjrobot/libcosim.py), and the
start-up is the same as through libcosim's connection API (parameters at their start values,
start time 0 from the DefaultExperiment). The checked values: plant q, dq (outputs, row k = after
the step to t_k), controller v (output, the value passed on) and plant v (input; libcosim's
observer reads an input back after the next step, so row k is the observation of step k+1, as in
libcosim.py). Observed: identical bit for bit; asserted to 1e-9 as asked.

ecos: `EcosSimulation(ssp_path=..., step_size=h)` with h the annotation's step (ecos's Python
API takes the step as an argument; it does not read the OSP annotation). ecos keeps an
accumulated double clock (t_k+1 = t_k + h), so the comparison is with the fmpy loop's float grid,
as in test_ecos.py (the clocks differ by rounding, ~1e-13 s; the results by ~1e-12). Plant v is
read from the plant's input (ecos's get_real of the controller's v is re-read after the new inputs
are set, see fjrobot/ecos.py).

Both masters run in child processes (this file run as a script): they load the FMUs with their
own logger callbacks, which must not share a process with fmpy's (FMI-NOTES). Skipped if the .ssp
or .fmu files or the masters are missing.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
NS = {"ssd": SSD, "ssc": SSC, "osp": OSP}
NS_PER_S = 1_000_000_000
REPO = Path(__file__).resolve().parents[2]
ROLES = ("trajectory", "controller", "plant")
LOOPS = {"dafc": ("ClosedLoop-Dafc.ssp", "Dafc"), "mfpic": ("ClosedLoop-Mfpic.ssp", "Mfpic")}
STOP = 1.0
TOL = 1e-9


# ---------------------------------------------------------------------------------------------
# child processes: python test_ssp.py libcosim|ecos SSP OUT.npz
# ---------------------------------------------------------------------------------------------


def _child_libcosim(ssp: str, out: str, stop_ns: int, names: dict[str, list[str]]) -> None:
    import ctypes

    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import libcosimc

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp)  # the step from the .ssd's OSP annotation
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    vr = {
        role: {v.name.decode(): v.reference for v in execution.slave_variables(index[role])}
        for role in index
    }
    observer = CosimObserver.create_time_series(buffer_size=1 << 16)
    assert execution.add_observer(observer=observer)
    for role, nms in names.items():
        for nm in nms:
            assert observer.start_time_series(index[role], vr[role][nm], CosimVariableType.REAL), (role, nm)
    assert execution.simulate_until(target_time=stop_ns)
    current = execution.status().current_time

    # libcosimpy's time_series_real_samples drops the step-0 sample (it counts step numbers
    # equal to 0 as missing), so the C function is called directly, as fjrobot/libcosim.py does
    get = libcosimc().cosim_observer_slave_get_real_samples
    get.restype = ctypes.c_int64
    get.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint32, ctypes.c_int64, ctypes.c_size_t,
                    ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int64), ctypes.POINTER(ctypes.c_int64)]
    cap = 1 << 16
    buf, steps, times = np.empty(cap), np.empty(cap, np.int64), np.empty(cap, np.int64)
    ptr = ctypes.cast(observer.ptr(), ctypes.c_void_p)
    values, first_times, first_steps = {}, None, None
    for role, nms in names.items():
        for nm in nms:
            got = get(ptr, index[role], vr[role][nm], 0, cap,
                      buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                      steps.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
                      times.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)))
            assert got > 0, (role, nm, got)
            values[f"{role}.{nm}"] = buf[:got].copy()
            if first_times is None:
                first_times, first_steps = times[:got].copy(), steps[:got].copy()
    np.savez(out, time_ns=first_times, steps=first_steps, current_time=current,
             slaves=json.dumps(index), **{"v:" + k: v for k, v in values.items()})
    del observer, execution


def _child_ecos(ssp: str, out: str, step: float, n_steps: int, names: dict[str, list[str]]) -> None:
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("warn")
    sim = EcosSimulation(ssp_path=ssp, step_size=step)
    try:
        assert sim.init(0.0), EcosLib.get_last_error()
        ids = [(f"{role}.{nm}", f"{role}::{nm}") for role, nms in names.items() for nm in nms]
        data = np.empty((n_steps + 1, len(ids)))
        times = np.empty(n_steps + 1)
        for k in range(n_steps + 1):
            if k:
                sim.step(1)
            data[k] = [sim.get_real(ident) for _, ident in ids]
            times[k] = sim.get_time()
        sim.terminate()
    finally:
        sim.free()
    np.savez(out, time=times, **{"v:" + key: data[:, j] for j, (key, _) in enumerate(ids)})


if __name__ == "__main__":
    kind, ssp_path, out_path, spec = sys.argv[1], sys.argv[2], sys.argv[3], json.loads(sys.argv[4])
    if kind == "libcosim":
        _child_libcosim(ssp_path, out_path, spec["stop_ns"], spec["names"])
    elif kind == "ecos-check":
        import ecospy  # noqa: F401  (loads libecosc.so, which needs libtbb.so.12)
    else:
        _child_ecos(ssp_path, out_path, spec["step"], spec["n_steps"], spec["names"])
    raise SystemExit(0)


# ---------------------------------------------------------------------------------------------
# the tests
# ---------------------------------------------------------------------------------------------

import pytest  # noqa: E402

from fjrobot.cosim import default_fmu_dir, simulate_loop  # noqa: E402

FMU_DIR = default_fmu_dir()


def _paths(controller: str) -> tuple[Path, dict[str, Path]]:
    ssp_name, ctrl_id = LOOPS[controller]
    fmus = {"trajectory": FMU_DIR / "Trajectory.fmu", "controller": FMU_DIR / f"{ctrl_id}.fmu",
            "plant": FMU_DIR / "Plant.fmu"}
    missing = [p.name for p in [FMU_DIR / ssp_name, *fmus.values()] if not p.is_file()]
    if missing:
        pytest.skip(f"missing in {FMU_DIR}: {missing} (cargo run -p build-fmu)")
    return FMU_DIR / ssp_name, fmus


def _md(path: Path):
    from fmpy import read_model_description

    return read_model_description(str(path))


def _indexed(names, base: str) -> list[str]:
    out = []
    for nm in names:
        if nm.startswith(base + "[") and nm.endswith("]") and nm[len(base) + 1 : -1].isdigit():
            out.append((int(nm[len(base) + 1 : -1]), nm))
    return [nm for _, nm in sorted(out)]


def expected_connections(md: dict) -> list[tuple[str, str, str, str]]:
    """The loop's connections, derived here from the model descriptions (not from build-fmu's
    code): controller inputs in model-description order, then v[i]."""
    def real(role, causality):
        return [v.name for v in md[role].modelVariables if v.causality == causality and v.type == "Real"]

    traj_out, plant_out = set(real("trajectory", "output")), set(real("plant", "output"))
    out = []
    for nm in real("controller", "input"):
        src = "trajectory" if nm in traj_out else "plant"
        assert (nm in traj_out) != (nm in plant_out), nm
        out.append((src, nm, "controller", nm))
    out += [("controller", nm, "plant", nm) for nm in _indexed(real("plant", "input"), "v")]
    return out


def read_ssd(ssp: Path) -> tuple[ET.Element, str]:
    with zipfile.ZipFile(ssp) as z:
        text = z.read("SystemStructure.ssd").decode("utf-8")
    return ET.fromstring(text), text


@pytest.mark.parametrize("controller", list(LOOPS))
def test_ssp_structure(controller, tmp_path):
    ssp, fmus = _paths(controller)
    with zipfile.ZipFile(ssp) as z:
        assert z.testzip() is None
        names = z.namelist()
        # the three FMUs and the presets' parameter values (test_presets.py checks those)
        ssv = [n for n in names if n.startswith("resources/") and n.endswith(".ssv")]
        assert "resources/paper.ssv" in ssv
        assert sorted(names) == sorted(["SystemStructure.ssd"] + [f"resources/{p.name}" for p in fmus.values()] + ssv)
        assert names[0] == "SystemStructure.ssd"
        for p in fmus.values():  # the very FMUs the fmpy comparison below runs
            assert z.read(f"resources/{p.name}") == p.read_bytes(), f"{ssp.name} holds a stale {p.name}"
        z.extractall(tmp_path)
    md = {role: _md(tmp_path / "resources" / p.name) for role, p in fmus.items()}

    root, text = read_ssd(ssp)
    assert root.tag == f"{{{SSD}}}SystemStructureDescription"
    assert root.get("version") == "1.0"
    assert root.get("name") == ssp.stem.replace("-", "_")  # an identifier, for OMSimulator
    # libcosim matches element names with their prefix: the prefixes must be exactly these
    for prefix, uri in (("ssd", SSD), ("ssc", SSC), ("osp", OSP)):
        assert f'xmlns:{prefix}="{uri}"' in text
    assert "<ssd:System " in text and "<ssc:Real/>" in text

    system = root.find("ssd:System", NS)
    components = system.findall("ssd:Elements/ssd:Component", NS)
    assert [c.get("name") for c in components] == list(ROLES)
    assert len(system.find("ssd:Elements", NS)) == 3  # nothing but the three components
    for c in components:
        role = c.get("name")
        assert c.get("type") == "application/x-fmu-sharedlibrary"
        assert c.get("source") == f"resources/{fmus[role].name}"

    connections = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                   for c in system.findall("ssd:Connections/ssd:Connection", NS)]
    want = expected_connections(md)
    assert connections == want

    # n connections per signal, n = the plant's number of joints
    n = len(_indexed([v.name for v in md["plant"].modelVariables], "v"))
    assert n >= 1
    signals = ["q_ref", "dq_ref", "q", "dq"] + (["tau_s", "dtheta_m"] if controller == "mfpic" else [])
    assert len(connections) == n * (len(signals) + 1)
    for base in signals + ["v"]:
        assert sum(1 for c in connections if _indexed([c[1]], base)) == n, base

    # connectors: exactly the ones used, kind = causality, one ssc:Real each, in md order
    for c in components:
        role = c.get("name")
        used = {sn for s, sn, _, _ in connections if s == role} | {dn for _, _, d, dn in connections if d == role}
        variables = {v.name: v for v in md[role].modelVariables}
        declared = c.findall("ssd:Connectors/ssd:Connector", NS)
        assert {k.get("name") for k in declared} == used, role
        assert len(declared) == len(used)
        order = list(variables)
        assert [k.get("name") for k in declared] == sorted(used, key=order.index)
        for k in declared:
            v = variables[k.get("name")]
            assert v.type == "Real"
            assert k.get("kind") == v.causality, (role, v.name)
            assert [child.tag for child in k] == [f"{{{SSC}}}Real"]
    for s, sn, d, dn in connections:  # start is an output, end an input
        assert dict((k.get("name"), k.get("kind")) for k in components[ROLES.index(s)].iter(f"{{{SSD}}}Connector"))[sn] == "output"
        assert dict((k.get("name"), k.get("kind")) for k in components[ROLES.index(d)].iter(f"{{{SSD}}}Connector"))[dn] == "input"

    experiment = root.find("ssd:DefaultExperiment", NS)
    assert float(experiment.get("startTime")) == 0.0
    assert float(experiment.get("stopTime")) == 15.0
    annotation = experiment.find("ssd:Annotations/ssc:Annotation", NS)
    assert annotation.get("type") == "com.opensimulationplatform"
    algorithm = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
    step = float(algorithm.get("baseStepSize"))
    for m in md.values():  # fmpy gives the attributes as text
        de = m.defaultExperiment
        assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 15.0, step)
    assert step == 0.001


def test_fmu_dir_lists_the_ssps_beside_the_fmus():
    """build-fmu writes both loops in a full build; nothing else but .fmu and .ssp files."""
    if not all((FMU_DIR / name).is_file() for name, _ in LOOPS.values()):
        pytest.skip(f"no SSPs in {FMU_DIR}")
    names = sorted(p.name for p in FMU_DIR.iterdir() if not p.name.startswith("."))
    assert [n for n in names if n.endswith(".ssp")] == sorted(name for name, _ in LOOPS.values())
    assert all(n.endswith((".fmu", ".ssp")) for n in names), names


# ---- masters ---------------------------------------------------------------------------------


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "python"), os.environ.get("PYTHONPATH", "")]))


def _child(kind: str, ssp: Path, out: Path, spec: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, __file__, kind, str(ssp), str(out), json.dumps(spec)],
                          capture_output=True, text=True, env=_env(), timeout=600)


def _names(n: int, controller_v: bool = True) -> dict[str, list[str]]:
    """What a child records: plant q, dq, v[i] (the input) and, for libcosim, controller v[i]."""
    names = {"plant": [f"{b}[{i}]" for b in ("q", "dq", "v") for i in range(1, n + 1)]}
    if controller_v:
        names["controller"] = [f"v[{i}]" for i in range(1, n + 1)]
    return names


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b))) / max(1.0, float(np.max(np.abs(a))))


def _fmpy(fmus: dict[str, Path], time_grid: str, step: float):
    return simulate_loop(fmus["trajectory"], fmus["controller"], fmus["plant"], stop_time=STOP, step=step,
                         order="delayed", time_grid=time_grid)


def _joints(ssp: Path) -> tuple[int, float]:
    root, _ = read_ssd(ssp)
    v = [c.get("endConnector") for c in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)
         if c.get("endElement") == "plant"]
    step = float(root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/"
                           "osp:FixedStepAlgorithm", NS).get("baseStepSize"))
    return len(v), step


@pytest.mark.parametrize("controller", list(LOOPS))
def test_libcosim_loads_the_ssp_and_matches_fmpy(controller, tmp_path):
    pytest.importorskip("libcosimpy")
    ssp, fmus = _paths(controller)
    n, step = _joints(ssp)
    step_ns = round(step * NS_PER_S)
    n_steps = round(STOP / step)
    out = tmp_path / "libcosim.npz"
    proc = _child("libcosim", ssp, out, {"stop_ns": n_steps * step_ns, "names": _names(n)})
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out) as z:
        t_ns, steps, current = z["time_ns"], z["steps"], int(z["current_time"])
        slaves = json.loads(str(z["slaves"]))
        lc = {k[2:]: z[k] for k in z.files if k.startswith("v:")}
    assert sorted(slaves) == sorted(ROLES)
    # the step came from the .ssd's annotation: n_steps + 1 samples at k * step_ns
    assert current == n_steps * step_ns
    np.testing.assert_array_equal(steps, np.arange(n_steps + 1))
    np.testing.assert_array_equal(t_ns, np.arange(n_steps + 1) * step_ns)

    fm = _fmpy(fmus, "ns", step)
    np.testing.assert_array_equal(fm.time, t_ns / NS_PER_S)
    diffs = {}
    for i in range(1, n + 1):
        for key in (f"plant.q[{i}]", f"plant.dq[{i}]", f"controller.v[{i}]"):
            diffs[key] = _rel(fm[key], lc[key])
        observed = lc[f"plant.v[{i}]"]
        as_set = np.append(observed[1:], lc[f"controller.v[{i}]"][-1])  # read back one step late
        diffs[f"plant.v[{i}]"] = _rel(fm[f"plant.v[{i}]"], as_set)
    worst = max(diffs, key=diffs.get)
    assert diffs[worst] <= TOL, f"{worst}: {diffs[worst]:.3e}"
    assert np.max(np.abs(fm.vector("plant", "q"))) > 1e-3  # the loop moved the robot


@pytest.fixture(scope="module")
def ecos_ok():
    proc = _child("ecos-check", Path("-"), Path("-"), {})
    if proc.returncode != 0:
        pytest.skip(f"ecospy does not load: {proc.stderr.strip()[-500:]}")


@pytest.mark.parametrize("controller", list(LOOPS))
def test_ecos_loads_the_ssp_and_matches_fmpy(controller, tmp_path, ecos_ok):
    ssp, fmus = _paths(controller)
    n, step = _joints(ssp)
    n_steps = round(STOP / step)
    out = tmp_path / "ecos.npz"
    proc = _child("ecos", ssp, out, {"step": step, "n_steps": n_steps, "names": _names(n, controller_v=False)})
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-3000:]
    with np.load(out) as z:
        t = z["time"]
        ec = {k[2:]: z[k] for k in z.files if k.startswith("v:")}
    expected_t = np.empty(n_steps + 1)  # ecos's clock: t_k+1 = t_k + h
    expected_t[0] = 0.0
    for k in range(n_steps):
        expected_t[k + 1] = expected_t[k] + step
    np.testing.assert_array_equal(t, expected_t)
    for arr in ec.values():
        assert np.all(np.isfinite(arr))  # ecos ignores FMI statuses; a failing FMU would freeze or NaN

    fm = _fmpy(fmus, "float", step)
    assert np.max(np.abs(fm.time - t)) <= 1e-12
    diffs = {}
    for i in range(1, n + 1):
        for key in (f"plant.q[{i}]", f"plant.dq[{i}]", f"plant.v[{i}]"):
            diffs[key] = _rel(fm[key], ec[key])
    worst = max(diffs, key=diffs.get)
    assert diffs[worst] <= TOL, f"{worst}: {diffs[worst]:.3e}"
    assert np.max(np.abs(fm.vector("plant", "q"))) > 1e-3
