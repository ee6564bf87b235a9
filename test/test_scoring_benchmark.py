"""Smoke test of ``benchmarks/scoring.py`` at tiny sizes: it runs and prints the promised JSON.

No timing is asserted; the figures depend on the machine.
"""
import json
import pathlib
import subprocess
import sys

import numpy as np

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / 'benchmarks' / 'scoring.py'


def _run(ros_env, *args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True,
                          text=True, env=ros_env, timeout=120)


def test_benchmark_prints_rates_for_each_size_and_the_loop(ros_env):
    """Every batch size has finite positive rates and a speed-up against the loop."""
    done = _run(ros_env, '--sizes', '7,1', '--repeat', '2', '--loop-postures', '5', '--no-pin')
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert [batch['batch_size'] for batch in figures['batches']] == [1, 7]
    for name in ('rula', 'reba'):
        loop = figures['loop'][name]
        assert np.isclose(loop['postures_per_s'] * loop['seconds_per_posture'], 1.0)
        for batch in figures['batches']:
            entry = batch[name]
            assert entry['seconds'] > 0
            assert np.isclose(entry['postures_per_s'], batch['batch_size'] / entry['seconds'])
            assert np.isclose(entry['speedup_vs_loop'],
                              entry['postures_per_s'] / loop['postures_per_s'])
        assert figures['goal']['met'][name] == (
            figures['batches'][-1][name]['postures_per_s'] >= figures['goal']['postures_per_s'])
    method = figures['loop']['method']
    assert 'extrapolated' in method and '5 postures' in method
    assert figures['goal']['batch_size'] == 7
    assert figures['numpy'] == np.__version__
    threads = figures['threads']
    assert threads['OMP_NUM_THREADS'] == threads['OPENBLAS_NUM_THREADS'] == '1'
    if threads.get('openblas'):
        assert threads['openblas']['threads'] == 1


def test_benchmark_rejects_bad_sizes(ros_env):
    """A batch size below 1 is a usage error."""
    done = _run(ros_env, '--sizes', '0,10')
    assert done.returncode == 2 and '--sizes' in done.stderr
