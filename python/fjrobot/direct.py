"""The fmpy closed loop's stepping on the raw FMI functions: `cosim.simulate_loop`'s default
engine ("direct"), for three `fmpy.fmi2.FMU2Slave` or three `fmpy.fmi3.FMU3Slave` instances.

The same FMI calls in the same order as the reference engine (`cosim._Loop.run` with the
per-FMU buffers, `engine="reference"`), so the results are equal bit for bit
(tests/python/test_cosim_mock.py, test_cosim.py and test_fmi3.py compare the two); only the
master's own work per step is less:

* the get, set and doStep functions (fmi2GetReal, fmi2SetReal, fmi2DoStep; under FMI 3.0
  fmi3GetFloat64, fmi3SetFloat64, fmi3DoStep) are bound once per instance as fresh ctypes
  function objects over the FMU's library (fmpy's own are not touched) and called directly,
  without argtypes, on ctypes objects made before the loop (components, value references,
  counts, the pointers into the rows, t_k and h_k as two c_double written before each step),
  which ctypes passes as they are: no wrapper, no array built per call, no conversion of Python
  ints. Each call is made on a tuple of its arguments made once (`f(*args)`: ctypes takes the
  tuple as it is, cheaper than building it per call);
* every communication point t_k has one row, and each get writes straight into it, each set
  reads straight from it: per step one get per FMU for all the values the master reads from it
  and one set for all the inputs of each FMU, and no copy per value. The row is laid out so that
  the values an FMU's inputs take are contiguous:

      [trajectory: other | -> controller][plant: -> controller | other][controller: other | -> plant][phi]

  (a value read from the trajectory or the plant feeds the controller from where it was read,
  the controller's v feeds the plant from where it was read; "other" are the remaining recorded
  outputs and extra variables). The unit of a call is a variable: under FMI 2.0 a scalar, under
  FMI 3.0 a whole array (`v`, 4 values) or a scalar (`q[1]`), whose values a call reads or writes
  contiguously and in order (nValues counts them). So under FMI 3.0 an input array must be fed
  element by element, in order, from whole variables of one FMU (the controller's array
  `dtheta_m` from the plant's array `dtheta_m`, its scalars `q[1]`..`q[4]` from the plant's
  scalars, the plant's `v` from the controller's `v`); a loop wired otherwise is refused by
  `supports` and steps on the reference engine. The steps work in BLOCK staging rows, copied
  into the run's rows after each block; after the run the columns are gathered into the
  recording arrays of the reference engine, so `_Loop.result` is shared. With phi given (a
  Python function per step), or an FMU with nothing to read or write, every point goes through
  `_exchange` instead (the same calls, one at a time).

Every call's status is checked as fmpy checks it (above fmi2Warning / fmi3Warning raises
`fmpy.fmi1.FMICallException` naming the function), before the next call is made. An fmi3DoStep
that sets terminateSimulation or earlyReturn raises `StepEnded` naming the FMU, the flag and the
step (fmpy's wrappers return the flags; the loop has no way to go on from a step that did not
end where the others did, nor results past an FMU that asked to end).
"""

from __future__ import annotations

import ctypes
from typing import Any, Callable, Sequence

import numpy as np

from .wiring import ROLES, CosimError

__all__ = ["RawFmi", "Layout", "StepEnded", "FUNCTIONS", "supports", "run", "check_step_flags"]

FMI_WARNING = 1  # fmi2Warning = fmi3Warning: the largest status that is not a failure (as fmpy's _call)
BLOCK = 256  # staging rows of the inlined stepper (_block_stepper)
FUNCTIONS = {2: ("fmi2GetReal", "fmi2SetReal", "fmi2DoStep"), 3: ("fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep")}


class StepEnded(CosimError):
    """An fmi3DoStep set terminateSimulation or earlyReturn (role, flag, t, h in the message)."""


def check_step_flags(role: str, flags: Any, t: float, h: float) -> None:
    """StepEnded if flags (fmpy's FMU3Slave.doStep result, (eventHandlingNeeded,
    terminateSimulation, earlyReturn, lastSuccessfulTime), or None from FMU2Slave) say the FMU
    asked to terminate or returned early (fmpy instantiates with earlyReturnAllowed = false)."""
    if flags and (flags[1] or flags[2]):
        what = ("terminateSimulation (the FMU asks to end the simulation)" if flags[1] else
                f"earlyReturn at lastSuccessfulTime = {flags[3]!r} (early return was not allowed)")
        raise StepEnded(f"{role}: fmi3DoStep(t = {t!r}, h = {h!r}) returned {what}; the loop stops")


class RawFmi:
    """The get, set and doStep functions of one live FMU2Slave (FMI 2.0) or FMU3Slave (3.0),
    bound once without argtypes: called on ctypes objects (see the module docstring)."""

    def __init__(self, slave: Any, fmi_version: int) -> None:
        self.component = int(slave.component)
        self.names = FUNCTIONS[fmi_version]
        self.get, self.set, self.do_step = (_untyped(name, slave.dll) for name in self.names)


def _untyped(name: str, dll: Any) -> Any:
    f = ctypes.CFUNCTYPE(ctypes.c_int)((name, dll))
    f.argtypes = None
    return f


def _failed(function: str, status: int) -> Exception:
    from fmpy.fmi1 import FMICallException

    return FMICallException(function=function, status=status)


def supports(loop: Any) -> bool:
    """True if the three FMUs are FMU2Slave instances read and written through cosim's _RealIO,
    or FMU3Slave instances through fmi3io.Float64IO (Float64 variables); every controller input
    is connected (the wiring ensures it; an input left at its start value would need the
    reference engine's buffer); and the values fit the row (Layout: under FMI 3.0 every input
    array fed whole, in order, from whole variables of one FMU)."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    from .cosim import _RealIO
    from .fmi3io import Float64IO

    io, slave = {2: (_RealIO, FMU2Slave), 3: (Float64IO, FMU3Slave)}[loop.fmus["plant"].fmi_version]
    if not all(isinstance(x, io) for x in (*loop.g.values(), loop.s_ctrl, loop.s_plant)):
        return False
    if not all(isinstance(f.slave, slave) for f in loop.fmus.values()):
        return False
    fed = sorted(p for p, _ in loop.from_traj) + sorted(p for p, _ in loop.from_plant)
    if sorted(fed) != list(range(len(loop.ctrl_in))):
        return False
    try:
        Layout(loop)
    except _NoLayout:
        return False
    return True


class _NoLayout(Exception):
    """The loop's values cannot be laid out in one row (see Layout)."""


Unit = tuple[str, int, int]  # (variable name, value reference, number of values)


def _unit(fmu: Any, name: str) -> tuple[Unit, int]:
    """The variable a Real name is (FMI 2.0) or is an element of (FMI 3.0), and the offset of
    the name's value in it."""
    v = fmu.var(name)
    if fmu.fmi_version == 2:
        return (name, v.valueReference, 1), 0
    if v.variable.type != "Float64":
        raise _NoLayout(f"{fmu.role}: {name!r} is {v.variable.type}, not Float64")
    return (v.variable.name, v.variable.valueReference, v.size), v.offset


def _whole(fmu: Any, names: Sequence[str]) -> list[Unit]:
    """The variables whose values, one after the other, are `names` in order; _NoLayout if they
    are not whole variables in order (an FMI 3.0 array's elements with one left out or swapped)."""
    units, i = [], 0
    while i < len(names):
        unit, offset = _unit(fmu, names[i])
        if offset != 0 or [_unit(fmu, nm) for nm in names[i:i + unit[2]]] != [(unit, k) for k in range(unit[2])]:
            raise _NoLayout(f"{fmu.role}: {names[i:i + unit[2]]} are not the variable {unit[0]} in order")
        units.append(unit)
        i += unit[2]
    return units


def _elements(fmu: Any, names: Sequence[str]) -> list[str]:
    """Every element of the variables of `names` (in their first appearance's order), each
    variable's in order: the names a set of those variables writes."""
    if fmu.fmi_version == 2:
        return list(dict.fromkeys(names))
    variables = list({id(fmu.var(nm).variable): fmu.var(nm).variable for nm in names}.values())
    return [nm for v in variables for nm, _ in sorted(((nm, e) for nm, e in fmu.vars.items() if e.variable is v),
                                                      key=lambda x: x[1].offset)]


class _Region:
    """The values of one get or set call: its variables, one after the other from `offset` in
    the row; column(name) is where a name's value lies (its variable's first occurrence)."""

    def __init__(self, fmu: Any, units: Sequence[Unit], offset: int) -> None:
        self.fmu, self.units, self.offset = fmu, list(units), offset
        self.vrs = [u[1] for u in self.units]
        self.n_values = sum(u[2] for u in self.units)
        self.start: dict[str, int] = {}
        at = offset
        for key, _, size in self.units:
            self.start.setdefault(key, at)
            at += size

    def column(self, name: str) -> int:
        unit, offset = _unit(self.fmu, name)
        return self.start[unit[0]] + offset


class Layout:
    """Where each value of a communication point lives in its row, and the five calls that read
    and write the row (get_t, get_p, get_c, set_c, set_p: _Region each; see the module
    docstring). _NoLayout if the values do not fit (see _whole)."""

    def __init__(self, loop: Any) -> None:
        traj, ctrl, plant = (loop.fmus[r] for r in ROLES)
        gn, t_out, p_out, c_out = loop.get_names, traj.names("output"), plant.names("output"), ctrl.names("output")
        src = {loop.ctrl_in[p]: ("trajectory", t_out[s]) for p, s in loop.from_traj}
        src.update({loop.ctrl_in[p]: ("plant", p_out[s]) for p, s in loop.from_plant})
        # the controller's inputs: the variables fed from the trajectory, then those fed from the plant
        cin_t = _elements(ctrl, [loop.ctrl_in[p] for p, _ in loop.from_traj])
        cin_p = _elements(ctrl, [loop.ctrl_in[p] for p, _ in loop.from_plant])
        role_of = {nm: role for nm, (role, _) in src.items()}
        if any(role_of.get(nm) != "trajectory" for nm in cin_t) or any(role_of.get(nm) != "plant" for nm in cin_p):
            raise _NoLayout("a controller input variable is fed from two FMUs, or in part")
        t_conn, p_conn = _whole(traj, [src[nm][1] for nm in cin_t]), _whole(plant, [src[nm][1] for nm in cin_p])
        # the plant's inputs: v from the controller, then phi
        plant_v = loop.plant_in[:loop.n_v]
        pin_v = _elements(plant, plant_v)
        if sorted(pin_v) != sorted(plant_v):
            raise _NoLayout("the plant's v is not set whole")
        v_of = dict(zip(plant_v, (c_out[s] for s in loop.v_src)))
        c_v = _whole(ctrl, [v_of[nm] for nm in pin_v])

        def others(fmu: Any, names: Sequence[str], conn: Sequence[Unit]) -> list[Unit]:
            skip, out = {u[0] for u in conn}, []
            for unit in (_unit(fmu, nm)[0] for nm in names):
                if unit[0] not in skip and unit not in out:
                    out.append(unit)
            return out

        t_units = others(traj, gn["trajectory"], t_conn) + t_conn
        p_units = p_conn + others(plant, gn["plant"], p_conn)
        c_units = others(ctrl, gn["controller"], c_v) + c_v
        self.get_t = _Region(traj, t_units, 0)
        self.get_p = _Region(plant, p_units, self.get_t.n_values)
        self.get_c = _Region(ctrl, c_units, self.get_p.offset + self.get_p.n_values)
        self.set_c = _Region(ctrl, _whole(ctrl, cin_t + cin_p), self.get_p.offset - sum(u[2] for u in t_conn))
        phi = _whole(plant, loop.plant_in[loop.n_v:])
        end_c = self.get_c.offset + self.get_c.n_values
        self.set_p = _Region(plant, _whole(plant, pin_v) + phi, end_c - sum(u[2] for u in c_v))
        self.phi_at, self.n_phi = end_c, sum(u[2] for u in phi)
        self.width = end_c + self.n_phi
        # columns of the reference engine's recording arrays
        self.cols = {
            "trajectory": [self.get_t.column(x) for x in gn["trajectory"]],
            "plant": [self.get_p.column(x) for x in gn["plant"]],
            "controller": [self.get_c.column(x) for x in gn["controller"]],
            "controller_in": [self.set_c.column(x) for x in loop.ctrl_in],
            "plant_in": [self.set_p.column(x) for x in loop.plant_in],
        }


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
    general = loop.phi_fn is not None or not all(region.units for region in b.regions)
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


class _StepFlags:
    """The out arguments of fmi3DoStep, one set per FMU: terminateSimulation and earlyReturn of
    the three FMUs are six bytes of one 8-byte word, so one read (`word.value`) tells whether any
    was set (eventHandlingNeeded is not read: no event mode; fmpy's master ignores it too).
    Under FMI 2.0 there are none: `args` are empty and the word stays 0."""

    def __init__(self, fmi_version: int) -> None:
        self.word = ctypes.c_uint64(0)
        self.event = ctypes.c_bool(False)
        self.last = [ctypes.c_double(0.0) for _ in ROLES]
        at, ev = ctypes.addressof(self.word), ctypes.addressof(self.event)
        self.args = {role: () if fmi_version == 2 else tuple(ctypes.c_void_p(a) for a in (
            ev, at + 2 * i, at + 2 * i + 1, ctypes.addressof(self.last[i]))) for i, role in enumerate(ROLES)}

    def check(self, t: float, h: float) -> None:
        """StepEnded for the first FMU whose doStep set a flag (if any did)."""
        if self.word.value:
            flags = (ctypes.c_bool * 8).from_buffer(self.word)
            for i, role in enumerate(ROLES):
                check_step_flags(role, (False, flags[2 * i], flags[2 * i + 1], self.last[i].value), t, h)


class _Bound:
    """The loop's calls bound once: per FMU its raw functions and component, per get or set call
    (regions: get_t, get_p, get_c, set_c, set_p) the ctypes arguments before and after the
    pointer into the row (component, value references, their count; FMI 3.0: nValues after)."""

    def __init__(self, loop: Any, lay: Layout, rows: np.ndarray) -> None:
        version = loop.fmus["plant"].fmi_version
        self.raw = {role: RawFmi(loop.fmus[role].slave, version) for role in ROLES}
        self.get_name, self.set_name, self.do_name = FUNCTIONS[version]
        self.flags = _StepFlags(version)
        self.true = ctypes.c_int(1) if version == 2 else ctypes.c_bool(True)  # noSetFMUStatePriorToCurrentPoint
        self.comp = {role: ctypes.c_void_p(raw.component) for role, raw in self.raw.items()}
        self.regions = (lay.get_t, lay.get_p, lay.get_c, lay.set_c, lay.set_p)
        self._vr_arrays = [(ctypes.c_uint * max(len(r.vrs), 1))(*r.vrs) for r in self.regions]
        calls = []
        for r, vrs in zip(self.regions, self._vr_arrays):
            raw = self.raw[r.fmu.role]
            f = raw.get if r in (lay.get_t, lay.get_p, lay.get_c) else raw.set
            pre = (self.comp[r.fmu.role], ctypes.c_void_p(ctypes.addressof(vrs)), ctypes.c_size_t(len(r.vrs)))
            calls.append((f, pre, () if version == 2 else (ctypes.c_size_t(r.n_values),), 8 * r.offset))
        # (function, arguments before the pointer, after it, byte offset in a row) of each call
        self.get_t, self.get_p, self.get_c, self.set_c, self.set_p = calls
        self.do = [(self.raw[r].do_step, self.comp[r], self.flags.args[r]) for r in ROLES]
        self.base, self.stride = rows.ctypes.data, rows.strides[0]


def _exchange(loop: Any, lay: Layout, b: _Bound, rows: np.ndarray) -> Callable[[int, float, str], None]:
    """exchange(k, t_k, order): the reads and writes of communication point k in row k, one
    call at a time (t_0, and every point when phi is given)."""
    phi_fn, phi_at, n_phi = loop.phi_fn, lay.phi_at, lay.n_phi

    def call(spec: tuple, row: int, name: str) -> None:
        f, pre, post, off = spec
        if pre[2].value and (st := f(*pre, ctypes.c_void_p(row + off), *post)) > FMI_WARNING:
            raise _failed(name, st)

    def exchange(k: int, t: float, order: str) -> None:
        row = b.base + k * b.stride
        call(b.get_t, row, b.get_name)
        call(b.get_p, row, b.get_name)
        if order != "sample-hold":
            call(b.get_c, row, b.get_name)  # Jacobi: the controller's output before its inputs change
        call(b.set_c, row, b.set_name)
        if order == "sample-hold":
            call(b.get_c, row, b.get_name)
        if phi_fn is not None:
            rows[k, phi_at:phi_at + n_phi] = phi_fn(t)
        call(b.set_p, row, b.set_name)

    return exchange


def _do_steps(b: _Bound, t: float, h: float) -> None:
    ct, ch = ctypes.c_double(t), ctypes.c_double(h)
    for f, c, flags in b.do:
        if (st := f(c, ct, ch, b.true, *flags)) > FMI_WARNING:
            raise _failed(b.do_name, st)
    b.flags.check(t, h)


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
    """step(k0, k1), k1 - k0 <= BLOCK: the same calls inlined, each on a tuple of ctypes objects
    made once: per doStep (t_k and h_k written into its two c_double before each step), and per
    get or set call and staging row, with the pointer into that row; the block is copied into
    `rows` after its steps."""
    stage = np.zeros((BLOCK, rows.shape[1]))
    sb, ss = stage.ctypes.data, stage.strides[0]
    A_t, A_p, A_c, A_cin, A_pin = ([(*pre, ctypes.c_void_p(sb + i * ss + off), *post) for i in range(BLOCK)]
                                   for _, pre, post, off in (b.get_t, b.get_p, b.get_c, b.set_c, b.set_p))
    # the three doSteps' arguments, t_k and h_k set in t and h before each step
    t, h = ctypes.c_double(0.0), ctypes.c_double(0.0)
    D_t, D_c, D_p = ((c, t, h, b.true, *flags) for _, c, flags in b.do)
    tg, pg, cg, cs, ps = (spec[0] for spec in (b.get_t, b.get_p, b.get_c, b.set_c, b.set_p))
    td, cd, pd = (f for f, _, _ in b.do)
    W, jacobi, word = FMI_WARNING, order != "sample-hold", b.flags.word
    get, set_, do = b.get_name, b.set_name, b.do_name

    def step(k0: int, k1: int) -> None:
        if k1 - k0 > BLOCK:
            raise ValueError(f"at most {BLOCK} steps at a time, got {k1 - k0}")
        for i in range(k1 - k0):
            t.value, h.value = times[k0 + i], steps[k0 + i]
            if (st := td(*D_t)) > W or (st := cd(*D_c)) > W or (st := pd(*D_p)) > W:
                raise _failed(do, st)
            if word.value:
                b.flags.check(t.value, h.value)
            if (st := tg(*A_t[i])) > W or (st := pg(*A_p[i])) > W:
                raise _failed(get, st)
            if jacobi and (st := cg(*A_c[i])) > W:
                raise _failed(get, st)
            if (st := cs(*A_cin[i])) > W:
                raise _failed(set_, st)
            if not jacobi and (st := cg(*A_c[i])) > W:
                raise _failed(get, st)
            if (st := ps(*A_pin[i])) > W:
                raise _failed(set_, st)
        rows[k0 + 1:k1 + 1] = stage[:k1 - k0]

    step.alive = (stage, A_t, A_p, A_c, A_cin, A_pin, D_t, D_c, D_p, b)  # what the pointers point into
    return step
