"""The plots at the end of a study (PNG, matplotlib's Agg backend).

- a grid of two axes: a heat map of the nonlinear largest error max_e (log colour scale; diverged
  cells hatched, failed runs crossed) with the linear analysis drawn over it: the contour where the
  resolved-band spectral radius is 1 (solid; modes other than the unresolved resonances decay
  inside) and, where the strict spectral radius crosses 1, that contour (dashed); one map per
  controller case;
- a grid of one axis: max_e against the axis, one line per case, and below it the linear
  analysis' spectral radii (strict and resolved-band) where the table has them;
- a Monte Carlo: histograms of max |e_j| per joint (as many columns as the plant has joints, each
  in its joint's unit from the table's metadata), one colour per case, and the largest error
  against every random factor (scatter).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from .spec import Study
from .store import joint_units

__all__ = ["study_plots"]

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _col(table: pa.Table, name: str) -> np.ndarray:
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)


def _cases(table: pa.Table, study: Study) -> list[tuple[str, pa.Table]]:
    import pyarrow.compute as pc

    out = []
    for case in study.cases:
        sub = table.filter(pc.equal(table.column("controller"), case.name))
        if sub.num_rows:
            out.append((case.name, sub))
    return out


def _axis_column(table: pa.Table, axis: Any) -> str:
    return axis.var if axis.var in table.column_names else axis.column


def _cell_grid(sub: pa.Table, cx: str, cy: str, xs: np.ndarray, ys: np.ndarray, name: str) -> np.ndarray:
    z = np.full((len(ys), len(xs)), np.nan)
    x, y, v = _col(sub, cx), _col(sub, cy), _col(sub, name)
    for xi, yi, vi in zip(x, y, v):
        z[np.argmin(np.abs(ys - yi)), np.argmin(np.abs(xs - xi))] = vi
    return z


def _heatmap(plt: Any, study: Study, name: str, sub: pa.Table, path: Path) -> Path:
    ax_x, ax_y = study.axes
    cx, cy = _axis_column(sub, ax_x), _axis_column(sub, ax_y)
    xs, ys = np.unique(_col(sub, cx)), np.unique(_col(sub, cy))
    z = _cell_grid(sub, cx, cy, xs, ys, "max_e")
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    from matplotlib.colors import LogNorm

    finite = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size else None
    mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis", norm=norm)
    fig.colorbar(mesh, ax=ax, label="nonlinear max |e| over joints and time (rad or m)")
    div = _cell_grid(sub, cx, cy, xs, ys, "diverged") if "diverged" in sub.column_names else None
    if div is not None and np.any(div == 1):
        ax.contourf(xs, ys, (div == 1).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
    status = sub.column("status").to_pylist()
    bad = [i for i, s in enumerate(status) if s != "ok"]
    if bad:
        ax.plot(_col(sub, cx)[bad], _col(sub, cy)[bad], "rx", label="run failed")
    _linear_contours(ax, sub, cx, cy, xs, ys)
    if ax_x.relative and ax_y.relative and cx != ax_x.column and cy != ax_y.column:
        x0 = _col(sub, cx)[0] / _col(sub, ax_x.column)[0]
        y0 = _col(sub, cy)[0] / _col(sub, ax_y.column)[0]
        ax.plot([x0], [y0], "w*", markersize=12, markeredgecolor="black", label=f"{name} preset")
    for axis, rel, vals in ((ax.xaxis, ax_x.relative, xs), (ax.yaxis, ax_y.relative, ys)):
        if rel or len(vals) > 2 and vals[-1] / vals[0] > 20:
            _log_axis(ax, axis)
    ax.set_xlabel(cx)
    ax.set_ylabel(cy)
    ax.set_title(f"{study.name}: {name}, h = {study.step * 1e3:g} ms, t_f = {study.stop_time:g} s", fontsize=10)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _log_axis(ax: Any, axis: Any) -> None:
    """A log axis with plain numbers at 1, 2, 5 x 10^k."""
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    (ax.set_xscale if axis is ax.xaxis else ax.set_yscale)("log")
    axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    fmt = ScalarFormatter()
    fmt.set_scientific(False)
    axis.set_major_formatter(fmt)
    axis.set_minor_formatter(NullFormatter())


def _linear_contours(ax: Any, sub: pa.Table, cx: str, cy: str, xs: np.ndarray, ys: np.ndarray) -> None:
    from matplotlib.lines import Line2D

    handles = []
    for col, style, label in (("rho_resolved", "-", "linear: resolved-band radius = 1"),
                              ("rho", "--", "linear: spectral radius = 1")):
        r = _cell_grid(sub, cx, cy, xs, ys, col)
        if len(xs) < 2 or len(ys) < 2 or not np.isfinite(r).any():
            continue
        if np.nanmin(r) < 1.0 < np.nanmax(r):
            ax.contour(xs, ys, r, levels=[1.0], colors="white", linestyles=style, linewidths=2)
            handles.append(Line2D([], [], color="black", linestyle=style, label=label))
    if handles:
        ax.add_artist(ax.legend(handles=handles, loc="upper right", fontsize=8))


def _line(plt: Any, study: Study, cases: list[tuple[str, pa.Table]], path: Path) -> Path:
    """max_e against the one axis, one line per case; below it, where the table has them, the
    linear analysis' spectral radii at the same gains (strict and resolved-band) with the line 1."""
    axis = study.axes[0]
    linear = [(name, sub) for name, sub in cases if np.isfinite(_col(sub, "rho")).any()]
    fig, axs = plt.subplots(2 if linear else 1, 1, figsize=(6.4, 6.4 if linear else 4.0), sharex=True,
                            squeeze=False, height_ratios=[3, 2] if linear else None)
    ax = axs[0][0]
    for k, (name, sub) in enumerate(cases):
        c = _axis_column(sub, axis)
        order = np.argsort(_col(sub, c))
        ax.plot(_col(sub, c)[order], _col(sub, "max_e")[order], "o-", color=_COLOURS[k % 5], label=name)
    ax.set_yscale("log")
    ax.set_ylabel("max |e| over joints and time (rad or m)")
    ax.set_title(f"{study.name}: h = {study.step * 1e3:g} ms, t_f = {study.stop_time:g} s", fontsize=10)
    ax.legend(fontsize=8)
    if linear:
        lx = axs[1][0]
        for k, (name, sub) in enumerate(linear):
            c = _axis_column(sub, axis)
            order = np.argsort(_col(sub, c))
            for col, style, what in (("rho", "o-", "spectral radius"), ("rho_resolved", "s--", "resolved-band")):
                lx.plot(_col(sub, c)[order], _col(sub, col)[order], style, color=_COLOURS[k % 5], ms=4,
                        label=f"{name}: {what}")
        lx.axhline(1.0, color="black", lw=0.8)
        lx.ticklabel_format(axis="y", useOffset=False)
        lx.set_ylabel("linear analysis: |lambda| max", fontsize=9)
        lx.legend(fontsize=7)
    bottom = axs[-1][0]
    if axis.relative:
        _log_axis(bottom, bottom.xaxis)
    bottom.set_xlabel(_axis_column(cases[0][1], axis))
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _mc_hist(plt: Any, study: Study, cases: list[tuple[str, pa.Table]], units: list[str], path: Path) -> Path:
    """One row of histograms per case (its own bins: the cases may lie decades apart), one
    column per joint (units: of each joint's position)."""
    n = len(units)
    fig, axs = plt.subplots(len(cases), n, figsize=(2.6 * n, 2.1 * len(cases) + 0.5), squeeze=False)
    for k, (name, sub) in enumerate(cases):
        for j in range(n):
            ax = axs[k][j]
            v = _col(sub, f"max_abs_e[{j + 1}]")
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=25, color=_COLOURS[k % 5])
            ax.ticklabel_format(axis="x", style="sci", scilimits=(-2, 3), useOffset=False)
            ax.tick_params(labelsize=7)
            if k == len(cases) - 1:
                ax.set_xlabel(f"max |e{j + 1}| ({units[j]})", fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{name}\nruns", fontsize=8)
    fig.suptitle(f"{study.name}: {study.samples} samples, seed {study.seed}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _mc_scatter(plt: Any, study: Study, cases: list[tuple[str, pa.Table]], path: Path) -> Path:
    params = study.mc_params
    fig, axs = plt.subplots(1, len(params), figsize=(3.4 * len(params), 3.2), squeeze=False)
    for i, mp in enumerate(params):
        ax = axs[0][i]
        for k, (name, sub) in enumerate(cases):
            ax.scatter(_col(sub, mp.name), _col(sub, "max_e"), s=6, alpha=0.6, color=_COLOURS[k % 5], label=name)
        ax.set_yscale("log")
        ax.set_xlabel(f"{mp.name} (factor on {', '.join(mp.vars) if len(mp.vars) < 3 else mp.vars[0] + ', ...'})",
                      fontsize=8)
        if i == 0:
            ax.set_ylabel("max |e| over joints (rad or m)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def study_plots(table: pa.Table, study: Study, out_dir: str | Path) -> list[Path]:
    """Write the study's plots into out_dir as <name>-*.png; returns their paths."""
    plt = _plt()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cases = _cases(table, study)
    if not cases:
        return []
    paths = []
    if study.mc_params:
        n = sum(1 for c in table.column_names if c.startswith("max_abs_e["))
        units = joint_units(table)
        units = units if units is not None and len(units) == n else ["rad or m"] * n  # a table of an older version
        paths.append(_mc_hist(plt, study, cases, units, out_dir / f"{study.name}-hist.png"))
        paths.append(_mc_scatter(plt, study, cases, out_dir / f"{study.name}-scatter.png"))
    elif len(study.axes) == 2:
        for name, sub in cases:
            paths.append(_heatmap(plt, study, name, sub, out_dir / f"{study.name}-{name}-map.png"))
    elif len(study.axes) == 1:
        paths.append(_line(plt, study, cases, out_dir / f"{study.name}-line.png"))
    return paths
