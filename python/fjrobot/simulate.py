"""`fjrobot simulate`: one closed loop on fmpy, with progress, a CSV and a plot of the errors."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Mapping

from . import presets
from .cosim import CosimError, scenario_fmus, simulate_loop
from .ssp import loop_ssp
from .progress import Progress


def _plot(res: Any, path: Path, controller: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e = res.vector("trajectory", "q_ref") - res.vector("plant", "q")
    n = e.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.8 * n + 0.6), sharex=True, squeeze=False, layout="constrained")
    for j in range(n):
        ax = axes[j][0]
        ax.plot(res.time, e[:, j], lw=0.8)
        ax.set_ylabel(f"e{j + 1}")
        ax.grid(alpha=0.3)
    axes[-1][0].set_xlabel("time t (s)")
    fig.suptitle(f"Tracking errors e = q_ref − q, {controller.upper()}")
    fig.savefig(path)
    plt.close(fig)


def simulate(controller: str, fmu_dir: Path, *, stop_time: float, step: float | None, order: str,
             controller_params: Mapping[str, Any], plant_params: Mapping[str, Any],
             csv: str | None, plot: str | None, preset: str | None = None, plant: str = "Plant") -> int:
    """Run the loop; print the largest error per joint; exit status 1 with a message on a bad set-up."""
    missing = [str(p) for p in scenario_fmus(controller, fmu_dir, plant) if not p.is_file()]
    if missing:
        print(f"fjrobot simulate: FMU(s) missing: {', '.join(missing)} (build them with `fjrobot build`)", file=sys.stderr)
        return 1
    fmus = scenario_fmus(controller, fmu_dir, plant)
    try:
        params, step = presets.resolve(loop_ssp(fmus[1]), preset, controller_params, step)
    except CosimError as exc:
        print(f"fjrobot simulate: {exc}", file=sys.stderr)
        return 1
    progress = Progress()
    progress.start(controller + (f" ({preset})" if preset else ""))
    try:
        res = simulate_loop(*fmus, stop_time=stop_time, step=step, order=order,
                            controller_params=params, plant_params=plant_params or None,
                            progress=progress, progress_every=max(1, int(round(0.05 / step))))
    except CosimError as exc:
        print(f"fjrobot simulate: {exc}", file=sys.stderr)
        return 1
    if csv:
        res.to_csv(csv)
        progress.note(f"wrote {csv}")
    if plot:
        _plot(res, Path(plot), controller)
        progress.note(f"wrote {plot}")
    e = res.vector("trajectory", "q_ref") - res.vector("plant", "q")
    v = res.vector("plant", "v")
    for j in range(e.shape[1]):
        print(f"joint {j + 1}: max |e| {abs(e[:, j]).max():.4g}, max |v| {abs(v[:, j]).max():.4g} V")
    return 0
