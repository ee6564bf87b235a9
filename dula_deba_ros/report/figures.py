"""The report's figures, drawn with matplotlib's Agg canvas (no display, no pyplot state).

* :func:`scores_figure`: scores over time, exact, rounded surrogate and continuous surrogate,
  as in the paper's Fig. 7.
* :func:`deviation_figure`: rounded surrogate minus exact over time, and its histogram
  (Fig. 8).
* :func:`levels_figure`: share of the time in each RULA action level and REBA risk level.
* :func:`ranking_figure`: the joints the gradient says to change first.

Series come from :meth:`~dula_deba_ros.report.series.Envelope.series`: with more frames than
points, each point is a bucket of frames, drawn as its min-max band and its mean.
"""
import io
from typing import Mapping

from matplotlib.figure import Figure
import numpy as np

# RULA action levels 1..4 and REBA risk levels 0..4, from acceptable to act now.
LEVEL_COLORS = {'rula': ('#4caf50', '#ffc107', '#ff5722', '#b71c1c'),
                'reba': ('#4caf50', '#cddc39', '#ffc107', '#ff5722', '#b71c1c')}
PAIRS = (('rula', 'dula', 'RULA', 'DULA', 7), ('reba', 'deba', 'REBA', 'DEBA', 15))


def png_bytes(figure: Figure, dpi: int = 110) -> bytes:
    """Render a figure to PNG bytes."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format='png', dpi=dpi)
    return buffer.getvalue()


def _band(ax, series: Mapping, name: str, **style):
    t = series['time_s']
    low, high, mean = (series[f'{name}_{s}'] for s in ('min', 'max', 'mean'))
    if np.any(high > low):
        ax.fill_between(t, low, high, step='mid', alpha=0.25, color=style.get('color'),
                        linewidth=0)
    ax.plot(t, mean, drawstyle=style.pop('drawstyle', 'default'), **style)


def scores_figure(series: Mapping, frames_per_point: int = 1) -> Figure:
    """Exact, rounded and continuous scores over time, RULA/DULA above REBA/DEBA."""
    figure = Figure(figsize=(10, 6), layout='constrained')
    axes = figure.subplots(2, 1, sharex=True)
    for ax, (exact, surrogate, exact_label, surrogate_label, top) in zip(axes, PAIRS):
        _band(ax, series, exact, color='black', lw=1.6, drawstyle='steps-mid',
              label=f'{exact_label} (exact)')
        _band(ax, series, f'{surrogate}_rounded', color='tab:orange', lw=1.2, ls='--',
              drawstyle='steps-mid', label=f'{surrogate_label} (rounded)')
        _band(ax, series, surrogate, color='tab:blue', lw=1.0,
              label=f'{surrogate_label} (continuous)')
        ax.set_ylabel('score')
        ax.set_ylim(0.5, top + 0.5)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=8, ncol=3)
    axes[-1].set_xlabel('time (s)')
    note = f' ({frames_per_point} frames per point: mean and min-max band)' if (
        frames_per_point > 1) else ''
    axes[0].set_title('Scores over time' + note)
    return figure


def deviation_figure(series: Mapping, deviation: Mapping) -> Figure:
    """Rounded surrogate minus exact score: over time (left) and how often (right).

    Args:
        series: Envelope series with ``dula_deviation`` and ``deba_deviation``.
        deviation: Method (``'dula'``, ``'deba'``) to its summary deviation entry (``counts``:
            deviation to frames; ``exact_share``).
    """
    figure = Figure(figsize=(10, 3.8), layout='constrained')
    left, right = figure.subplots(1, 2, width_ratios=(3, 1))
    width = 0.4
    for offset, (name, color) in zip((-width / 2, width / 2),
                                     (('dula', 'tab:blue'), ('deba', 'tab:red'))):
        _band(left, series, f'{name}_deviation', color=color, lw=1.0, drawstyle='steps-mid',
              label=f'{name.upper()} - {"RULA" if name == "dula" else "REBA"} '
                    f'({100 * deviation[name]["exact_share"]:.1f} % equal)')
        counts = {int(k): v for k, v in deviation[name]['counts'].items()}
        total = max(sum(counts.values()), 1)
        values = sorted(counts)
        shares = [100 * counts[v] / total for v in values]
        right.bar(np.array(values) + offset, shares, width, color=color, label=name.upper())
        for value, share in zip(values, shares):
            right.text(value + offset, share, str(counts[value]), ha='center', va='bottom',
                       fontsize=6)
    left.axhline(0, color='grey', lw=0.8)
    left.set_xlabel('time (s)')
    left.set_ylabel('rounded surrogate - exact')
    left.legend(fontsize=8)
    left.grid(alpha=0.3)
    right.set_xlabel('deviation')
    right.xaxis.get_major_locator().set_params(integer=True)
    left.yaxis.get_major_locator().set_params(integer=True)
    right.set_yscale('log')
    right.set_ylabel('% of frames (log; labels: frames)')
    right.legend(fontsize=8)
    figure.suptitle('Deviation of the rounded surrogates from the exact scores')
    return figure


def levels_figure(methods: Mapping) -> Figure:
    """Share of frames in each level, exact and rounded surrogate, as stacked bars."""
    figure = Figure(figsize=(10, 3.2), layout='constrained')
    ax = figure.subplots()
    rows = (('rula', 'RULA action level'), ('dula', 'DULA (rounded) action level'),
            ('reba', 'REBA risk level'), ('deba', 'DEBA (rounded) risk level'))
    for y, (name, label) in enumerate(rows):
        left = 0.0
        levels = methods[name]['levels']
        for index, level in enumerate(levels):
            color = LEVEL_COLORS['rula' if name in ('rula', 'dula') else 'reba'][index]
            width = 100 * level['share']
            ax.barh(y, width, left=left, color=color, edgecolor='white')
            if width > 6:
                ax.text(left + width / 2, y, f"{level['level']}: {width:.0f} %", ha='center',
                        va='center', fontsize=7)
            left += width
    ax.set_yticks(range(len(rows)), [label for _, label in rows])
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel('% of the recording')
    ax.set_title('Time in each action / risk level')
    return figure


def ranking_figure(rankings: Mapping, count: int = 8) -> Figure:
    """Score change per 10 % of the range of motion, top joints of each surrogate."""
    figure = Figure(figsize=(10, 3.6), layout='constrained')
    axes = figure.subplots(1, 2)
    for ax, name in zip(axes, ('dula', 'deba')):
        entry = rankings.get(name, {})
        joints = entry.get('joints', [])[:count]
        labels = [f"{'↓' if j['direction'] == 'decrease' else '↑'} {j['joint']}"
                  for j in joints]
        ax.barh(range(len(joints)), [j['per_tenth_range'] for j in joints],
                color='tab:blue' if name == 'dula' else 'tab:red')
        ax.set_yticks(range(len(joints)), labels, fontsize=8)
        ax.invert_yaxis()
        scores = ', '.join(map(str, entry.get('high_scores', [])))
        ax.set_title(f"{name.upper()} gradient over {entry.get('frames', 0)} frames with "
                     f"{'RULA' if name == 'dula' else 'REBA'} {scores}", fontsize=9)
        ax.set_xlabel('score change per 10 % of the range', fontsize=8)
    figure.supxlabel('↓ decrease, ↑ increase the angle to lower the score', fontsize=8)
    return figure
