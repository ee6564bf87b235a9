"""Teleoperation with posture feedback against the acceptance alpha (paper Fig. 10), as JSON.

The simulated cell (:class:`~dula_deba_ros.simulation.teleop_cell.TeleopCell`) runs each task
type once per acceptance alpha, without ROS but with the feedback loop of ``dula-deba demo``
(:mod:`dula_deba_ros.nodes.bringup`): the cell ticks at ``--rate-hz`` (50 Hz, as the node);
in the task phase, first at 0.5 s and then every ``--period-s`` (3 s), the current posture is
optimized by SLSQP on the shipped DULA model with the right hand held within 5 mm (the
``posture_optimizer`` node's defaults, without its wall-clock deadline, so that runs are
deterministic), and a successful answer is suggested to the cell, which accepts
``q + alpha (q* - q)`` (alpha 0: the suggestion is ignored, i.e. no feedback) and clutches to
reconfigure when that is far. Every tick's posture is scored with exact RULA and REBA (worse
side, the monitor's default) and DULA; per task and alpha the script prints the time-weighted
mean RULA, REBA and DULA, the share of time at RULA >= 5 (action level 3 or 4), the task
completion time, clutches and suggestions (``run_summary`` of
:mod:`dula_deba_ros.simulation.demo_report`). Deterministic: no random numbers, no deadline.

Both feedback modes of the nodes (``--modes service,continuous``): ``service`` solves cold at
each feedback time, as teleop_sim calling optimize_posture; ``continuous`` runs the
``posture_optimizer``'s continuous solver (``ContinuousSolver`` of
:mod:`dula_deba_ros.optimization.continuous`: warm-started, at ``--continuous-rate-hz`` of
simulated time, on every tick's posture, the deadline out of reach) and at each feedback time
the cell takes its newest solution if it is at most ``--max-age-s`` old, as teleop_sim's
``feedback_mode`` ``continuous``. Each row also gives its risk reduction (``1 - mean RULA /
mean RULA at alpha 0``, the run without feedback; REBA likewise) and completion time ratio
against alpha 0 of its mode, and the solves' median wall time (the one figure that is not
deterministic). The 30 runs take about a minute on one idle core.

Usage: ``python benchmarks/teleop_alpha.py [--tasks pick_and_place,valve_turning,welding]
[--alphas 0,0.25,0.5,0.75,1] [--modes service,continuous] [--figure docs/fig10_acceptance.png]``.
"""
import argparse
import json
import os
import pathlib
import platform
import sys
import time

# Before numpy is imported: its BLAS reads these once, when it loads.
for _variable in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ[_variable] = '1'
# Run from a checkout without an install.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from dula_deba_ros.ergonomics.reba import reba  # noqa: E402
from dula_deba_ros.ergonomics.rula import rula  # noqa: E402
from dula_deba_ros.optimization.continuous import ContinuousSolver  # noqa: E402
from dula_deba_ros.optimization.objective import SurrogateObjective  # noqa: E402
from dula_deba_ros.optimization.problem import ProblemConfig  # noqa: E402
from dula_deba_ros.optimization.slsqp import SlsqpSolver  # noqa: E402
from dula_deba_ros.simulation.cell import CellConfig  # noqa: E402
from dula_deba_ros.simulation.demo_report import run_summary, RunRecord  # noqa: E402
from dula_deba_ros.simulation.tasks import TASK_TYPES  # noqa: E402
from dula_deba_ros.simulation.teleop_cell import TeleopCell  # noqa: E402
from dula_deba_ros.surrogates.model import Surrogate  # noqa: E402

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)
MODES = ('service', 'continuous')
# The continuous solver's deadline: long enough never to be met, so that runs are deterministic.
NO_DEADLINE_S = 60.0
# The teleop_sim node's first request for feedback, simulated s.
FIRST_FEEDBACK_S = 0.5


def time_weighted_mean(time_s: np.ndarray, values: np.ndarray) -> float:
    """Mean of a piecewise-constant series (each value holds until the next sample)."""
    if len(values) == 1:
        return float(values[0])
    weights = np.diff(time_s)
    return float(np.sum(values[:-1] * weights) / max(np.sum(weights), 1e-12))


def run_task(task: str, alpha: float, solver: SlsqpSolver, surrogate: Surrogate,
             rate_hz: float, period_s: float, max_s: float, mode: str = 'service',
             continuous_rate_hz: float = 30.0, max_age_s: float = 0.25) -> dict:
    """Run one task at one acceptance in one feedback mode; return its numbers.

    Args:
        task: Task type.
        alpha: Acceptance, 0..1.
        solver: The posture optimizer (service mode; the continuous one is built on it).
        surrogate: DULA, for the reported DULA mean.
        rate_hz: Cell ticks per simulated second.
        period_s: Feedback period, simulated s.
        max_s: Longest simulated run, s.
        mode: ``service`` or ``continuous``.
        continuous_rate_hz: Continuous solves per simulated second.
        max_age_s: Continuous mode: the oldest solution the cell takes, simulated s.
    """
    continuous = None
    if mode == 'continuous':
        continuous = ContinuousSolver(SlsqpSolver(solver.objective, solver.human, solver.config),
                                      rate_hz=continuous_rate_hz, deadline_s=NO_DEADLINE_S)
    newest = None  # continuous: the newest accepted solve
    solve_s = []
    cell = TeleopCell(CellConfig(task=task, acceptance=alpha))
    dt_s = 1.0 / rate_hz
    state = cell.state
    times, postures, phases = [state.time_s], [state.human_rad], [state.phase]
    answers, suggestions, next_feedback_s = [], 0, FIRST_FEEDBACK_S
    while state.phase != 'done' and state.time_s < max_s:
        state = cell.step(dt_s)
        times.append(state.time_s)
        postures.append(state.human_rad)
        phases.append(state.phase)
        if continuous is not None:
            # The optimizer follows the operator whatever the phase, as the node does.
            out = continuous.step(state.human_rad, stamp_s=state.time_s)
            if out is not None:
                newest = out
                solve_s.append(out.result.wall_time_s)
                answers.append({'success': True, 'warm': out.warm,
                                'exact_before': float(out.result.exact_before),
                                'exact_after': float(out.result.exact_after)})
        if state.phase == 'task' and state.time_s >= next_feedback_s - 1e-9:
            if continuous is None:
                next_feedback_s = state.time_s + period_s
                result = solver.solve(state.human_rad)
                solve_s.append(result.wall_time_s)
                answers.append({'success': bool(result.success),
                                'exact_before': float(result.exact_before),
                                'exact_after': float(result.exact_after)})
                if result.success:
                    cell.suggest(result.posture_rad)
                    suggestions += 1
            elif newest is not None and state.time_s - newest.stamp_s <= max_age_s + 1e-9:
                # The newest recent solution, taken once; else wait for one.
                next_feedback_s = state.time_s + period_s
                cell.suggest(newest.result.posture_rad)
                newest = None
                suggestions += 1
    angles_rad = np.asarray(postures)
    angles_deg = np.rad2deg(angles_rad)
    rula_scores = rula(angles_deg).score.astype(float)
    reba_scores = reba(angles_deg).score.astype(float)
    dula_scores = surrogate.evaluate(angles_rad, gradient=False).value.astype(float)
    record = RunRecord(task=task, time_s=times, rula=rula_scores.tolist(),
                       dula=dula_scores.tolist(), phase=phases,
                       completion_s=state.time_s if state.phase == 'done' else None,
                       clutches=cell.clutches, suggestions=suggestions, optimizations=answers)
    summary = run_summary(record)
    gains = [a['exact_before'] - a['exact_after'] for a in answers if a['success']]
    return {
        'mode': mode, 'alpha': alpha, 'completion_s': summary['completion_s'],
        'mean_rula': summary['mean_rula'],
        'mean_reba': round(time_weighted_mean(np.asarray(times), reba_scores), 3),
        'mean_dula': summary['mean_dula'],
        'share_rula_5_or_more': summary['share_rula_action_3_or_more'],
        'max_rula': summary['max_rula'], 'final_rula': summary['final_rula'],
        'clutches': summary['clutches'], 'suggestions': summary['suggestions'],
        'optimizations': summary['optimizations'],
        'mean_suggested_rula_drop': round(float(np.mean(gains)), 3) if gains else None,
        'ticks': len(times) - 1,
        'median_solve_ms': round(float(np.median(solve_s)) * 1e3, 2) if solve_s else None,
    }


def compare_with_alpha_0(rows: list) -> None:
    """Add each row's risk reduction and completion time ratio against alpha 0 of its mode."""
    base = {r['mode']: r for r in rows if r['alpha'] == 0.0}
    for row in rows:
        without = base.get(row['mode'])
        if without is None:
            continue
        row['rula_risk_reduction'] = round(1.0 - row['mean_rula'] / without['mean_rula'], 3)
        row['reba_risk_reduction'] = round(1.0 - row['mean_reba'] / without['mean_reba'], 3)
        if row['completion_s'] and without['completion_s']:
            row['completion_time_ratio'] = round(row['completion_s'] / without['completion_s'],
                                                 3)


def draw(results: dict, path: str) -> None:
    """Mean RULA (and REBA) and completion time against alpha, one line per task."""
    from matplotlib.figure import Figure
    figure = Figure(figsize=(11, 4), dpi=100)
    axes = figure.subplots(1, 3)
    for task, all_rows in results.items():
        color = None
        for mode, style in (('service', 'o-'), ('continuous', 's--')):
            rows = [r for r in all_rows if r['mode'] == mode]
            if not rows:
                continue
            alphas = [r['alpha'] for r in rows]
            label = f'{task} ({mode})'
            line, = axes[0].plot(alphas, [r['mean_rula'] for r in rows], style, label=label,
                                 color=color)
            color = line.get_color()
            axes[1].plot(alphas, [r['mean_reba'] for r in rows], style, color=color)
            done = [(r['alpha'], r['completion_s']) for r in rows
                    if r['completion_s'] is not None]
            axes[2].plot(*zip(*done), style, color=color, label=label)
    for ax, label in zip(axes, ('mean exact RULA (worse side)', 'mean exact REBA (worse side)',
                                'task completion time (simulated s)')):
        ax.set_xlabel('acceptance alpha')
        ax.set_ylabel(label)
        ax.set_xticks(ALPHAS)
        ax.grid(alpha=0.3)
    axes[0].legend(loc='best', fontsize='small')
    figure.suptitle('Posture feedback every 3 s (SLSQP on DULA) against the acceptance alpha; '
                    'solid: service, dashed: continuous')
    figure.tight_layout()
    figure.savefig(path)


def parse_list(text: str, cast=str) -> list:
    """Comma-separated values."""
    return [cast(item) for item in text.split(',') if item.strip()]


def main(argv=None) -> int:
    """Run the benchmark; print JSON; optionally draw the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--tasks', default=','.join(TASK_TYPES))
    parser.add_argument('--alphas', default=','.join(f'{a:g}' for a in ALPHAS))
    parser.add_argument('--rate-hz', type=float, default=50.0)
    parser.add_argument('--period-s', type=float, default=3.0)
    parser.add_argument('--max-s', type=float, default=120.0, help='longest run, simulated s')
    parser.add_argument('--modes', default=','.join(MODES), help='feedback modes')
    parser.add_argument('--continuous-rate-hz', type=float, default=30.0,
                        help='continuous solves per simulated second')
    parser.add_argument('--max-age-s', type=float, default=0.25,
                        help='continuous: oldest solution taken, simulated s')
    parser.add_argument('--figure', help='write the figure (PNG) here')
    args = parser.parse_args(argv)
    tasks, alphas = parse_list(args.tasks), parse_list(args.alphas, float)
    unknown = sorted(set(tasks) - set(TASK_TYPES))
    if unknown:
        parser.error(f'unknown task(s) {unknown}; choose from {TASK_TYPES}')
    if any(not 0.0 <= a <= 1.0 for a in alphas):
        parser.error(f'alphas must be in [0, 1], got {alphas}')
    modes = parse_list(args.modes)
    if not modes or set(modes) - set(MODES):
        parser.error(f'modes must be among {MODES}, got {modes}')
    torch.set_num_threads(1)
    start = time.perf_counter()
    surrogate = Surrogate.shipped('dula')
    human = TeleopCell(CellConfig(task=tasks[0])).human
    solver = SlsqpSolver(SurrogateObjective(surrogate), human,
                         ProblemConfig(side='right', tolerance_m=0.005))
    results = {}
    for task in tasks:
        results[task] = [run_task(task, alpha, solver, surrogate, args.rate_hz, args.period_s,
                                  args.max_s, mode, args.continuous_rate_hz, args.max_age_s)
                         for mode in modes for alpha in alphas]
        compare_with_alpha_0(results[task])
    if args.figure:
        draw(results, args.figure)
    out = {'settings': {'rate_hz': args.rate_hz, 'feedback_period_s': args.period_s,
                        'first_feedback_s': FIRST_FEEDBACK_S, 'max_s': args.max_s,
                        'modes': modes, 'continuous_rate_hz': args.continuous_rate_hz,
                        'continuous_max_age_s': args.max_age_s,
                        'optimizer': 'slsqp on shipped dula, right hand within 0.005 m',
                        'scores': 'exact RULA/REBA, worse side, time-weighted'},
           'results': results,
           'wall_s': round(time.perf_counter() - start, 2), 'python': platform.python_version()}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
