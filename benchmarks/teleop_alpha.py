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
The 15 runs take about 15 s on one core; no coarse tick is needed.

Usage: ``python benchmarks/teleop_alpha.py [--tasks pick_and_place,valve_turning,welding]
[--alphas 0,0.25,0.5,0.75,1] [--figure docs/fig10_acceptance.png]``.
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
from dula_deba_ros.optimization.objective import SurrogateObjective  # noqa: E402
from dula_deba_ros.optimization.problem import ProblemConfig  # noqa: E402
from dula_deba_ros.optimization.slsqp import SlsqpSolver  # noqa: E402
from dula_deba_ros.simulation.cell import CellConfig  # noqa: E402
from dula_deba_ros.simulation.demo_report import run_summary, RunRecord  # noqa: E402
from dula_deba_ros.simulation.tasks import TASK_TYPES  # noqa: E402
from dula_deba_ros.simulation.teleop_cell import TeleopCell  # noqa: E402
from dula_deba_ros.surrogates.model import Surrogate  # noqa: E402

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)
# The teleop_sim node's first request for feedback, simulated s.
FIRST_FEEDBACK_S = 0.5


def time_weighted_mean(time_s: np.ndarray, values: np.ndarray) -> float:
    """Mean of a piecewise-constant series (each value holds until the next sample)."""
    if len(values) == 1:
        return float(values[0])
    weights = np.diff(time_s)
    return float(np.sum(values[:-1] * weights) / max(np.sum(weights), 1e-12))


def run_task(task: str, alpha: float, solver: SlsqpSolver, surrogate: Surrogate,
             rate_hz: float, period_s: float, max_s: float) -> dict:
    """Run one task at one acceptance; return its numbers.

    Args:
        task: Task type.
        alpha: Acceptance, 0..1.
        solver: The posture optimizer.
        surrogate: DULA, for the reported DULA mean.
        rate_hz: Cell ticks per simulated second.
        period_s: Feedback period, simulated s.
        max_s: Longest simulated run, s.
    """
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
        if state.phase == 'task' and state.time_s >= next_feedback_s - 1e-9:
            next_feedback_s = state.time_s + period_s
            result = solver.solve(state.human_rad)
            answers.append({'success': bool(result.success),
                            'exact_before': float(result.exact_before),
                            'exact_after': float(result.exact_after)})
            if result.success:
                cell.suggest(result.posture_rad)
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
        'alpha': alpha, 'completion_s': summary['completion_s'],
        'mean_rula': summary['mean_rula'],
        'mean_reba': round(time_weighted_mean(np.asarray(times), reba_scores), 3),
        'mean_dula': summary['mean_dula'],
        'share_rula_5_or_more': summary['share_rula_action_3_or_more'],
        'max_rula': summary['max_rula'], 'final_rula': summary['final_rula'],
        'clutches': summary['clutches'], 'suggestions': summary['suggestions'],
        'optimizations': summary['optimizations'],
        'mean_suggested_rula_drop': round(float(np.mean(gains)), 3) if gains else None,
        'ticks': len(times) - 1,
    }


def draw(results: dict, path: str) -> None:
    """Mean RULA (and REBA) and completion time against alpha, one line per task."""
    from matplotlib.figure import Figure
    figure = Figure(figsize=(11, 4), dpi=100)
    axes = figure.subplots(1, 3)
    for task, rows in results.items():
        alphas = [r['alpha'] for r in rows]
        line, = axes[0].plot(alphas, [r['mean_rula'] for r in rows], 'o-', label=task)
        axes[1].plot(alphas, [r['mean_reba'] for r in rows], 'o-', color=line.get_color())
        done = [(r['alpha'], r['completion_s']) for r in rows if r['completion_s'] is not None]
        axes[2].plot(*zip(*done), 'o-', color=line.get_color(), label=task)
    for ax, label in zip(axes, ('mean exact RULA (worse side)', 'mean exact REBA (worse side)',
                                'task completion time (simulated s)')):
        ax.set_xlabel('acceptance alpha')
        ax.set_ylabel(label)
        ax.set_xticks(ALPHAS)
        ax.grid(alpha=0.3)
    axes[0].legend(loc='best', fontsize='small')
    figure.suptitle('Simulated teleoperation with posture feedback (SLSQP on DULA every 3 s) '
                    'against the acceptance alpha')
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
    parser.add_argument('--figure', help='write the figure (PNG) here')
    args = parser.parse_args(argv)
    tasks, alphas = parse_list(args.tasks), parse_list(args.alphas, float)
    unknown = sorted(set(tasks) - set(TASK_TYPES))
    if unknown:
        parser.error(f'unknown task(s) {unknown}; choose from {TASK_TYPES}')
    if any(not 0.0 <= a <= 1.0 for a in alphas):
        parser.error(f'alphas must be in [0, 1], got {alphas}')
    torch.set_num_threads(1)
    start = time.perf_counter()
    surrogate = Surrogate.shipped('dula')
    human = TeleopCell(CellConfig(task=tasks[0])).human
    solver = SlsqpSolver(SurrogateObjective(surrogate), human,
                         ProblemConfig(side='right', tolerance_m=0.005))
    results = {task: [run_task(task, alpha, solver, surrogate, args.rate_hz, args.period_s,
                               args.max_s) for alpha in alphas] for task in tasks}
    if args.figure:
        draw(results, args.figure)
    out = {'settings': {'rate_hz': args.rate_hz, 'feedback_period_s': args.period_s,
                        'first_feedback_s': FIRST_FEEDBACK_S, 'max_s': args.max_s,
                        'optimizer': 'slsqp on shipped dula, right hand within 0.005 m',
                        'scores': 'exact RULA/REBA, worse side, time-weighted'},
           'results': results,
           'wall_s': round(time.perf_counter() - start, 2), 'python': platform.python_version()}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
