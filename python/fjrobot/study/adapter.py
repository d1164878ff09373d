"""The one place where the studies touch the fmpy closed-loop master (`fjrobot.cosim`).

A study runs thousands of closed loops on the same three FMUs. `cosim.simulate_loop` unpacks,
instantiates and frees every FMU on every call; here a `LoopSession` unpacks each FMU once, keeps
one instance per role alive, and runs `simulate_loop` itself on those instances, calling
fmi2Reset (start values restored) instead of fmi2Instantiate from the second run on. The loop,
its wiring and its recording stay `simulate_loop`'s: a session's run is the same sequence of FMI
calls as a fresh `simulate_loop` after instantiation (tests/python/test_study.py checks that the
results are equal bit for bit, also after a run with other parameters).

How: while a session runs, `cosim._Fmu` (simulate_loop's per-FMU helper) is replaced by
`_ReusedFmu`, which takes the already unpacked directory and the live instance from the session.
If the master is restructured, this module is what to adapt.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
import threading
from ctypes import byref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from .. import cosim
from ..ssp import loop_ssp
from ..wiring import ROLES, ModelDesc

__all__ = ["CosimResult", "LoopSession", "RunError", "fmu_digest", "scenario_paths"]

CosimResult = cosim.CosimResult
_PATCH_LOCK = threading.Lock()  # simulate_loop looks _Fmu up as a module global: one run at a time


def scenario_paths(controller: str, fmu_dir: str | Path) -> dict[str, Path]:
    """{"trajectory", "controller", "plant"} -> .fmu path for controller "dafc" or "mfpic", and
    "ssp" -> the closed loop's SSP beside them (the loop's wiring, fjrobot.ssp)."""
    traj, ctrl, plant = cosim.scenario_fmus(controller, fmu_dir)
    return {"trajectory": traj, "controller": ctrl, "plant": plant, "ssp": loop_ssp(ctrl)}


def fmu_digest(data: bytes) -> str:
    """A short content hash of an FMU's bytes (names the unpacked directory)."""
    return hashlib.sha256(data).hexdigest()[:16]


class RunError(RuntimeError):
    """A run that failed; the message includes what the FMUs logged (warnings and errors)."""


LOG_KEEP = 8  # messages of status warning or worse kept per run and role


@dataclass
class _Slot:
    """One role's FMU: its file, model description, unpacked directory and live instance, and
    the messages its logger callback received during the current run."""

    desc: ModelDesc
    unzipdir: str
    slave: Any = None
    log: list[str] = field(default_factory=list)
    _callbacks: Any = None

    def callbacks(self) -> Any:
        """fmi2CallbackFunctions whose logger keeps warnings and errors in self.log (instead of
        printing them: a study runs thousands of loops)."""
        if self._callbacks is None:
            from fmpy import calloc, free
            from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                                   fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
            from fmpy.logging import addLoggerProxy

            def logger(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
                if status >= 1 and len(self.log) < LOG_KEEP:  # fmi2Warning and worse
                    self.log.append(message.decode("utf-8", "replace"))

            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(logger)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(cb))
            self._callbacks = cb
        return self._callbacks

    def discard(self) -> None:
        """Free the instance (after an error: the next run instantiates a fresh one)."""
        if self.slave is not None:
            try:
                self.slave.freeInstance()
            except Exception:
                pass
            self.slave = None


class _ReusedFmu(cosim._Fmu):
    """cosim._Fmu over a session's slot: no unpacking, reset instead of a new instance, and
    close() keeps the instance and the files."""

    session: "LoopSession | None" = None  # set while a session runs (under _PATCH_LOCK)

    def __init__(self, path: str | Path, role: str, instance_name: str) -> None:  # noqa: D107
        assert self.session is not None, "_ReusedFmu outside LoopSession.run"
        slot = self.session.slots[role]
        self.path, self.role, self.md, self.vars = slot.desc.path, role, slot.desc.md, slot.desc.vars
        self.instance_name = instance_name
        self.unzipdir = slot.unzipdir
        self.slot = slot
        self.slave = None
        self.instantiated = False
        self.initialized = False

    def instantiate(self, logging_on: bool) -> None:
        if self.slot.slave is None:
            from fmpy.fmi2 import FMU2Slave

            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                                   modelIdentifier=self.md.coSimulation.modelIdentifier,
                                   instanceName=self.instance_name)
            self.slave.instantiate(visible=False, callbacks=self.slot.callbacks(), loggingOn=logging_on)
            self.instantiated = True
            self.slot.slave = self.slave
        else:
            self.slave = self.slot.slave
            self.slave.reset()
            self.instantiated = True

    def close(self) -> None:
        """Terminate; on any failure free the instance so that the next run starts clean."""
        if self.slave is not None and self.initialized:
            try:
                self.slave.terminate()
            except Exception:
                self.slot.discard()
        self.slave = None


class LoopSession:
    """Three FMUs unpacked once into `workdir`, instantiated on the first run and reset for
    every further one. fmus: role -> .fmu path, or role -> the .fmu's bytes (a worker that has
    no access to the client's files), and optionally "ssp" -> the loop's SSP (path or bytes; by
    default the SSP beside the controller FMU). Not thread-safe by itself; runs are serialised by
    a lock."""

    def __init__(self, fmus: Mapping[str, str | Path | bytes], workdir: str | Path | None = None) -> None:
        self._own_dir = workdir is None
        self.workdir = Path(tempfile.mkdtemp(prefix="fjr-study-") if workdir is None else workdir)
        self.slots: dict[str, _Slot] = {}
        self.runs = 0
        from fmpy import extract

        try:
            for role in ROLES:
                path = self._materialise(role, fmus[role])
                unzipdir = self.workdir / f"{path.stem}-unzipped"
                if not unzipdir.is_dir():
                    extract(str(path), unzipdir=str(unzipdir))
                self.slots[role] = _Slot(ModelDesc(path, role), str(unzipdir))
            self.ssp = self._materialise("ssp", fmus["ssp"], ".ssp") if fmus.get("ssp") is not None else None
        except BaseException:
            self.close()
            raise

    def _materialise(self, role: str, src: str | Path | bytes, suffix: str = ".fmu") -> Path:
        if not isinstance(src, (bytes, bytearray)):
            return Path(src)
        path = self.workdir / f"{role}-{fmu_digest(bytes(src))}{suffix}"
        if not path.is_file():
            tmp = path.with_suffix(".part")
            tmp.write_bytes(bytes(src))
            tmp.replace(path)
        return path

    def run(self, **kwargs: Any) -> CosimResult:
        """cosim.simulate_loop(trajectory, controller, plant, **kwargs) on the session's FMUs."""
        with _PATCH_LOCK:
            original = cosim._Fmu
            cosim._Fmu = _ReusedFmu
            _ReusedFmu.session = self
            for slot in self.slots.values():
                slot.log.clear()
            try:
                paths = [self.slots[r].desc.path for r in ROLES]
                if self.ssp is not None:
                    kwargs.setdefault("ssp", self.ssp)
                result = cosim.simulate_loop(*paths, **kwargs)
            except Exception as e:
                log = "; ".join(f"{role}: {m}" for role, slot in self.slots.items() for m in slot.log)
                for slot in self.slots.values():  # an instance may be in the error state
                    slot.discard()
                raise RunError(f"{e}" + (f" | FMU log: {log}" if log else "")) from e
            except BaseException:
                for slot in self.slots.values():
                    slot.discard()
                raise
            finally:
                cosim._Fmu = original
                _ReusedFmu.session = None
            self.runs += 1
            return result

    def close(self) -> None:
        """Free the instances and delete the unpacked files (if the session made the directory)."""
        for slot in self.slots.values():
            slot.discard()
        self.slots = {}
        if self._own_dir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> "LoopSession":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
