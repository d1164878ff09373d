"""The project's paper report: runs the scenarios of SPEC §5 on the FMUs and writes what it finds.

    python -m fjrobot.report --fmu-dir DIR [--out out/report] [--stop-time 15] [--step 0.001]
                             [--scenarios S1,S1-stable,S2] [--stability-json FILE]

Scenarios (all on fmpy, `cosim.simulate_loop`, sample-hold order: no added delay):
  S1         "paper as written": plant, trajectory and DAFC defaults (alpha = 200, 600, 500, 400)
  S1-stable  the same with the DAFC adaptation gains alpha of the stability analysis's stable
             design (the Rust bin `stability`, run from the repository root)
  S2         the MFPIC of SPEC §4 with its defaults (Table 4), tau_s and dtheta_m wired from the plant

Writes into the output folder: report.md, summary.json, <scenario>.csv (time and every recorded
variable), PNG figures like the paper's Figs. 3-8 (S1, S1-stable) and 10-11 (S2),
stability.json (the analysis's own output) and, with the diagnostic runs, stability-h0.2ms.json
(the analysis rerun at h = 0.2 ms, whose design is used only if strictly stable). Exit status 0 only if every requested scenario ran;
a scenario that cannot run (FMU missing, simulation error, stability analysis failed for
S1-stable) is reported in report.md and summary.json and makes the exit status non-zero.

Every explanation in the "Differences from the paper" section is generated from the numbers of
the runs and of the analysis; nothing there is a stored result.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import platform
import subprocess
import sys
import time as _time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from .cosim import CosimResult, fmu_paths, simulate_loop

__all__ = [
    "PAPER",
    "SCENARIOS",
    "StabilityInfo",
    "parse_stability",
    "run_stability",
    "joint_metrics",
    "main",
]

REPO_ROOT = Path(__file__).resolve().parents[2]

# --------------------------------------------------------------------------------------------
# the paper's numbers (section 4 text; nothing else is stored)
# --------------------------------------------------------------------------------------------

PAPER = {
    "S1": {
        "max_e": [0.049, -0.069, 0.007, 0.005],
        "max_i": [0.61, 0.53, -3.7, 0.003],
        "source": "Simulation 1, section 4 (Figs. 5, 7)",
    },
    "S2": {
        "max_e": [0.25, 0.23, 0.023, 0.089],
        "max_tau_d4": 615.0,
        "source": "Simulation 2, section 4 (Figs. 10, 11)",
    },
}
PAPER["S1-stable"] = PAPER["S1"]  # the paper has only one DAFC run; compare both with it
PAPER_ALPHA = [200.0, 600.0, 500.0, 400.0]


@dataclass
class Scenario:
    name: str
    controller: str  # "dafc" | "mfpic"
    title: str
    description: str


SCENARIOS: dict[str, Scenario] = {
    "S1": Scenario(
        "S1", "dafc", "S1 — DAFC, paper as written",
        "Plant, trajectory and DAFC defaults (kp = kd = 1, k1 = 0.4, alpha = 200, 600, 500, 400, "
        "sigma = 0.3, v_max = 42 V, Q = I), h = 1 ms, sample-hold order.",
    ),
    "S1-stable": Scenario(
        "S1-stable", "dafc", "S1-stable — DAFC with the stability analysis's design alpha",
        "As S1, with the adaptation gains alpha chosen by the project's linear stability analysis "
        "(SPEC §6); every other parameter at its default.",
    ),
    "S2": Scenario(
        "S2", "mfpic", "S2 — MFPIC (SPEC §4 interpretation)",
        "The MFPIC with its defaults (Table 4 gains k_i, k_p; s_e = s_r = 1, G0 = 1, beta = 0.5, "
        "k_tau = 1), plant tau_s and dtheta_m wired to the controller, same plant and trajectory.",
    ),
}
DEFAULT_SCENARIOS = ("S1", "S1-stable", "S2")


# --------------------------------------------------------------------------------------------
# progress display
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# stability analysis: run the Rust bin, adapt its JSON
# --------------------------------------------------------------------------------------------


@dataclass
class StabilityInfo:
    """What the report needs from the stability analysis (any schema, see parse_stability).

    ran: the analysis ran and its JSON was read; ok: it also gave a usable design alpha.
    Windows are lists of (lo, hi); None at an end means no bound inside the scan."""

    ok: bool
    ran: bool = False
    message: str = ""
    raw: Any = None
    schema: str | None = None
    wall_time: float = 0.0
    command: list[str] = field(default_factory=list)
    step: float | None = None
    paper_alpha: list[float] | None = None
    paper_spectral_radius: float | None = None
    paper_eigenvalues: list[complex] = field(default_factory=list)
    paper_stable: bool | None = None
    paper_modes: list[dict[str, Any]] = field(default_factory=list)
    open_loop_modes: list[dict[str, Any]] = field(default_factory=list)
    linearised: list[dict[str, Any]] = field(default_factory=list)
    alpha_windows: list[list[tuple[float | None, float | None]]] | None = None
    alpha_stable_at_nominal: list[bool] | None = None
    alpha_scan: tuple[float, float] | None = None
    uniform_scale_window: list[tuple[float | None, float | None]] | None = None
    uniform_stable_at_unit: bool | None = None
    uniform_scan: tuple[float, float] | None = None
    design_alpha: list[float] | None = None
    design_rule: str | None = None
    design_error: str | None = None
    design_spectral_radius: float | None = None
    design_eigenvalues: list[complex] = field(default_factory=list)
    design_modes: list[dict[str, Any]] = field(default_factory=list)
    design_windows: list[list[tuple[float | None, float | None]]] | None = None
    design_margins: list[dict[str, Any]] = field(default_factory=list)
    design_criterion: str | None = None
    design_strictly_stable: bool | None = None
    design_resolved_spectral_radius: float | None = None
    design_resonances: list[dict[str, Any]] = field(default_factory=list)
    design_uniform_window: list[tuple[float | None, float | None]] | None = None
    paper_resolved_spectral_radius: float | None = None
    paper_resonances: list[dict[str, Any]] = field(default_factory=list)
    uniform_criterion: str | None = None
    uniform_resolved_window: list[tuple[float | None, float | None]] | None = None
    uniform_resolved_criterion: str | None = None
    unresolved_resonances: list[dict[str, Any]] = field(default_factory=list)
    horizon: float | None = None
    max_amplification: float | None = None
    step_sensitivity: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def cx(z: Iterable[complex]) -> list[list[float]]:
            return [[float(c.real), float(c.imag)] for c in z]

        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("raw",)}
        d["paper_eigenvalues"] = cx(self.paper_eigenvalues)
        d["design_eigenvalues"] = cx(self.design_eigenvalues)
        return _jsonable(d)


def _interval_from_report(iv: Mapping[str, Any]) -> tuple[float | None, float | None]:
    lo = iv.get("lower")
    hi = iv.get("upper")
    return (float(lo["value"]) if isinstance(lo, Mapping) else None,
            float(hi["value"]) if isinstance(hi, Mapping) else None)


def _mode_from_report(m: Mapping[str, Any]) -> dict[str, Any]:
    z = m.get("z")
    s = m.get("s") or {}
    return {
        "z": complex(z["re"], z["im"]) if isinstance(z, Mapping) else None,
        "modulus": m.get("modulus"),
        "s": complex(s.get("re", 0.0), s.get("im", 0.0)),
        "wn": m.get("natural_frequency"),
        "wd": m.get("damped_frequency"),
        "zeta": m.get("damping_ratio"),
        "joint": m.get("joint"),
        "share": (max(m["joint_participation"]) if m.get("joint_participation") else None),
        "state": m.get("dominant_state"),
    }


def _parse_stability_report_v1(doc: Mapping[str, Any], n: int) -> StabilityInfo:
    """The `stability-report/1` schema of the project's stability crate (stability/src/report.rs)."""
    info = StabilityInfo(ok=False, ran=True, raw=doc, schema=str(doc.get("schema")))
    info.step = doc.get("step")
    nom = doc.get("nominal") or {}
    info.paper_alpha = [float(a) for a in nom.get("alpha", [])] or None
    info.paper_spectral_radius = nom.get("spectral_radius")
    info.paper_stable = nom.get("stable")
    info.paper_modes = [_mode_from_report(m) for m in nom.get("modes", [])]
    info.paper_resolved_spectral_radius = nom.get("resolved_spectral_radius")
    info.paper_resonances = list(nom.get("resonances") or [])
    info.horizon = doc.get("horizon")
    info.max_amplification = doc.get("max_amplification")
    info.unresolved_resonances = list(doc.get("unresolved_resonances") or [])
    for sp in doc.get("step_sensitivity") or []:
        if isinstance(sp, Mapping):
            info.step_sensitivity.append({"step": sp.get("step"), "unresolved_resonances": sp.get("unresolved_resonances"),
                                          "intervals": [_interval_from_report(iv) for iv in sp.get("intervals", [])]})
    for m in info.paper_modes:
        if m["z"] is not None:
            info.paper_eigenvalues.append(m["z"])
            if abs(m["z"].imag) > 0:
                info.paper_eigenvalues.append(m["z"].conjugate())
    info.open_loop_modes = [_mode_from_report(m) for m in (doc.get("open_loop") or {}).get("continuous_modes", [])]
    info.linearised = list((doc.get("gains") or {}).get("linearised", []))
    scan = doc.get("scan") or {}
    if "min" in scan:
        info.alpha_scan = (float(scan["min"]), float(scan["max"]))
    wins = doc.get("windows_others_at_nominal")
    if isinstance(wins, list):
        wins = sorted(wins, key=lambda w: w.get("joint", 0))
        info.alpha_windows = [[_interval_from_report(iv) for iv in w.get("intervals", [])] for w in wins]
        info.alpha_stable_at_nominal = [bool(w.get("stable_at_nominal")) for w in wins]
    uni = doc.get("uniform_scale") or {}
    if "intervals" in uni:
        info.uniform_scale_window = [_interval_from_report(iv) for iv in uni["intervals"]]
        info.uniform_stable_at_unit = uni.get("stable_at_unit_scale")
        info.uniform_criterion = uni.get("criterion")
        us = uni.get("scan") or {}
        if "min" in us:
            info.uniform_scan = (float(us["min"]), float(us["max"]))
    rb = doc.get("uniform_scale_resolved_band")
    if isinstance(rb, Mapping) and "intervals" in rb:
        info.uniform_resolved_window = [_interval_from_report(iv) for iv in rb["intervals"]]
        info.uniform_resolved_criterion = rb.get("criterion")
    info.notes = [str(x) for x in doc.get("notes", [])]
    info.extra = {k: doc.get(k) for k in ("model", "robot", "joints", "step") if k in doc}
    info.extra["operating_point"] = doc.get("operating_point")
    info.extra["open_loop_zoh_spectral_radius"] = (doc.get("open_loop") or {}).get("zoh_spectral_radius")
    design = doc.get("design")
    info.design_error = doc.get("design_error")
    if isinstance(design, Mapping):
        info.design_alpha = [float(a) for a in design.get("alpha", [])] or None
        info.design_rule = design.get("rule")
        cl = design.get("closed_loop") or {}
        info.design_spectral_radius = cl.get("spectral_radius")
        info.design_modes = [_mode_from_report(m) for m in cl.get("modes", [])]
        info.design_eigenvalues = [m["z"] for m in info.design_modes if m["z"] is not None]
        dw = design.get("windows_others_at_design")
        if isinstance(dw, list):
            dw = sorted(dw, key=lambda w: w.get("joint", 0))
            info.design_windows = [[_interval_from_report(iv) for iv in w.get("intervals", [])] for w in dw]
        info.design_margins = list(design.get("margins", []))
        info.design_criterion = design.get("criterion")
        info.design_strictly_stable = design.get("strictly_stable")
        info.design_resolved_spectral_radius = cl.get("resolved_spectral_radius")
        info.design_resonances = list(cl.get("resonances") or [])
        du = design.get("uniform_scale") or {}
        if "intervals" in du:
            info.design_uniform_window = [_interval_from_report(iv) for iv in du["intervals"]]
    if info.design_alpha is None:
        info.message = "the stability analysis proposes no stable design" + (f": {info.design_error}" if info.design_error else "")
        return info
    if len(info.design_alpha) != n or any(not (a > 0 and math.isfinite(a)) for a in info.design_alpha):
        info.message = f"design alpha {info.design_alpha} is not {n} positive finite gains"
        return info
    info.ok = True
    info.message = "ok"
    return info


def _norm_key(k: str) -> str:
    return "".join(ch for ch in str(k).lower() if ch.isalnum())


def _walk(obj: Any, path: tuple[str, ...] = ()) -> Iterable[tuple[tuple[str, ...], Any]]:
    """(path, value) for every node of a JSON document (dict keys and list indices)."""
    yield path, obj
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            yield from _walk(v, path + (str(k),))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _walk(v, path + (f"#{i}",))


def _find(doc: Any, *token_sets: Sequence[str], under: Sequence[str] = (), exclude: Sequence[str] = (),
          pred: Callable[[Any], bool] | None = None) -> tuple[tuple[str, ...], Any] | None:
    """First node whose last key contains every token of one of token_sets (tried in order),
    whose path contains every token of `under` and none of `exclude`, and for which pred holds.
    Shorter paths win within one token set."""
    nodes = [(p, v) for p, v in _walk(doc) if p and not p[-1].startswith("#")]
    for tokens in token_sets:
        hits = []
        for p, v in nodes:
            last = _norm_key(p[-1])
            full = "/".join(_norm_key(x) for x in p)
            if all(_norm_key(t) in last for t in tokens) and all(_norm_key(u) in full for u in under) \
                    and not any(_norm_key(x) in full for x in exclude) and (pred is None or pred(v)):
                hits.append((len(p), p, v))
        if hits:
            hits.sort(key=lambda h: h[0])
            return hits[0][1], hits[0][2]
    return None


def _as_complex(x: Any) -> complex | None:
    if isinstance(x, bool):
        return None
    if isinstance(x, (int, float)):
        return complex(float(x), 0.0)
    if isinstance(x, str):
        try:
            return complex(x.replace(" ", "").replace("i", "j"))
        except ValueError:
            return None
    if isinstance(x, (list, tuple)) and len(x) == 2 and all(isinstance(y, (int, float)) and not isinstance(y, bool) for y in x):
        return complex(float(x[0]), float(x[1]))
    if isinstance(x, Mapping):
        re_ = next((x[k] for k in x if _norm_key(k) in ("re", "real")), None)
        im_ = next((x[k] for k in x if _norm_key(k) in ("im", "imag", "imaginary")), 0.0)
        if isinstance(re_, (int, float)):
            return complex(float(re_), float(im_ or 0.0))
        # {"value": [re, im], "abs": ...} and the like
        for k in x:
            if _norm_key(k) in ("value", "lambda", "eigenvalue", "z"):
                return _as_complex(x[k])
    return None


def _as_complex_list(x: Any) -> list[complex] | None:
    if isinstance(x, Mapping):
        for k in x:
            if _norm_key(k) in ("values", "eigenvalues", "list", "all"):
                return _as_complex_list(x[k])
        return None
    if not isinstance(x, list):
        return None
    out = []
    for y in x:
        c = _as_complex(y)
        if c is None:
            return None
        out.append(c)
    return out


def _as_float(x: Any) -> float | None:
    if isinstance(x, bool) or x is None:
        return None
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, str):
        try:
            return float(x)
        except ValueError:
            return None
    if isinstance(x, Mapping):
        for k in x:
            if _norm_key(k) in ("value", "rho", "spectralradius", "radius"):
                return _as_float(x[k])
    return None


def _as_float_list(x: Any, n: int | None = None) -> list[float] | None:
    if isinstance(x, Mapping):
        # {"1": a, "2": b} or {"alpha": [...]}
        for k in x:
            if _norm_key(k) in ("alpha", "values", "value", "gains"):
                return _as_float_list(x[k], n)
        try:
            items = sorted(x.items(), key=lambda kv: int(str(kv[0]).strip("[]joint_ ")))
            vals = [_as_float(v) for _, v in items]
            if all(v is not None for v in vals) and vals:
                return vals  # type: ignore[return-value]
        except ValueError:
            return None
        return None
    if not isinstance(x, list) or not x:
        return None
    vals = [_as_float(v) for v in x]
    if any(v is None for v in vals):
        return None
    if n is not None and len(vals) != n:
        return None
    return vals  # type: ignore[return-value]


def _as_interval(x: Any) -> tuple[float, float] | None:
    if isinstance(x, (list, tuple)) and len(x) == 2:
        lo, hi = _as_float(x[0]), _as_float(x[1])
        if lo is not None and hi is not None:
            return (lo, hi)
        if x[1] is None and lo is not None:
            return (lo, math.inf)
    if isinstance(x, Mapping):
        lo = hi = None
        for k, v in x.items():
            nk = _norm_key(k)
            if nk in ("lo", "low", "lower", "min", "from", "start", "alphamin", "minalpha", "lowerbound", "left", "a"):
                lo = _as_float(v)
            elif nk in ("hi", "high", "upper", "max", "to", "end", "alphamax", "maxalpha", "upperbound", "right", "b"):
                hi = _as_float(v) if v is not None else math.inf
        if lo is not None and hi is not None:
            return (lo, hi)
    return None


def _as_intervals(x: Any) -> list[tuple[float, float]] | None:
    """One window (lo, hi) or a list of windows."""
    iv = _as_interval(x)
    if iv is not None:
        return [iv]
    if isinstance(x, Mapping):
        for k in x:
            if _norm_key(k) in ("window", "windows", "interval", "intervals", "range", "ranges", "stable", "stablerange"):
                got = _as_intervals(x[k])
                if got is not None:
                    return got
        return None
    if isinstance(x, list) and x:
        out = []
        for y in x:
            iv = _as_interval(y)
            if iv is None:
                return None
            out.append(iv)
        return out
    return None


def _per_joint_windows(x: Any, n: int | None) -> list[list[tuple[float, float]]] | None:
    """Per-joint windows from a list (one entry per joint) or a {joint: window} map."""
    entries: list[Any] | None = None
    if isinstance(x, list):
        entries = x
    elif isinstance(x, Mapping):
        try:
            entries = [v for _, v in sorted(x.items(), key=lambda kv: int("".join(c for c in str(kv[0]) if c.isdigit()) or "x"))]
        except ValueError:
            entries = None
    if not entries:
        return None
    out = []
    for e in entries:
        w = _as_intervals(e)
        if w is None and isinstance(e, Mapping):
            # {"joint": 1, "alpha_min": .., "alpha_max": ..} or nested {"window": ...}
            w = _as_intervals({k: v for k, v in e.items() if _norm_key(k) != "joint"})
        if w is None:
            return None
        out.append(w)
    if n is not None and len(out) != n:
        return None
    return out


def parse_stability(doc: Any, n: int = 4) -> StabilityInfo:
    """Adapt the stability bin's JSON to StabilityInfo, tolerant of the schema's spelling.

    Looks for (case/punctuation-insensitive key tokens):
      paper spectral radius   'spectral radius' under a 'paper' key (or a top-level one)
      paper eigenvalues       'eigenvalues' under 'paper' ([re, im] pairs, {re, im}, "a+bj")
      per-joint alpha windows 'window'/'range'/'interval' with 'alpha' or 'joint'
      uniform scale window    'uniform'/'scale' + 'window'/'range'
      design alpha            'design'/'chosen'/'stable'/'recommended' + 'alpha'
    Missing pieces stay None; `ok` needs at least the design alpha.
    """
    if isinstance(doc, Mapping) and str(doc.get("schema", "")).startswith("stability-report/"):
        return _parse_stability_report_v1(doc, n)
    info = StabilityInfo(ok=False, raw=doc)
    if not isinstance(doc, Mapping):
        info.message = "stability JSON is not an object"
        return info
    info.ran = True

    is_float = lambda v: _as_float(v) is not None  # noqa: E731
    is_cx_list = lambda v: _as_complex_list(v) is not None and len(_as_complex_list(v) or []) > 0  # noqa: E731

    # paper gains
    hit = _find(doc, ("paper", "alpha"), ("alpha",), under=("paper",), pred=lambda v: _as_float_list(v, n) is not None)
    if hit:
        info.paper_alpha = _as_float_list(hit[1], n)
    hit = _find(doc, ("spectral", "radius"), ("rho",), ("radius",), under=("paper",), pred=is_float) \
        or _find(doc, ("paper", "spectral"), ("paper", "rho"), pred=is_float)
    if hit:
        info.paper_spectral_radius = _as_float(hit[1])
    hit = _find(doc, ("eigenvalues",), ("eig",), under=("paper",), pred=is_cx_list) \
        or _find(doc, ("paper", "eig"), pred=is_cx_list)
    if hit:
        info.paper_eigenvalues = _as_complex_list(hit[1]) or []
    hit = _find(doc, ("stable",), under=("paper",), pred=lambda v: isinstance(v, bool))
    if hit:
        info.paper_stable = bool(hit[1])
    elif info.paper_spectral_radius is not None:
        info.paper_stable = info.paper_spectral_radius < 1.0

    # per-joint windows
    for tokens in (("alpha", "window"), ("joint", "window"), ("window",), ("alpha", "range"), ("joint", "range"),
                   ("alpha", "interval"), ("stable", "alpha", "range"), ("ranges",), ("intervals",), ("joints",)):
        hit = _find(doc, tokens, exclude=("uniform", "scale"), pred=lambda v: _per_joint_windows(v, n) is not None)
        if hit:
            info.alpha_windows = _per_joint_windows(hit[1], n)
            break
    hit = _find(doc, ("uniform", "window"), ("uniform", "range"), ("uniform", "interval"), ("scale", "window"),
                ("scale", "range"), ("uniform",), pred=lambda v: _as_intervals(v) is not None)
    if hit:
        info.uniform_scale_window = _as_intervals(hit[1])

    # design
    hit = _find(doc, ("design", "alpha"), ("chosen", "alpha"), ("stable", "alpha"), ("recommended", "alpha"),
                ("selected", "alpha"), ("alpha",), under=("design",), pred=lambda v: _as_float_list(v, n) is not None) \
        or _find(doc, ("design", "alpha"), ("chosen", "alpha"), ("stable", "alpha"), ("recommended", "alpha"),
                 ("selected", "alpha"), exclude=("paper", "window", "range"), pred=lambda v: _as_float_list(v, n) is not None)
    if hit:
        info.design_alpha = _as_float_list(hit[1], n)
    hit = _find(doc, ("spectral", "radius"), ("rho",), ("radius",), under=("design",), pred=is_float) \
        or _find(doc, ("design", "spectral"), ("design", "rho"), ("stable", "spectral"), pred=is_float)
    if hit:
        info.design_spectral_radius = _as_float(hit[1])
    hit = _find(doc, ("eigenvalues",), ("eig",), under=("design",), pred=is_cx_list)
    if hit:
        info.design_eigenvalues = _as_complex_list(hit[1]) or []

    # unrecognised but useful scalars (kept for the report's raw table)
    for p, v in _walk(doc):
        if p and not any(s.startswith("#") for s in p) and isinstance(v, (int, float, str, bool)) and len(p) <= 3:
            info.extra["/".join(p)] = v

    if info.design_alpha is None:
        info.message = "the stability JSON has no recognisable design alpha (one per joint)"
        return info
    if any(not (a > 0 and math.isfinite(a)) for a in info.design_alpha):
        info.message = f"design alpha {info.design_alpha} is not positive and finite"
        return info
    info.ok = True
    info.message = "ok"
    return info


def run_stability(out_dir: Path, json_path: Path | None = None, timeout: float = 1800.0,
                  n: int = 4, note: Callable[[str], None] = print, step: float | None = None,
                  name: str = "stability.json") -> StabilityInfo:
    """Run `cargo run --release -q -p stability -- --json FILE [--step H]` from the repo root
    (unless json_path is given: then just read that file) and adapt its output. FILE is
    out_dir/name; a stale copy from an earlier report is removed first, so a failed run can
    never be read as this one's result."""
    target = out_dir / name
    cmd: list[str] = []
    t0 = _time.perf_counter()
    if json_path is None:
        cmd = ["cargo", "run", "--release", "-q", "-p", "stability", "--", "--json", str(target.resolve())]
        if step is not None:
            cmd += ["--step", repr(float(step))]
        target.unlink(missing_ok=True)
        note("== stability analysis: " + " ".join(cmd))
        try:
            proc = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout)
        except FileNotFoundError as exc:
            return StabilityInfo(ok=False, message=f"cannot run cargo: {exc}", command=cmd)
        except subprocess.TimeoutExpired:
            return StabilityInfo(ok=False, message=f"stability analysis timed out after {timeout:.0f} s", command=cmd)
        wall = _time.perf_counter() - t0
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout or "").strip().splitlines()[-15:]
            return StabilityInfo(ok=False, command=cmd, wall_time=wall,
                                 message=f"stability analysis exited with status {proc.returncode}:\n" + "\n".join(tail))
        if not target.is_file():
            return StabilityInfo(ok=False, command=cmd, wall_time=wall,
                                 message=f"stability analysis succeeded but wrote no {target}")
        src = target
    else:
        src = Path(json_path)
        wall = 0.0
        cmd = ["(read)", str(src)]
        if not src.is_file():
            return StabilityInfo(ok=False, message=f"stability JSON {src} not found", command=cmd)
        if src.resolve() != target.resolve():
            target.write_bytes(src.read_bytes())
    try:
        doc = json.loads(src.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        return StabilityInfo(ok=False, command=cmd, wall_time=wall, message=f"cannot read stability JSON {src}: {exc}")
    info = parse_stability(doc, n=n)
    info.command = cmd
    info.wall_time = wall
    return info


# --------------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------------


def _signed_peak(x: np.ndarray) -> tuple[float, int]:
    k = int(np.argmax(np.abs(x)))
    return float(x[k]), k


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _vector_or_none(res: CosimResult, role: str, base: str) -> np.ndarray | None:
    try:
        return res.vector(role, base)
    except KeyError:
        return None


def joint_metrics(res: CosimResult, v_max: Sequence[float], tol: float = 1e-9) -> list[dict[str, Any]]:
    """Per-joint numbers of one run. e = q_ref - q (trajectory and plant outputs at t_k);
    v = the voltage the plant held over [t_k, t_k+1); saturation: |v| >= v_max - tol."""
    t = res.time
    h = res.step
    q = res.vector("plant", "q")
    q_ref = res.vector("trajectory", "q_ref")
    e = q_ref - q
    v = res.vector("plant", "v")
    ia = _vector_or_none(res, "plant", "i_a")
    n = q.shape[1]
    out = []
    held = slice(0, max(1, len(t) - 1))  # v_k is held over [t_k, t_k+1); the last row is not held
    for j in range(n):
        m: dict[str, Any] = {"joint": j + 1}
        ej = e[:, j]
        m["max_e_signed"], k = _signed_peak(ej)
        m["max_abs_e"] = abs(m["max_e_signed"])
        m["t_max_e"] = float(t[k])
        m["rms_e"] = _rms(ej)
        m["final_e"] = float(ej[-1])
        vj = v[:, j]
        m["peak_v_signed"], k = _signed_peak(vj)
        m["peak_abs_v"] = abs(m["peak_v_signed"])
        m["rms_v"] = _rms(vj)
        vm = float(v_max[j])
        sat = np.abs(vj[held]) >= vm - tol
        m["v_max"] = vm
        m["t_sat"] = float(np.count_nonzero(sat) * h)
        m["frac_sat"] = float(np.count_nonzero(sat) / sat.size)
        m["first_sat"] = float(t[held][np.argmax(sat)]) if sat.any() else None
        if ia is not None:
            ij = ia[:, j]
            m["max_i_signed"], k = _signed_peak(ij)
            m["max_abs_i"] = abs(m["max_i_signed"])
            m["t_max_i"] = float(t[k])
            m["rms_i"] = _rms(ij)
        else:
            m["max_i_signed"] = m["max_abs_i"] = m["t_max_i"] = m["rms_i"] = None
        # error envelope in thirds of the run (growth = instability / growing oscillation)
        thirds = np.array_split(np.arange(len(t)), 3)
        m["max_abs_e_thirds"] = [float(np.max(np.abs(ej[idx]))) if idx.size else None for idx in thirds]
        out.append(m)
    return out


# --------------------------------------------------------------------------------------------
# model-description helpers
# --------------------------------------------------------------------------------------------


def _md_vars(path: Path) -> dict[str, Any]:
    from fmpy import read_model_description

    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def _start(vars_: Mapping[str, Any], name: str, default: float | None = None) -> float | None:
    v = vars_.get(name)
    if v is None or v.start is None:
        return default
    try:
        return float(v.start)
    except (TypeError, ValueError):
        if str(v.start).lower() in ("true", "false"):
            return float(str(v.start).lower() == "true")
        return default


def _vec_start(vars_: Mapping[str, Any], base: str, n: int) -> list[float | None]:
    return [_start(vars_, f"{base}[{i}]") for i in range(1, n + 1)]


def _units(plant_vars: Mapping[str, Any], n: int) -> list[str]:
    out = []
    for i in range(1, n + 1):
        v = plant_vars.get(f"q[{i}]")
        u = None
        if v is not None:
            u = getattr(v, "unit", None) or getattr(v, "declaredType", None) and getattr(v.declaredType, "unit", None)
        if not u:
            u = "m" if (n == 4 and i == 3) else "rad"
        out.append(str(u))
    return out


def _torque_unit(q_unit: str) -> str:
    return "N" if q_unit == "m" else "N·m"


def _v_max_for(controller_vars: Mapping[str, Any], plant_vars: Mapping[str, Any], n: int,
               params: Mapping[str, Any] | None) -> list[float]:
    """Saturation limit per joint: the controller's v_max / u_max[i] (as set or default), else
    the plant's u_max[i], else 42 V (Table 3)."""
    params = dict(params or {})
    out = []
    for i in range(1, n + 1):
        val = None
        for name in ("v_max", f"v_max[{i}]", "u_max", f"u_max[{i}]"):
            if name in params:
                val = float(params[name])
            elif name in controller_vars:
                val = _start(controller_vars, name)
            if val is not None:
                break
        if val is None:
            val = _start(plant_vars, f"u_max[{i}]", 42.0)
        out.append(float(val))
    return out


# --------------------------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------------------------


@dataclass
class Run:
    scenario: Scenario
    status: str = "not run"  # "ok" | "failed" | "skipped"
    reason: str = ""
    params: dict[str, Any] = field(default_factory=dict)
    result: CosimResult | None = None
    wall_time: float | None = None
    metrics: list[dict[str, Any]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


def _record_for(controller_vars: Mapping[str, Any], controller: str) -> dict[str, list[str]]:
    rec: dict[str, list[str]] = {}
    if controller == "dafc":
        extra = [nm for nm in ("P[1,1]", "P[1,2]", "P[2,2]") if nm in controller_vars]
        if extra:
            rec["controller"] = extra
    return rec


def _run_one(run: Run, paths: Mapping[str, Path], stop_time: float, step: float, progress: Progress,
             label: str | None = None, plant_params: Mapping[str, Any] | None = None, order: str = "sample-hold") -> None:
    sc = run.scenario
    ctrl_path = paths[sc.controller]
    missing = [str(p) for p in (paths["trajectory"], ctrl_path, paths["plant"]) if not p.is_file()]
    if missing:
        run.status, run.reason = "failed", f"FMU(s) missing: {', '.join(missing)}"
        return
    cvars = _md_vars(ctrl_path)
    progress.start(label or sc.name)
    t0 = _time.perf_counter()
    try:
        res = simulate_loop(
            paths["trajectory"], ctrl_path, paths["plant"],
            stop_time=stop_time, step=step, order=order,
            controller_params=run.params or None, plant_params=plant_params,
            record=_record_for(cvars, sc.controller),
            progress=progress, progress_every=max(1, int(round(0.05 / step))),
        )
    except Exception as exc:  # noqa: BLE001 - any failure of one scenario is reported, not fatal
        run.status = "failed"
        run.reason = f"{type(exc).__name__}: {exc}"
        run.wall_time = _time.perf_counter() - t0
        progress.note(f"[{label or sc.name}] FAILED: {run.reason}")
        run.extra["traceback"] = traceback.format_exc()
        return
    run.wall_time = res.wall_time
    run.result = res
    run.status = "ok"


@dataclass
class Diagnostic:
    name: str
    base: str  # the scenario it varies
    change: str
    status: str = "not run"
    reason: str = ""
    wall_time: float | None = None
    metrics: list[dict[str, Any]] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)
    step: float | None = None  # the communication step of the run (None: the report's h)
    extra: dict[str, Any] = field(default_factory=dict)


# The strictly stable design: at the paper's h = 1 ms the analysis may find no strictly stable
# alpha (a resonance above Nyquist) and fall back to its resolved-band criterion; at a step below
# that mode's limit it can design a strictly stable loop. This diagnostic reruns the analysis at
# STRICT_STEP and runs the closed loop at that step with its design, if (and only if) strict.
STRICT_STEP = 2e-4
STRICT_JSON = f"stability-h{STRICT_STEP * 1e3:g}ms.json"
STRICT_NAME = f"S1-stable at h = {STRICT_STEP * 1e3:g} ms (strictly stable design)"


def _strict_design_diagnostic(runs: Mapping[str, Run], paths: Mapping[str, Path], plant_vars: Mapping[str, Any],
                              n: int, stop_time: float, out: Path, progress: Progress) -> Diagnostic | None:
    """S1-stable rerun at h = STRICT_STEP with the design alpha of the stability analysis run at
    that step (its JSON kept as STRICT_JSON), used only if the analysis says `strictly_stable`;
    otherwise the diagnostic is skipped with the reason. None if S1-stable was not requested."""
    base = runs.get("S1-stable")
    if base is None:
        return None
    n_steps = int(round(stop_time / STRICT_STEP))
    d = Diagnostic(STRICT_NAME, "S1-stable",
                   f"h = {STRICT_STEP * 1e3:g} ms ({n_steps} steps) with the design alpha of the stability analysis rerun "
                   f"with --step {STRICT_STEP:g} (`{STRICT_JSON}`), used only if strictly stable",
                   step=STRICT_STEP)
    if base.status != "ok":
        d.status, d.reason = "skipped", f"S1-stable did not run ({base.reason or base.status}); there is no 1 ms run to compare with"
        progress.note(f"[{d.name}] SKIPPED: {d.reason}")
        return d
    st2 = run_stability(out, n=n, note=progress.note, step=STRICT_STEP, name=STRICT_JSON)
    d.extra["stability"] = {
        "json": STRICT_JSON, "command": st2.command, "wall_time": st2.wall_time, "ran": st2.ran, "ok": st2.ok,
        "message": st2.message, "step": st2.step, "alpha": st2.design_alpha, "criterion": st2.design_criterion,
        "strictly_stable": st2.design_strictly_stable, "spectral_radius": st2.design_spectral_radius,
    }
    reason = None
    if not st2.ran:
        reason = f"the stability analysis at h = {STRICT_STEP * 1e3:g} ms failed ({st2.message})"
    elif st2.step is None or not math.isclose(float(st2.step), STRICT_STEP, rel_tol=1e-9):
        reason = f"the stability analysis reports step {st2.step}, not the requested {STRICT_STEP:g} s"
    elif not st2.ok:
        reason = f"the stability analysis at h = {STRICT_STEP * 1e3:g} ms gives no usable design ({st2.message})"
    elif st2.design_strictly_stable is not True:
        reason = (f"the stability analysis at h = {STRICT_STEP * 1e3:g} ms gives no strictly stable design "
                  f"(strictly_stable = {json.dumps(st2.design_strictly_stable)}, criterion \"{st2.design_criterion}\", "
                  f"spectral radius {_f(st2.design_spectral_radius, 10)}); its design alpha is not used")
    if reason is not None:
        d.status, d.reason = "skipped", reason
        progress.note(f"[{d.name}] SKIPPED: {reason}")
        return d
    d.params = {"alpha": list(st2.design_alpha)}
    d.change = (f"h = {STRICT_STEP * 1e3:g} ms ({n_steps} steps) and the strictly stable design alpha = "
                + ", ".join(_f(a) for a in st2.design_alpha)
                + f" (spectral radius {_f(st2.design_spectral_radius, 10)}) of the stability analysis rerun with "
                f"--step {STRICT_STEP:g} (`{STRICT_JSON}`, wall time {st2.wall_time:.1f} s)")
    tmp = Run(base.scenario, params=d.params)
    _run_one(tmp, paths, stop_time, STRICT_STEP, progress, label=d.name)
    d.status, d.reason, d.wall_time = tmp.status, tmp.reason, tmp.wall_time
    if tmp.status == "ok":
        cvars = _md_vars(paths[base.scenario.controller])
        d.metrics = joint_metrics(tmp.result, _v_max_for(cvars, plant_vars, n, d.params))
        d.extra["n_steps"] = tmp.result.info.get("n_steps")
        d.extra["simulated"] = [float(tmp.result.time[0]), float(tmp.result.time[-1])]
    return d


def _diagnostics(runs: Mapping[str, Run], paths: Mapping[str, Path], hold: dict | None, plant_vars: Mapping[str, Any],
                 n: int, stop_time: float, step: float, progress: Progress) -> list[Diagnostic]:
    """Variations of the scenarios that ran, to test the explanations of the differences:
    the same run from the plant's static equilibrium (the controller holding it), and the
    stable design with the one-step-delay (Jacobi) exchange."""
    plan: list[tuple[Diagnostic, Run, dict[str, Any] | None, str]] = []
    eq_ok = hold is not None and "i_a" in hold and "tau_s" in hold
    for name, r in runs.items():
        if r.status != "ok":
            continue
        if eq_ok:
            d = Diagnostic(f"{name} from equilibrium", name,
                           "plant start_at_equilibrium = true (q = 0 held by the springs, Ia = r g/Km) and the controller "
                           "starting at the holding output: " + ("DAFC ŷ5(0) = R·Ia0 (holding voltage)" if r.scenario.controller == "dafc"
                                                                  else "MFPIC τ_d(0) = tau_s at equilibrium (holding torque)"))
            params = dict(r.params)
            if r.scenario.controller == "dafc":
                R = [float(_start(plant_vars, f"R[{i}]", 0.0) or 0.0) for i in range(1, n + 1)]
                y0 = np.zeros((n, 9))
                y0[:, 4] = [R[j] * hold["i_a"][j] for j in range(n)]
                params["yhat0"] = y0.tolist()
            else:
                params["tau_d0"] = list(hold["tau_s"])
            d.params = params
            plan.append((d, r, {"start_at_equilibrium": True}, "sample-hold"))
        if name == "S1-stable":
            d = Diagnostic(f"{name}, delayed exchange", name, "values exchanged only between steps (Jacobi, one step of delay), "
                           "as libcosim and ecos do")
            d.params = dict(r.params)
            plan.append((d, r, None, "delayed"))
    done = []
    for d, r, plant_params, order in plan:
        tmp = Run(r.scenario, params=d.params)
        _run_one(tmp, paths, stop_time, step, progress, label=d.name, plant_params=plant_params, order=order)
        d.status, d.reason, d.wall_time = tmp.status, tmp.reason, tmp.wall_time
        if tmp.status == "ok":
            cvars = _md_vars(paths[r.scenario.controller])
            d.metrics = joint_metrics(tmp.result, _v_max_for(cvars, plant_vars, n, d.params))
        done.append(d)
    return done


def _holding_point(paths: Mapping[str, Path]) -> dict[str, Any] | None:
    """The plant's static equilibrium at its default q0 (start_at_equilibrium): holding current
    and spring torque per joint, read at t = 0 (no step)."""
    pv = _md_vars(paths["plant"]) if paths["plant"].is_file() else {}
    if "start_at_equilibrium" not in pv or not paths["dafc"].is_file():
        return None
    try:
        res = simulate_loop(paths["trajectory"], paths["dafc"], paths["plant"], stop_time=0.0, step=1e-3,
                            plant_params={"start_at_equilibrium": True})
    except Exception as exc:  # noqa: BLE001
        return {"error": f"{type(exc).__name__}: {exc}"}
    out: dict[str, Any] = {}
    for base in ("i_a", "tau_s", "theta_m", "q"):
        arr = _vector_or_none(res, "plant", base)
        if arr is not None:
            out[base] = [float(x) for x in arr[0]]
    return out


# --------------------------------------------------------------------------------------------
# derived evidence
# --------------------------------------------------------------------------------------------


def _yhat_evidence(res: CosimResult, k1: float, sigma: float) -> dict[str, Any] | None:
    """How the 9 centres of each joint's DAFC compare (Fig. 8), and how much the Z-Z rule fires."""
    try:
        Y = res.matrix("controller", "yhat")  # (N, n, 9)
    except KeyError:
        return None
    from .transcriptions import psi

    n = Y.shape[1]
    if Y.shape[2] < 5:
        return None  # not the 9-rule DAFC (e.g. a test double)
    q = res.vector("plant", "q")
    dq = res.vector("plant", "dq")
    e = res.vector("trajectory", "q_ref") - q
    de = res.vector("trajectory", "dq_ref") - dq
    h = res.step
    ie = np.vstack([np.zeros((1, n)), np.cumsum(h * e[:-1], axis=0)])  # forward Euler, as the DAFC
    x1 = e + k1 * ie
    x2 = de + k1 * e
    stride = max(1, Y.shape[0] // 3000)
    joints = []
    for j in range(n):
        yj = Y[:, j, :]
        final = yj[-1]
        y5 = final[4]
        others = np.delete(final, 4)
        spread_final = float(np.max(np.abs(final - y5)))
        spread_all = float(np.max(np.abs(yj - yj[:, [4]])))
        idx = range(0, Y.shape[0], stride)
        psi5 = np.array([psi(float(x1[k, j]), float(x2[k, j]), sigma)[4] for k in idx])
        joints.append({
            "joint": j + 1,
            "final": [float(x) for x in final],
            "final_yhat5": float(y5),
            "max_abs_final_other": float(np.max(np.abs(others))),
            "max_spread_final": spread_final,
            "max_spread_over_run": spread_all,
            "max_abs_yhat5": float(np.max(np.abs(yj[:, 4]))),
            "max_abs_other_over_run": float(np.max(np.abs(np.delete(yj, 4, axis=1)))),
            "psi5_min": float(psi5.min()),
            "psi5_mean": float(psi5.mean()),
            "psi5_frac_above_0_9": float(np.mean(psi5 > 0.9)),
            "max_abs_x1": float(np.max(np.abs(x1[:, j]))),
            "max_abs_x2": float(np.max(np.abs(x2[:, j]))),
        })
    return {"joints": joints, "psi_sample_stride": stride}


def _mfpic_evidence(res: CosimResult, cvars: Mapping[str, Any], n: int) -> dict[str, Any]:
    """Observed torque-command rate against the bound |dtau_d/dt| <= G0 (k_p s_r + k_i s_e)."""
    out: dict[str, Any] = {}
    tau = _vector_or_none(res, "controller", "tau_d")
    g0 = _start(cvars, "G0", _start(cvars, "g0", 1.0))
    beta = _start(cvars, "beta", 0.5)
    kp = [(_start(cvars, f"k_p[{i}]") if f"k_p[{i}]" in cvars else _start(cvars, f"kp[{i}]")) for i in range(1, n + 1)]
    ki = [(_start(cvars, f"k_i[{i}]") if f"k_i[{i}]" in cvars else _start(cvars, f"ki[{i}]")) for i in range(1, n + 1)]

    def scal(base: str, i: int) -> float:
        for nm in (f"{base}[{i}]", base):
            if nm in cvars:
                return float(_start(cvars, nm, 1.0) or 1.0)
        return 1.0

    s_e = [scal("s_e", i) for i in range(1, n + 1)]
    s_r = [scal("s_r", i) for i in range(1, n + 1)]
    out["G0"], out["beta"], out["k_p"], out["k_i"], out["s_e"], out["s_r"] = g0, beta, kp, ki, s_e, s_r
    if tau is None:
        return out
    h = res.step
    rate = np.abs(np.diff(tau, axis=0)) / h
    T = res.time[-1] - res.time[0]
    joints = []
    for j in range(n):
        bound = None
        if kp[j] is not None and ki[j] is not None and g0 is not None:
            bound = float(g0 * (kp[j] * s_r[j] + ki[j] * s_e[j]))
        joints.append({
            "joint": j + 1,
            "rate_bound": bound,
            "max_rate_observed": float(rate[:, j].max()) if rate.size else 0.0,
            "max_abs_tau_d": float(np.max(np.abs(tau[:, j]))),
            "max_tau_d_signed": _signed_peak(tau[:, j])[0],
            "max_reachable_tau_d": (bound * T) if bound is not None else None,
            "final_tau_d": float(tau[-1, j]),
        })
    out["joints"] = joints
    out["duration"] = float(T)
    return out


def _start_evidence(res: CosimResult, n: int, window: float = 0.5) -> dict[str, Any]:
    """What happens at t = 0: accelerations, initial fall, time until the error first turns."""
    out: dict[str, Any] = {}
    ddq = _vector_or_none(res, "plant", "ddq")
    q = res.vector("plant", "q")
    e = res.vector("trajectory", "q_ref") - q
    t = res.time
    w = t <= t[0] + window
    out["window"] = window
    out["ddq0"] = [float(x) for x in ddq[0]] if ddq is not None else None
    out["ddq_at_1"] = [float(x) for x in ddq[1]] if ddq is not None and len(t) > 1 else None
    out["max_abs_e_window"] = [float(np.max(np.abs(e[w, j]))) for j in range(n)]
    out["e_signed_peak_window"] = [_signed_peak(e[w, j])[0] for j in range(n)]
    out["t_peak_window"] = [float(t[w][np.argmax(np.abs(e[w, j]))]) for j in range(n)]
    tau_s = _vector_or_none(res, "plant", "tau_s")
    if tau_s is not None:
        out["tau_s_end"] = [float(x) for x in tau_s[-1]]
    return out


# --------------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 110,
                         "savefig.bbox": "tight"})
    return plt


def _grid(n: int) -> tuple[int, int]:
    return (1, 1) if n == 1 else ((1, 2) if n == 2 else (int(math.ceil(n / 2)), 2))


def _save(fig, path: Path, files: list[str]) -> None:
    fig.savefig(path)
    files.append(path.name)


def _per_joint_figure(plt, t, series: Sequence[tuple[np.ndarray, str, dict]], title: str, ylabels: Sequence[str],
                      path: Path, files: list[str], hlines: Sequence[float] | None = None) -> None:
    n = series[0][0].shape[1]
    rows, cols = _grid(n)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.0 * rows + 0.6), squeeze=False, sharex=True, layout="constrained")
    for j in range(n):
        ax = axes[j // cols][j % cols]
        for arr, label, style in series:
            ax.plot(t, arr[:, j], label=label, **style)
        if hlines is not None:
            for y in (hlines[j], -hlines[j]):
                ax.axhline(y, color="0.5", lw=0.8, ls=":")
        ax.set_title(f"joint {j + 1}")
        ax.set_ylabel(ylabels[j])
        if j // cols == rows - 1 or j + cols >= n:
            ax.set_xlabel("time t (s)")
        if len(series) > 1 and j == 0:
            ax.legend(loc="best", fontsize=8)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    fig.suptitle(title)
    _save(fig, path, files)
    plt.close(fig)


def figures_for(run: Run, out: Path, units: Sequence[str]) -> None:
    plt = _plt()
    res = run.result
    assert res is not None
    t = res.time
    n = len(units)
    name = run.scenario.name
    files = run.files
    q = res.vector("plant", "q")
    q_ref = res.vector("trajectory", "q_ref")
    e = q_ref - q
    v = res.vector("plant", "v")
    ia = _vector_or_none(res, "plant", "i_a")
    vmax = [m["v_max"] for m in run.metrics]
    ctrl = run.scenario.controller.upper()
    _per_joint_figure(plt, t, [(q_ref, "q_ref (desired)", {"color": "k", "ls": "--", "lw": 1.2}),
                               (q, "q (actual)", {"color": "C0", "lw": 1.0})],
                      f"{name}: joint trajectories (cf. paper Figs. 3–4)", [f"q{j + 1} ({units[j]})" for j in range(n)],
                      out / f"{name}_fig3-4_trajectories.png", files)
    fig_e = "fig10" if run.scenario.controller == "mfpic" else "fig5"
    _per_joint_figure(plt, t, [(e, "e = q_ref − q", {"color": "C3", "lw": 0.9})],
                      f"{name}: tracking errors of the {ctrl} (cf. paper Fig. {fig_e[3:]})",
                      [f"e{j + 1} ({units[j]})" for j in range(n)], out / f"{name}_{fig_e}_errors.png", files)
    fig_v = "fig11" if run.scenario.controller == "mfpic" else "fig6"
    _per_joint_figure(plt, t, [(v, "v", {"color": "C2", "lw": 0.8})],
                      f"{name}: motor voltages of the {ctrl} (cf. paper Fig. {fig_v[3:]}); dotted: ±v_max",
                      [f"v{j + 1} (V)" for j in range(n)], out / f"{name}_{fig_v}_voltages.png", files, hlines=vmax)
    if ia is not None:
        _per_joint_figure(plt, t, [(ia, "i_a", {"color": "C1", "lw": 0.8})],
                          f"{name}: motor currents (cf. paper Fig. 7)", [f"i_a{j + 1} (A)" for j in range(n)],
                          out / f"{name}_fig7_currents.png", files)
    if run.scenario.controller == "dafc":
        try:
            Y = res.matrix("controller", "yhat")
        except KeyError:
            Y = None
        if Y is not None:
            rows, cols = _grid(n)
            fig, axes = plt.subplots(rows, cols, figsize=(11, 3.2 * rows + 0.8), squeeze=False, sharex=True, layout="constrained")
            m = Y.shape[2]
            for j in range(n):
                ax = axes[j // cols][j % cols]
                for l in range(m):
                    if l == 4:
                        continue
                    ax.plot(t, Y[:, j, l], lw=0.8, color=f"C{l}", label=f"ŷ{l + 1}")
                if m >= 5:
                    ax.plot(t, Y[:, j, 4], color="k", lw=1.6, label="ŷ5 (Z–Z rule)")
                ax.set_title(f"joint {j + 1}")
                ax.set_ylabel("ŷ_l (V)")
                if j // cols == rows - 1 or j + cols >= n:
                    ax.set_xlabel("time t (s)")
                if j == 0:
                    ax.legend(loc="best", fontsize=7, ncol=3)
            for j in range(n, rows * cols):
                axes[j // cols][j % cols].set_visible(False)
            fig.suptitle(f"{name}: adapting parameters ŷ_l, l = 1..{m}, of each joint (cf. paper Fig. 8)")
            _save(fig, out / f"{name}_fig8_yhat.png", files)
            plt.close(fig)
    else:
        tau = _vector_or_none(res, "controller", "tau_d")
        if tau is not None:
            _per_joint_figure(plt, t, [(tau, "τ_d", {"color": "C4", "lw": 0.8})],
                              f"{name}: torque command τ_d of the MFPIC (cf. paper Fig. 11)",
                              [f"τ_d{j + 1} ({_torque_unit(units[j])})" for j in range(n)],
                              out / f"{name}_fig11_torque.png", files)


def comparison_figure(runs: Sequence[Run], out: Path, units: Sequence[str], files: list[str]) -> None:
    ok = [r for r in runs if r.status == "ok"]
    if len(ok) < 2:
        return
    plt = _plt()
    n = len(units)
    rows, cols = _grid(n)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.0 * rows + 0.6), squeeze=False, sharex=True, layout="constrained")
    for j in range(n):
        ax = axes[j // cols][j % cols]
        for r in ok:
            res = r.result
            e = res.vector("trajectory", "q_ref")[:, j] - res.vector("plant", "q")[:, j]
            ax.plot(res.time, e, lw=0.8, label=r.scenario.name)
        ax.set_title(f"joint {j + 1}")
        ax.set_ylabel(f"e{j + 1} ({units[j]})")
        if j // cols == rows - 1 or j + cols >= n:
            ax.set_xlabel("time t (s)")
        if j == 0:
            ax.legend(fontsize=8)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    fig.suptitle("Tracking errors of all scenarios on the same plant and trajectory")
    _save(fig, out / "compare_errors.png", files)
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# markdown
# --------------------------------------------------------------------------------------------


def _f(x: Any, digits: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0:
        return "0"
    ax = abs(x)
    if ax >= 1e5 or ax < 1e-3:
        return f"{x:.{max(1, digits - 1)}e}"
    return f"{x:.{digits}g}"


def _cx(z: complex) -> str:
    if abs(z.imag) < 1e-15:
        return _f(z.real, 6)
    return f"{_f(z.real, 6)} {'+' if z.imag >= 0 else '−'} {_f(abs(z.imag), 6)}i"


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def cell(c: Any) -> str:
        return str(c).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(cell(c) for c in r) + " |")
    return "\n".join(lines)


def _ratio(a: float | None, b: float | None) -> str:
    if a is None or b is None or b == 0:
        return "—"
    return f"{a / b:.3g}×"


def _scenario_section(run: Run, units: Sequence[str]) -> str:
    sc = run.scenario
    lines = [f"### {sc.title}", "", sc.description, ""]
    if run.params:
        lines += [f"Parameters set: `{json.dumps(_jsonable(run.params))}`", ""]
    if run.status != "ok":
        lines += [f"**Not run ({run.status}):** {run.reason}", ""]
        return "\n".join(lines)
    res = run.result
    lines += [f"Simulated {res.time[0]:g}–{res.time[-1]:g} s, h = {res.step * 1e3:g} ms, "
              f"{res.info.get('n_steps')} steps, order {res.order}; wall time {run.wall_time:.2f} s. "
              f"Raw results: `{sc.name}.csv`.", ""]
    if run.extra.get("P"):
        P = run.extra["P"]
        lines += ["Lyapunov solution of (28) as the DAFC FMU computed it (calculated parameters): "
                  + ", ".join(f"{k} = {_f(v, 6)}" for k, v in P.items()) + ".", ""]
    paper = PAPER.get(sc.name, {})
    pe = paper.get("max_e")
    pi = paper.get("max_i")
    header = ["joint", "max abs(e)", "signed max e", "paper max e", "ratio", "t at max (s)", "RMS e",
              "max i_a (signed, A)", "paper max i_a (A)", "peak abs(v) (V)", "RMS v (V)", "RMS i_a (A)",
              "time in saturation (s)", "first saturation (s)"]
    rows = []
    for m in run.metrics:
        j = m["joint"] - 1
        u = units[j]
        rows.append([
            m["joint"], f"{_f(m['max_abs_e'])} {u}", f"{_f(m['max_e_signed'])} {u}",
            f"{_f(pe[j])} {u}" if pe and j < len(pe) else "—",
            _ratio(m["max_abs_e"], abs(pe[j])) if pe and j < len(pe) else "—",
            _f(m["t_max_e"]), f"{_f(m['rms_e'])} {u}",
            _f(m["max_i_signed"]), _f(pi[j]) if pi and j < len(pi) else "—",
            _f(m["peak_abs_v"]), _f(m["rms_v"]), _f(m["rms_i"]),
            f"{_f(m['t_sat'])} ({100 * m['frac_sat']:.1f} %)", _f(m["first_sat"]),
        ])
    lines += [_table(header, rows), ""]
    if paper:
        lines += [f"Paper's values from {paper['source']}; the paper reports one signed maximum per joint "
                  "and does not say whether it is the largest absolute value.", ""]
    pngs = [f for f in run.files if f.endswith(".png")]
    if pngs:
        lines += ["Figures:", ""]
        for f in pngs:
            lines += [f"![{f}]({f})", ""]
    return "\n".join(lines)


def _in_windows(x: float, windows: Sequence[tuple[float | None, float | None]] | None) -> bool | None:
    if windows is None:
        return None
    return any((lo is None or lo < x) and (hi is None or x < hi) for lo, hi in windows)


def _fmt_windows(windows: Sequence[tuple[float | None, float | None]] | None,
                 scan: tuple[float, float] | None) -> str:
    if windows is None:
        return "—"
    if not windows:
        return "none (no stable value in the scan" + (f" {_f(scan[0])}…{_f(scan[1])}" if scan else "") + ")"
    parts = []
    for lo, hi in windows:
        l = _f(lo) if lo is not None else (f"≤{_f(scan[0])}" if scan else "0")
        r = _f(hi) if hi is not None else (f"≥{_f(scan[1])}" if scan else "∞")
        parts.append(f"({l}, {r})")
    return " ∪ ".join(parts)


def _modes_table(modes: Sequence[Mapping[str, Any]], k: int, discrete: bool) -> str:
    rows = []
    for i, m in enumerate(modes[:k]):
        z = m.get("z")
        row = [i + 1]
        if discrete:
            row += [_cx(z) if z is not None else "—", _f(m.get("modulus"), 10),
                    "**unstable**" if (m.get("modulus") or 0) >= 1 else "stable"]
        s_ = m.get("s")
        row += [_cx(s_) if s_ is not None else "—", _f(m.get("wn"), 6), _f(m.get("zeta"), 4),
                f"{m.get('joint')} ({100 * m['share']:.0f} %)" if m.get("share") is not None else str(m.get("joint")),
                f"`{m.get('state')}`"]
        rows.append(row)
    head = ["#"] + (["λ (discrete)", "abs(λ)", ""] if discrete else []) + \
        ["s = ln(λ)/h (1/s)" if discrete else "s (1/s)", "ωn (rad/s)", "ζ", "joint (share)", "dominant state"]
    return _table(head, rows)


def _stability_section(st: StabilityInfo | None, n: int) -> str:
    lines = ["## Stability analysis (SPEC §6)", ""]
    if st is None:
        return "\n".join(lines + ["Not run.", ""])
    lines += [f"Command: `{' '.join(st.command)}` (wall time {st.wall_time:.1f} s). Its JSON is kept as "
              f"`stability.json`" + (f" (schema `{st.schema}`)." if st.schema else "."), ""]
    if not st.ran:
        return "\n".join(lines + [f"**The stability analysis failed:** {st.message}", "",
                                  "S1-stable cannot run without its design alpha.", ""])
    if not st.ok:
        lines += [f"**No stable design:** {st.message}. S1-stable is skipped.", ""]
    if st.extra.get("model"):
        lines += [f"Model: {st.extra['model']}; robot: {st.extra.get('robot', '—')}; h = {_f(st.step)} s.", ""]
    if st.linearised:
        lines += ["Linearised DAFC about zero error (only the Z–Z rule fires): v = kP e + kI ∫e + kII ∫∫e, per joint "
                  "with the paper's alpha:", ""]
        lines += [_table(["joint", "kP (V per rad or m)", "kI", "kII"],
                         [[d.get("joint"), _f(d.get("proportional")), _f(d.get("integral")), _f(d.get("double_integral"))]
                          for d in st.linearised]), ""]
    pa = st.paper_alpha or PAPER_ALPHA[:n]
    rows = []
    for j in range(n):
        w = st.alpha_windows[j] if st.alpha_windows and j < len(st.alpha_windows) else None
        inside = st.alpha_stable_at_nominal[j] if st.alpha_stable_at_nominal else _in_windows(pa[j], w)
        dw = st.design_windows[j] if st.design_windows and j < len(st.design_windows) else None
        rows.append([j + 1, _f(pa[j]) if j < len(pa) else "—", _fmt_windows(w, st.alpha_scan),
                     _f(inside) if inside is not None else "—",
                     _f(st.design_alpha[j]) if st.design_alpha and j < len(st.design_alpha) else "—",
                     _fmt_windows(dw, st.alpha_scan) if dw is not None else "—"])
    lines += [_table(["joint", "paper alpha", "stable alpha_j window (others at paper alpha)", "paper alpha stable",
                      "design alpha", "window (others at design)"], rows), ""]
    def reson(rs: Sequence[Mapping[str, Any]]) -> str:
        if not rs:
            return "—"
        return "; ".join(
            f"joint {r.get('joint')} at {_f(r.get('natural_frequency'), 5)} rad/s"
            + (f", abs(λ) = {_f(r.get('modulus'), 10)}, ×{_f(r.get('amplification_over_horizon'), 4)} over {_f(st.horizon)} s"
               if r.get("modulus") is not None else "")
            + (f", ζ = {_f(r.get('damping_ratio'), 3)}, ωn·h = {_f(r.get('omega_h'), 4)}" if r.get("omega_h") is not None else "")
            for r in rs)

    qrows = [
        ["spectral radius ρ of the sampled loop, paper alpha", _f(st.paper_spectral_radius, 10)],
        ["paper alpha stable (ρ < 1)", _f(st.paper_stable)],
        ["spectral radius without the unresolved resonance(s), paper alpha", _f(st.paper_resolved_spectral_radius, 10)],
        ["unresolved resonances of the plant (not resolved by the sampling)", reson(st.unresolved_resonances)],
        ["uniform scale s (alpha = s · paper alpha), " + (st.uniform_criterion or "strict"),
         _fmt_windows(st.uniform_scale_window, st.uniform_scan)],
    ]
    if st.uniform_resolved_window is not None:
        qrows.append(["uniform scale s, " + (st.uniform_resolved_criterion or "resolved band"),
                      _fmt_windows(st.uniform_resolved_window, st.uniform_scan)])
    qrows += [
        ["design alpha", ", ".join(_f(a) for a in st.design_alpha) if st.design_alpha else "—"],
        ["design criterion", st.design_criterion or "—"],
        ["design strictly stable (ρ < 1)", _f(st.design_strictly_stable)],
        ["spectral radius, design alpha", _f(st.design_spectral_radius, 10)],
        ["spectral radius without the unresolved resonance(s), design alpha", _f(st.design_resolved_spectral_radius, 10)],
        ["resonances with the design alpha", reson(st.design_resonances)],
        ["uniform scale window of the design alpha", _fmt_windows(st.design_uniform_window, st.uniform_scan)
         if st.design_uniform_window is not None else "—"],
        ["design rule", st.design_rule or "—"],
        ["why no design", st.design_error or "—"],
    ]
    lines += [_table(["quantity", "value"], qrows), ""]
    if st.step_sensitivity:
        lines += ["Sensitivity to the communication step (uniform-scale window of the paper's alpha):", "",
                  _table(["h (ms)", "unresolved resonances", "stable scale window"],
                         [[_f(sp["step"] * 1e3), sp.get("unresolved_resonances"), _fmt_windows(sp["intervals"], st.uniform_scan)]
                          for sp in st.step_sensitivity]), ""]
    if st.paper_modes:
        lines += [f"Dominant modes of the linearised sampled loop with the paper's alpha (one of each conjugate pair, "
                  f"abs(λ) descending; {len(st.paper_modes)} listed by the analysis):", ""]
        lines += [_modes_table(st.paper_modes, 8, True), ""]
    elif st.paper_eigenvalues:
        ev = sorted(st.paper_eigenvalues, key=lambda z: -abs(z))[:12]
        lines += ["Largest eigenvalues with the paper's alpha: " + ", ".join(f"{_cx(z)} (abs {_f(abs(z), 8)})" for z in ev), ""]
    if st.design_modes:
        lines += ["Dominant modes with the design alpha:", "", _modes_table(st.design_modes, 6, True), ""]
    if st.open_loop_modes:
        osc = [m for m in st.open_loop_modes if m.get("wd") and m["wd"] > 1e-6]
        if osc:
            lines += ["Open-loop plant: oscillatory modes (continuous time) " + "; ".join(
                f"{_f(m['wd'], 5)} rad/s, ζ = {_f(m['zeta'], 3)} (joint {m['joint']}, `{m['state']}`)" for m in osc) + ".", ""]
    if st.notes:
        lines += ["Notes of the analysis:", ""] + [f"- {x}" for x in st.notes] + [""]
    return "\n".join(lines)


def _comparison_section(runs: Mapping[str, Run], units: Sequence[str]) -> str:
    names = [nm for nm in ("S1", "S1-stable", "S2") if nm in runs and runs[nm].status == "ok"]
    lines = ["## DAFC (as written, stable design) vs MFPIC on the same plant and trajectory", ""]
    if len(names) < 2:
        return "\n".join(lines + ["Fewer than two scenarios ran; nothing to compare.", ""])
    keys = [("max_abs_e", "max abs(e)", True), ("rms_e", "RMS e", True), ("peak_abs_v", "peak abs(v) (V)", False),
            ("rms_v", "RMS v (V)", False), ("max_abs_i", "peak abs(i_a) (A)", False), ("rms_i", "RMS i_a (A)", False),
            ("t_sat", "time in saturation (s)", False)]
    n = len(units)
    header = ["joint", "quantity"] + names
    rows = []
    for j in range(n):
        for key, label, unit in keys:
            row = [j + 1, label + (f" ({units[j]})" if unit else "")]
            for nm in names:
                row.append(_f(runs[nm].metrics[j].get(key)))
            rows.append(row)
    lines += [_table(header, rows), ""]
    walls = [[nm, _f(runs[nm].wall_time, 4)] for nm in names]
    lines += ["Wall times of the runs (s): " + ", ".join(f"{a} {b}" for a, b in walls), ""]
    return "\n".join(lines)


def _diagnostics_section(diags: Sequence[Diagnostic], runs: Mapping[str, Run], units: Sequence[str]) -> str:
    lines = ["## Diagnostic runs", "",
             "Variations of the scenarios above, run to test the explanations below (same plant, trajectory and stop "
             "time, and the base scenario's h unless the change says otherwise; not part of the paper's set).", ""]
    if not diags:
        return "\n".join(lines + ["None run.", ""])
    rows = []
    for d in diags:
        base = runs[d.base]
        if d.status != "ok":
            rows.append([d.name, d.change, f"{d.status}: {d.reason}", "", "", "", ""])
            continue
        rows.append([
            d.name, d.change,
            ", ".join(f"{_f(m['max_abs_e'])} {units[m['joint'] - 1]}" for m in d.metrics),
            ", ".join(f"{_f(m['max_abs_e'])}" for m in base.metrics),
            ", ".join(f"{_f(m['max_i_signed'])}" for m in d.metrics),
            ", ".join(f"{_f(m['t_sat'])}" for m in d.metrics),
            _f(d.wall_time, 4),
        ])
    lines += [_table(["run", "change", "max abs(e) per joint", "same, base scenario", "max i_a per joint (A)",
                      "time in saturation per joint (s)", "wall time (s)"], rows), ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# differences from the paper (generated from the numbers)
# --------------------------------------------------------------------------------------------


def _differences(runs: Mapping[str, Run], st: StabilityInfo | None, units: Sequence[str], hold: dict | None,
                 plant_vars: Mapping[str, Any], stop_time: float,
                 diags: Sequence[Diagnostic] = ()) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    n = len(units)

    def add(topic: str, text: str, evidence: dict[str, Any], reproduced: bool | None = None) -> None:
        out.append({"topic": topic, "text": text, "evidence": _jsonable(evidence), "reproduced": reproduced})

    pe = PAPER["S1"]["max_e"]
    pi = PAPER["S1"]["max_i"]

    # ---- S1 as written ---------------------------------------------------------------------
    s1 = runs.get("S1")
    if s1 is not None and s1.status == "ok":
        ms = s1.metrics
        sat_joints = [m for m in ms if m["t_sat"] > 0]
        worse = [m for m in ms if m["joint"] <= len(pe) and m["max_abs_e"] > 1.5 * abs(pe[m["joint"] - 1])]
        parts = []
        ev: dict[str, Any] = {"max_abs_e": [m["max_abs_e"] for m in ms], "paper_max_e": pe[:n],
                              "t_sat": [m["t_sat"] for m in ms], "first_sat": [m["first_sat"] for m in ms],
                              "max_abs_e_thirds": [m["max_abs_e_thirds"] for m in ms]}
        if st is not None and st.paper_spectral_radius is not None:
            rho = st.paper_spectral_radius
            ev["paper_spectral_radius"] = rho
            if rho >= 1.0:
                growth = math.log(rho) / s1.result.step
                ev["growth_rate_per_s"] = growth
                parts.append(
                    f"The project's linearised sampled loop with the paper's gains has spectral radius ρ = {rho:.6f} ≥ 1: "
                    f"the equilibrium the controller should hold is unstable (the dominant mode grows like exp({growth:.3g} t), "
                    f"doubling every {math.log(2) / growth:.3g} s while the voltage is unsaturated).")
            else:
                parts.append(f"The linearised sampled loop with the paper's gains has spectral radius ρ = {rho:.6f} < 1 (stable about the start).")
        if st is not None and st.paper_modes:
            unstable = [m for m in st.paper_modes if (m.get("modulus") or 0) >= 1.0]
            if unstable:
                ev["unstable_modes"] = unstable
                parts.append("Its unstable modes (|λ| ≥ 1) are: " + "; ".join(
                    f"joint {m['joint']} ({m['state']}), |λ| = {m['modulus']:.7f}, "
                    f"s = {m['s'].real:+.4g} {'+' if m['s'].imag >= 0 else '−'} {abs(m['s'].imag):.4g}i 1/s "
                    f"(ωn {m['wn']:.4g} rad/s, growth time constant {1 / m['s'].real:.3g} s)"
                    for m in unstable if m["s"].real > 0) + ".")
            h_ = st.step or s1.result.step
            nyq = math.pi / h_
            above = [m for m in st.open_loop_modes if (m.get("wd") or 0) > nyq]
            if above:
                parts.append("The open-loop plant has oscillatory mode(s) above the Nyquist frequency π/h = "
                             f"{nyq:.5g} rad/s of the {h_ * 1e3:g} ms sampling: " + ", ".join(
                                 f"{m['wd']:.5g} rad/s (joint {m['joint']}, ζ = {_f(m['zeta'], 3)})" for m in above)
                             + "; the sampled controller sees them aliased.")
                ev["modes_above_nyquist"] = above
        if st is not None and st.linearised:
            parts.append("About zero error the DAFC is the linear controller v = kP e + kI ∫e + kII ∫∫e with kP = αP22 = " + ", ".join(
                f"{_f(d.get('proportional'))}" for d in st.linearised) + " V per rad (or m) on joints 1–" + str(len(st.linearised))
                + "; a motor voltage of kP·e drives the motor near the speed kP·e/Kb, i.e. the link near r·kP·e/Kb, a "
                "position-loop bandwidth of r·kP/Kb = " + ", ".join(
                    _f(_bandwidth(d, plant_vars)) for d in st.linearised)
                + " rad/s against the flexible modes listed in the stability section.")
            ev["linearised"] = st.linearised
        if st is not None and (st.alpha_stable_at_nominal or st.alpha_windows):
            flags = st.alpha_stable_at_nominal or [bool(_in_windows(PAPER_ALPHA[j], st.alpha_windows[j]))
                                                   for j in range(min(n, len(st.alpha_windows or [])))]
            outside = [j + 1 for j, ok in enumerate(flags) if not ok]
            if outside:
                parts.append("With the other joints at the paper's gains, no joint's own alpha makes the loop stable"
                             if all(not w for w in (st.alpha_windows or [])) and st.alpha_windows else
                             "The paper's alpha lies outside the stable window of joint(s) " + ", ".join(map(str, outside)))
                parts[-1] += "."
            ev["paper_alpha_outside_window"] = outside
        if st is not None and st.uniform_scale_window is not None and not st.uniform_scale_window:
            parts.append("No common scale s of the paper's alpha (equivalently, no scale of Q) in "
                         + (f"{_f(st.uniform_scan[0])}…{_f(st.uniform_scan[1])}" if st.uniform_scan else "the scan")
                         + " is stable either.")
        if sat_joints:
            first = min(m["first_sat"] for m in sat_joints)
            parts.append(
                "The voltage saturates (|v| ≥ v_max) on joint(s) " + ", ".join(str(m["joint"]) for m in sat_joints) +
                f"; the first saturation is at t = {first:.3f} s, and the time in saturation is " +
                ", ".join(f"{m['t_sat']:.3g} s (joint {m['joint']})" for m in sat_joints) +
                ". The paper says the control efforts stay below the maximum voltage without chattering (Fig. 6).")
        else:
            parts.append("The voltage never reaches v_max, as in the paper's Fig. 6.")
        cmp_ = "; ".join(
            f"joint {m['joint']}: {m['max_e_signed']:.4g} {units[m['joint'] - 1]} (paper {pe[m['joint'] - 1]:g}, "
            f"{m['max_abs_e'] / abs(pe[m['joint'] - 1]):.3g}×)" for m in ms if m["joint"] <= len(pe))
        parts.append("Largest tracking errors: " + cmp_ + ".")
        grow = [m for m in ms if m["max_abs_e_thirds"][0] and m["max_abs_e_thirds"][2] is not None
                and m["max_abs_e_thirds"][2] > 2 * m["max_abs_e_thirds"][0]]
        if grow:
            parts.append("The error envelope grows over the run on joint(s) " + ", ".join(
                f"{m['joint']} (max |e| per third of the run: " + ", ".join(_f(x) for x in m["max_abs_e_thirds"]) + ")"
                for m in grow) + ".")
        reproduced = not worse and not sat_joints
        if not reproduced:
            parts.append("The paper's Simulation 1 therefore cannot be reproduced with the model and gains as written"
                         + (" (the errors exceed the paper's by more than 50 % on joint(s) "
                            + ", ".join(str(m["joint"]) for m in worse) + ")" if worse else "") + ".")
        add("S1 as written (paper gains)", " ".join(parts), ev, reproduced)

    # ---- S1 with the stable design ------------------------------------------------------------
    s1s = runs.get("S1-stable")
    if s1s is not None:
        if s1s.status == "ok":
            ms = s1s.metrics
            parts = [f"With the analysis's design alpha = {', '.join(_f(a) for a in (st.design_alpha or []))}"
                     + (f" (spectral radius {st.design_spectral_radius:.6f})" if st and st.design_spectral_radius is not None else "")
                     + ", the largest errors are " + "; ".join(
                         f"joint {m['joint']}: {m['max_e_signed']:.4g} {units[m['joint'] - 1]} (paper {pe[m['joint'] - 1]:g}, "
                         f"{m['max_abs_e'] / abs(pe[m['joint'] - 1]):.3g}×)" for m in ms if m["joint"] <= len(pe)) + "."]
            if st is not None and st.design_criterion:
                parts.append(f"The analysis chose it by the criterion \"{st.design_criterion}\"" + (
                    " and the loop is strictly stable." if st.design_strictly_stable else
                    (", so it is not strictly stable: " + "; ".join(
                        f"the joint-{rr.get('joint')} resonance at {_f(rr.get('natural_frequency'), 5)} rad/s has |λ| = "
                        f"{_f(rr.get('modulus'), 10)} (×{_f(rr.get('amplification_over_horizon'), 4)} over {_f(st.horizon)} s)"
                        for rr in st.design_resonances) + (f"; all other modes decay (|λ| ≤ {_f(st.design_resolved_spectral_radius, 8)})"
                                                         if st.design_resolved_spectral_radius is not None else "") + ".")))
            sat = [m for m in ms if m["t_sat"] > 0]
            parts.append(("The voltage saturates on joint(s) " + ", ".join(f"{m['joint']} ({m['t_sat']:.3g} s)" for m in sat) + ".")
                         if sat else "The voltage stays below v_max throughout.")
            if st is not None and st.design_alpha:
                ratio = [a / b for a, b in zip(st.design_alpha, PAPER_ALPHA)]
                parts.append("The design lowers α to " + ", ".join(f"{100 * x:.3g} %" for x in ratio)
                             + " of the paper's values, so the loop is slower than the paper's would be; the joints' largest "
                             "errors occur at t = " + ", ".join(f"{_f(m['t_max_e'])} s" for m in ms) + ".")
            if s1 is not None and s1.status == "ok":
                parts.append("Compared with S1: max |e| " + ", ".join(
                    f"joint {a['joint']} {_f(a['max_abs_e'])} → {_f(b['max_abs_e'])}" for a, b in zip(s1.metrics, ms)) + ".")
            ev_s: dict[str, Any] = {"design_alpha": st.design_alpha if st else None, "max_abs_e": [m["max_abs_e"] for m in ms],
                                    "t_sat": [m["t_sat"] for m in ms]}
            dstrict = next((d for d in diags if d.name == STRICT_NAME), None)
            if dstrict is not None:
                parts.append(_strict_design_sentence(dstrict, s1s, st, units))
                ev_s["strict_design"] = {"status": dstrict.status, "reason": dstrict.reason, "step": dstrict.step,
                                         "stability": dstrict.extra.get("stability"),
                                         "max_abs_e": [m["max_abs_e"] for m in dstrict.metrics],
                                         "max_i_signed": [m["max_i_signed"] for m in dstrict.metrics],
                                         "t_sat": [m["t_sat"] for m in dstrict.metrics], "wall_time": dstrict.wall_time}
            add("S1 with a stable design", " ".join(parts), ev_s)
        else:
            add("S1 with a stable design", f"Not run: {s1s.reason}", {})

    # ---- currents ----------------------------------------------------------------------------------
    cur = [(nm, runs[nm]) for nm in ("S1", "S1-stable") if nm in runs and runs[nm].status == "ok"]
    if cur and cur[0][1].metrics and cur[0][1].metrics[0].get("max_i_signed") is not None:
        parts = []
        ev = {}
        for nm, r in cur:
            parts.append(f"{nm}: peak currents " + ", ".join(
                f"{_f(m['max_i_signed'])} A" for m in r.metrics) + " (paper " + ", ".join(f"{x:g} A" for x in pi[:n]) + ").")
            ev[nm] = [m["max_i_signed"] for m in r.metrics]
        if hold and "i_a" in hold:
            parts.append("The plant's own static equilibrium at q = 0 needs holding currents " + ", ".join(
                f"{_f(x)} A" for x in hold["i_a"]) + " (Ia = r g(q0)/Km; spring torques " +
                ", ".join(f"{_f(x)} {_torque_unit(units[j])}" for j, x in enumerate(hold.get('tau_s', []))) +
                "): motor 3 carries the gravity load of links 3–4, which is why its current is the largest and negative "
                "(SPEC §1 sign convention).")
            ev["holding_current"] = hold["i_a"]
            if n >= 3 and abs(hold["i_a"][2]) > 0:
                parts.append(f"The paper's −3.7 A for motor 3 is {3.7 / abs(hold['i_a'][2]):.3g}× the static holding current.")
        for nm, r in cur:
            parts.append(f"{nm}: the peaks occur at t = " + ", ".join(f"{_f(m['t_max_i'])} s" for m in r.metrics)
                         + "; RMS currents " + ", ".join(f"{_f(m['rms_i'])} A" for m in r.metrics) + ".")
        add("Motor currents (Fig. 7)", " ".join(parts), ev)

    # ---- Fig. 8: yhat ------------------------------------------------------------------------------
    for nm in ("S1", "S1-stable"):
        r = runs.get(nm)
        if r is None or r.status != "ok" or "yhat" not in r.extra or r.extra["yhat"] is None:
            continue
        yj = r.extra["yhat"]["joints"]
        parts = [f"{nm}: the paper says all nine ŷ_l of each controller are equal (indistinguishable in Fig. 8). "
                 "With the DAFC as specified, ŷ_l' = α (Xᵀ P2) ψ_l: each centre moves in proportion to its own firing "
                 "strength ψ_l, and near zero error only the Z–Z rule (l = 5) fires."]
        vmx = {m["joint"]: m["v_max"] for m in r.metrics}
        kinds = {}
        for d in yj:
            if d["max_abs_other_over_run"] <= 0.1 * d["max_abs_yhat5"]:
                kind = "ŷ5 dominates"
            elif d["max_abs_other_over_run"] > d["max_abs_yhat5"]:
                kind = "the other centres outgrow ŷ5"
            else:
                kind = "ŷ5 and the others are of similar size but not equal"
            kinds[d["joint"]] = kind
            wind = d["max_abs_other_over_run"] > vmx.get(d["joint"], math.inf) or d["max_abs_yhat5"] > vmx.get(d["joint"], math.inf)
            parts.append(
                f"Joint {d['joint']}: {kind} — max |ŷ5| over the run {_f(d['max_abs_yhat5'])} V, max |ŷ_l| of the other eight "
                f"{_f(d['max_abs_other_over_run'])} V, largest |ŷ_l − ŷ5| {_f(d['max_spread_over_run'])} V; ψ5 mean "
                f"{d['psi5_mean']:.3f}, min {d['psi5_min']:.3f}, ψ5 > 0.9 for {100 * d['psi5_frac_above_0_9']:.1f} % of the time"
                + (f"; centres beyond v_max = {_f(vmx.get(d['joint']))} V: the adaptation winds up while the output is "
                   "clipped (law (31) has no projection or saturation feedback)" if wind else "") + ".")
        equal = all(d["max_spread_over_run"] <= 1e-6 * max(1.0, abs(d["max_abs_yhat5"])) for d in yj)
        parts.append("The nine centres are equal here, as the paper says." if equal else
                     "The centres are not equal: ŷ_l(t) = ŷ_l(0) + ∫ α XᵀP2 ψ_l dt differ whenever the firing strengths ψ_l "
                     "differ, and with the membership functions (18) ψ5 → 1, ψ_l → 0 (l ≠ 5) near zero error while large "
                     "errors fire the outer rules. Fig. 8's remark cannot be reproduced with (20), (21), (31) as written.")
        r.extra["yhat"]["classification"] = kinds
        add(f"Adapting parameters ŷ (Fig. 8), {nm}", " ".join(parts), r.extra["yhat"], equal)

    # ---- t = 0: joint 3 falls under gravity ---------------------------------------------------------
    base = next((runs[nm] for nm in ("S1", "S1-stable", "S2") if nm in runs and runs[nm].status == "ok"), None)
    if base is not None and "start" in base.extra:
        se = base.extra["start"]
        parts = []
        if se.get("ddq0") is not None:
            parts.append("All scenarios start from the SPEC default state (q = 0, θm = 0, Ia = 0, at rest) with "
                         "ŷ(0) = 0, so v(0) = 0 and no spring torque holds the links: the plant's accelerations at "
                         "t = 0 are ddq(0) = " + ", ".join(f"{_f(x)} {units[j]}/s²" for j, x in enumerate(se["ddq0"])) + ".")
        if n >= 3:
            for nm in ("S1", "S1-stable", "S2"):
                r = runs.get(nm)
                if r is None or r.status != "ok":
                    continue
                s = r.extra["start"]
                parts.append(f"{nm}: in the first {s['window']:g} s joint 3's error peaks at {_f(s['e_signed_peak_window'][2])} "
                             f"{units[2]} (t = {s['t_peak_window'][2]:.3f} s).")
        dmap = {d.base: d for d in diags if d.name.endswith("from equilibrium") and d.status == "ok"}
        cmp_ev = {}
        for nm in ("S1", "S1-stable", "S2"):
            r, d = runs.get(nm), dmap.get(nm)
            if r is None or r.status != "ok" or d is None:
                continue
            cmp_ev[nm] = {"default": [m["max_abs_e"] for m in r.metrics], "equilibrium": [m["max_abs_e"] for m in d.metrics],
                          "default_i": [m["max_i_signed"] for m in r.metrics], "equilibrium_i": [m["max_i_signed"] for m in d.metrics]}
            parts.append(f"{nm} started from the static equilibrium instead (diagnostic run): max |e| " + ", ".join(
                f"joint {a['joint']} {_f(a['max_abs_e'])} → {_f(b_['max_abs_e'])} {units[a['joint'] - 1]}"
                for a, b_ in zip(r.metrics, d.metrics)) + "; peak currents " + ", ".join(
                f"{_f(a['max_i_signed'])} → {_f(b_['max_i_signed'])} A" for a, b_ in zip(r.metrics, d.metrics)) + ".")
        se = dict(se, equilibrium_comparison=cmp_ev)
        if cmp_ev:
            parts.append("So the part of each error that disappears with the equilibrium start is due to the initial fall "
                         "under gravity, not to the controller's tracking; the paper does not say how its simulation started.")
        else:
            parts.append("The paper does not say how its simulation started (an equilibrium start, the SPEC §1 option, "
                         "would avoid the fall).")
        add("Start at t = 0 (joint 3 under gravity)", " ".join(parts), se)

    # ---- S2 -----------------------------------------------------------------------------------------
    s2 = runs.get("S2")
    if s2 is not None and s2.status == "ok":
        ms = s2.metrics
        p2 = PAPER["S2"]["max_e"]
        parts = ["Largest MFPIC tracking errors: " + "; ".join(
            f"joint {m['joint']}: {m['max_e_signed']:.4g} {units[m['joint'] - 1]} (paper {p2[m['joint'] - 1]:g}, "
            f"{m['max_abs_e'] / p2[m['joint'] - 1]:.3g}×)" for m in ms if m["joint"] <= len(p2)) + "."]
        grow = [m for m in ms if m["max_abs_e_thirds"][0] and m["max_abs_e_thirds"][2] is not None
                and m["max_abs_e_thirds"][2] > 1.2 * m["max_abs_e_thirds"][0]]
        if grow:
            parts.append("The error grows over the run on joint(s) " + ", ".join(str(m["joint"]) for m in grow)
                         + " (the paper: oscillations of joints 1 and 2 increase).")
        ev: dict[str, Any] = {"max_abs_e": [m["max_abs_e"] for m in ms], "paper": p2[:n]}
        mf = s2.extra.get("mfpic") or {}
        if mf.get("joints"):
            rows = mf["joints"]
            parts.append(
                "Under this project's interpretation (SPEC §4) the torque command is an incremental PI with "
                "|F_E|, |F_R| ≤ 1 and G_k ≤ G0, so it can change at most |dτ_d/dt| ≤ G0 (k_p s_r + k_i s_e) per second: "
                + ", ".join(f"joint {d['joint']}: bound {_f(d['rate_bound'])}, observed max {_f(d['max_rate_observed'])} "
                            f"{_torque_unit(units[d['joint'] - 1])}/s" for d in rows) + ".")
            parts.append(f"Over {mf.get('duration', stop_time):g} s τ_d can therefore reach at most " + ", ".join(
                f"{_f(d['max_reachable_tau_d'])} {_torque_unit(units[d['joint'] - 1])}" for d in rows)
                + "; the run's largest |τ_d| is " + ", ".join(f"{_f(d['max_abs_tau_d'])}" for d in rows) + ".")
            if n >= 4 and rows[3]["max_reachable_tau_d"] is not None:
                parts.append(f"The paper's 615 N·m for joint 4 (Fig. 11) is {615.0 / max(rows[3]['max_reachable_tau_d'], 1e-300):.3g}× what "
                             "this interpretation can produce: the paper's MFPIC must differ (other output scaling or "
                             "gain units); its source (Tang et al. 2001) is not available here.")
            if hold and "tau_s" in hold and n >= 3 and rows[2]["rate_bound"]:
                need = abs(hold["tau_s"][2])
                tneed = need / rows[2]["rate_bound"]
                parts.append(f"Joint 3 needs {_f(need)} N of spring force just to hold links 3–4 against gravity; at "
                             f"{_f(rows[2]['rate_bound'])} N/s the command needs at least {_f(tneed)} s to get there "
                             f"({'longer than' if tneed > stop_time else 'within'} the {stop_time:g} s run), so joint 3 sags and its error is "
                             "set by that ramp rather than by the fuzzy rules.")
                ev["joint3_holding_force"] = need
                ev["joint3_time_to_hold"] = tneed
            ev["mfpic"] = mf
        qf = s2.result.vector("plant", "q")[-1]
        dqf = s2.result.vector("plant", "dq")[-1]
        far = [j for j in range(n) if s2.metrics[j]["max_abs_e"] > 10 * p2[j]] if n <= len(p2) else []
        if far:
            parts.append("At t = " + f"{s2.result.time[-1]:g} s the joints stand at q = " + ", ".join(
                f"{_f(qf[j])} {units[j]}" for j in range(n)) + " moving at dq = " + ", ".join(
                f"{_f(dqf[j])} {units[j]}/s" for j in range(n)) + "; the plant model has no end stops (SPEC §1 specifies "
                "none), so errors of joint(s) " + ", ".join(str(j + 1) for j in far) + " are those of the unconstrained model.")
        d2 = next((d for d in diags if d.base == "S2" and d.name.endswith("from equilibrium") and d.status == "ok"), None)
        if d2 is not None:
            parts.append("Started from the static equilibrium with τ_d(0) = the holding torque (diagnostic run), the MFPIC's "
                         "max |e| is " + ", ".join(f"{_f(m['max_abs_e'])} {units[m['joint'] - 1]}" for m in d2.metrics)
                         + " (paper " + ", ".join(f"{x:g}" for x in p2[:n]) + ").")
            ev["equilibrium_start"] = [m["max_abs_e"] for m in d2.metrics]
        sat = [m for m in ms if m["t_sat"] > 0]
        if sat:
            parts.append("The MFPIC's voltage saturates on joint(s) " + ", ".join(f"{m['joint']} ({m['t_sat']:.3g} s)" for m in sat) + ".")
        add("S2: MFPIC", " ".join(parts), ev)

    # ---- master / sampling ------------------------------------------------------------------------
    text = ("All runs use the exact sample-and-hold loop (SPEC §2): at each t_k the master sets the controller's inputs, "
            "reads its v (direct feedthrough) and passes it to the plant before stepping, so there is no added delay; the "
            "plant integrates internally with v held. The paper gives T = 1 ms but not its solver or coupling.")
    ev2: dict[str, Any] = {"order": "sample-hold"}
    dl = next((d for d in diags if d.name.endswith("delayed exchange") and d.status == "ok"), None)
    if dl is not None and dl.base in runs and runs[dl.base].status == "ok":
        base_m = runs[dl.base].metrics
        text += (f" With the one-step-delay exchange of libcosim/ecos instead (diagnostic run), {dl.base}'s max |e| becomes "
                 + ", ".join(f"{_f(b_['max_abs_e'])} (was {_f(a['max_abs_e'])}) {units[a['joint'] - 1]}" for a, b_ in zip(base_m, dl.metrics))
                 + " and the time in saturation " + ", ".join(f"{_f(b_['t_sat'])} s" for b_ in dl.metrics) + ".")
        ev2["delayed"] = {"max_abs_e": [m["max_abs_e"] for m in dl.metrics], "t_sat": [m["t_sat"] for m in dl.metrics]}
    add("Sampling and coupling", text, ev2)
    return out


def _strict_design_sentence(d: Diagnostic, base: Run, st: StabilityInfo | None, units: Sequence[str]) -> str:
    """One sentence: the strictly stable design at d.step against S1-stable at the report's h."""
    hd = f"{(d.step or 0.0) * 1e3:g} ms"
    hb = f"{base.result.step * 1e3:g} ms" if base.result is not None else "the report's h"
    if d.status != "ok":
        return f"The diagnostic run with a strictly stable design at h = {hd} was not run ({d.status}): {d.reason}."
    sx = d.extra.get("stability") or {}
    alpha = sx.get("alpha") or []

    def ratio(a: float | None, b: float | None) -> str:
        return f"×{a / b:.3g}" if a is not None and b else "×—"

    text = (f"At h = {hd} the analysis rerun with --step {d.step:g} (`{sx.get('json')}`) finds a strictly stable design, "
            f"alpha = " + ", ".join(_f(a) for a in alpha))
    if st is not None and st.design_alpha and len(st.design_alpha) == len(alpha):
        text += " (" + ", ".join(ratio(a, b) for a, b in zip(alpha, st.design_alpha)) + f" the {hb} design's)"
    text += f", spectral radius {_f(sx.get('spectral_radius'), 10)} < 1"
    if st is not None and st.design_spectral_radius is not None:
        text += (f" (at {hb}: {_f(st.design_spectral_radius, 10)}, "
                 + ("strictly stable" if st.design_strictly_stable else "not strictly stable") + ")")
    ms, mb = d.metrics, base.metrics
    t_end = (d.extra.get("simulated") or [0.0, 0.0])[1]
    text += (f"; run with it at h = {hd} for {t_end:g} s ({d.extra.get('n_steps')} steps, diagnostic run, wall time "
             f"{d.wall_time:.2g} s) the loop has max |e| " + ", ".join(
                 f"{_f(a['max_abs_e'])} {units[a['joint'] - 1]}" for a in ms) + f" on joints 1–{len(ms)} ("
             + ", ".join(ratio(a["max_abs_e"], b["max_abs_e"]) for a, b in zip(ms, mb)) + f" those of S1-stable at {hb}), "
             "peak i_a " + ", ".join(_f(a["max_i_signed"]) for a in ms) + " A (at " + hb + ": "
             + ", ".join(_f(b["max_i_signed"]) for b in mb) + " A) and time in saturation "
             + ", ".join(_f(a["t_sat"]) for a in ms) + " s (at " + hb + ": " + ", ".join(_f(b["t_sat"]) for b in mb) + " s)")
    pairs = [(a["joint"], a["max_abs_e"] / b["max_abs_e"]) for a, b in zip(ms, mb) if a["max_abs_e"] > 0 and b["max_abs_e"] > 0]
    if pairs:
        j, r = max(pairs, key=lambda jr: abs(math.log(jr[1])))
        text += f", the largest change of max |e| being on joint {j} (×{r:.3g})"
    return text + "."


def _bandwidth(lin: Mapping[str, Any], plant_vars: Mapping[str, Any]) -> float | None:
    """r kP / Kb: the position-loop crossover of the linearised DAFC with an ideal velocity-source motor."""
    j = lin.get("joint")
    r = _start(plant_vars, f"r[{j}]")
    kb = _start(plant_vars, f"Kb[{j}]")
    kp = lin.get("proportional")
    if r is None or kb is None or kp is None or kb == 0:
        return None
    return float(r * kp / kb)


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else (None if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, complex):
        return [x.real, x.imag]
    return x


# --------------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------------


def _parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m fjrobot.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", required=True, help="folder with Trajectory.fmu, Plant.fmu, Dafc.fmu, Mfpic.fmu")
    ap.add_argument("--out", default="out/report", help="output folder (default out/report)")
    ap.add_argument("--stop-time", type=float, default=15.0, help="simulated time in s (default 15)")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step h in s (default 0.001)")
    ap.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS),
                    help="comma-separated subset of " + ", ".join(SCENARIOS))
    ap.add_argument("--stability-json", default=None,
                    help="use this stability-analysis JSON instead of running the stability bin")
    ap.add_argument("--no-stability", action="store_true", help="do not run the stability analysis (S1-stable needs it)")
    ap.add_argument("--no-diagnostics", action="store_true",
                    help="skip the diagnostic runs (equilibrium start, delayed exchange, the strictly stable design at "
                         f"h = {STRICT_STEP * 1e3:g} ms with its second stability analysis) behind 'Differences from the paper'")
    return ap.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parse_args(argv)
    wall0 = _time.perf_counter()
    requested = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    unknown = [s for s in requested if s not in SCENARIOS]
    if unknown:
        print(f"unknown scenario(s) {unknown}; known: {list(SCENARIOS)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fmu_dir = Path(args.fmu_dir)
    paths = fmu_paths(fmu_dir)
    progress = Progress()
    note = progress.note

    plant_vars = _md_vars(paths["plant"]) if paths["plant"].is_file() else {}
    n = len([nm for nm in plant_vars if nm.startswith("q[")]) or 4
    units = _units(plant_vars, n)

    # ---- stability analysis ------------------------------------------------------------------
    st: StabilityInfo | None = None
    if not args.no_stability and ("S1-stable" in requested or "S1" in requested or args.stability_json):
        st = run_stability(out, Path(args.stability_json) if args.stability_json else None, n=n, note=note)
        note(f"== stability analysis: {'ok' if st.ok else ('no stable design' if st.ran else 'FAILED')}"
             + (f" (paper rho {st.paper_spectral_radius})" if st.ran else "")
             + (f", design alpha {st.design_alpha}" if st.ok else f": {st.message}"))

    # ---- scenarios ------------------------------------------------------------------------------
    runs: dict[str, Run] = {}
    for name in requested:
        run = Run(SCENARIOS[name])
        runs[name] = run
        if name == "S1-stable":
            if st is None or not st.ok:
                run.status = "skipped"
                if st is None:
                    run.reason = "the stability analysis was not run (--no-stability); there is no design alpha to use"
                elif not st.ran:
                    run.reason = f"the stability analysis failed ({st.message}); there is no design alpha to use"
                else:
                    run.reason = f"{st.message}; S1-stable needs a stable design alpha"
                note(f"[{name}] SKIPPED: {run.reason}")
                continue
            run.params = {"alpha": list(st.design_alpha)}
        note(f"== {run.scenario.title}")
        _run_one(run, paths, args.stop_time, args.step, progress)
        if run.status != "ok":
            continue
        cpath = paths[run.scenario.controller]
        cvars = _md_vars(cpath)
        vmax = _v_max_for(cvars, plant_vars, n, run.params)
        run.metrics = joint_metrics(run.result, vmax)
        run.extra["start"] = _start_evidence(run.result, n)
        if run.scenario.controller == "dafc":
            k1 = float(_start(cvars, "k1", 0.4) or 0.4)
            sigma = float(_start(cvars, "sigma", 0.3) or 0.3)
            run.extra["yhat"] = _yhat_evidence(run.result, k1, sigma)
            P = {nm: float(run.result[f"controller.{nm}"][0]) for nm in ("P[1,1]", "P[1,2]", "P[2,2]")
                 if f"controller.{nm}" in run.result}
            if P:
                run.extra["P"] = P
        else:
            run.extra["mfpic"] = _mfpic_evidence(run.result, cvars, n)
        t0 = _time.perf_counter()
        csv = out / f"{name}.csv"
        run.result.to_csv(csv)
        run.files.append(csv.name)
        note(f"[{name}] wrote {csv} ({_time.perf_counter() - t0:.1f} s)")
        t0 = _time.perf_counter()
        figures_for(run, out, units)
        note(f"[{name}] wrote {len(run.files) - 1} figures ({_time.perf_counter() - t0:.1f} s)")

    hold = _holding_point(paths)
    diags: list[Diagnostic] = []
    (out / STRICT_JSON).unlink(missing_ok=True)  # only this report's second analysis may be in the folder
    if not args.no_diagnostics:
        note("== diagnostic runs (variations that test the explanations)")
        diags = _diagnostics(runs, paths, hold, plant_vars, n, args.stop_time, args.step, progress)
        strict = _strict_design_diagnostic(runs, paths, plant_vars, n, args.stop_time, out, progress)
        if strict is not None:
            diags.append(strict)
    common_files: list[str] = []
    comparison_figure(list(runs.values()), out, units, common_files)
    diffs = _differences(runs, st, units, hold, plant_vars, args.stop_time, diags)

    failed = [nm for nm, r in runs.items() if r.status != "ok"]
    exit_code = 1 if failed else 0

    # ---- report.md --------------------------------------------------------------------------------
    now = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    md = [
        "# Paper report: Decentralized Direct Adaptive Fuzzy Control for Flexible-Joint Robots",
        "",
        f"Generated {now} by `python -m fjrobot.report` from the FMUs in `{fmu_dir}` "
        f"(stop time {args.stop_time:g} s, h = {args.step * 1e3:g} ms). Every number below was computed by this run; "
        "the paper's values are quoted beside them from its section 4.",
        "",
        "## Runs",
        "",
        _table(["scenario", "controller", "status", "wall time (s)", "note"],
               [[nm, r.scenario.controller.upper(), r.status, _f(r.wall_time, 4), r.reason or ""] for nm, r in runs.items()]),
        "",
    ]
    if st is not None:
        md += [f"Stability analysis: {'ok, design alpha found' if st.ok else ('ran, no stable design' if st.ran else 'failed')}"
               + ("" if st.ok else f" ({st.message})") + f", wall time {st.wall_time:.1f} s.", ""]
    if failed:
        md += [f"**Scenario(s) not run: {', '.join(failed)}. The report command exits with status {exit_code}.**", ""]
    md += ["## Per-scenario results", ""]
    for r in runs.values():
        md += [_scenario_section(r, units), ""]
    md += [_stability_section(st, n), ""]
    md += [_comparison_section(runs, units), ""]
    if common_files:
        md += [f"![errors of all scenarios]({common_files[0]})", ""]
    md += [_diagnostics_section(diags, runs, units), ""]
    md += ["## Differences from the paper", "",
           "Each item is generated from the numbers of the runs above and of the stability analysis.", ""]
    for d in diffs:
        tag = "" if d["reproduced"] is None else (" — reproduced" if d["reproduced"] else " — **not reproduced**")
        md += [f"### {d['topic']}{tag}", "", d["text"], ""]
    md += ["## Environment", "",
           f"Python {platform.python_version()} on {platform.platform()}; total wall time of the report "
           f"{_time.perf_counter() - wall0:.1f} s.", ""]
    (out / "report.md").write_text("\n".join(md))

    # ---- summary.json -----------------------------------------------------------------------------
    summary = {
        "generated": now,
        "fmu_dir": str(fmu_dir),
        "stop_time": args.stop_time,
        "step": args.step,
        "order": "sample-hold",
        "units": units,
        "paper": PAPER,
        "stability": st.to_json() if st is not None else None,
        "scenarios": {
            nm: {
                "status": r.status,
                "reason": r.reason,
                "controller": r.scenario.controller,
                "title": r.scenario.title,
                "params": r.params,
                "wall_time": r.wall_time,
                "joints": r.metrics,
                "files": r.files,
                "csv": next((f for f in r.files if f.endswith(".csv")), None),
                "figures": [f for f in r.files if f.endswith(".png")],
                "evidence": {k: v for k, v in r.extra.items() if k != "traceback"},
            }
            for nm, r in runs.items()
        },
        "holding_point": hold,
        "diagnostics": [{"name": d.name, "base": d.base, "change": d.change, "status": d.status, "reason": d.reason,
                         "wall_time": d.wall_time, "params": d.params, "step": d.step if d.step is not None else args.step,
                         "extra": d.extra, "joints": d.metrics} for d in diags],
        "comparison_figure": common_files,
        "differences": diffs,
        "failed": failed,
        "exit_code": exit_code,
        "wall_time": _time.perf_counter() - wall0,
    }
    (out / "summary.json").write_text(json.dumps(_jsonable(summary), indent=1))
    note(f"== wrote {out / 'report.md'} and {out / 'summary.json'}; total wall time {_time.perf_counter() - wall0:.1f} s")
    if failed:
        note(f"== scenario(s) not run: {', '.join(failed)} -> exit status {exit_code}")
    return exit_code


if __name__ == "__main__":
    raise SystemExit(main())
