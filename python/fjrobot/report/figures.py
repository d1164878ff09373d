"""The report's PNG figures, like the paper's Figs. 3-8 (DAFC) and 10-11 (MFPIC)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from .metrics import vector_or_none
from .modelvars import torque_unit
from .runs import Run


def pyplot():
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
    plt = pyplot()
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
    ia = vector_or_none(res, "plant", "i_a")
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
        tau = vector_or_none(res, "controller", "tau_d")
        if tau is not None:
            _per_joint_figure(plt, t, [(tau, "τ_d", {"color": "C4", "lw": 0.8})],
                              f"{name}: torque command τ_d of the MFPIC (cf. paper Fig. 11)",
                              [f"τ_d{j + 1} ({torque_unit(units[j])})" for j in range(n)],
                              out / f"{name}_fig11_torque.png", files)


def comparison_figure(runs: Sequence[Run], out: Path, units: Sequence[str], files: list[str]) -> None:
    ok = [r for r in runs if r.status == "ok"]
    if len(ok) < 2:
        return
    plt = pyplot()
    n = len(units)
    rows, cols = _grid(n)
    fig, axes = plt.subplots(rows, cols, figsize=(11, 3.0 * rows + 0.6), squeeze=False, sharex=True, layout="constrained")
    for j in range(n):
        ax = axes[j // cols][j % cols]
        for r in ok:
            res = r.result
            e = res.vector("trajectory", "q_ref")[:, j] - res.vector("plant", "q")[:, j]
            # |e| on a log scale: S2's fall of joint 3 (tens of metres) and the DAFC's
            # hundredths stay readable in one panel; e = 0 (the start) is left out
            ax.plot(res.time, abs(e), lw=0.8, label=r.scenario.name)
        ax.set_yscale("log", nonpositive="mask")
        ax.grid(alpha=0.3, which="both")
        ax.set_title(f"joint {j + 1}")
        ax.set_ylabel(f"abs(e{j + 1}) ({units[j]}, log)")
        if j // cols == rows - 1 or j + cols >= n:
            ax.set_xlabel("time t (s)")
        if j == 0:
            ax.legend(fontsize=8)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    fig.suptitle("Tracking errors abs(q_ref − q) of all scenarios on the same plant and trajectory (log scale)")
    _save(fig, out / "compare_errors.png", files)
    plt.close(fig)
