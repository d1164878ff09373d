"""The fmpy closed loop's stepping on the raw FMI 2.0 functions: `cosim.simulate_loop`'s default
engine ("direct"), for three `fmpy.fmi2.FMU2Slave` instances.

The same FMI calls in the same order as the reference engine (`cosim._Loop.run` with the
per-FMU buffers, `engine="reference"`), so the results are equal bit for bit
(tests/python/test_cosim_mock.py and test_cosim.py compare the two); only the master's own work
per step is less:

* fmi2GetReal, fmi2SetReal and fmi2DoStep are bound once per instance as fresh ctypes
  function objects over the FMU's library (fmpy's own are not touched) and called directly: no
  wrapper, no array built per call. In the steps they are called without argtypes on ctypes
  objects made before the loop (components, value references, counts, every t_k and h_k as
  c_double, the pointers into the rows), which ctypes passes as they are: about 40 % less time
  per call than converting Python ints;
* every communication point t_k has one row, and each get writes straight into it, each set
  reads straight from it: per step one fmi2GetReal per FMU for all the values the master reads
  from it and one fmi2SetReal for all the inputs of each FMU, and no copy per value. The row is
  laid out so that the values an FMU's inputs take are contiguous:

      [trajectory: other | -> controller][plant: -> controller | other][controller: other | -> plant][phi]

  (a value read from the trajectory or the plant feeds the controller from where it was read,
  the controller's v feeds the plant from where it was read; "other" are the remaining recorded
  outputs and extra variables). The steps work in BLOCK staging rows, copied into the run's rows
  after each block; after the run the columns are gathered into the recording arrays of the
  reference engine, so `_Loop.result` is shared. With phi given (a Python function per step),
  or an FMU with nothing to read or write, every point goes through `_exchange` instead (the
  same calls, ints for pointers).

Every call's status is checked as fmpy checks it (above fmi2Warning raises
`fmpy.fmi1.FMICallException` naming the function), before the next call is made.
"""

from __future__ import annotations

import ctypes
from typing import Any, Callable, Sequence

import numpy as np

__all__ = ["RawFmi2", "Layout", "supports", "run"]

FMI2_WARNING = 1  # fmi2Warning: the largest status that is not a failure (as fmpy's _call)
BLOCK = 256  # staging rows of the inlined stepper (_block_stepper)

_GETSET = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)
_DOSTEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


class RawFmi2:
    """fmi2GetReal, fmi2SetReal, fmi2DoStep of one live FMU2Slave, bound once: called as
    get(component, vr_address, n, value_address) etc., all plain ints (and floats for doStep)."""

    def __init__(self, slave: Any) -> None:
        dll = slave.dll
        self.component = int(slave.component)
        self.get_real = _GETSET(("fmi2GetReal", dll))
        self.set_real = _GETSET(("fmi2SetReal", dll))
        self.do_step = _DOSTEP(("fmi2DoStep", dll))
        # the same three without argtypes, for arguments that are ctypes objects made once
        # (ctypes passes those as they are: about 40 % less time per call than converting ints)
        self.untyped = {name: _untyped(name, dll) for name in ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep")}


def _untyped(name: str, dll: Any) -> Any:
    f = ctypes.CFUNCTYPE(ctypes.c_int)((name, dll))
    f.argtypes = None
    return f


def _failed(function: str, status: int) -> Exception:
    from fmpy.fmi1 import FMICallException

    return FMICallException(function=function, status=status)


def supports(loop: Any) -> bool:
    """True if every FMU of the loop is an FMI 2.0 FMU2Slave read and written through cosim's
    _RealIO (the FMI 3.0 element I/O stays on the reference engine) and every controller input
    is connected (the wiring ensures it; an input left at its start value would need the
    reference engine's buffer)."""
    from fmpy.fmi2 import FMU2Slave

    from .cosim import _RealIO

    ios = [*loop.g.values(), loop.s_ctrl, loop.s_plant]
    if not all(isinstance(io, _RealIO) for io in ios):
        return False
    if not all(isinstance(f.slave, FMU2Slave) for f in loop.fmus.values()):
        return False
    fed = sorted(p for p, _ in loop.from_traj) + sorted(p for p, _ in loop.from_plant)
    return sorted(fed) == list(range(len(loop.ctrl_in)))


class Layout:
    """Where each value of a communication point lives in its row, and the value references of
    the five calls that read and write the row (see the module docstring)."""

    def __init__(self, loop: Any) -> None:
        traj, ctrl, plant = (loop.fmus[r] for r in ("trajectory", "controller", "plant"))
        gn = loop.get_names
        t_out, p_out, c_out = traj.names("output"), plant.names("output"), ctrl.names("output")
        t_conn = [t_out[s] for _, s in loop.from_traj]
        p_conn = [p_out[s] for _, s in loop.from_plant]
        c_v = [c_out[s] for s in loop.v_src]
        # the names each get call reads, in row order
        t_names = [x for x in gn["trajectory"] if x not in t_conn] + t_conn
        p_names = p_conn + [x for x in gn["plant"] if x not in p_conn]
        c_names = [x for x in gn["controller"] if x not in c_v] + c_v
        self.off_t, self.off_p = 0, len(t_names)
        self.off_c = self.off_p + len(p_names)
        self.off_cin = self.off_p - len(t_conn)  # the controller's inputs: [t_conn | p_conn]
        self.off_pin = self.off_c + len(c_names) - len(c_v)  # the plant's inputs: [c_v | phi]
        self.n_phi = len(loop.plant_in) - loop.n_v
        self.width = self.off_c + len(c_names) + self.n_phi
        self.vr_t, self.vr_p, self.vr_c = traj.real_vrs(t_names), plant.real_vrs(p_names), ctrl.real_vrs(c_names)
        cin_names = [loop.ctrl_in[p] for p, _ in loop.from_traj] + [loop.ctrl_in[p] for p, _ in loop.from_plant]
        self.vr_cin = ctrl.real_vrs(cin_names)
        self.vr_pin = plant.real_vrs(loop.plant_in)
        # columns of the reference engine's recording arrays (first occurrence of each name)
        self.cols = {
            "trajectory": [self.off_t + t_names.index(x) for x in gn["trajectory"]],
            "plant": [self.off_p + p_names.index(x) for x in gn["plant"]],
            "controller": [self.off_c + c_names.index(x) for x in gn["controller"]],
            "controller_in": [self.off_cin + cin_names.index(x) for x in loop.ctrl_in],
            "plant_in": list(range(self.off_pin, self.off_pin + len(loop.plant_in))),
        }


def _vr_array(vrs: Sequence[int]) -> ctypes.Array:
    return (ctypes.c_uint * max(len(vrs), 1))(*vrs)


def run(loop: Any, progress: Callable[[float, float], None] | None, every: int) -> None:
    """cosim._Loop.run on the raw functions; fills loop.rec as the reference engine does."""
    lay = Layout(loop)
    rows = np.zeros((loop.n_steps + 1, lay.width))
    b = _Bound(loop, lay, rows)
    times: list[float] = loop.times.tolist()
    steps: list[float] = loop.steps.tolist()
    exchange = _exchange(loop, lay, b, rows)
    exchange(0, times[0], "sample-hold")  # t_0: dependency order for both orders (cosim._Loop.run)
    if progress is not None:
        progress(times[0], loop.t_stop)
    general = loop.phi_fn is not None or not all(spec[3] for spec in (b.get_t, b.get_p, b.get_c, b.set_c, b.set_p))
    step = _stepper(b, exchange, times, steps, loop.order) if general else _block_stepper(b, rows, times, steps, loop.order)
    k, every = 0, max(1, int(every))
    report_at = every
    while k < loop.n_steps:
        k_end = min(loop.n_steps, k + BLOCK, report_at)
        step(k, k_end)
        k = k_end
        if k == report_at or k == loop.n_steps:
            report_at += every
            if progress is not None:
                progress(times[k], loop.t_stop)
    for role, cols in lay.cols.items():
        loop.rec[role] = rows[:, cols]


class _Bound:
    """The loop's calls bound to plain ints: per FMU the component, per call its value
    references (address, count) and the byte offset of its values within a row."""

    def __init__(self, loop: Any, lay: Layout, rows: np.ndarray) -> None:
        raw = {role: RawFmi2(loop.fmus[role].slave) for role in ("trajectory", "controller", "plant")}
        self.raw = raw
        self._vr_arrays = [_vr_array(v) for v in (lay.vr_t, lay.vr_p, lay.vr_c, lay.vr_cin, lay.vr_pin)]
        addr = [ctypes.addressof(v) for v in self._vr_arrays]
        counts = [len(v) for v in (lay.vr_t, lay.vr_p, lay.vr_c, lay.vr_cin, lay.vr_pin)]
        offs = [8 * o for o in (lay.off_t, lay.off_p, lay.off_c, lay.off_cin, lay.off_pin)]
        comp = {r: raw[r].component for r in raw}
        # (function, component, vr address, count, byte offset) of the five get/set calls
        self.get_t = (raw["trajectory"].get_real, comp["trajectory"], addr[0], counts[0], offs[0])
        self.get_p = (raw["plant"].get_real, comp["plant"], addr[1], counts[1], offs[1])
        self.get_c = (raw["controller"].get_real, comp["controller"], addr[2], counts[2], offs[2])
        self.set_c = (raw["controller"].set_real, comp["controller"], addr[3], counts[3], offs[3])
        self.set_p = (raw["plant"].set_real, comp["plant"], addr[4], counts[4], offs[4])
        self.do = [(raw[r].do_step, comp[r]) for r in ("trajectory", "controller", "plant")]
        self.base, self.stride = rows.ctypes.data, rows.strides[0]


def _exchange(loop: Any, lay: Layout, b: _Bound, rows: np.ndarray) -> Callable[[int, float, str], None]:
    """exchange(k, t_k, order): the reads and writes of communication point k in row k, one
    call at a time (t_0, and every point when phi is given)."""
    phi_fn, phi_at, n_phi = loop.phi_fn, lay.off_pin + loop.n_v, lay.n_phi

    def call(spec: tuple, row: int, name: str) -> None:
        f, c, vr, n, off = spec
        if n and (st := f(c, vr, n, row + off)) > FMI2_WARNING:
            raise _failed(name, st)

    def exchange(k: int, t: float, order: str) -> None:
        row = b.base + k * b.stride
        call(b.get_t, row, "fmi2GetReal")
        call(b.get_p, row, "fmi2GetReal")
        if order != "sample-hold":
            call(b.get_c, row, "fmi2GetReal")  # Jacobi: the controller's output before its inputs change
        call(b.set_c, row, "fmi2SetReal")
        if order == "sample-hold":
            call(b.get_c, row, "fmi2GetReal")
        if phi_fn is not None:
            rows[k, phi_at:phi_at + n_phi] = phi_fn(t)
        call(b.set_p, row, "fmi2SetReal")

    return exchange


def _do_steps(b: _Bound, t: float, h: float) -> None:
    for f, c in b.do:
        if (st := f(c, t, h, 1)) > FMI2_WARNING:
            raise _failed("fmi2DoStep", st)


def _stepper(b: _Bound, exchange: Callable[[int, float, str], None], times: list[float], steps: list[float],
             order: str) -> Callable[[int, int], None]:
    """step(k0, k1): communication steps k0..k1-1 (doStep of the three FMUs from t_k, then the
    exchange at t_k+1), one exchange call per point (phi given, or an FMU with nothing to read or
    write)."""
    def step(k0: int, k1: int) -> None:
        for k in range(k0, k1):
            _do_steps(b, times[k], steps[k])
            exchange(k + 1, times[k + 1], order)

    return step


def _block_stepper(b: _Bound, rows: np.ndarray, times: list[float], steps: list[float],
                   order: str) -> Callable[[int, int], None]:
    """step(k0, k1), k1 - k0 <= BLOCK: the same calls inlined, on ctypes objects made once: the
    components, value references and counts, every t_k and h_k as c_double, and the pointers
    into BLOCK staging rows; the block is copied into `rows` after its steps."""
    stage = np.zeros((BLOCK, rows.shape[1]))
    sb, ss = stage.ctypes.data, stage.strides[0]
    specs = (b.get_t, b.get_p, b.get_c, b.set_c, b.set_p)
    P_t, P_p, P_c, P_cin, P_pin = ([ctypes.c_void_p(sb + i * ss + spec[4]) for i in range(BLOCK)] for spec in specs)
    obj = {}  # one c_double per distinct value
    T = [obj.setdefault(x, ctypes.c_double(x)) if x not in obj else obj[x] for x in times]
    H = [obj.setdefault(x, ctypes.c_double(x)) if x not in obj else obj[x] for x in steps]
    raw = b.raw
    u = {r: raw[r].untyped for r in raw}
    comp = {r: ctypes.c_void_p(raw[r].component) for r in raw}
    vr = [ctypes.c_void_p(spec[2]) for spec in specs]
    cnt = [ctypes.c_size_t(spec[3]) for spec in specs]
    td, cd, pd = (u[r]["fmi2DoStep"] for r in ("trajectory", "controller", "plant"))
    tg, pg, cg = (u[r]["fmi2GetReal"] for r in ("trajectory", "plant", "controller"))
    cs, ps = u["controller"]["fmi2SetReal"], u["plant"]["fmi2SetReal"]
    tc, cc, pc = comp["trajectory"], comp["controller"], comp["plant"]
    (vt, vp, vc, vcin, vpin), (nt, np_, nc, ncin, npin) = vr, cnt
    true, W, jacobi = ctypes.c_int(1), FMI2_WARNING, order != "sample-hold"

    def step(k0: int, k1: int) -> None:
        if k1 - k0 > BLOCK:
            raise ValueError(f"at most {BLOCK} steps at a time, got {k1 - k0}")
        for i in range(k1 - k0):
            t, h = T[k0 + i], H[k0 + i]
            if (st := td(tc, t, h, true)) > W or (st := cd(cc, t, h, true)) > W or (st := pd(pc, t, h, true)) > W:
                raise _failed("fmi2DoStep", st)
            if (st := tg(tc, vt, nt, P_t[i])) > W or (st := pg(pc, vp, np_, P_p[i])) > W:
                raise _failed("fmi2GetReal", st)
            if jacobi and (st := cg(cc, vc, nc, P_c[i])) > W:
                raise _failed("fmi2GetReal", st)
            if (st := cs(cc, vcin, ncin, P_cin[i])) > W:
                raise _failed("fmi2SetReal", st)
            if not jacobi and (st := cg(cc, vc, nc, P_c[i])) > W:
                raise _failed("fmi2GetReal", st)
            if (st := ps(pc, vpin, npin, P_pin[i])) > W:
                raise _failed("fmi2SetReal", st)
        rows[k0 + 1:k1 + 1] = stage[:k1 - k0]

    step.alive = (stage, P_t, P_p, P_c, P_cin, P_pin, T, H, comp, vr, cnt, b)  # what the pointers point into
    return step
