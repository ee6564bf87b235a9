"""The live demo's report from run records: numbers and files, without ROS."""
import json

import pytest

from dula_deba_ros.simulation.demo_report import RunRecord, summarize, write_report


def record(rula, dula, completion_s, clutches=0):
    """A run sampled every 0.5 s."""
    return RunRecord(task='welding', time_s=[0.5 * i for i in range(len(rula))], rula=rula,
                     dula=dula, phase=['task'] * len(rula), completion_s=completion_s,
                     clutches=clutches, suggestions=clutches,
                     optimizations=[{'success': True}] * clutches)


def test_time_weighted_means_levels_and_risk_reduction():
    without = record([6, 6, 4, 4, 4], [6.2, 5.8, 4.1, 3.9, 4.0], completion_s=2.0)
    with_ = record([6, 3, 3, 3, 3], [6.0, 3.1, 2.9, 3.0, 3.0], completion_s=3.0, clutches=1)
    summary = summarize({'without_feedback': without, 'with_feedback': with_})
    # Each value holds until the next sample: (6 + 6 + 4 + 4) / 4 and (6 + 3 + 3 + 3) / 4.
    assert summary['without_feedback']['mean_rula'] == 5.0
    assert summary['with_feedback']['mean_rula'] == 3.75
    assert summary['without_feedback']['share_rula_action_3_or_more'] == 0.5
    assert summary['with_feedback']['share_rula_action_3_or_more'] == 0.25
    assert summary['comparison']['rula_risk_reduction'] == pytest.approx(1 - 3.75 / 5.0)
    assert summary['comparison']['completion_time_ratio'] == 1.5
    assert summary['with_feedback']['optimizations_succeeded'] == 1


def test_report_files_are_written(tmp_path):
    runs = {'without_feedback': record([5, 5, 4], [5.0, 4.9, 4.2], 1.0),
            'with_feedback': record([5, 3, 3], [5.0, 3.2, 3.0], 1.5, clutches=1)}
    summary = write_report(runs, tmp_path / 'demo')
    assert json.loads((tmp_path / 'demo' / 'summary.json').read_text()) == summary
    assert (tmp_path / 'demo' / 'scores.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    report = (tmp_path / 'demo' / 'report.md').read_text()
    assert 'task completion time (s) | 1.0 | 1.5 |' in report
    # Time-weighted over the two 0.5 s intervals: (5 + 5) / 2 and (5 + 3) / 2.
    assert '| mean RULA | 5.0 | 4.0 |' in report
    assert '| median solve time (ms) | - | - |' in report  # no solve times in the answers
    assert '| RULA risk reduction | 20.0 % |' in report
    assert '| completion time ratio | 1.5 |' in report
    assert 'None' not in report


def test_each_feedback_run_is_compared_with_the_run_without():
    runs = {'without_feedback': record([6, 6, 4, 4, 4], [6.0] * 5, completion_s=2.0),
            'with_feedback': record([6, 3, 3, 3, 3], [4.0] * 5, completion_s=3.0, clutches=1),
            'continuous_feedback': record([6, 6, 2, 2, 2], [3.0] * 5, completion_s=2.5,
                                          clutches=2)}
    summary = summarize(runs)
    comparison = summary['comparison']
    assert comparison['rula_risk_reduction'] == pytest.approx(1 - 3.75 / 5.0)
    # (6 + 6 + 2 + 2) / 4 = 4 against 5.
    assert comparison['continuous_rula_risk_reduction'] == pytest.approx(0.2)
    assert comparison['continuous_dula_risk_reduction'] == pytest.approx(0.5)
    assert comparison['completion_time_ratio'] == 1.5
    assert comparison['continuous_completion_time_ratio'] == 1.25
    assert summary['continuous_feedback']['clutches'] == 2
    assert summary['with_feedback']['median_solve_ms'] is None  # no times in the answers
    runs['continuous_feedback'].optimizations = [
        {'success': True, 'time_s': t} for t in (0.004, 0.002, 0.009)]
    assert summarize(runs)['continuous_feedback']['median_solve_ms'] == 4.0
    # Without the run without feedback there is nothing to compare with.
    assert 'comparison' not in summarize({'continuous_feedback': runs['continuous_feedback']})
