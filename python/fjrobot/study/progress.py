"""A one-line progress bar on stderr: runs done, runs/s, ETA."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress", "format_duration"]


def format_duration(s: float) -> str:
    if s != s or s == float("inf"):
        return "?"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m{sec:02d}s" if h else (f"{m}m{sec:02d}s" if m else f"{sec}s")


class Progress:
    """total: runs of the study (with --limit: of the limited study); done: runs already in the
    table (a resumed study). The rate counts only the runs of this session."""

    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None, enabled: bool = True,
                 every_s: float = 0.5, width: int = 30) -> None:
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.every_s, self.width = every_s, width
        self.t0 = time.monotonic()
        self.last = -1e9
        self.failed = 0
        self.shown = -1  # the `done` of the last line written

    def line(self) -> str:
        new = self.done - self.start_done
        dt = max(time.monotonic() - self.t0, 1e-9)
        rate = new / dt
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(round(frac * self.width))
        fail = f"  {self.failed} failed" if self.failed else ""
        return (f"[{bar:<{self.width}}] {self.done}/{self.total} runs  {rate:.2f} runs/s  "
                f"ETA {format_duration(eta) if self.done < self.total else '0s'}{fail}")

    def advance(self, failed: bool = False) -> None:
        self.done += 1
        self.failed += int(failed)
        now = time.monotonic()
        if self.enabled and (now - self.last >= self.every_s or self.done == self.total):
            self.last = now
            self._show()

    def _show(self) -> None:
        self.shown = self.done
        self.stream.write("\r" + self.line())
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            if self.shown != self.done:
                self._show()
            self.stream.write("\n")
            self.stream.flush()
