"""Closed-loop co-simulation of Trajectory -> controller (DAFC or MFPIC) -> plant on fmpy.

Three FMI 2.0 co-simulation FMUs, one `fmpy.fmi2.FMU2Slave` each, or the three FMI 3.0 ones
(`fmi_version=3`: <Name>-fmi3.fmu, one `fmpy.fmi3.FMU3Slave` each, array variables read and
written whole with fmi3GetFloat64/fmi3SetFloat64), coupled by the FMI variable names of
docs/MODEL.md §7 (under FMI 3.0 the names of the elements: "v[1]" is element 1 of the array v):

    controller input X  <- trajectory output X if the trajectory has one, else plant output X
                           (DAFC: q_ref, dq_ref, q, dq; MFPIC also tau_s, dtheta_m)
    plant input v[i]    <- controller output v[i]
    plant input phi[i]  <- the `phi` argument (constant or a function of time), if given

Orders (`order=`):

"sample-hold"  exact sampled loop, no added delay. At each t_k: read the trajectory's and the
               plant's outputs, set the controller's inputs, read the controller's v (direct
               feedthrough), set the plant's v; then doStep(t_k, h) on all three.
"delayed"      values are exchanged only between steps (Jacobi, like libcosim and ecos): after
               every FMU has stepped to t_{k+1}, all outputs are read first, then all inputs are
               set. The v the plant holds over [t_{k+1}, t_{k+2}) is then the controller's output
               at t_{k+1} computed with the inputs of t_k: one step of delay. At t_0 the exchange is
               done in dependency order (as libcosim's initialisation iterations converge to), so
               both orders start from the same consistent values.

Recorded, at every communication point t_0..t_N (row k = t_k, N = (stop - start)/h):
"<role>.<name>" for every Real output of each FMU (as read by the master, i.e. the value that was
passed on), and for every input the master set (as set); role is "trajectory", "controller" or
"plant"; plus any extra Real variables named in `record`. In "delayed" order the controller
outputs recorded at t_k are the ones read before the controller's inputs were set at t_k.

Use:
    res = simulate_loop("Trajectory.fmu", "Dafc.fmu", "Plant.fmu", stop_time=15.0, step=1e-3,
                        controller_params={"alpha": [200, 600, 500, 400]})
    res = run_scenario("dafc", fmi_version=3)   # the same loop over the FMI 3.0 FMUs, bit for bit
    res.time, res["plant.q[1]"], res.vector("plant", "q"), res.matrix("controller", "yhat")
    res.to_csv("out.csv")
"""

from __future__ import annotations

import difflib
import itertools
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .fmi3io import Float64IO
from .paths import default_fmu_dir, fmu_file, fmu_paths
from .wiring import (
    INDEX_RE,
    ROLES,
    CosimError,
    ModelDesc,
    expand_params,
    indexed_names,
    phi_function,
    positive_step,
    settable_values,
    whole_steps,

)
from . import direct, presets
from .ssp import loop_connections, loop_ssp
from .unpack import release, shared_unpacking, unpack

__all__ = [
    "ORDERS",
    "ENGINES",
    "ROLES",
    "CosimError",
    "CosimResult",
    "simulate_loop",
    "run_scenario",
    "default_fmu_dir",
    "fmu_paths",
    "expand_params",
    "shared_unpacking",
]

ORDERS = ("sample-hold", "delayed")
ENGINES = ("direct", "reference")  # how the loop steps (direct.py); the same FMI calls, the same bits


def scenario_fmus(controller: str, fmu_dir: str | Path | None = None, fmi_version: int = 2, *,
                  plant: str = "Plant") -> tuple[Path, Path, Path]:
    """(trajectory, controller, plant) FMU paths in fmu_dir; controller: "dafc" or "mfpic";
    plant: the plant FMU's name (see fmu_paths)."""
    if controller not in ("dafc", "mfpic"):
        raise CosimError(f"controller must be 'dafc' or 'mfpic', got {controller!r}")
    p = fmu_paths(fmu_dir, fmi_version, plant=plant)
    return p["trajectory"], p[controller], p["plant"]


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------


@dataclass
class CosimResult:
    time: np.ndarray  # (N+1,)
    values: dict[str, np.ndarray]  # "<role>.<name>" -> (N+1,)
    order: str
    step: float
    wall_time: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return self.values[key]
        except KeyError:
            close = difflib.get_close_matches(key, list(self.values), n=5)
            raise KeyError(f"{key!r} not recorded; close matches: {close}") from None

    def __contains__(self, key: str) -> bool:
        return key in self.values

    @property
    def names(self) -> list[str]:
        return list(self.values)

    def _indexed(self, role: str, base: str) -> dict[tuple[int, ...], np.ndarray]:
        prefix = f"{role}."
        out = {}
        for key, arr in self.values.items():
            if not key.startswith(prefix):
                continue
            m = INDEX_RE.match(key[len(prefix) :])
            if m and m.group("base") == base:
                out[tuple(int(s) for s in m.group("idx").split(","))] = arr
        if not out:
            raise KeyError(f"no recorded variable {role}.{base}[...]")
        return out

    def vector(self, role: str, base: str) -> np.ndarray:
        """Stack role.base[1..n] into an (N+1, n) array."""
        d = self._indexed(role, base)
        if any(len(k) != 1 for k in d):
            raise KeyError(f"{role}.{base} is not a vector")
        n = max(k[0] for k in d)
        if sorted(d) != [(i,) for i in range(1, n + 1)]:
            raise KeyError(f"{role}.{base}[1..{n}] incomplete: {sorted(d)}")
        return np.column_stack([d[(i,)] for i in range(1, n + 1)])

    def matrix(self, role: str, base: str) -> np.ndarray:
        """Stack role.base[i,l] into an (N+1, n, m) array."""
        d = self._indexed(role, base)
        if any(len(k) != 2 for k in d):
            raise KeyError(f"{role}.{base} is not a matrix")
        n = max(k[0] for k in d)
        m = max(k[1] for k in d)
        if sorted(d) != sorted(itertools.product(range(1, n + 1), range(1, m + 1))):
            raise KeyError(f"{role}.{base}[1..{n},1..{m}] incomplete")
        out = np.empty((self.time.size, n, m))
        for (i, l), arr in d.items():
            out[:, i - 1, l - 1] = arr
        return out

    def to_csv(self, path: str | Path, names: Sequence[str] | None = None) -> Path:
        """Write time and the recorded variables (all, or `names`) as CSV, full precision."""
        path = Path(path)
        cols = list(self.values) if names is None else list(names)
        data = np.column_stack([self.time] + [self[c] for c in cols])
        header = ",".join(["time"] + [f'"{c}"' if "," in c else c for c in cols])
        # The bytes of np.savetxt(fmt="%.17g", delimiter=","), a block of rows formatted per `%`
        # (one C-level pass instead of one Python call per row: about 7 % less time; the rest is
        # the formatting itself, about 0.5 µs a number). %.17g reads back to the same bits.
        rows = 4096
        line = ",".join(["%.17g"] * data.shape[1]) + "\n"
        with open(path, "w", encoding="latin1") as f:
            f.write(header + "\n")
            for i in range(0, data.shape[0], rows):
                block = data[i:i + rows]
                f.write((line * block.shape[0]) % tuple(block.ravel().tolist()))
        return path


# ---------------------------------------------------------------------------------------------
# one FMU
# ---------------------------------------------------------------------------------------------


class _RealIO:
    """A fixed list of Real value references with preallocated ctypes buffers (one call per get/set)."""

    def __init__(self, slave: Any, vrs: Sequence[int]) -> None:
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        self.slave = slave
        self.n = len(vrs)
        self._vr = (fmi2ValueReference * max(self.n, 1))(*vrs)
        self._buf = (fmi2Real * max(self.n, 1))()
        self.values = np.ctypeslib.as_array(self._buf)[: self.n]  # view on the ctypes buffer

    def get(self) -> np.ndarray:
        """Read into self.values (a view: copy it if kept)."""
        if self.n:
            self.slave.fmi2GetReal(self.slave.component, self._vr, self.n, self._buf)
        return self.values

    def set(self) -> None:
        """Write self.values (fill it first)."""
        if self.n:
            self.slave.fmi2SetReal(self.slave.component, self._vr, self.n, self._buf)


class _Fmu(ModelDesc):
    def __init__(self, path: str | Path, role: str, instance_name: str, fmi_version: int | None = 2) -> None:
        super().__init__(path, role, fmi_version)
        self.instance_name = instance_name
        self.unzipdir: str | None = None
        self.slave: Any = None
        self.instantiated = False
        self.initialized = False
        self.unzipdir, self.own_unzipdir = unpack(self.path)  # shared inside unpack.shared_unpacking()

    def instantiate(self, logging_on: bool) -> None:
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.slave = (FMU2Slave if self.fmi_version == 2 else FMU3Slave)(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.instance_name,
        )
        if self.fmi_version == 2:
            self.slave.instantiate(visible=False, callbacks=None, loggingOn=logging_on)
        else:
            self.slave.instantiate(visible=False, loggingOn=logging_on)
        self.instantiated = True

    def enter_initialization(self, t0: float, t_stop: float) -> None:
        """FMI 2.0: setupExperiment and enterInitializationMode; FMI 3.0: enterInitializationMode."""
        if self.fmi_version == 2:
            self.slave.setupExperiment(startTime=t0, stopTime=t_stop)
            self.slave.enterInitializationMode()
        else:
            self.slave.enterInitializationMode(startTime=t0, stopTime=t_stop)

    def real_io(self, names: Sequence[str]) -> _RealIO | Float64IO:
        """One get/set call for these Real variables (FMI 3.0: elements)."""
        self.real_vrs(names)  # the type check
        if self.fmi_version == 2:
            return _RealIO(self.slave, self.real_vrs(names))
        return Float64IO(self.slave, [self.var(nm) for nm in names])

    def real_vrs(self, names: Sequence[str]) -> list[int]:
        vrs = []
        for nm in names:
            v = self.var(nm)
            if v.type != "Real":
                raise CosimError(f"{self.role}: {nm!r} is {v.type}, not Real")
            vrs.append(v.valueReference)
        return vrs

    def set_params(self, params: Mapping[str, Any] | None) -> None:
        """Set parameters (name -> value), grouped by type, one call per type."""
        if self.fmi_version == 3:
            self._set_params_fmi3(params)
            return
        groups: dict[str, tuple[list[int], list[Any]]] = {}
        for v, value in settable_values(self, params):
            t = "Integer" if v.type == "Enumeration" else v.type
            vrs, vals = groups.setdefault(t, ([], []))
            vrs.append(v.valueReference)
            vals.append(value)
        s = self.slave
        for t, (vrs, vals) in groups.items():
            if t == "Real":
                s.setReal(vrs, vals)
            elif t == "Integer":
                s.setInteger(vrs, vals)
            elif t == "Boolean":
                s.setBoolean(vrs, vals)
            else:
                s.setString(vrs, vals)

    def _set_params_fmi3(self, params: Mapping[str, Any] | None) -> None:
        """FMI 3.0: one set call per variable; an array with some elements given is read first and
        written whole."""
        by_var: dict[int, tuple[Any, dict[int, Any]]] = {}
        for e, value in settable_values(self, params):
            by_var.setdefault(id(e.variable), (e, {}))[1][e.offset] = value
        s = self.slave
        for e, given in by_var.values():
            vr = [e.variable.valueReference]
            get, put = {"Real": (s.getFloat64, s.setFloat64), "Integer": (s.getInt32, s.setInt32),
                        "Enumeration": (s.getInt64, s.setInt64), "Boolean": (s.getBoolean, s.setBoolean),
                        "String": (s.getString, s.setString)}[e.type]
            values = list(get(vr, e.size)) if len(given) < e.size else [None] * e.size
            for k, value in given.items():
                values[k] = value
            put(vr, values)

    def close(self) -> None:
        """Terminate (if initialized), free, delete the extracted files. Never raises."""
        if self.slave is not None and self.instantiated:
            if self.initialized:
                try:
                    self.slave.terminate()
                except Exception:
                    pass
            try:
                self.slave.freeInstance()
            except Exception:
                pass
            self.instantiated = False
        self.slave = None
        release(self.unzipdir, getattr(self, "own_unzipdir", True))
        self.unzipdir = None


# ---------------------------------------------------------------------------------------------
# the loop
# ---------------------------------------------------------------------------------------------


def simulate_loop(
    trajectory_fmu: str | Path,
    controller_fmu: str | Path,
    plant_fmu: str | Path,
    *,
    stop_time: float = 15.0,
    step: float | None = None,
    start_time: float = 0.0,
    order: str = "sample-hold",
    trajectory_params: Mapping[str, Any] | None = None,
    controller_params: Mapping[str, Any] | None = None,
    plant_params: Mapping[str, Any] | None = None,
    phi: Any = None,
    record: Mapping[str, Sequence[str]] | None = None,
    csv_path: str | Path | None = None,
    logging_on: bool = False,
    progress: Callable[[float, float], None] | None = None,
    progress_every: int = 100,
    time_grid: str = "float",
    ssp: str | Path | None = None,
    preset: str | None = None,
    fmi_version: int | None = None,
    engine: str = "direct",
) -> CosimResult:
    """Run the closed loop from start_time to stop_time with communication step `step`.

    preset: a named parameter set of the SSP ("paper", "stable", "stable-0.2ms"; see presets.py):
    its controller values under controller_params (an explicit one wins) and its step unless
    `step` is given. Without a preset the step defaults to 1 ms.

    *_params: name -> value, set in initialization mode (Booleans via setBoolean; array values are
    expanded to structured names, see expand_params). phi: None, a constant (scalar or n values)
    or a function t -> n values for the plant's phi[i] inputs. record: {role: [extra Real names]}.
    csv_path: also write the results there. progress: called as progress(t, t_stop) after every
    `progress_every` communication steps and after the last one (for progress displays; it must
    not touch the FMUs). time_grid: "float" (default) t_k = start + k*step, every doStep with
    `step`; "ns" libcosim's clock: times are integer nanoseconds, t_k = (start_ns + k*step_ns)/1e9
    and doStep(t_k, t_k+1 - t_k) (so the step varies by an ulp); with order="delayed" this
    reproduces libcosim's fixed-step loop bit for bit (see libcosim.py). ssp: the SSP whose
    connections wire the loop (default: ssp.loop_ssp(controller_fmu), the ClosedLoop-*.ssp that
    build-fmu writes beside the FMUs; the FMI 3.0 loop is wired from the same SSP, by element
    names). fmi_version: 2 or 3, the version the three FMUs must be, or None (default) for the
    version they are (all three the same). engine: "direct" (default, direct.py: the raw FMI 2.0
    or FMI 3.0 functions) or "reference" (see _Loop.run; the same FMI calls and bits). Returns a
    CosimResult (info["fmi_version"], info["engine"]: the engine that stepped).
    """
    if order not in ORDERS:
        raise CosimError(f"order must be one of {ORDERS}, got {order!r}")
    if time_grid not in ("float", "ns"):
        raise CosimError(f"time_grid must be 'float' or 'ns', got {time_grid!r}")
    ssp = ssp if ssp is not None else loop_ssp(controller_fmu)
    controller_params, step = presets.resolve(ssp, preset, controller_params, step)
    t0 = float(start_time)
    h = positive_step(step)
    span = float(stop_time) - t0
    n_steps = whole_steps(span, h)
    if n_steps is None or n_steps < 0:
        raise CosimError(f"(stop_time - start_time) = {span} is not a whole number of steps {h}")
    record = dict(record or {})
    unknown_roles = set(record) - set(ROLES)
    if unknown_roles:
        raise CosimError(f"record: unknown roles {sorted(unknown_roles)}; roles are {ROLES}")
    loop = _Loop(order, t0, h, n_steps, time_grid, engine)
    try:
        loop.load({"trajectory": trajectory_fmu, "controller": controller_fmu, "plant": plant_fmu}, fmi_version)
        loop.wire(ssp, phi, record)
        loop.initialise({"trajectory": trajectory_params, "controller": controller_params, "plant": plant_params},
                        logging_on)
        loop.run(progress, progress_every)
        result = loop.result()
    finally:
        loop.close()
    if csv_path is not None:
        result.to_csv(csv_path)
    return result


class _Loop:
    """The state of one simulate_loop call: the three FMUs, the wiring as index arrays, the
    value buffers and the recording arrays."""

    def __init__(self, order: str, t0: float, h: float, n_steps: int, time_grid: str, engine: str = "direct") -> None:
        self.order, self.t0, self.h, self.n_steps, self.time_grid = order, t0, h, n_steps, time_grid
        if engine not in ENGINES:
            raise CosimError(f"engine must be one of {ENGINES}, got {engine!r}")
        self.engine = engine
        self.t_stop = t0 + n_steps * h
        self.fmus: dict[str, _Fmu] = {}
        self.wall0 = _time.perf_counter()

    def load(self, paths: Mapping[str, str | Path], fmi_version: int | None) -> None:
        for role in ROLES:
            self.fmus[role] = _Fmu(paths[role], role, instance_name=role, fmi_version=fmi_version)
        versions = {role: f.fmi_version for role, f in self.fmus.items()}
        if len(set(versions.values())) > 1:
            raise CosimError(f"the three FMUs must be of one FMI version; got {versions}")

    def wire(self, ssp: str | Path, phi: Any, record: Mapping[str, Sequence[str]]) -> None:
        """The SSP's connections (ssp.loop_connections) as index arrays, and the get lists."""
        traj, ctrl, plant = self.fmus["trajectory"], self.fmus["controller"], self.fmus["plant"]
        connections = loop_connections(ssp, self.fmus)
        traj_out, plant_out, ctrl_out = traj.names("output"), plant.names("output"), ctrl.names("output")
        self.ctrl_in = ctrl_in = ctrl.names("input")
        # (controller input position, trajectory / plant output position)
        self.from_traj = [(ctrl_in.index(dn), traj_out.index(sn)) for src, sn, _, dn in connections if src == "trajectory"]
        self.from_plant = [(ctrl_in.index(dn), plant_out.index(sn)) for src, sn, _, dn in connections if src == "plant"]
        plant_v = [dn for _, _, dst, dn in connections if dst == "plant"]
        self.v_src = np.array([ctrl_out.index(sn) for _, sn, dst, _ in connections if dst == "plant"], dtype=np.intp)
        plant_phi = indexed_names(plant.names("input"), "phi")
        self.phi_fn = phi_function(phi, plant_phi)
        self.plant_in = plant_v + (plant_phi if self.phi_fn is not None else [])
        self.n_v = len(plant_v)
        # get lists: outputs first, then extra recorded variables
        self.get_names = {
            role: outs + [x for x in record.get(role, []) if x not in outs]
            for role, outs in (("trajectory", traj_out), ("controller", ctrl_out), ("plant", plant_out))
        }

    def initialise(self, params: Mapping[str, Mapping[str, Any] | None], logging_on: bool) -> None:
        for role in ROLES:
            f = self.fmus[role]
            f.instantiate(logging_on)
            f.enter_initialization(self.t0, self.t_stop)
            f.set_params(params[role])
            f.slave.exitInitializationMode()
            f.initialized = True  # terminate() is legal from here on (not in initialization mode)
        traj, ctrl, plant = self.fmus["trajectory"], self.fmus["controller"], self.fmus["plant"]
        self.g = {role: self.fmus[role].real_io(self.get_names[role]) for role in ROLES}
        self.s_ctrl = ctrl.real_io(self.ctrl_in)
        self.s_plant = plant.real_io(self.plant_in)
        n_pts = self.n_steps + 1
        self.rec = {role: np.empty((n_pts, self.g[role].n)) for role in ROLES}
        self.rec["controller_in"] = np.empty((n_pts, self.s_ctrl.n))
        self.rec["plant_in"] = np.empty((n_pts, self.s_plant.n))
        self.times, self.steps = self._grid(n_pts)

    def _grid(self, n_pts: int) -> tuple[np.ndarray, np.ndarray]:
        t0, h = self.t0, self.h
        if self.time_grid == "ns":
            h_ns, t0_ns = round(h * 1e9), round(t0 * 1e9)
            if h_ns <= 0 or abs(h_ns - h * 1e9) > 1e-3 or abs(t0_ns - t0 * 1e9) > 1e-3:
                raise CosimError(f"time_grid='ns' needs whole nanoseconds; step {h!r}, start {t0!r}")
            times = (t0_ns + np.arange(n_pts, dtype=np.int64) * h_ns) / 1e9
            return times, np.diff(times)
        return t0 + h * np.arange(n_pts), np.full(max(self.n_steps, 0), h)

    def _exchanges(self) -> tuple[Callable[[int, float], None], Callable[[int, float], None]]:
        """(exchange in dependency order, Jacobi exchange), as closures over local buffers."""
        g_traj, g_ctrl, g_plant = self.g["trajectory"], self.g["controller"], self.g["plant"]
        s_ctrl, s_plant, phi_fn, n_v, v_src = self.s_ctrl, self.s_plant, self.phi_fn, self.n_v, self.v_src
        r_traj, r_ctrl, r_plant = self.rec["trajectory"], self.rec["controller"], self.rec["plant"]
        r_cin, r_pin = self.rec["controller_in"], self.rec["plant_in"]
        yt, yc, yp = g_traj.values, g_ctrl.values, g_plant.values
        uc, up = s_ctrl.values, s_plant.values
        ct_pos = np.array([p for p, _ in self.from_traj], dtype=np.intp)
        ct_src = np.array([s for _, s in self.from_traj], dtype=np.intp)
        cp_pos = np.array([p for p, _ in self.from_plant], dtype=np.intp)
        cp_src = np.array([s for _, s in self.from_plant], dtype=np.intp)

        def exchange_in_dependency_order(k: int, t: float) -> None:
            g_traj.get()
            g_plant.get()
            uc[ct_pos] = yt[ct_src]
            uc[cp_pos] = yp[cp_src]
            s_ctrl.set()
            g_ctrl.get()
            up[:n_v] = yc[v_src]
            if phi_fn is not None:
                up[n_v:] = phi_fn(t)
            s_plant.set()
            r_traj[k] = yt
            r_plant[k] = yp
            r_ctrl[k] = yc
            r_cin[k] = uc
            r_pin[k] = up

        def exchange_jacobi(k: int, t: float) -> None:
            g_traj.get()
            g_plant.get()
            g_ctrl.get()  # before the controller's inputs change: the delayed value
            uc[ct_pos] = yt[ct_src]
            uc[cp_pos] = yp[cp_src]
            s_ctrl.set()
            up[:n_v] = yc[v_src]
            if phi_fn is not None:
                up[n_v:] = phi_fn(t)
            s_plant.set()
            r_traj[k] = yt
            r_plant[k] = yp
            r_ctrl[k] = yc
            r_cin[k] = uc
            r_pin[k] = up

        return exchange_in_dependency_order, exchange_jacobi

    def run(self, progress: Callable[[float, float], None] | None, progress_every: int) -> None:
        """Step the loop: engine "direct" (direct.py: the raw FMI 2.0 or 3.0 functions, every value
        read and written in place in one preallocated row per communication point), or "reference"
        (per-FMU buffers through fmpy's wrappers; also the loops direct.supports() refuses). Both
        make the same FMI calls in the same order and raise direct.StepEnded for an fmi3DoStep
        that sets terminateSimulation or earlyReturn. self.stepping: (wall s, CPU s) of this."""
        t0, c0 = _time.perf_counter(), _time.process_time()
        if self.engine == "direct" and direct.supports(self):
            self.engine_used = "direct"
            direct.run(self, progress, progress_every)
        else:
            self.engine_used = "reference"
            self._run_reference(progress, progress_every)
        self.stepping = (_time.perf_counter() - t0, _time.process_time() - c0)

    def _run_reference(self, progress: Callable[[float, float], None] | None, progress_every: int) -> None:
        first, jacobi = self._exchanges()
        exchange = first if self.order == "sample-hold" else jacobi
        times, steps, n_steps, t_stop = self.times, self.steps, self.n_steps, self.t_stop
        slaves = [(role, self.fmus[role].slave) for role in ROLES]
        first(0, float(times[0]))
        every = max(1, int(progress_every))
        if progress is not None:
            progress(float(times[0]), t_stop)
        for k in range(n_steps):
            t = float(times[k])
            hk = float(steps[k])
            for role, s in slaves:  # FMU3Slave.doStep returns its flags, FMU2Slave's None
                if (flags := s.doStep(t, hk)) and (flags[1] or flags[2]):
                    direct.check_step_flags(role, flags, t, hk)
            exchange(k + 1, float(times[k + 1]))
            if progress is not None and ((k + 1) % every == 0 or k + 1 == n_steps):
                progress(float(times[k + 1]), t_stop)

    def result(self) -> CosimResult:
        values: dict[str, np.ndarray] = {}
        for role, names, arr in (
            ("trajectory", self.get_names["trajectory"], self.rec["trajectory"]),
            ("controller", self.get_names["controller"], self.rec["controller"]),
            ("plant", self.get_names["plant"], self.rec["plant"]),
            ("controller", self.ctrl_in, self.rec["controller_in"]),
            ("plant", self.plant_in, self.rec["plant_in"]),
        ):
            for j, nm in enumerate(names):
                values[f"{role}.{nm}"] = arr[:, j].copy()
        fmus = self.fmus
        return CosimResult(
            time=self.times, values=values, order=self.order, step=self.h,
            wall_time=_time.perf_counter() - self.wall0,
            info={
                "time_grid": self.time_grid,
                "fmi_version": fmus["plant"].fmi_version,
                "engine": getattr(self, "engine_used", self.engine),
                # the stepping alone (t_0's exchange and the N steps): wall and process CPU time, s
                "stepping_wall_time": getattr(self, "stepping", (None, None))[0],
                "stepping_cpu_time": getattr(self, "stepping", (None, None))[1],
                "fmus": {role: str(f.path) for role, f in fmus.items()},
                "model_names": {role: f.md.modelName for role, f in fmus.items()},
                "controller_inputs_from_trajectory": [self.ctrl_in[p] for p, _ in self.from_traj],
                "controller_inputs_from_plant": [self.ctrl_in[p] for p, _ in self.from_plant],
                "n_steps": self.n_steps,
            },
        )

    def close(self) -> None:
        for f in self.fmus.values():
            f.close()


def run_scenario(
    controller: str = "dafc",
    fmu_dir: str | Path | None = None,
    fmi_version: int = 2,
    *,
    plant: str = "Plant",
    **kwargs: Any,
) -> CosimResult:
    """simulate_loop with Trajectory.fmu, Dafc.fmu or Mfpic.fmu, and the plant FMU `<plant>.fmu`
    (default Plant.fmu) from fmu_dir (default: default_fmu_dir()); fmi_version=3: the
    <Name>-fmi3.fmu files. controller: "dafc" or "mfpic"."""
    return simulate_loop(*scenario_fmus(controller, fmu_dir, fmi_version, plant=plant), fmi_version=fmi_version,
                         **kwargs)
