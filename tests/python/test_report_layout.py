"""The figures' fixed layout (python/fjrobot/report/figures.py): `layout_problems` finds a text
outside the figure and panels that overlap; the report's figures drawn with the fixed layout show
every title, label and tick label clear of the others (no fallback needed for the scenarios'
kinds of data, 1, 2, 4 and 6 joints), and where the fixed margins do not fit (a y tick label wider
than any the measured room allows) `_save` lays the figure out again with constrained layout
and the result has no problem either. No FMUs needed."""

from __future__ import annotations

import numpy as np
import pytest

from fjrobot.report import figures


def draw_grid(n: int, scale: float, ylabel_pad: float | None = None):
    plt = figures.pyplot()
    rows, cols = figures._grid(n)
    fig, axes = figures._subplots(plt, rows, cols, 3.0 * rows + 0.6)
    t = np.linspace(0.0, 15.0, 1501)
    for j in range(n):
        ax = axes[j // cols][j % cols]
        ax.plot(t, scale * 10.0 ** (-j) * np.sin(t + j), label="q (actual)")
        ax.set_title(f"joint {j + 1}")
        ax.set_ylabel(f"q{j + 1} (rad)", labelpad=ylabel_pad)
        if j // cols == rows - 1 or j + cols >= n:
            ax.set_xlabel("time t (s)")
        if j == 0:
            ax.legend(loc="best", fontsize=8)
    for j in range(n, rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    fig.suptitle("S1: joint trajectories (cf. paper Figs. 3–4)")
    return plt, fig


@pytest.mark.parametrize("n", [1, 2, 4, 6])
@pytest.mark.parametrize("scale", [1.0, -0.02, 2.5e4])
def test_fixed_layout_fits_the_report_figures(n, scale, tmp_path):
    plt, fig = draw_grid(n, scale)
    files: list[str] = []
    figures._save(fig, tmp_path / "f.png", files)
    assert fig.get_layout_engine() is None, figures.layout_problems(fig)  # drawn once, no fallback
    assert figures.layout_problems(fig) == []
    assert files == ["f.png"] and (tmp_path / "f.png").stat().st_size > 10_000
    plt.close(fig)


def test_problems_are_found_and_constrained_layout_takes_over(tmp_path):
    plt, fig = draw_grid(4, 1.0)
    figures._fit_columns(fig)
    for ax in fig.axes:  # the y labels pushed far left after the columns were fitted: do not fit
        ax.yaxis.labelpad = 120.0
    fig.canvas.draw()
    found = figures.layout_problems(fig)
    assert any("outside the figure" in p for p in found) and any("overlap" in p for p in found)
    # _save fits the columns to those labels again; the first row's x labels, reaching into the
    # second row's titles, are what the fixed margins do not provide for
    for ax in fig.axes[:2]:
        ax.set_xlabel("a label below the first row")
    figures._save(fig, tmp_path / "f.png", [])
    assert fig.get_layout_engine() is not None  # the fallback
    assert figures.layout_problems(fig) == []
    plt.close(fig)


def test_overlapping_rows_are_found():
    plt, fig = draw_grid(4, 1.0)
    for ax in fig.axes[:2]:
        ax.set_xlabel("a label below the first row")  # into the next row's titles
    fig.canvas.draw()
    assert any("overlap" in p for p in figures.layout_problems(fig))
    plt.close(fig)


@pytest.mark.filterwarnings("ignore:constrained_layout not applied")  # matplotlib's, for labels this wide
def test_labels_wider_than_the_figure_allows_go_to_constrained_layout(tmp_path):
    plt, fig = draw_grid(2, 1.0)
    fig.axes[1].tick_params(axis="y", labelsize=400)  # y tick labels wider than a column can give
    assert figures._fit_columns(fig) is False
    figures._save(fig, tmp_path / "f.png", [])  # no error: laid out by constrained layout instead
    assert fig.get_layout_engine() is not None and (tmp_path / "f.png").is_file()
    plt.close(fig)
