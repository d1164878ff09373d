"""Where the fmpy master unpacks an FMU file.

By default every run unpacks its own copy of each FMU (fmpy.extract, a fresh temporary folder)
and removes it when the run ends. Inside `shared_unpacking()` each file (path, size, modification
time) is unpacked once and its folder reused by every run of the block, then removed when the
outermost block ends: the report's dozen runs of the same three FMUs unpack each once.
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["shared_unpacking", "unpack", "release"]

_shared: dict[tuple[str, int, int], str] | None = None
_depth = 0


@contextmanager
def shared_unpacking() -> Iterator[None]:
    """Reuse one unpacked folder per FMU file within this block (nested blocks share the outer one)."""
    global _shared, _depth
    if _depth == 0:
        _shared = {}
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0:
            folders, _shared = list((_shared or {}).values()), None
            for d in folders:
                shutil.rmtree(d, ignore_errors=True)


def unpack(path: str | Path) -> tuple[str, bool]:
    """(folder, owned) for the FMU file `path`: owned means the caller removes it (release)."""
    from fmpy import extract

    if _shared is None:
        return str(extract(str(path))), True
    st = os.stat(path)
    key = (str(Path(path).resolve()), st.st_size, st.st_mtime_ns)
    folder = _shared.get(key)
    if folder is None or not os.path.isdir(folder):
        folder = _shared[key] = str(extract(str(path)))
    return folder, False


def release(folder: str | None, owned: bool) -> None:
    """Remove an unpacked folder the caller owns; a shared one stays until its block ends."""
    if folder is not None and owned:
        shutil.rmtree(folder, ignore_errors=True)
