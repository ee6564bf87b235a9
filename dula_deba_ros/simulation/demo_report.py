"""The live demo's report: the same task without and with posture feedback, compared. No ROS.

A run is what the monitor said while the simulated cell worked (:class:`RunRecord`: simulated
time, RULA and DULA of every scored joint state, the cell's phase). The runs are
``without_feedback``, ``with_feedback`` (the cell calls ``optimize_posture``) and
``continuous_feedback`` (the optimizer re-solves continuously, the cell takes its newest
posture). :func:`summarize` computes per run the task completion time, the time-weighted mean
RULA and DULA, the share of time at RULA action level 3 or more, the clutches, and for each
feedback run against the one without the risk reduction ``1 - mean_with / mean_without`` and
the completion time ratio (keys prefixed ``continuous_`` for the continuous run).
:func:`write_report` writes ``summary.json``, ``scores.png`` (RULA and DULA over time, every
run; matplotlib's Agg canvas) and ``report.md`` into a folder.
"""
from dataclasses import dataclass, field
import json
import pathlib

from matplotlib.figure import Figure
import numpy as np

LABELS = {'without_feedback': 'without posture feedback',
          'with_feedback': 'with posture feedback (service)',
          'continuous_feedback': 'with continuous posture feedback'}
# Prefix of a feedback run's keys in the comparison.
PREFIXES = {'with_feedback': '', 'continuous_feedback': 'continuous_'}


@dataclass
class RunRecord:
    """One run of the cell, as observed on the topics.

    Attributes:
        task: The task type.
        time_s: Simulated time of each scored joint state, s.
        rula: RULA of each (the monitor's reported side).
        dula: DULA of each.
        phase: The cell's phase at each (``'task'``, ``'clutch'``, ``'done'``).
        completion_s: Simulated time the task was done, s (None if it was not).
        clutches: Reconfigurations.
        suggestions: Optimal postures the operator received.
        optimizations: JSON answers of optimize_posture, parsed (continuous: one per solve,
            ``success`` when it was published).
    """

    task: str
    time_s: list = field(default_factory=list)
    rula: list = field(default_factory=list)
    dula: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    completion_s: object = None
    clutches: int = 0
    suggestions: int = 0
    optimizations: list = field(default_factory=list)


def _time_weighted_mean(time_s: np.ndarray, values: np.ndarray) -> float:
    """Mean of a piecewise-constant series (each value holds until the next sample)."""
    if len(values) == 1:
        return float(values[0])
    weights = np.diff(time_s)
    return float(np.sum(values[:-1] * weights) / max(np.sum(weights), 1e-12))


def run_summary(run: RunRecord) -> dict:
    """Numbers of one run."""
    order = np.argsort(run.time_s, kind='stable')
    time_s = np.asarray(run.time_s, float)[order]
    rula, dula = np.asarray(run.rula, float)[order], np.asarray(run.dula, float)[order]
    if not len(time_s):
        return {'samples': 0, 'completion_s': run.completion_s}
    high = (rula >= 5).astype(float)  # RULA action level 3 or 4
    solve_s = [o['time_s'] for o in run.optimizations if o.get('time_s') is not None]
    return {
        'samples': int(len(time_s)),
        'completion_s': None if run.completion_s is None else round(run.completion_s, 3),
        'mean_rula': round(_time_weighted_mean(time_s, rula), 3),
        'mean_dula': round(_time_weighted_mean(time_s, dula), 3),
        'max_rula': int(rula.max()), 'final_rula': int(rula[-1]),
        'share_rula_action_3_or_more': round(_time_weighted_mean(time_s, high), 3),
        'clutches': int(run.clutches), 'suggestions': int(run.suggestions),
        'optimizations': len(run.optimizations),
        'optimizations_succeeded': sum(1 for o in run.optimizations if o.get('success')),
        'median_solve_ms': round(float(np.median(solve_s)) * 1e3, 2) if solve_s else None,
    }


def summarize(runs: dict) -> dict:
    """Numbers of the runs and the comparison of each feedback run with the run without."""
    out = {name: run_summary(run) for name, run in runs.items()}
    without = out.get('without_feedback')
    comparison = {}
    for name, prefix in PREFIXES.items():
        with_ = out.get(name)
        if not (without and with_ and without.get('samples') and with_.get('samples')):
            continue
        for score in ('rula', 'dula'):
            before, after = without[f'mean_{score}'], with_[f'mean_{score}']
            comparison[f'{prefix}{score}_risk_reduction'] = round(1.0 - after / before, 3)
        if without['completion_s'] and with_['completion_s']:
            comparison[f'{prefix}completion_time_ratio'] = round(
                with_['completion_s'] / without['completion_s'], 3)
    if comparison:
        out['comparison'] = comparison
    return out


def scores_figure(runs: dict) -> Figure:
    """RULA (steps) and DULA (lines) over simulated time, one colour per run."""
    figure = Figure(figsize=(9, 6), dpi=100)
    axes = figure.subplots(2, 1, sharex=True)
    colors = {'without_feedback': '#c62828', 'with_feedback': '#1565c0',
              'continuous_feedback': '#2e7d32'}
    for name, run in runs.items():
        order = np.argsort(run.time_s, kind='stable')
        time_s = np.asarray(run.time_s, float)[order]
        axes[0].step(time_s, np.asarray(run.rula)[order], where='post', color=colors.get(name),
                     label=LABELS.get(name, name))
        axes[1].plot(time_s, np.asarray(run.dula)[order], color=colors.get(name),
                     label=LABELS.get(name, name))
        if run.completion_s is not None:
            for ax in axes:
                ax.axvline(run.completion_s, color=colors.get(name), linestyle=':')
    for ax, label in zip(axes, ('RULA', 'DULA')):
        ax.set_ylabel(label)
        ax.set_ylim(0.5, 7.5)
    axes[1].set_xlabel('simulated time (s); dotted: task done')
    axes[0].legend(loc='upper right')
    task = next(iter(runs.values())).task if runs else ''
    axes[0].set_title(f"{task}: the operator's risk with and without posture feedback")
    figure.tight_layout()
    return figure


# The report's rows: (summary key, label, shown as a percentage).
RUN_ROWS = (
    ('completion_s', 'task completion time (s)', False),
    ('mean_rula', 'mean RULA', False), ('mean_dula', 'mean DULA', False),
    ('share_rula_action_3_or_more', 'time at RULA >= 5 (action level 3 or 4)', True),
    ('clutches', 'clutches', False), ('suggestions', 'suggestions', False),
    ('optimizations', 'solves', False), ('median_solve_ms', 'median solve time (ms)', False))
COMPARISON_ROWS = (
    ('rula_risk_reduction', 'RULA risk reduction', True),
    ('dula_risk_reduction', 'DULA risk reduction', True),
    ('completion_time_ratio', 'completion time ratio', False))


def _cell(value, percent: bool) -> str:
    """A table cell: '-' for a missing value, a share as a percentage."""
    if value is None:
        return '-'
    return f'{value * 100:.1f} %' if percent else str(value)


def _table(columns: list, rows: tuple, values) -> list:
    """Markdown lines of a table: a column per run, a row per ``rows`` entry.

    ``values(key)`` gives the row's value in each column (None where there is none).
    """
    lines = ['| | ' + ' | '.join(columns) + ' |', '|---|' + '---|' * len(columns)]
    for key, label, percent in rows:
        lines.append(f'| {label} | ' + ' | '.join(_cell(v, percent) for v in values(key))
                     + ' |')
    return lines


def write_report(runs: dict, folder) -> dict:
    """Write ``summary.json``, ``scores.png`` and ``report.md`` into ``folder``.

    Returns:
        The summary.
    """
    folder = pathlib.Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    summary = summarize(runs)
    (folder / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    scores_figure(runs).savefig(folder / 'scores.png')
    names = list(runs)
    lines = ['# Simulated teleoperation: posture feedback', '',
             f'Task: {next(iter(runs.values())).task}', '', '![scores](scores.png)', '']
    lines += _table([LABELS.get(n, n) for n in names], RUN_ROWS,
                    lambda key: [summary[n].get(key) for n in names])
    comparison = summary.get('comparison', {})
    compared = [name for name, prefix in PREFIXES.items()
                if f'{prefix}rula_risk_reduction' in comparison]
    if compared:
        lines += ['', 'Against the run without posture feedback (risk reduction: 1 - mean with '
                  '/ mean without):', '']
        lines += _table([LABELS[n] for n in compared], COMPARISON_ROWS,
                        lambda key: [comparison.get(PREFIXES[n] + key) for n in compared])
    (folder / 'report.md').write_text('\n'.join(lines) + '\n')
    return summary
