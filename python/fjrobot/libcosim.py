"""The same closed loop as `cosim.simulate_loop`, coupled by libcosim (libcosimpy) instead of fmpy.

Three slaves, "trajectory", "controller", "plant", connected by the FMI variable names of docs/MODEL.md §7
exactly as cosim.py wires them (`ssp.loop_connections`: read from the SSP build-fmu writes):

    controller input X  <- trajectory output X if the trajectory has one, else plant output X
    plant input v[i]    <- controller output v[i]

Parameters are set with libcosim's initial values (`cosim_execution_set_*_initial_value`), with
the same array shorthands and type checks as cosim.py (`{"alpha": [200, 600, 500, 400]}`, see
`wiring.settable_values`). Times are integer nanoseconds (the step must be a whole number of ns).
The loop runs with libcosim's fixed-step algorithm; a time-series observer records every Real
variable of every slave at every step, and the result is returned as a `cosim.CosimResult` with
the same keys and recording rules as the fmpy master's "delayed" order:

- "<role>.<output>" at row k: the value libcosim read after the step to t_k (row 0: after
  initialisation);
- "<role>.<input>" at row k: the value the master *set* at t_k, i.e. the one the FMU holds over
  [t_k, t_k+1). libcosim's observer reads inputs back after a step, so the input set at t_k is
  observed at step k+1; row k takes the observation of step k+1, and the last row the value
  transferred after the last step (the connected output at t_N). `info["input_check"]` holds the
  largest difference between these and the connected outputs they came from (0 for a pure
  Jacobi exchange).

Exchange semantics, compared with cosim.py "delayed" (see also `semantics_note()`):

- Steps: libcosim steps every slave from t_k to t_k+1 with the inputs it transferred after the
  previous step, then reads all outputs and transfers them (Jacobi: one step of delay through the
  controller's direct feedthrough). cosim.py's "delayed" order does the same.
- Clock: libcosim keeps time in integer nanoseconds and calls doStep(t_k, t_k+1 - t_k) with
  t_k = k*h_ns / 1e9 computed in double, so the step handed to the FMUs varies by an ulp
  (0.0009999999999999992, 0.0010000000000000009, ... for h = 1 ms) and t_k differs from
  k*0.001 in about one point of seven. cosim.py's default float grid (t_k = k*h, step h) therefore
  differs from libcosim by rounding only; amplified by the stiff, almost undamped joint-4 link
  mode this shows as ~1e-12 in dq[4] and ~1e-8 in ddq[4] after 2 s. With
  `simulate_loop(..., order="delayed", time_grid="ns")` the fmpy loop uses libcosim's clock and
  the two agree bit for bit on the project's FMUs (tests/python/test_libcosim.py).
- Initialisation: libcosim sets the start values in the instantiated state, enters
  initialisation mode, runs N = 3 rounds of {set inputs, read outputs, transfer} *in
  initialisation mode*, exits initialisation mode, reads the outputs once more and transfers them
  without re-evaluating the controller. The plant therefore holds over [t_0, t_1) the controller's
  v computed in initialisation mode from the plant outputs of initialisation mode. cosim.py
  computes its t_0 exchange after exitInitializationMode in dependency order. Both give the same
  v_0 if each FMU's outputs in initialisation mode already equal its outputs after exiting it
  (the FMU computes its initial state from its parameters when they are set); with the project's
  defaults (zero initial state, yhat(0) = 0, u_0 = 0) v_0 = 0 either way.
"""

from __future__ import annotations

import ctypes
import time as _time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from . import presets
from .cosim import CosimResult, scenario_fmus
from .ssp import loop_connections, loop_ssp
from .wiring import ROLES, CosimError, ModelDesc, settable_values

__all__ = ["simulate_loop_libcosim", "run_scenario_libcosim", "semantics_note", "load_npz", "NS"]

NS = 1_000_000_000


def semantics_note() -> str:
    return __doc__.split("Exchange semantics", 1)[1].split("\n", 1)[1].strip()


def _to_ns(t: float, what: str) -> int:
    ns = int(round(float(t) * NS))
    if abs(ns - float(t) * NS) > 1e-3:
        raise CosimError(f"{what} = {t!r} s is not a whole number of nanoseconds")
    return ns


def _get_real_samples_fn():
    from libcosimpy._internal import libcosimc

    f = libcosimc().cosim_observer_slave_get_real_samples
    f.restype = ctypes.c_int64
    f.argtypes = [
        ctypes.c_void_p,
        ctypes.c_int,
        ctypes.c_uint32,
        ctypes.c_int64,
        ctypes.c_size_t,
        ctypes.POINTER(ctypes.c_double),
        ctypes.POINTER(ctypes.c_int64),
        ctypes.POINTER(ctypes.c_int64),
    ]
    return f


def simulate_loop_libcosim(
    trajectory_fmu: str | Path,
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    *,
    stop_time: float = 15.0,
    step: float | None = None,
    trajectory_params: Mapping[str, Any] | None = None,
    controller_params: Mapping[str, Any] | None = None,
    plant_params: Mapping[str, Any] | None = None,
    progress: Callable[[float, float], None] | None = None,
    chunk_steps: int = 500,
    log_level: str = "WARNING",
    ssp: str | Path | None = None,
    preset: str | None = None,
) -> CosimResult:
    """Run the closed loop in libcosim from 0 to stop_time with communication step `step`.

    Returns a CosimResult (order "libcosim") with every Real variable of the three FMUs, keys as
    in cosim.py. progress(t, t_stop) is called between chunks of `chunk_steps` steps (the loop
    itself runs inside libcosim: cosim_execution_simulate_until).

    preset: a named parameter set of the SSP (presets.py), as in cosim.simulate_loop: its values
    under controller_params, its step unless `step` is given (default 1 ms).
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    ssp = ssp if ssp is not None else loop_ssp(controller_fmu)
    controller_params, step = presets.resolve(ssp, preset, controller_params, step)

    log_output_level(getattr(CosimLogLevel, log_level))
    h_ns, n_steps = _steps_ns(step, stop_time)
    wall0 = _time.perf_counter()
    paths = {"trajectory": Path(trajectory_fmu), "controller": Path(controller_fmu), "plant": Path(plant_fmu)}
    desc = {role: ModelDesc(p, role) for role, p in paths.items()}
    connections = loop_connections(ssp if ssp is not None else loop_ssp(controller_fmu), desc)

    execution = CosimExecution.from_step_size(step_size=h_ns)
    slaves: dict[str, Any] = {}
    observer = None
    try:
        index = _add_slaves(execution, slaves, paths, desc, connections)
        params = {"trajectory": trajectory_params, "controller": controller_params, "plant": plant_params}
        _set_initial_values(execution, index, desc, params)
        observer, observed = _observe_all(execution, index, desc, n_steps)
        t_setup_end = _time.perf_counter()
        _simulate(execution, n_steps, h_ns, chunk_steps, progress)
        t_sim_end = _time.perf_counter()
        times, raw = _read_samples(observer, observed, index, desc, n_steps, h_ns)
        t_read_end = _time.perf_counter()
    finally:
        del observer
        del execution
        slaves.clear()
    t_teardown_end = _time.perf_counter()
    values, input_check = _as_recorded(raw, desc, connections)
    sim_wall = t_sim_end - t_setup_end
    return CosimResult(
        time=times / NS,
        values=values,
        order="libcosim",
        step=h_ns / NS,
        wall_time=_time.perf_counter() - wall0,
        info={
            "fmus": {role: str(p) for role, p in paths.items()},
            "connections": [f"{s}.{sn} -> {d}.{dn}" for s, sn, d, dn in connections],
            "n_steps": int(n_steps),
            "simulation_wall_time": sim_wall,
            "timing": {"setup": t_setup_end - wall0, "simulate": sim_wall, "read_samples": t_read_end - t_sim_end,
                       "teardown": t_teardown_end - t_read_end},
            "input_check": input_check,
        },
    )


def _steps_ns(step: float, stop_time: float) -> tuple[int, int]:
    """(h in ns, number of steps); CosimError unless both are whole ns and stop is k h, k >= 1."""
    h_ns = _to_ns(step, "step")
    if h_ns <= 0:
        raise CosimError(f"step must be positive, got {step!r}")
    stop_ns = _to_ns(stop_time, "stop_time")
    if stop_ns % h_ns:
        raise CosimError(f"stop_time {stop_time} is not a whole number of steps {step}")
    n_steps = stop_ns // h_ns
    if n_steps < 1:
        raise CosimError("need at least one step")
    return h_ns, n_steps


def _add_slaves(execution: Any, slaves: dict[str, Any], paths: Mapping[str, Path], desc: Mapping[str, ModelDesc],
                connections: Sequence[tuple[str, str, str, str]]) -> dict[str, int]:
    """Add the three FMUs (kept alive in `slaves`) and connect them; role -> slave index."""
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy._internal import get_last_error_message

    index: dict[str, int] = {}
    for role in ROLES:
        slaves[role] = CosimLocalSlave(fmu_path=str(paths[role].resolve()), instance_name=role)
        idx = execution.add_local_slave(local_slave=slaves[role])
        if idx < 0:
            raise CosimError(f"libcosim could not add {paths[role]}: {get_last_error_message()}")
        index[role] = idx
    for src, sn, dst, dn in connections:
        rc = execution.connect_real_variables(index[src], desc[src].vr(sn), index[dst], desc[dst].vr(dn))
        if rc != 0:
            raise CosimError(f"libcosim: cannot connect {src}.{sn} -> {dst}.{dn}: {get_last_error_message()}")
    return index


def _set_initial_values(execution: Any, index: Mapping[str, int], desc: Mapping[str, ModelDesc],
                        params: Mapping[str, Mapping[str, Any] | None]) -> None:
    from libcosimpy._internal import get_last_error_message

    for role in ROLES:
        for v, value in settable_values(desc[role], params[role]):
            if v.type == "Real":
                ok = execution.real_initial_value(index[role], v.valueReference, value)
            elif v.type in ("Integer", "Enumeration"):
                ok = execution.integer_initial_value(index[role], v.valueReference, value)
            elif v.type == "Boolean":
                ok = execution.boolean_initial_value(index[role], v.valueReference, value)
            else:
                ok = execution.string_initial_value(index[role], v.valueReference, value)
            if not ok:
                raise CosimError(f"libcosim: cannot set {role}.{v.name} = {value!r}: {get_last_error_message()}")


def _observe_all(execution: Any, index: Mapping[str, int], desc: Mapping[str, ModelDesc],
                 n_steps: int) -> tuple[Any, dict[str, list[str]]]:
    """A time-series observer of every Real variable, every step."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message

    observer = CosimObserver.create_time_series(buffer_size=n_steps + 2)
    if not execution.add_observer(observer=observer):
        raise CosimError(f"libcosim: cannot add observer: {get_last_error_message()}")
    observed = {role: desc[role].real_names() for role in desc}
    for role, names in observed.items():
        for nm in names:
            if not observer.start_time_series(index[role], desc[role].vr(nm), CosimVariableType.REAL):
                raise CosimError(f"libcosim: cannot observe {role}.{nm}: {get_last_error_message()}")
    return observer, observed


def _simulate(execution: Any, n_steps: int, h_ns: int, chunk_steps: int,
              progress: Callable[[float, float], None] | None) -> None:
    from libcosimpy._internal import get_last_error_message

    t_stop = n_steps * h_ns / NS
    if progress is not None:
        progress(0.0, t_stop)
    done = 0
    chunk = max(1, int(chunk_steps))
    while done < n_steps:
        k = min(n_steps, done + chunk)
        if not execution.simulate_until(target_time=k * h_ns):
            raise CosimError(f"libcosim simulation failed before t = {k * h_ns / NS} s: {get_last_error_message()}")
        done = k
        if progress is not None:
            progress(done * h_ns / NS, t_stop)
    status = execution.status()
    if status.current_time != n_steps * h_ns:
        raise CosimError(f"libcosim stopped at {status.current_time} ns, expected {n_steps * h_ns}")


def _read_samples(observer: Any, observed: Mapping[str, list[str]], index: Mapping[str, int],
                  desc: Mapping[str, ModelDesc], n_steps: int, h_ns: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(time points in ns, "<role>.<name>" -> the observed samples t_0..t_N)."""
    get_samples = _get_real_samples_fn()
    n_pts = n_steps + 1
    buf = np.empty(n_pts, dtype=np.float64)
    steps_buf = np.empty(n_pts, dtype=np.int64)
    times_buf = np.empty(n_pts, dtype=np.int64)
    obs_ptr = ctypes.cast(observer.ptr(), ctypes.c_void_p)
    raw: dict[str, np.ndarray] = {}
    times = None
    for role, names in observed.items():
        for nm in names:
            got = get_samples(
                obs_ptr, index[role], desc[role].vr(nm), 0, n_pts,
                buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                steps_buf.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
                times_buf.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
            )
            if got != n_pts or not np.array_equal(steps_buf, np.arange(n_pts)):
                raise CosimError(f"libcosim observer returned {got} samples of {role}.{nm}, expected {n_pts}")
            if times is None:
                times = times_buf.copy()
            raw[f"{role}.{nm}"] = buf.copy()
    assert times is not None
    if not np.array_equal(times, np.arange(n_pts, dtype=np.int64) * h_ns):
        raise CosimError("libcosim observer time points are not k*h")
    return times, raw


def _as_recorded(raw: Mapping[str, np.ndarray], desc: Mapping[str, ModelDesc],
                 connections: Sequence[tuple[str, str, str, str]]) -> tuple[dict[str, np.ndarray], float]:
    """The samples with cosim.py's recording rules (inputs as set at t_k), and the largest
    difference between an input as set and its source (0 for a consistent exchange)."""
    inputs = {(dst, dn): (src, sn) for src, sn, dst, dn in connections}
    values: dict[str, np.ndarray] = {}
    input_check = 0.0
    for key, arr in raw.items():
        role, nm = key.split(".", 1)
        causality = desc[role].vars[nm].causality
        if causality == "input":
            if (role, nm) not in inputs:
                continue  # unconnected inputs (phi) are not recorded, as in cosim.py without phi
            src = raw["{}.{}".format(*inputs[(role, nm)])]
            as_set = np.empty_like(arr)
            as_set[:-1] = arr[1:]  # set at t_k, read back after the step to t_k+1
            as_set[-1] = src[-1]  # transferred after the last step
            input_check = max(input_check, float(np.max(np.abs(as_set - src))))
            values[key] = as_set
        else:
            values[key] = arr  # outputs; parameters, calculated parameters, locals: as observed
    return values, input_check


def run_scenario_libcosim(controller: str = "dafc", fmu_dir: str | Path | None = None, plant: str = "Plant",
        **kwargs: Any) -> CosimResult:
    """simulate_loop_libcosim with Trajectory.fmu, Dafc.fmu or Mfpic.fmu, `<plant>.fmu` (default Plant.fmu) from fmu_dir."""
    return simulate_loop_libcosim(*scenario_fmus(controller, fmu_dir, plant), **kwargs)


def _main(argv: Sequence[str] | None = None) -> int:
    """python -m fjrobot.libcosim [--fmu-dir D] [--controller dafc|mfpic] [--stop-time T] [--step H] [--preset NAME]
    [--trajectory-params JSON] [--controller-params JSON] [--plant-params JSON] [--npz FILE]:
    run the loop in libcosim (in its own process, as the tests and the bench do) and print the
    wall times as JSON; --npz also saves time and every value."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m fjrobot.libcosim", description=_main.__doc__)
    ap.add_argument("--fmu-dir", default=None)
    ap.add_argument("--controller", default="dafc", choices=("dafc", "mfpic"))
    ap.add_argument("--stop-time", type=float, default=15.0)
    ap.add_argument("--step", type=float, default=None, help="default: the preset's, else 0.001")
    ap.add_argument("--preset", default=None, help="a named parameter set of the SSP (paper, stable, stable-0.2ms)")
    ap.add_argument("--trajectory-params", default=None, help="JSON object")
    ap.add_argument("--controller-params", default=None, help="JSON object")
    ap.add_argument("--plant-params", default=None, help="JSON object")
    ap.add_argument("--npz", default=None, help="write time and all values here")
    a = ap.parse_args(argv)
    js = lambda x: json.loads(x) if x else None  # noqa: E731
    res = run_scenario_libcosim(
        a.controller, a.fmu_dir, stop_time=a.stop_time, step=a.step,
        trajectory_params=js(a.trajectory_params), controller_params=js(a.controller_params),
        plant_params=js(a.plant_params), preset=a.preset,
    )
    if a.npz:
        np.savez(a.npz, time=res.time, **{"v:" + k: v for k, v in res.values.items()})
    print(json.dumps({"wall_time": res.wall_time, "simulation_wall_time": res.info["simulation_wall_time"],
                      "n_steps": res.info["n_steps"], "input_check": res.info["input_check"]}))
    return 0


def load_npz(path: str | Path) -> CosimResult:
    """The CosimResult saved by `python -m fjrobot.libcosim --npz` (order "libcosim")."""
    with np.load(path) as z:
        t = z["time"]
        values = {k[2:]: z[k] for k in z.files if k.startswith("v:")}
    return CosimResult(time=t, values=values, order="libcosim", step=float(t[1] - t[0]) if t.size > 1 else 0.0)


if __name__ == "__main__":
    raise SystemExit(_main())
