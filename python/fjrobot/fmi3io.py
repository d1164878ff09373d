"""Reading and writing FMI 3.0 Float64 values by element name in one call (cosim.py's FMI 3.0
loop on the reference engine; the direct engine, direct.py, reads the same whole variables
straight into its rows): an array variable is read and written whole (fmi3GetFloat64 /
fmi3SetFloat64 with nValues = its number of elements), the elements picked out by index from
buffers made once."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np


class Float64IO:
    """cosim's `_RealIO` for FMI 3.0 element names (wiring.Element): one fmi3GetFloat64 /
    fmi3SetFloat64 of the whole variables they belong to; `values` holds the elements asked
    for, in their order. Elements of an array that are not asked for keep, on set, the
    values read when this was made."""

    def __init__(self, slave: Any, elements: Sequence[Any]) -> None:
        from fmpy.fmi3 import fmi3Float64, fmi3ValueReference

        self.slave = slave
        self.n = len(elements)
        variables: list[Any] = []
        for e in elements:
            if not any(e.variable is v for v in variables):
                variables.append(e.variable)
        at, first = 0, {}
        for v in variables:
            first[id(v)] = at
            at += next(e.size for e in elements if e.variable is v)
        self._nvr, self._n_values = len(variables), at
        self._vr = (fmi3ValueReference * max(self._nvr, 1))(*[v.valueReference for v in variables])
        self._buf = (fmi3Float64 * max(at, 1))()
        self._all = np.ctypeslib.as_array(self._buf)[:at]
        self._pick = np.array([first[id(e.variable)] + e.offset for e in elements], dtype=np.intp)
        # The elements asked for are the variables' elements in order (the usual case): values is
        # the buffer itself, nothing to pick.
        self._whole = at == self.n and bool(np.array_equal(self._pick, np.arange(self.n)))
        self.values = self._all if self._whole else np.zeros(self.n)
        if self._nvr:
            self.slave.fmi3GetFloat64(self.slave.component, self._vr, self._nvr, self._buf, self._n_values)

    def get(self) -> np.ndarray:
        """Read into self.values (kept between calls: copy it if kept)."""
        if self.n:
            self.slave.fmi3GetFloat64(self.slave.component, self._vr, self._nvr, self._buf, self._n_values)
            if not self._whole:
                np.take(self._all, self._pick, out=self.values)
        return self.values

    def set(self) -> None:
        """Write self.values (fill it first)."""
        if self.n:
            if not self._whole:
                self._all[self._pick] = self.values
            self.slave.fmi3SetFloat64(self.slave.component, self._vr, self._nvr, self._buf, self._n_values)
