"""The linear stability analysis (the `stability` binary, docs/MODEL.md §6) as the studies use it:
the stable design's alpha, and the spectral radius of the sampled closed loop at given gains.

Both come from the binary's `--json` report: `design.alpha` and `nominal.spectral_radius` /
`nominal.resolved_spectral_radius` (the loop at the `--alpha` given). Nothing is copied from a
previous run: the design is recomputed for each study.

The robot is the study's plant's own: the text of its FMU's `resources/robot.toml` is passed in
(`robot`), written into each call's temporary folder and given as `--robot FILE`; so a worker
needs no file of the client's, only the text (which travels with the FMUs, task.StudyPlugin).
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from .spec import StudyError

__all__ = ["default_stability_binary", "run_stability", "design_alpha", "spectral_radius"]

TIMEOUT_S = 300.0


def default_stability_binary() -> Path:
    """$FJR_STABILITY, else <repo>/target/release/stability."""
    env = os.environ.get("FJR_STABILITY")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "target" / "release" / "stability"


def run_stability(binary: str | Path, args: list[str], robot: str | None = None) -> dict[str, Any]:
    """Run `stability ARGS [--robot FILE] --json TMP` and return the parsed report; robot: the
    text of a robot file (None: the binary's default, the paper's SCARA). StudyError with the
    binary's message if it is missing, fails or takes longer than TIMEOUT_S."""
    binary = Path(binary)
    if not binary.is_file():
        raise StudyError(f"stability binary not found: {binary} (build it: cargo build --release -p stability, "
                         "or set --stability / $FJR_STABILITY)")
    with tempfile.TemporaryDirectory(prefix="fjr-stab-") as d:
        out = Path(d) / "report.json"
        if robot is not None:
            (Path(d) / "robot.toml").write_text(robot, encoding="utf-8")
            args = [*args, "--robot", str(Path(d) / "robot.toml")]
        try:
            proc = subprocess.run([str(binary), *args, "--json", str(out)], capture_output=True, text=True,
                                  timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise StudyError(f"stability {' '.join(args)}: no answer within {TIMEOUT_S:g} s") from None
        if proc.returncode != 0:
            msg = (proc.stderr.strip() or proc.stdout.strip())[-500:]
            raise StudyError(f"stability {' '.join(args)} failed: {msg}")
        return json.loads(out.read_text())


def _args(step: float, alpha: list[float] | None = None, gains: Mapping[str, float] | None = None) -> list[str]:
    args = ["--no-step-sensitivity", "--step", repr(float(step))]
    if alpha is not None:
        args += ["--alpha", ",".join(repr(float(a)) for a in alpha)]
    for opt, v in sorted((gains or {}).items()):
        args += [f"--{opt}", repr(float(v))]
    return args


def design_alpha(binary: str | Path, step: float, nominal: list[float] | None = None,
                 robot: str | None = None) -> list[float]:
    """The stable design alpha of the analysis at communication step `step` (default gains) for
    the nominal gains `nominal` (the DAFC FMU's alpha[i]: the binary needs them for a robot of
    other than 4 joints, as build-fmu's `stable` preset) on `robot` (robot file text)."""
    report = run_stability(binary, _args(step, nominal), robot)
    design = report.get("design")
    if not design:
        raise StudyError(f"the stability analysis found no stable design at h = {step:g} s: "
                         f"{report.get('design_error')}")
    return [float(a) for a in design["alpha"]]


@lru_cache(maxsize=4096)
def _radius(binary: str, step: float, alpha: tuple[float, ...], gains: tuple[tuple[str, float], ...],
            robot: str | None) -> tuple[float, float]:
    nominal = run_stability(binary, _args(step, list(alpha), dict(gains)), robot)["nominal"]
    return float(nominal["spectral_radius"]), float(nominal["resolved_spectral_radius"])


def spectral_radius(binary: str | Path, inputs: Mapping[str, Any], robot: str | None = None) -> tuple[float, float]:
    """(max |lambda|, the same without the unresolved resonances) of the sampled closed loop
    for the inputs of points.RunSpec.linear (alpha, step, kp, kd, k1, q11, q12, q22) on `robot`
    (robot file text; None: the paper's SCARA)."""
    gains = tuple(sorted((k, float(v)) for k, v in inputs.items() if k not in ("alpha", "step")))
    return _radius(str(binary), float(inputs["step"]), tuple(float(a) for a in inputs["alpha"]), gains, robot)
