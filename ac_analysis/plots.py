"""Report figure of one or more overlaid runs (matplotlib, Agg backend).

Per joint: q against P, e inside ±ϑ (Eqs. 8–9), e/ϑ inside ±1 (the late-run bound at the
scale of the early one) and u (Eq. 30); below, α̃ (Eq. 34).  Each run has its colour; the
reference and the bound, the same for every run, are drawn once, in colours of their own.
Every panel has its time axis; `plot_runs` writes PNG and SVG.  Each curve is drawn
through its min/max envelope at the figure's width (`envelope`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use('Agg')

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import EngFormatter  # noqa: E402

from ac_analysis.metrics import RAD_TO_DEG  # noqa: E402
from ac_analysis.run_data import RecordedRun  # noqa: E402
from ac_analysis.summary import Tracking, adaptive_gain, effort, states_and_reference  # noqa: E402

JOINT_TITLES = ('Main boom', 'Auxiliary boom')
FIGURE_SIZE_IN = (13, 16)
FIGURE_DPI = 110
# Points per curve: two per pixel column of the figure (a panel is narrower), so that the
# envelope draws every extreme a pixel could show.
ENVELOPE_BINS = FIGURE_SIZE_IN[0] * FIGURE_DPI
ALPHA_STYLES = ('-', '--', ':')
REFERENCE_COLOUR = 'black'  # P: no run's colour
BOUND_COLOUR = 'tab:red'  # ±ϑ and ±1: no run's colour (the runs' cycle skips it)


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS):
    """(t, y) decimated to `bins` time bins: each bin's minimum and maximum, in time order.

    A curve of more than 2·bins samples is drawn through the extremes of each bin, so a
    one-step spike, a crossing of the bound and chattering keep their full height; NaN
    samples are skipped (a bin of NaN only stays NaN, a gap).
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    n = len(t)
    if n <= 2 * bins or t[-1] <= t[0]:
        return t, y
    which = np.minimum(((t - t[0]) * (bins / (t[-1] - t[0]))).astype(np.int64), bins - 1)
    starts = np.flatnonzero(np.concatenate(([True], np.diff(which) != 0)))
    filled = np.where(np.isnan(y), np.inf, y)
    lo = starts + _arg_reduce(np.minimum, filled, starts)
    filled = np.where(np.isnan(y), -np.inf, y)
    hi = starts + _arg_reduce(np.maximum, filled, starts)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    index = np.column_stack([first, second]).ravel()
    return t[index], y[index]


def _arg_reduce(ufunc, y: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Offset in each bin (bins begin at `starts`) of its first extreme under `ufunc`."""
    extreme = ufunc.reduceat(y, starts)
    counts = np.diff(np.append(starts, len(y)))
    hits = np.flatnonzero(y == np.repeat(extreme, counts))
    # The first hit at or after each bin's start lies inside the bin (its extreme is there).
    return hits[np.searchsorted(hits, starts)] - starts


def _plot(ax, t, y, **style) -> None:
    ax.plot(*envelope(t, y), **style)


def _style_legend(ax, entries, loc='best') -> None:
    """Entries (label, linestyle, width[, colour]): what a line means, whatever the run."""
    handles = [
        Line2D([], [], color=e[3] if len(e) > 3 else '0.3', linestyle=e[1], linewidth=e[2])
        for e in entries
    ]
    ax.legend(handles, [e[0] for e in entries], loc=loc, fontsize='small', framealpha=0.8)


# long: one figure's panels in reading order; each panel is a few calls to its axes
def comparison_figure(
    runs: Sequence[RecordedRun], trackings: Sequence[Tracking], labels: Sequence[str]
) -> Figure:
    """The comparison figure of `runs` (with their `trackings`), one colour and label per run."""
    if not (len(runs) == len(trackings) == len(labels)) or not runs:
        raise ValueError(
            'plot_runs needs one tracking and one label per run, and at least one run'
        )
    colors = [
        c
        for c in plt.rcParams['axes.prop_cycle'].by_key()['color']
        if c not in ('#d62728', '#000000')  # tab:red and black are the bound's and P's
    ]
    fig = plt.figure(figsize=FIGURE_SIZE_IN, layout='constrained')
    grid = fig.add_gridspec(5, 2, height_ratios=(1, 1, 0.8, 1, 0.9))
    ax_q = [fig.add_subplot(grid[0, j]) for j in range(2)]
    ax_e = [fig.add_subplot(grid[1, j], sharex=ax_q[j]) for j in range(2)]
    ax_r = [fig.add_subplot(grid[2, j], sharex=ax_q[j]) for j in range(2)]
    ax_u = [fig.add_subplot(grid[3, j], sharex=ax_q[j]) for j in range(2)]
    ax_a = fig.add_subplot(grid[4, :], sharex=ax_q[0])
    any_bound = reference_drawn = bound_drawn = False
    for n, (run, tr, label) in enumerate(zip(runs, trackings, labels)):
        color = colors[n % len(colors)]
        qp = states_and_reference(run)
        u = effort(run)
        alpha = adaptive_gain(run)
        for j in range(2):
            if qp is not None:
                t, q, p = qp
                _plot(ax_q[j], t, q[:, j] * RAD_TO_DEG, color=color, linewidth=1.6)
                if not reference_drawn:
                    _plot(
                        ax_q[j],
                        t,
                        p[:, j] * RAD_TO_DEG,
                        color=REFERENCE_COLOUR,
                        linestyle='--',
                        linewidth=1.0,
                    )
            _plot(ax_e[j], tr.time, tr.error[:, j] * RAD_TO_DEG, color=color, linewidth=1.6)
            if tr.bound is not None:
                any_bound = True
                with np.errstate(divide='ignore', invalid='ignore'):
                    ratio = tr.error[:, j] / tr.bound[:, j]
                _plot(ax_r[j], tr.time, ratio, color=color, linewidth=1.4)
                if not bound_drawn:
                    for sign in (1.0, -1.0):
                        _plot(
                            ax_e[j],
                            tr.time,
                            sign * tr.bound[:, j] * RAD_TO_DEG,
                            color=BOUND_COLOUR,
                            linestyle='--',
                            linewidth=1.0,
                        )
                        ax_r[j].axhline(sign, color=BOUND_COLOUR, linestyle='--', linewidth=1.0)
            if u is not None:
                _plot(ax_u[j], u[0], u[1][:, j], color=color, linewidth=1.2)
        reference_drawn = reference_drawn or qp is not None
        bound_drawn = bound_drawn or tr.bound is not None
        if alpha is not None:
            for i in range(3):
                _plot(
                    ax_a,
                    alpha[0],
                    alpha[1][:, i],
                    color=color,
                    linestyle=ALPHA_STYLES[i],
                    linewidth=1.4,
                )

    for j in range(2):
        ax_q[j].set_title(f'{JOINT_TITLES[j]}: joint angle q{j + 1} and reference P{j + 1}')
        ax_q[j].set_ylabel(f'q{j + 1}, P{j + 1} [deg]')
        _style_legend(
            ax_q[j],
            [
                (f'q{j + 1} measured', '-', 1.6, '0.3'),
                (f'P{j + 1} reference', '--', 1.0, REFERENCE_COLOUR),
            ],
        )
        ax_e[j].set_title(
            f'{JOINT_TITLES[j]}: tracking error e{j + 1} = q{j + 1} − P{j + 1}'
            + (f' within ±ϑ{j + 1} (Eq. 9)' if any_bound else '')
        )
        ax_e[j].set_ylabel(f'e{j + 1} [deg]')
        ax_e[j].axhline(0.0, color='0.6', linewidth=0.6)
        _style_legend(
            ax_e[j],
            [(f'e{j + 1}', '-', 1.6, '0.3')]
            + ([(f'±ϑ{j + 1}', '--', 1.0, BOUND_COLOUR)] if any_bound else []),
            loc='best',
        )
        ax_r[j].set_title(f'{JOINT_TITLES[j]}: e{j + 1}/ϑ{j + 1}, inside ±1 while the bound holds')
        ax_r[j].set_ylabel(f'e{j + 1}/ϑ{j + 1} [–]')
        ax_r[j].axhline(0.0, color='0.6', linewidth=0.6)
        ax_u[j].set_title(f'{JOINT_TITLES[j]}: control input u{j + 1} (Eq. 30)')
        ax_u[j].set_ylabel(f'u{j + 1} [N·m]')
        ax_u[j].yaxis.set_major_formatter(EngFormatter(sep=' '))
        ax_u[j].set_xlabel('t [s]')
    ax_a.set_title('Adaptive gain α̃ (Eq. 34)')
    ax_a.set_ylabel('α̃ [-]')
    ax_a.set_xlabel('t [s]')
    _style_legend(ax_a, [(f'α̃{i + 1}', ALPHA_STYLES[i], 1.4) for i in range(3)], loc='upper left')
    for ax in ax_q + ax_e + ax_r + ax_u + [ax_a]:
        ax.grid(True, linewidth=0.5, alpha=0.5)
        ax.margins(x=0)
        ax.set_xlabel('t [s]')
        ax.tick_params(labelbottom=True)  # shared axes hide all but the last row's labels
    fig.legend(
        [Line2D([], [], color=colors[n % len(colors)], linewidth=2.5) for n in range(len(runs))],
        list(labels),
        loc='outside upper center',
        ncols=min(len(runs), 6),
        fontsize='medium',
    )
    return fig


def plot_runs(
    runs: Sequence[RecordedRun], trackings: Sequence[Tracking], labels: Sequence[str], path: Path
) -> Path:
    """Write `comparison_figure` as a PNG at `path`, and as SVG beside it."""
    fig = comparison_figure(runs, trackings, labels)
    try:
        fig.savefig(path, dpi=FIGURE_DPI)
        # The layout the PNG was drawn with holds for the SVG: not computed a second time.
        fig.set_layout_engine('none')
        fig.savefig(Path(path).with_suffix('.svg'))
    finally:
        plt.close(fig)
    return Path(path)
