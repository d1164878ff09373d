"""The same closed loop as `cosim.simulate_loop`, coupled by ecos (ecospy) instead of fmpy.

Three model instances, "trajectory", "controller", "plant", connected by the FMI variable names
of docs/MODEL.md §7 exactly as cosim.py wires them (`ssp.loop_connections`: read from the SSP build-fmu writes):

    controller input X  <- trajectory output X if the trajectory has one, else plant output X
                           (DAFC: q_ref, dq_ref, q, dq; MFPIC also tau_s, dtheta_m)
    plant input v[i]    <- controller output v[i]
    plant input phi[i]  <- the constant `phi` argument, if given

Parameters (and a constant phi) go into an ecos parameter set ("ecos.py") that `init` applies
after enterInitializationMode, with the same array shorthands as cosim.py
(`{"alpha": [200, 600, 500, 400]}`); names and types are checked against the model description
first, as in cosim.py (`wiring.settable_values`; ecos itself only logs a warning for an unknown
name). The loop is ecos's `fixed_step_algorithm` (`EcosSimulation.step`); values are read with `EcosSimulation.get_real`
after init and after every step (`record_every`), and returned as a `cosim.CosimResult`
(order "ecos") with cosim.py's keys:

- "<role>.<output>" for every Real output of the three FMUs. For an output that is connected to
  an input, the value recorded is the one ecos passed on (read back from the connected input,
  see below), as cosim.py records "the value that was passed on". An output that is *not*
  connected is recorded as ecos's `get_real` returns it, which is the value read after the new
  inputs were set (see "Exchange semantics"); for such outputs with direct feedthrough (DAFC's
  e[i]) that is a different sample than cosim.py's "delayed" record; they are listed in
  `info["read_after_inputs"]`.
- "<role>.<input>" for every input the master sets (the connected ones and phi if given): the
  value read back from the FMU after the step, i.e. the one it holds over [t_k, t_k+1).
  `info["input_check"]` is the largest difference between a connected input and the source
  output recorded at the same row, over the sources without direct feedthrough (0 for ecos's
  Jacobi exchange).

Exchange semantics, compared with cosim.py "delayed" (see also `semantics_note()`):

- Steps: `simulation::step` first runs the algorithm, which for every instance (in parallel, TBB)
  applies pending sets, calls doStep(t_k, h) and reads the marked variables (fmi2GetReal); then
  every connection copies the value read into its sink's pending set; then every instance applies
  its sets and reads its variables again. The plant therefore holds over [t_k+1, t_k+2) the
  controller's v read right after the step to t_k+1, computed with the inputs of t_k (Jacobi, one
  step of delay), as in cosim.py's "delayed" order. The second read, after the sets, is what
  `get_real` returns: for direct-feedthrough outputs it is evaluated with the inputs of t_k+1,
  so ecos's own `get_real("controller::v[i]")` is *not* the v the plant got; ecos.py records
  the plant's input instead. (A connected output's passed-on value can only be had through the
  sink, or through a connection modifier called from ecos's threads.)
- Clock: ecos keeps time as a double and advances it by `t += h` (fixed_step_algorithm returns
  currentTime + stepSize), calling doStep(t_k, h) with the accumulated t_k: for h = 1 ms,
  t_2000 = 1.9999999999998905, not 2.0. cosim.py's float grid uses t_k = k*h (and its "ns" grid
  k*h_ns/1e9), so the trajectory is sampled at times differing by rounding (|dt| ~ 1e-13 s after
  2 s); the results then differ by ~1e-12 (checked to 1e-9 by tests/python/test_ecos.py). With a
  step that is a power of two (e.g. 2**-10 s) the accumulated sum is exact, both grids are the
  same doubles, and ecos and cosim.py "delayed" agree bit for bit (a copy of cosim.py with an
  accumulated grid, t_k+1 = t_k + h, also reproduces ecos bit for bit at h = 1 ms). ecos.py
  calls `step(n)` with the exact step count rather than `step_until(T)`, whose stopping rule
  on the accumulated clock is ecos's business.
- Initialisation (from ecos's simulation.cpp, consistent with the tests' non-trivial starts):
  ecos enters initialisation mode for every instance (setupExperiment(start) first), queues the
  parameter set, then runs (number of instances) rounds of
  {apply sets, read, transfer} in initialisation mode, exits initialisation mode, reads, transfers
  once more, applies the sets and reads. The plant thus holds over [t_0, t_1) the controller's
  v read after exitInitializationMode, computed with the inputs transferred from the other FMUs'
  outputs in initialisation mode; cosim.py computes v_0 after exitInitializationMode in
  dependency order. Both give the same v_0 when each FMU's outputs in initialisation mode equal
  its outputs after exiting it, as for the project's FMUs (the same condition as for libcosim,
  see libcosim.py).
- Errors: ecos 0.7.2 ignores the status of every FMI call. An FMU that rejects a parameter
  (fmi2SetInteger -> fmi2Error, e.g. the plant's integration_method = 7) goes to its Error state,
  and ecos still returns True from init, then steps it (each fmi2DoStep -> fmi2Error) with the
  time advancing and the outputs frozen at their last values; the only trace is a *debug* log
  line "[<fmu>] fmi2Error fmi2DoStep: ..." on stdout. ecospy's `step` returns only the new
  time. ecos.py therefore runs ecos at log level "debug" with stdout captured and raises on any
  such line (`check_fmi_status`), and also checks that the time advanced by n*h and that every
  recorded value is finite.
- Output: ecos's CSV writer formats reals with std::to_string (6 decimals), too coarse for a
  comparison, so ecos.py reads the values with get_real instead.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import sys
import tempfile
import time as _time
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from . import presets
from .cosim import CosimResult, scenario_fmus
from .ssp import loop_connections, loop_ssp
from .wiring import (
    ROLES,
    CosimError,
    ModelDesc,
    indexed_names,
    phi_function,
    positive_step,
    settable_values,
    whole_steps,
)

__all__ = ["simulate_loop_ecos", "run_scenario_ecos", "semantics_note", "load_npz", "ecos_available"]

PARAMETER_SET = "ecos.py"


def semantics_note() -> str:
    return __doc__.split("Exchange semantics", 1)[1].split("\n", 1)[1].strip()


def ecos_available() -> tuple[bool, str]:
    """(True, version) if ecospy imports and its native library loads (it needs libtbb12),
    else (False, reason). Loads no FMU."""
    try:
        from ecospy import EcosLib
    except ImportError as exc:  # also OSError from CDLL (missing libtbb.so.12)
        return False, f"ecospy not importable: {exc}"
    except OSError as exc:
        return False, f"ecospy's native library does not load: {exc}"
    return True, repr(EcosLib.version())


# how ecos 0.7.2 logs a non-OK FMI status: "[<fmu path>] fmi2Error fmi2DoStep: <message>" (debug level)
_FMI_BAD_STATUS = re.compile(r"\] (fmi2Error|fmi2Fatal|fmi2Discard) ")
_ECOS_LOG_LINE = re.compile(r"^\[[^\]]*\] \[ecos\] \[(?P<level>\w+)\] ")


@contextlib.contextmanager
def _captured_stdout_fd(sink: list[str]) -> Iterator[None]:
    """Redirect file descriptor 1 (where ecos's spdlog logger writes) to a temporary file; on exit
    restore it and append the captured lines to `sink`."""
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            libc.fflush(None)
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            sink.extend(tmp.read().decode("utf-8", "replace").splitlines())


def _replay(lines: Sequence[str]) -> None:
    """Write back what the capture swallowed, except blank lines and ecos's debug/trace lines
    (the FMI error lines among those go into the CosimError)."""
    keep = [ln for ln in lines
            if ln.strip() and not ((m := _ECOS_LOG_LINE.match(ln)) and m.group("level") in ("debug", "trace"))]
    if keep:
        sys.stdout.write("\n".join(keep) + "\n")
        sys.stdout.flush()


def simulate_loop_ecos(
    trajectory_fmu: str | Path,
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    *,
    stop_time: float = 15.0,
    step: float | None = None,
    trajectory_params: Mapping[str, Any] | None = None,
    controller_params: Mapping[str, Any] | None = None,
    plant_params: Mapping[str, Any] | None = None,
    phi: Any = None,
    record_every: int = 1,
    progress: Callable[[float, float], None] | None = None,
    log_level: str = "warn",
    check_fmi_status: bool = True,
    ssp: str | Path | None = None,
    preset: str | None = None,
) -> CosimResult:
    """Run the closed loop in ecos from 0 to stop_time with communication step `step`.

    phi: None or a constant (scalar or n values) for the plant's phi[i] inputs. record_every:
    read the values every that many steps (the steps in between run inside ecos with one
    `step(n)` call; the last row is always t_N). Returns a CosimResult (order "ecos"), keys and
    recording rules in the module docstring; time = ecos's accumulated clock.

    check_fmi_status: ecos ignores the status of every FMI call (an FMU that returns fmi2Error
    from fmi2SetInteger, fmi2ExitInitializationMode or fmi2DoStep leaves init() True and the loop
    running on frozen values) and reports it only as a *debug* log line on stdout. With True
    (default), the log level is "debug" for the run, file descriptor 1 is redirected to a
    temporary file while ecos runs, and any fmi2Error/fmi2Fatal/fmi2Discard line raises
    CosimError; the captured output, less ecos's debug lines, is written back to stdout. With
    False, nothing is redirected and `log_level` applies.
    preset: a parameter set of the SSP, as in cosim.simulate_loop.
    """
    from ecospy import EcosLib

    EcosLib.set_log_level("debug" if check_fmi_status else log_level)
    ssp = ssp if ssp is not None else loop_ssp(controller_fmu)
    controller_params, step = presets.resolve(ssp, preset, controller_params, step)
    h = positive_step(step)
    n_steps = whole_steps(float(stop_time), h)
    if n_steps is None or n_steps < 1:
        raise CosimError(f"stop_time {stop_time} is not a positive whole number of steps {h}")
    every = max(1, int(record_every))

    wall0 = _time.perf_counter()
    paths = {"trajectory": Path(trajectory_fmu), "controller": Path(controller_fmu), "plant": Path(plant_fmu)}
    desc = {role: ModelDesc(p, role) for role, p in paths.items()}
    connections = loop_connections(ssp if ssp is not None else loop_ssp(controller_fmu), desc)
    params = {"trajectory": trajectory_params, "controller": controller_params, "plant": plant_params}
    entries, phi_set = _entries(desc, params, phi)
    plan = _ReadPlan(desc, connections, phi_set)

    n_rows = n_steps // every + (1 if n_steps % every else 0) + 1
    data = np.empty((n_rows, len(plan.read)))
    times = np.empty(n_rows)
    log_lines: list[str] = []
    capture = _captured_stdout_fd(log_lines) if check_fmi_status else contextlib.nullcontext()
    try:
        with capture:
            t_setup_end, t_sim_end = _run(paths, connections, entries, h, n_steps, every, plan, data, times, progress)
    finally:
        if check_fmi_status:
            _replay(log_lines)  # also when ecos.py raised: keep what ecos said
    t_teardown_end = _time.perf_counter()
    if check_fmi_status:
        _check_fmi_status(log_lines)
    _check_run(times, data, plan.read, n_steps, h)
    values, input_check = plan.assemble(data)
    sim_wall = t_sim_end - t_setup_end
    info = {
        "time_grid": "accumulated",
        "fmus": {role: str(p) for role, p in paths.items()},
        "connections": [f"{s}.{sn} -> {d}.{dn}" for s, sn, d, dn in connections],
        "n_steps": n_steps, "record_every": every, "simulation_wall_time": sim_wall,
        "timing": {"setup": t_setup_end - wall0, "simulate": sim_wall, "teardown": t_teardown_end - t_sim_end},
        "input_check": input_check, "read_after_inputs": plan.read_after_inputs(),
        "ecos_version": repr(EcosLib.version()),
    }
    return CosimResult(time=times, values=values, order="ecos", step=h, wall_time=_time.perf_counter() - wall0, info=info)


def _entries(desc: Mapping[str, ModelDesc], params: Mapping[str, Mapping[str, Any] | None],
             phi: Any) -> tuple[dict[str, Any], list[str]]:
    """The parameter set ("role::name" -> value), with a constant phi; and the phi inputs set."""
    entries: dict[str, Any] = {}
    for role in ROLES:
        entries.update({f"{role}::{v.name}": value for v, value in settable_values(desc[role], params[role])})
    phi_set: list[str] = []
    if phi is not None:
        if callable(phi):
            raise CosimError("ecos.py supports a constant phi only (no per-step input from Python)")
        phi_set = indexed_names(desc["plant"].names("input"), "phi")
        for nm, val in zip(phi_set, phi_function(phi, phi_set)(0.0)):
            entries[f"plant::{nm}"] = float(val)
    return entries, phi_set


class _ReadPlan:
    """What is read from ecos and how it is recorded: every output that is not passed on through a
    feedthrough, and every input (a passed-on feedthrough output is recorded as its sink's input)."""

    def __init__(self, desc: Mapping[str, ModelDesc], connections: Sequence[tuple[str, str, str, str]],
                 phi_set: Sequence[str]) -> None:
        self.desc, self.connections = desc, connections
        self.sink_of = {(s, sn): (d, dn) for s, sn, d, dn in connections}
        self.rec_inputs = [(d, dn) for _, _, d, dn in connections] + [("plant", nm) for nm in phi_set]
        self.rec_outputs = [(role, nm) for role in ROLES for nm in desc[role].names("output")]
        self.read = [(role, nm) for role, nm in self.rec_outputs
                     if not ((role, nm) in self.sink_of and nm in desc[role].feedthrough)] + self.rec_inputs
        self.ids = [f"{role}::{nm}".encode() for role, nm in self.read]
        self.col = {key: j for j, key in enumerate(self.read)}

    def assemble(self, data: np.ndarray) -> tuple[dict[str, np.ndarray], float]:
        values: dict[str, np.ndarray] = {}
        for role, nm in self.rec_outputs:
            key = (role, nm) if (role, nm) in self.col else self.sink_of[(role, nm)]
            values[f"{role}.{nm}"] = data[:, self.col[key]].copy()
        for role, nm in self.rec_inputs:
            values[f"{role}.{nm}"] = data[:, self.col[(role, nm)]].copy()
        input_check = 0.0
        for s, sn, d, dn in self.connections:
            if sn not in self.desc[s].feedthrough:
                input_check = max(input_check, float(np.max(np.abs(values[f"{d}.{dn}"] - values[f"{s}.{sn}"]))))
        return values, input_check

    def read_after_inputs(self) -> list[str]:
        return sorted(f"{role}.{nm}" for role, nm in self.rec_outputs
                      if nm in self.desc[role].feedthrough and (role, nm) not in self.sink_of)


def _run(paths: Mapping[str, Path], connections: Sequence[tuple[str, str, str, str]], entries: Mapping[str, Any],
         h: float, n_steps: int, every: int, plan: _ReadPlan, data: np.ndarray, times: np.ndarray,
         progress: Callable[[float, float], None] | None) -> tuple[float, float]:
    """Build, initialise and step the ecos simulation, sampling into data/times; returns the wall
    clock at the end of the set-up and of the stepping."""
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    ss = sim = None
    try:
        ss = EcosSimulationStructure()
        for role in ROLES:
            ss.add_model(role, str(paths[role].resolve()))
        for s, sn, d, dn in connections:
            ss.make_real_connection(f"{s}::{sn}", f"{d}::{dn}")
        if entries and not ss.add_parameter_set(PARAMETER_SET, entries):
            raise CosimError(f"ecos: cannot add the parameter set: {EcosLib.get_last_error()}")
        sim = EcosSimulation(structure=ss, step_size=h)  # raises with ecos's message (e.g. bad connection)
        if not sim.init(0.0, PARAMETER_SET if entries else None):
            raise CosimError(f"ecos: init failed: {EcosLib.get_last_error()}")
        get_real = sim._get_real  # the bound C function, called with pre-encoded identifiers
        handle = sim.sim
        buf = ctypes.c_double()
        ref = ctypes.byref(buf)

        def sample(row: int) -> None:
            out = data[row]
            for j, ident in enumerate(plan.ids):
                if not get_real(handle, ident, ref):
                    raise CosimError(f"ecos: cannot read {ident.decode()}: {EcosLib.get_last_error()}")
                out[j] = buf.value
            times[row] = sim.get_time()

        t_setup_end = _time.perf_counter()
        sample(0)
        t_stop_nominal = n_steps * h
        if progress is not None:
            progress(0.0, t_stop_nominal)
        done, row = 0, 0
        while done < n_steps:
            k = min(every, n_steps - done)
            sim.step(k)
            done += k
            row += 1
            sample(row)
            if progress is not None:
                progress(times[row], t_stop_nominal)
        t_sim_end = _time.perf_counter()
        sim.terminate()
        return t_setup_end, t_sim_end
    finally:
        if sim is not None:
            sim.free()
        if ss is not None:
            ss.free()


def _check_fmi_status(log_lines: Sequence[str]) -> None:
    bad_status = [ln for ln in log_lines if _FMI_BAD_STATUS.search(ln)]
    if bad_status:
        more = f" (+{len(bad_status) - 5} more)" if len(bad_status) > 5 else ""
        raise CosimError("an FMU returned a non-OK status under ecos (which ignores it):\n  "
                         + "\n  ".join(bad_status[:5]) + more)


def _check_run(times: np.ndarray, data: np.ndarray, read: Sequence[tuple[str, str]], n_steps: int, h: float) -> None:
    expected_t = 0.0
    for _ in range(n_steps):
        expected_t += h  # ecos's clock
    if times[-1] != expected_t:
        raise CosimError(f"ecos stopped at t = {times[-1]!r}, expected {expected_t!r} after {n_steps} steps")
    bad = [read[j] for j in range(len(read)) if not np.all(np.isfinite(data[:, j]))]
    if bad:
        raise CosimError(f"ecos: non-finite values in {bad[:5]} (a failing doStep is not reported by ecospy)")


def run_scenario_ecos(controller: str = "dafc", fmu_dir: str | Path | None = None, plant: str = "Plant",
        **kwargs: Any) -> CosimResult:
    """simulate_loop_ecos with Trajectory.fmu, Dafc.fmu or Mfpic.fmu, `<plant>.fmu` (default Plant.fmu) from fmu_dir."""
    return simulate_loop_ecos(*scenario_fmus(controller, fmu_dir, plant), **kwargs)


def load_npz(path: str | Path) -> CosimResult:
    """The CosimResult saved by `python -m fjrobot.ecos --npz` (order "ecos"; info from the JSON)."""
    import json

    with np.load(path) as z:
        t = z["time"]
        values = {k[2:]: z[k] for k in z.files if k.startswith("v:")}
        info = json.loads(str(z["info"])) if "info" in z.files else {}
    return CosimResult(time=t, values=values, order="ecos", step=float(info.get("step", t[1] - t[0])), info=info)


def _main(argv: Sequence[str] | None = None) -> int:
    """python -m fjrobot.ecos [--fmu-dir D] [--controller dafc|mfpic] [--stop-time T] [--step H]
    [--trajectory-params JSON] [--controller-params JSON] [--plant-params JSON] [--phi JSON]
    [--record-every K] [--npz FILE]: run the loop in ecos (in its own process, as the tests do:
    ecos loads the FMUs with its own logger) and print the wall times and checks as JSON;
    --npz also saves time and every value. `--check` only reports whether ecospy loads."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m fjrobot.ecos", description=_main.__doc__)
    ap.add_argument("--check", action="store_true", help="print {ok, detail} about ecospy and exit")
    ap.add_argument("--fmu-dir", default=None)
    ap.add_argument("--controller", default="dafc", choices=("dafc", "mfpic"))
    ap.add_argument("--stop-time", type=float, default=15.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--trajectory-params", default=None, help="JSON object")
    ap.add_argument("--controller-params", default=None, help="JSON object")
    ap.add_argument("--plant-params", default=None, help="JSON object")
    ap.add_argument("--phi", default=None, help="JSON number or list (constant)")
    ap.add_argument("--record-every", type=int, default=1)
    ap.add_argument("--npz", default=None, help="write time and all values here")
    a = ap.parse_args(argv)
    if a.check:
        ok, detail = ecos_available()
        print(json.dumps({"ok": ok, "detail": detail}))
        return 0
    js = lambda x: json.loads(x) if x else None  # noqa: E731
    res = run_scenario_ecos(
        a.controller, a.fmu_dir, stop_time=a.stop_time, step=a.step,
        trajectory_params=js(a.trajectory_params), controller_params=js(a.controller_params),
        plant_params=js(a.plant_params), phi=js(a.phi), record_every=a.record_every,
    )
    summary = {k: res.info[k] for k in ("simulation_wall_time", "n_steps", "input_check", "read_after_inputs",
                                        "ecos_version", "time_grid", "record_every")}
    summary["wall_time"] = res.wall_time
    summary["step"] = res.step
    if a.npz:
        np.savez(a.npz, time=res.time, info=json.dumps(summary), **{"v:" + k: v for k, v in res.values.items()})
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())
