"""One progress line for long runs: label, simulated time / stop time, elapsed wall time."""

from __future__ import annotations

import sys
import time as _time


class Progress:
    """One progress line: scenario, simulated time / stop time, elapsed wall time.

    On a TTY the line is rewritten in place (\\r); otherwise a line is printed every
    `interval` seconds of wall time (and at the end)."""

    def __init__(self, stream=None, interval: float = 5.0) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = interval
        self.label = ""
        self.t0 = _time.perf_counter()
        self.last = -1e9
        self._width = 0

    def start(self, label: str) -> None:
        self.label = label
        self.t0 = _time.perf_counter()
        self.last = -1e9

    def __call__(self, t: float, t_stop: float) -> None:
        now = _time.perf_counter()
        done = t >= t_stop - 1e-12
        if not self.tty and not done and now - self.last < self.interval:
            return
        if self.tty and not done and now - self.last < 0.1:
            return
        self.last = now
        pct = 100.0 * t / t_stop if t_stop > 0 else 100.0
        msg = f"[{self.label}] t = {t:7.3f} / {t_stop:g} s ({pct:5.1f} %), wall {now - self.t0:7.1f} s"
        if self.tty:
            pad = max(0, self._width - len(msg))
            self.stream.write("\r" + msg + " " * pad)
            self._width = len(msg)
            if done:
                self.stream.write("\n")
                self._width = 0
        else:
            self.stream.write(msg + "\n")
        self.stream.flush()

    def note(self, msg: str) -> None:
        if self.tty and self._width:
            self.stream.write("\n")
            self._width = 0
        self.stream.write(msg + "\n")
        self.stream.flush()
