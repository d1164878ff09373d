"""The linear stability analysis (docs/MODEL.md §6): run the Rust bin `stability` and read the one
JSON schema it writes, `stability-report/1` (stability/src/report.rs)."""

from __future__ import annotations

import json
import math
import subprocess
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from ..paths import repo_root
from .fmt import jsonable

SCHEMA = "stability-report/1"


@dataclass
class StabilityInfo:
    """What the report needs from the stability analysis (from the `stability-report/1` JSON, see parse_stability).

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
        return jsonable(d)


def _interval(iv: Mapping[str, Any]) -> tuple[float | None, float | None]:
    """A `StableInterval` {lower: {value, ...} | null, upper: ...} as (lo, hi)."""
    lo = iv.get("lower")
    hi = iv.get("upper")
    return (float(lo["value"]) if isinstance(lo, Mapping) else None,
            float(hi["value"]) if isinstance(hi, Mapping) else None)


def _intervals(ivs: Iterable[Mapping[str, Any]]) -> list[tuple[float | None, float | None]]:
    return [_interval(iv) for iv in ivs]


def _mode(m: Mapping[str, Any]) -> dict[str, Any]:
    """A `Mode` (z, modulus, s, frequencies, damping, joint participation, dominant state)."""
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


def _joint_windows(wins: list[Mapping[str, Any]]) -> list[list[tuple[float | None, float | None]]]:
    return [_intervals(w.get("intervals", [])) for w in sorted(wins, key=lambda w: w.get("joint", 0))]


def _read_nominal(info: StabilityInfo, doc: Mapping[str, Any]) -> None:
    """The loop with the nominal (paper's) alpha, the plant alone, the step sensitivity."""
    nom = doc["nominal"]
    info.paper_alpha = [float(a) for a in nom.get("alpha", [])] or None
    info.paper_spectral_radius = nom.get("spectral_radius")
    info.paper_stable = nom.get("stable")
    info.paper_modes = [_mode(m) for m in nom.get("modes", [])]
    info.paper_resolved_spectral_radius = nom.get("resolved_spectral_radius")
    info.paper_resonances = list(nom.get("resonances") or [])
    for m in info.paper_modes:
        if m["z"] is not None:
            info.paper_eigenvalues.append(m["z"])
            if abs(m["z"].imag) > 0:
                info.paper_eigenvalues.append(m["z"].conjugate())
    info.open_loop_modes = [_mode(m) for m in doc["open_loop"].get("continuous_modes", [])]
    info.linearised = list(doc["gains"].get("linearised", []))
    for sp in doc.get("step_sensitivity") or []:
        info.step_sensitivity.append({"step": sp.get("step"), "unresolved_resonances": sp.get("unresolved_resonances"),
                                      "intervals": _intervals(sp.get("intervals", []))})


def _read_windows(info: StabilityInfo, doc: Mapping[str, Any]) -> None:
    """The per-joint windows and the uniform-scale windows (strict and resolved band)."""
    scan = doc["scan"]
    info.alpha_scan = (float(scan["min"]), float(scan["max"]))
    wins = doc["windows_others_at_nominal"]
    info.alpha_windows = _joint_windows(wins)
    info.alpha_stable_at_nominal = [bool(w.get("stable_at_nominal")) for w in sorted(wins, key=lambda w: w.get("joint", 0))]
    uni = doc["uniform_scale"]
    info.uniform_scale_window = _intervals(uni["intervals"])
    info.uniform_stable_at_unit = uni.get("stable_at_unit_scale")
    info.uniform_criterion = uni.get("criterion")
    us = uni.get("scan") or {}
    if "min" in us:
        info.uniform_scan = (float(us["min"]), float(us["max"]))
    rb = doc.get("uniform_scale_resolved_band")
    if rb is not None:
        info.uniform_resolved_window = _intervals(rb["intervals"])
        info.uniform_resolved_criterion = rb.get("criterion")


def _read_design(info: StabilityInfo, design: Mapping[str, Any]) -> None:
    info.design_alpha = [float(a) for a in design.get("alpha", [])] or None
    info.design_rule = design.get("rule")
    cl = design.get("closed_loop") or {}
    info.design_spectral_radius = cl.get("spectral_radius")
    info.design_modes = [_mode(m) for m in cl.get("modes", [])]
    info.design_eigenvalues = [m["z"] for m in info.design_modes if m["z"] is not None]
    if isinstance(design.get("windows_others_at_design"), list):
        info.design_windows = _joint_windows(design["windows_others_at_design"])
    info.design_margins = list(design.get("margins", []))
    info.design_criterion = design.get("criterion")
    info.design_strictly_stable = design.get("strictly_stable")
    info.design_resolved_spectral_radius = cl.get("resolved_spectral_radius")
    info.design_resonances = list(cl.get("resonances") or [])
    du = design.get("uniform_scale") or {}
    if "intervals" in du:
        info.design_uniform_window = _intervals(du["intervals"])


def parse_stability(doc: Any, n: int = 4) -> StabilityInfo:
    """Read the `stability-report/1` JSON of `stability --json FILE` (stability/src/report.rs).

    Any other document (another schema, a missing section) is not read: the result has ran=False
    and a message naming what is wrong. ok needs a design alpha of n positive finite gains."""
    if not isinstance(doc, Mapping) or doc.get("schema") != SCHEMA:
        got = doc.get("schema") if isinstance(doc, Mapping) else type(doc).__name__
        return StabilityInfo(ok=False, raw=doc, message=f"the stability JSON is not schema {SCHEMA!r} (got {got!r})")
    info = StabilityInfo(ok=False, ran=True, raw=doc, schema=SCHEMA)
    try:
        info.step = doc["step"]
        info.horizon = doc.get("horizon")
        info.max_amplification = doc.get("max_amplification")
        info.unresolved_resonances = list(doc.get("unresolved_resonances") or [])
        _read_nominal(info, doc)
        _read_windows(info, doc)
        if doc.get("design") is not None:
            _read_design(info, doc["design"])
    except (KeyError, TypeError, ValueError) as exc:
        return StabilityInfo(ok=False, raw=doc, schema=SCHEMA,
                             message=f"the stability JSON ({SCHEMA}) lacks or mistypes {exc}")
    info.notes = [str(x) for x in doc.get("notes", [])]
    info.extra = {k: doc.get(k) for k in ("model", "robot", "joints", "step") if k in doc}
    info.extra["operating_point"] = doc.get("operating_point")
    info.extra["open_loop_zoh_spectral_radius"] = doc["open_loop"].get("zoh_spectral_radius")
    info.design_error = doc.get("design_error")
    if info.design_alpha is None:
        info.message = "the stability analysis proposes no stable design" + (f": {info.design_error}" if info.design_error else "")
    elif len(info.design_alpha) != n or any(not (a > 0 and math.isfinite(a)) for a in info.design_alpha):
        info.message = f"design alpha {info.design_alpha} is not {n} positive finite gains"
    else:
        info.ok, info.message = True, "ok"
    return info


def run_stability(out_dir: Path, json_path: Path | None = None, timeout: float = 1800.0,
                  n: int = 4, note: Callable[[str], None] = print, step: float | None = None,
                  name: str = "stability.json", robot: Path | None = None) -> StabilityInfo:
    """Run `cargo run --release -q -p stability -- --json FILE [--step H]` from the repo root
    (unless json_path is given: then just read that file) and adapt its output. FILE is
    out_dir/name (robot: the robot file to analyse, default the paper's SCARA); a stale copy from an earlier report is removed first, so a failed run can
    never be read as this one's result."""
    target = out_dir / name
    cmd: list[str] = []
    t0 = _time.perf_counter()
    if json_path is None:
        cmd = ["cargo", "run", "--release", "-q", "-p", "stability", "--", "--json", str(target.resolve())]
        if step is not None:
            cmd += ["--step", repr(float(step))]
        if robot is not None:  # the robot of the plant under test (report.robot_check)
            cmd += ["--robot", str(Path(robot).resolve())]
        target.unlink(missing_ok=True)
        note("== stability analysis: " + " ".join(cmd))
        try:
            proc = subprocess.run(cmd, cwd=repo_root(), capture_output=True, text=True, timeout=timeout)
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


