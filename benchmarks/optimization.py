"""Postural optimization benchmark (issue 4), printed as JSON; optionally the Fig. 11 plot.

Seeded start postures, uniform in the default ranges of motion (the scoring benchmark's
distribution: mostly high-risk postures), are optimized with the right hand held within 5 mm
of where it is, by SLSQP on DULA and DEBA and by CEM on exact RULA, exact REBA and DULA. For
each method: median and 95th-percentile wall time per solve (and the CPU time, which the
machine's other load does not inflate), exact RULA/REBA of the right side before and after,
hand error, success count. The goals of the issue are checked at the end. One thread: the BLAS
and OpenMP thread counts are set to 1 before numpy is imported, and torch uses one thread.

Trajectories (``--trajectories``): SLSQP on DULA along the recorded Xsens trajectory
kicking-003 (frames at ``--trajectory-hz``, clipped into the ranges of motion) and along the
three simulated teleoperation tasks (the human-like motion model following each task's
target), each solve warm-started from the previous solution with the hand held where it is in
that frame (the first solve of each, with nothing to start from, is cold and is listed apart);
the same postures solved cold for comparison. Per solve: wall and CPU time (median, p99),
exact RULA before and after, hand error.

SLSQP's iteration budgets (``--slsqp-iterations SOFTER,FINAL,WARM``): each softer stage's, the
surrogate's own stage's and a warm solve's, to weigh time against quality (default: the
solver's defaults).

Usage: ``python benchmarks/optimization.py [--postures 100] [--methods slsqp-dula,...]
[--figure docs/fig11_optimization.png] [--trajectories] [--slsqp-iterations 15,5,5]``;
``--replot OUT.json --figure FILE.png`` redraws the figure from an earlier run's JSON.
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

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, RangeOfMotion  # noqa: E402
from dula_deba_ros.kinematics.human import HumanModel  # noqa: E402
from dula_deba_ros.optimization.cem import CemSolver  # noqa: E402
from dula_deba_ros.optimization.objective import (  # noqa: E402
    ExactObjective, SurrogateObjective)
from dula_deba_ros.optimization.slsqp import SlsqpSolver  # noqa: E402
from dula_deba_ros.surrogates.model import Surrogate  # noqa: E402

METHODS = ('slsqp-dula', 'slsqp-deba', 'cem-rula', 'cem-reba', 'cem-dula')
GOALS = {'slsqp_dula_median_s': 0.010, 'cem_rula_solve_s': 2.0, 'hand_error_m': 0.005,
         'improvement_gap': 0.5, 'warm_p99_s': 0.005, 'cem_rula_median_s': 0.3}
KICKING = '/work/shared/data/xsens/kicking-003.mvnx'
TASK_STEPS = 150
PAPER = {'slsqp_dula_s': 0.19, 'cem_s': 162.0}
# A pure-Python reference loop; about 0.13 s on an idle recent x86 core.
REFERENCE = 'sum(range(10**7))'


def start_postures(count: int, seed: int) -> np.ndarray:
    """Postures uniform in the default ranges of motion, shape (count, 22), radians."""
    rom = RangeOfMotion.default()
    return np.deg2rad(np.random.default_rng(seed).uniform(rom.lower_deg, rom.upper_deg,
                                                          (count, 22)))


def build(method: str, human: HumanModel, samples: int, budget: dict = None):
    """Return the solver of ``method``; ``budget``: SLSQP iteration settings (see main)."""
    solver, model = method.split('-')
    if model in ('rula', 'reba'):
        objective = ExactObjective(model)
    else:
        objective = SurrogateObjective(Surrogate.shipped(model))
    if solver == 'slsqp':
        return SlsqpSolver(objective, human, **(budget or {}))
    return CemSolver(objective, human, samples=samples, seed=0)


def reference_s() -> float:
    """Seconds of the reference loop now (the machine's speed and load)."""
    start = time.perf_counter()
    sum(range(10 ** 7))
    return time.perf_counter() - start


def run_method(method: str, postures: np.ndarray, human: HumanModel, samples: int,
               budget: dict = None) -> dict:
    """Solve every posture with ``method``; return its figures and per-solve records."""
    solver = build(method, human, samples, budget)
    solver.solve(postures[0])  # warm-up: caches, first-call costs
    records = []
    load_before = os.getloadavg()[0]
    for posture in postures:
        cpu = time.process_time()
        result = solver.solve(posture)
        records.append({'wall_s': result.wall_time_s, 'cpu_s': time.process_time() - cpu,
                        'before': result.exact_before, 'after': result.exact_after,
                        'hand_error_m': result.hand_error_m, 'success': result.success,
                        'iterations': result.iterations, 'evaluations': result.evaluations})
    wall = np.array([r['wall_s'] for r in records])
    cpu = np.array([r['cpu_s'] for r in records])
    before = np.array([r['before'] for r in records])
    after = np.array([r['after'] for r in records])
    error = np.array([r['hand_error_m'] for r in records])
    return {
        'method': method,
        'exact': 'rula' if method.endswith(('dula', 'rula')) else 'reba',
        'solves': len(records),
        'success': int(sum(r['success'] for r in records)),
        'wall_s': {'median': float(np.median(wall)), 'p95': float(np.percentile(wall, 95)),
                   'max': float(wall.max())},
        'cpu_s': {'median': float(np.median(cpu)), 'p95': float(np.percentile(cpu, 95))},
        'exact_before_mean': float(before.mean()),
        'exact_after_mean': float(after.mean()),
        'improvement_mean': float((before - after).mean()),
        'improved_share': float(np.mean(after < before)),
        'worse_count': int(np.sum(after > before)),
        'hand_error_m': {'max': float(error.max()), 'p95': float(np.percentile(error, 95))},
        'iterations_median': float(np.median([r['iterations'] for r in records])),
        'evaluations_median': float(np.median([r['evaluations'] for r in records])),
        'load_average_1min': [load_before, os.getloadavg()[0]],
        'wall_s_each': [round(r['wall_s'], 6) for r in records],
    }


def _figures(records: list) -> dict:
    """Wall/CPU medians and p99, exact scores and hand errors of per-solve records."""
    wall = np.array([r['wall_s'] for r in records])
    cpu = np.array([r['cpu_s'] for r in records])
    before = np.array([r['before'] for r in records])
    after = np.array([r['after'] for r in records])
    return {
        'solves': len(records), 'success': int(sum(r['success'] for r in records)),
        'wall_s': {'median': float(np.median(wall)), 'p99': float(np.percentile(wall, 99)),
                   'max': float(wall.max())},
        'cpu_s': {'median': float(np.median(cpu)), 'p99': float(np.percentile(cpu, 99))},
        'exact_before_mean': float(before.mean()), 'exact_after_mean': float(after.mean()),
        'worse_count': int(np.sum(after > before)),
        'hand_error_max_m': float(max(r['hand_error_m'] for r in records)),
        'evaluations_median': float(np.median([r['evaluations'] for r in records])),
    }


def _solve_along(solver, postures: np.ndarray, warm: bool) -> dict:
    """Solve each posture (hand held where it is), warm-started from the last or cold.

    Warm: the figures are of the warm-started solves. A solve with no solution to start from
    (the trajectory's first, or one after a failed solve) is solved cold: its wall time is
    listed apart (``cold_starts_wall_s``), as the cold figures count it.
    """
    records, cold_starts, previous = [], [], None
    for posture in postures:
        cpu = time.process_time()
        result = solver.solve(posture, warm_start_rad=previous if warm else None)
        record = {'wall_s': result.wall_time_s, 'cpu_s': time.process_time() - cpu,
                  'before': result.exact_before, 'after': result.exact_after,
                  'hand_error_m': result.hand_error_m, 'success': result.success,
                  'evaluations': result.evaluations}
        if warm and previous is None:
            cold_starts.append(result.wall_time_s)
        else:
            records.append(record)
        previous = np.array(result.posture_rad) if result.success else None
    figures = _figures(records)
    if warm:
        figures['cold_starts_wall_s'] = cold_starts
    return figures


def trajectories(human: HumanModel, rate_hz: float) -> dict:
    """The recorded and simulated trajectories, each as postures (T, 22) in radians."""
    from dula_deba_ros.inputs.mvnx.reader import read_mvnx
    from dula_deba_ros.simulation.human_motion import HumanMotion
    from dula_deba_ros.simulation.tasks import make_task, TASK_TYPES
    out = {}
    recording = read_mvnx(KICKING)
    every = max(1, int(round(recording.header.frame_rate_hz / rate_hz)))
    out['kicking-003'] = np.clip(np.deg2rad(recording.angles_deg[::every]), human.lower_rad,
                                 human.upper_rad)
    motion = HumanMotion(human)
    dt_s = 1.0 / rate_hz
    for kind in TASK_TYPES:
        x = start_postures(1, 7)[0] * 0.5
        x[[JOINT_INDEX['right_elbow_flexion'], JOINT_INDEX['left_elbow_flexion']]] = 1.2
        x = np.clip(x, human.lower_rad, human.upper_rad)
        task = make_task(kind, motion.hand(x)[:3, 3])
        postures = []
        for _ in range(TASK_STEPS):
            x = motion.step(x, dt_s, task.target(motion.hand(x)[:3, 3], dt_s), None)
            postures.append(x)
            if task.done:
                break
        out[kind] = np.array(postures)
    return out


def run_trajectories(human: HumanModel, rate_hz: float, budget: dict = None) -> dict:
    """Warm-started and cold SLSQP-DULA along every trajectory."""
    solver = build('slsqp-dula', human, 0, budget)
    out = {}
    for name, postures in trajectories(human, rate_hz).items():
        solver.solve(postures[0])  # warm-up
        load = os.getloadavg()[0]
        out[name] = {'postures': len(postures), 'warm': _solve_along(solver, postures, True),
                     'cold': _solve_along(solver, postures, False),
                     'load_average_1min': [load, os.getloadavg()[0]]}
    return out


def goals(results: dict) -> dict:
    """Check the issue's goals on the methods that were run."""
    out = {}
    dula, rula = results.get('slsqp-dula'), results.get('cem-rula')
    if dula:
        out['slsqp_dula_median_at_most_10_ms'] = {
            'value_s': dula['wall_s']['median'], 'cpu_s': dula['cpu_s']['median'],
            'met': dula['wall_s']['median'] <= GOALS['slsqp_dula_median_s']}
    if rula:
        out['cem_rula_at_most_2_s_a_solve'] = {
            'median_s': rula['wall_s']['median'], 'max_s': rula['wall_s']['max'],
            'met': rula['wall_s']['max'] <= GOALS['cem_rula_solve_s']}
        out['cem_rula_median_at_most_0.3_s'] = {
            'median_s': rula['wall_s']['median'], 'cpu_s': rula['cpu_s']['median'],
            'met': rula['wall_s']['median'] <= GOALS['cem_rula_median_s']}
    out['hand_error_at_most_5_mm'] = {
        'max_m': max(r['hand_error_m']['max'] for r in results.values()),
        'met': all(r['hand_error_m']['max'] <= GOALS['hand_error_m'] for r in results.values())}
    if dula and rula:
        out['slsqp_dula_improvement_within_0.5_of_cem_rula'] = {
            'slsqp_dula': dula['improvement_mean'], 'cem_rula': rula['improvement_mean'],
            'met': dula['improvement_mean'] >= rula['improvement_mean']
            - GOALS['improvement_gap']}
    return out


def plot(results: dict, path: str, load: float):
    """Write the Fig. 11-style plot: solve times (log) and exact scores before and after.

    Args:
        results: Method to its figures (with ``wall_s_each``).
        path: The PNG file.
        load: The machine's load average during the run, for the title.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    methods = list(results)
    figure, (times, scores) = plt.subplots(1, 2, figsize=(11, 4.4))
    walls = [results[m]['wall_s_each'] for m in methods]
    times.boxplot(walls, showfliers=True)
    times.set_xticks(range(1, len(methods) + 1), methods, rotation=20)
    times.set_yscale('log')
    times.set_ylabel('solve time (s, log scale)')
    times.axhline(PAPER['slsqp_dula_s'], color='tab:blue', linestyle='--', linewidth=1,
                  label='paper: SLSQP-DULA 0.19 s')
    times.axhline(PAPER['cem_s'], color='tab:red', linestyle='--', linewidth=1,
                  label='paper: CEM 162 s')
    times.axhline(GOALS['slsqp_dula_median_s'], color='tab:green', linestyle=':',
                  linewidth=1, label='goals: SLSQP-DULA 20 ms, CEM-RULA 2 s')
    times.axhline(GOALS['cem_rula_solve_s'], color='tab:green', linestyle=':', linewidth=1)
    times.set_ylim(5e-3, 1e3)
    times.legend(fontsize=7, loc='upper left')
    times.set_title(f'wall time per solve (one thread, load average {load:.1f})', fontsize=10)
    x = np.arange(len(methods))
    before = [results[m]['exact_before_mean'] for m in methods]
    after = [results[m]['exact_after_mean'] for m in methods]
    scores.bar(x - 0.2, before, 0.4, label='before', color='0.7')
    scores.bar(x + 0.2, after, 0.4, label='after', color='tab:blue')
    for i, m in enumerate(methods):
        scores.text(i + 0.2, after[i] + 0.1, results[m]['exact'].upper(), ha='center',
                    fontsize=7)
    scores.set_xticks(x, methods, rotation=20)
    scores.set_ylabel('exact score of the right side (mean)')
    scores.set_title(f'risk before and after ({results[methods[0]]["solves"]} postures, '
                     'hand within 5 mm)', fontsize=10)
    scores.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv=None) -> int:
    """Parse the options, run the benchmark and print its JSON on stdout."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--postures', type=int, default=100,
                        help='seeded start postures (default: 100)')
    parser.add_argument('--seed', type=int, default=0, help='random seed (default: 0)')
    parser.add_argument('--methods', default=','.join(METHODS),
                        help=f'comma-separated subset of {",".join(METHODS)}')
    parser.add_argument('--samples', type=int, default=10_000,
                        help='CEM samples per iteration (default: 10000)')
    parser.add_argument('--height-m', type=float, default=1.75, help='body height (1.75 m)')
    parser.add_argument('--figure', metavar='FILE.png', help='also write the Fig. 11 plot')
    parser.add_argument('--trajectories', action='store_true',
                        help='also run warm-started SLSQP-DULA along the trajectories')
    parser.add_argument('--trajectory-hz', type=float, default=30.0,
                        help='solves per second of trajectory (default: 30)')
    parser.add_argument('--slsqp-iterations', metavar='SOFTER,FINAL,WARM',
                        help="SLSQP iterations of each softer stage, of the surrogate's own "
                             "stage and of a warm solve (default: the solver's)")
    parser.add_argument('--replot', metavar='FILE.json',
                        help="draw --figure from this script's earlier JSON output and exit")
    args = parser.parse_args(argv)
    if args.replot:
        if not args.figure:
            parser.error('--replot needs --figure')
        with open(args.replot, encoding='utf-8') as stream:
            earlier = json.load(stream)
        plot(earlier['methods'], args.figure, earlier['machine']['load_average'][0])
        return 0
    methods = [m for m in args.methods.split(',') if m]
    unknown = sorted(set(methods) - set(METHODS))
    if unknown or args.postures < 1 or not (methods or args.trajectories):
        parser.error(f'unknown methods {unknown} or --postures < 1')
    budget = {}
    if args.slsqp_iterations:
        try:
            budget = dict(zip(('max_iterations', 'final_iterations', 'warm_iterations'),
                              (int(n) for n in args.slsqp_iterations.split(',')), strict=True))
        except ValueError:
            parser.error(f'--slsqp-iterations needs three integers, got '
                         f'{args.slsqp_iterations!r}')
    torch.set_num_threads(1)
    human = HumanModel.from_height(args.height_m)
    postures = start_postures(args.postures, args.seed)
    references = [reference_s()]
    results = {}
    for method in methods:
        results[method] = run_method(method, postures, human, args.samples, budget)
        references.append(reference_s())
    along = run_trajectories(human, args.trajectory_hz, budget) if args.trajectories else None
    if args.figure and results:
        plot(results, args.figure, float(np.mean([r['load_average_1min'][0]
                                                  for r in results.values()])))
    figures = {
        'benchmark': 'postural optimization, right hand held within 5 mm of its start',
        'postures': f'{args.postures} uniform in the default ranges of motion, seed '
                    f'{args.seed}; body height {args.height_m} m; free joints: trunk, neck, '
                    'right arm (13)',
        'timing': 'wall clock per solve (OptimizationResult.wall_time_s, after one warm-up '
                  'solve), and process CPU time; one thread',
        'slsqp_iterations': budget or 'defaults',
        'methods': results,
        'goals': goals(results) if results else {},
        'trajectories': along,
        'paper': PAPER,
        'machine': {'python': platform.python_version(), 'numpy': np.__version__,
                    'torch': torch.__version__, 'processor': platform.processor() or None,
                    'cpus': os.cpu_count(), 'load_average': list(os.getloadavg()),
                    'reference_loop': {'code': REFERENCE, 'seconds': references,
                                       'idle_recent_core_s': 0.13}},
    }
    if along:
        worst = max(t['warm']['wall_s']['p99'] for t in along.values())
        figures['goals']['warm_slsqp_dula_p99_at_most_5_ms'] = {
            'worst_p99_s': worst,
            'worst_cpu_p99_s': max(t['warm']['cpu_s']['p99'] for t in along.values()),
            'met': worst <= GOALS['warm_p99_s']}
    print(json.dumps(figures, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
