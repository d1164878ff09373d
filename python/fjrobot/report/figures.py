"""The report's PNG figures, like the paper's Figs. 3-8 (DAFC) and 10-11 (MFPIC).

Each figure is a grid of per-joint panels (two columns) laid out with fixed margins (`_LAYOUT`,
in inches, the room constrained layout gives these panels' titles, labels and tick labels) and
drawn once. After that one draw `layout_problems` checks that every panel's text (title, axis
labels, tick labels, legend) lies inside the figure and clear of the other panels and of the
suptitle; if not (e.g. unusually wide tick labels), the figure is laid out again by matplotlib's
constrained layout and drawn again. Constrained layout plus savefig's tight bounding box cost three
passes over every tick and text, about 0.6 s a figure; the fixed layout needs one.
"""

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

    plt.rcParams.update({"font.size": 10, "axes.grid": True, "grid.alpha": 0.3, "figure.dpi": 110})
    return plt


# Margins of the panel grid, inches: left of the first column and between the columns (y tick
# labels and y label), right (the last x tick label's overhang), top (suptitle and the first
# row's titles), bottom (x tick labels and x label), between rows (the next row's titles).
_LAYOUT = {"left": 0.80, "wgap": 0.80, "right": 0.12, "top": 0.56, "bottom": 0.50, "hgap": 0.42}


def _subplots(plt, rows: int, cols: int, height: float):
    """The figure of a rows x cols panel grid, 11 in wide, with the fixed margins of `_LAYOUT`
    (`_fit_columns` widens them to the y tick labels before the figure is drawn)."""
    fig, axes = plt.subplots(rows, cols, figsize=(11, height), squeeze=False, sharex=True)
    _place(fig, rows, cols, _LAYOUT)
    return fig, axes


def _place(fig, rows: int, cols: int, L: dict) -> None:
    w, h = fig.get_size_inches()
    pw = (w - L["left"] - L["right"] - (cols - 1) * L["wgap"]) / cols
    ph = (h - L["top"] - L["bottom"] - (rows - 1) * L["hgap"]) / rows
    fig.subplots_adjust(left=L["left"] / w, right=1 - L["right"] / w, bottom=L["bottom"] / h, top=1 - L["top"] / h,
                        wspace=L["wgap"] / pw, hspace=L["hgap"] / ph)


def _fit_columns(fig) -> bool:
    """Widen the room left of each column to its widest y tick labels and y label (measured
    without drawing: the ticks of the autoscaled axes and their text extents). False (and the
    figure left as it was) when that room would leave a panel narrower than an inch."""
    axes = [a for a in fig.axes if a.get_visible()]
    if not axes:
        return True
    renderer = fig.canvas.get_renderer()
    rows, cols = axes[0].get_subplotspec().get_gridspec().get_geometry()
    need = [0.0] * cols
    for ax in axes:
        c = ax.get_subplotspec().colspan.start
        # The y axis' tick marks, tick labels, label pad and label as this draw will show them
        # (Axis.get_tightbbox updates the ticks and the label position for the current view).
        deco = ax.yaxis.get_tightbbox(renderer)
        room = ax.get_window_extent(renderer).x0 - deco.x0 if deco is not None else 0.0
        need[c] = max(need[c], room / fig.dpi + 0.06)
    L = dict(_LAYOUT)
    L["left"] = max(L["left"], need[0])
    if cols > 1:
        L["wgap"] = max(L["wgap"], max(need[1:]))
    if fig.get_size_inches()[0] - L["left"] - L["right"] - (cols - 1) * L["wgap"] < cols * 1.0:
        return False
    _place(fig, rows, cols, L)
    return True


def suptitle_artist(fig):
    """The figure's suptitle as a Text artist, or None (public API only: the figure text that
    shows `fig.get_suptitle()`)."""
    text = fig.get_suptitle()
    return next((t for t in fig.texts if text and t.get_text() == text), None)


def layout_problems(fig) -> list[str]:
    """After a draw: what lies outside the figure or overlaps (each panel's texts and area vs the
    other panels' and the suptitle). Empty when the layout shows everything."""
    from matplotlib.transforms import Bbox

    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    problems: list[str] = []
    panels = []
    for i, ax in enumerate(a for a in fig.axes if a.get_visible()):
        # The panel and all it shows: titles, axis labels, tick labels, offset texts, legend.
        b = Bbox.union([ax.get_window_extent(renderer), ax.get_tightbbox(renderer)])
        if b.x0 < page.x0 - 0.5 or b.y0 < page.y0 - 0.5 or b.x1 > page.x1 + 0.5 or b.y1 > page.y1 + 0.5:
            problems.append(f"panel {i + 1}: a text outside the figure ({b.bounds})")
        panels.append(b)
    sup = suptitle_artist(fig)
    if sup is not None:
        sb = sup.get_window_extent(renderer)
        if sb.x0 < page.x0 or sb.x1 > page.x1 or sb.y1 > page.y1 + 0.5:
            problems.append("the suptitle is outside the figure")
        panels.append(sb)
    for i in range(len(panels)):
        for j in range(i + 1, len(panels)):
            if panels[i].overlaps(panels[j]):
                problems.append(f"panels {i + 1} and {j + 1} overlap")
    return problems


def _grid(n: int) -> tuple[int, int]:
    return (1, 1) if n == 1 else ((1, 2) if n == 2 else (int(math.ceil(n / 2)), 2))


def _save(fig, path: Path, files: list[str]) -> None:
    """Draw once with the fixed layout; if something does not fit, with constrained layout again;
    write the drawn pixels as PNG (what savefig writes, without drawing again)."""
    import matplotlib as mpl

    sup = suptitle_artist(fig)
    if sup is not None:  # a fixed distance from the top edge, not 2 % of the height
        sup.set_y(1 - 0.09 / fig.get_size_inches()[1])
    fits = _fit_columns(fig)
    fig.canvas.draw()
    if not fits or layout_problems(fig):
        fig.set_layout_engine("constrained")
        fig.canvas.draw()
    mpl.image.imsave(path, fig.canvas.buffer_rgba(), format="png", origin="upper", dpi=fig.dpi,
                     metadata={"Software": f"Matplotlib version{mpl.__version__}, https://matplotlib.org/"},
                     pil_kwargs={"compress_level": _PNG_LEVEL})
    files.append(path.name)


_PNG_LEVEL = 1  # zlib level of the PNGs: 1 (fastest) takes half the time of PIL's default 6, files about 10 % larger


def _per_joint_figure(plt, t, series: Sequence[tuple[np.ndarray, str, dict]], title: str, ylabels: Sequence[str],
                      path: Path, files: list[str], hlines: Sequence[float] | None = None) -> None:
    n = series[0][0].shape[1]
    rows, cols = _grid(n)
    fig, axes = _subplots(plt, rows, cols, 3.0 * rows + 0.6)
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
            fig, axes = _subplots(plt, rows, cols, 3.2 * rows + 0.8)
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
    fig, axes = _subplots(plt, rows, cols, 3.0 * rows + 0.6)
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
