"""Absurd values over real rclpy: the monitor and the optimizer name them and keep working.

Finite but absurd positions (1e300 rad, -1e300 rad, degrees sent as radians) and angles beyond
their range of motion by more than ``rom_margin_deg`` are bad messages: the monitor publishes
ERROR statuses that name the joint and the value and no scores, the optimizer does not keep the
posture; both stay alive and go on with good messages. Angles beyond the range by less than the
margin (real motion capture) and subnormal values are scored.
"""
import math

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from ros_harness import NodeProcess, subprocess_env
from test_node_ergonomics_monitor import key, METHODS, MonitorPeer, stamp_of, statuses
from test_node_posture_optimizer import OptimizerPeer

from dula_deba_ros.ergonomics import CANONICAL_JOINTS, JOINT_INDEX, reba, rula
from dula_deba_ros.simulation.cell import default_start_rad

MONITOR = 'dula_deba_ros.nodes.ergonomics_monitor'
OPTIMIZER = 'dula_deba_ros.nodes.posture_optimizer'
NAMESPACE = '/bad_values'
ELBOW = JOINT_INDEX['right_elbow_flexion']


def posture_with(index, value_rad):
    """The neutral posture (rad) with one joint set to ``value_rad``, (22,)."""
    posture = np.zeros(22)
    posture[index] = value_rad
    return posture


# Case -> (positions in rad, the joint the status must name, text of the value it must show).
REJECTED = {
    'all_1e300': (np.full(22, 1e300), 'trunk_flexion', '1e+300'),
    'all_minus_1e300': (np.full(22, -1e300), 'trunk_flexion', '-1e+300'),
    'one_1e300': (posture_with(JOINT_INDEX['neck_rotation'], 1e300), 'neck_rotation', '1e+300'),
    'elbow_beyond_margin': (posture_with(ELBOW, math.radians(150.0 + 31.0)),
                            'right_elbow_flexion', '181 deg'),
    'degrees_as_radians': (posture_with(JOINT_INDEX['left_wrist_deviation'], 25.0),
                           'left_wrist_deviation', '25 rad'),
    'max_float': (posture_with(JOINT_INDEX['right_knee_flexion'], 1.7976931348623157e308),
                  'right_knee_flexion', '1.79769e+308'),
}
# Scored: within the margin (as real recordings are), and subnormal values.
SCORED = {
    'elbow_within_margin': posture_with(ELBOW, math.radians(150.0 + 29.0)),
    'subnormal': np.full(22, 5e-324),
    'wrist_like_kicking_003': posture_with(JOINT_INDEX['right_wrist_deviation'],
                                           math.radians(-39.8)),
}


@pytest.fixture(scope='module')
def monitor(tmp_path_factory):
    """The node under test, errors not throttled and no markers, with a peer; own namespace."""
    process = NodeProcess(MONITOR, subprocess_env(), tmp_path_factory.mktemp('monitor'),
                          {'error_throttle_s': 0.0, 'markers': False}, namespace=NAMESPACE)
    peer = MonitorPeer('bad_values_peer', NAMESPACE)
    try:
        peer.wait_for_monitor(process)
        yield process, peer
    finally:
        peer.close()
        status = process.stop()
        assert status == 0, process.output()


def test_absurd_and_out_of_range_values_are_named_and_the_monitor_goes_on(monitor):
    process, peer = monitor
    before = {m: len(peer.scores[m]) for m in METHODS}
    for offset, (positions, _, _) in enumerate(REJECTED.values()):
        peer.send(500 + offset, CANONICAL_JOINTS, positions)
    peer.wait_for(range(500, 500 + len(REJECTED)), process)
    for offset, (case, (_, joint, shown)) in enumerate(REJECTED.items()):
        got = statuses(peer.assessments[key(stamp_of(500 + offset))])
        assert set(got) == {f'ergonomics: {m}' for m in (*METHODS, 'input')}, case
        for name, (level, message, values) in got.items():
            assert level == DiagnosticStatus.ERROR[0], (case, name)
            assert 'beyond the range of motion' in message, (case, message)
            assert joint in message and shown in message, (case, message)
            assert 'score' not in values, case
    peer.spin_for(0.3)
    assert {m: len(peer.scores[m]) for m in METHODS} == before
    # The node is alive and scores the good messages after them as the core does.
    for offset, positions in enumerate(SCORED.values()):
        peer.send(600 + offset, CANONICAL_JOINTS, positions)
    peer.wait_for(range(600, 600 + len(SCORED)), process)
    for offset, (case, positions) in enumerate(SCORED.items()):
        got = statuses(peer.assessments[key(stamp_of(600 + offset))])
        angles_deg = np.rad2deg(positions)
        for method, scorer in (('rula', rula), ('reba', reba)):
            level, message, values = got[f'ergonomics: {method}']
            result = scorer(angles_deg)
            assert int(values['score']) == max(result.right.score, result.left.score), case
        for method in ('dula', 'deba'):
            score = float(got[f'ergonomics: {method}'][2]['score'])
            assert math.isfinite(score) and 0.0 < score < 16.0, (case, score)
        assert got['ergonomics: input'][2]['rejected'] == str(len(REJECTED)), case
    peer.spin_for(0.3)
    assert {m: len(peer.scores[m]) - before[m] for m in METHODS} == {
        m: len(SCORED) for m in METHODS}
    assert process.alive()
    assert 'beyond the range of motion: right_elbow_flexion' in process.output()


def test_the_optimizer_keeps_the_last_good_posture_and_names_the_bad_one(tmp_path, ros_env):
    namespace = '/bad_values_optimizer'
    process = NodeProcess(OPTIMIZER, ros_env, tmp_path, {'model': 'dula', 'deadline_s': 5.0},
                          namespace=namespace)
    peer = OptimizerPeer(namespace)
    try:
        success, answer = peer.call(process, timeout_s=60.0)
        assert not success and answer['rejected'] == 0, answer
        start = default_start_rad()
        success, answer = peer.send_until_kept(start, process, sec=7)
        assert success and answer['rejected'] == 0, answer
        absurd = start.copy()
        absurd[ELBOW] = 1e300
        beyond = start.copy()
        beyond[JOINT_INDEX['trunk_flexion']] = math.radians(-30.0 - 31.0)
        answers = []

        def rejected_both():
            peer.send(absurd, sec=8)
            peer.send(beyond, sec=9)
            peer.spin_for(0.2)
            answers.append(peer.call(process))
            return answers[-1][1].get('rejected', 0) >= 2
        peer.spin_until(rejected_both, 30.0, 'both bad postures rejected', process)
        success, answer = answers[-1]
        # The posture solved is still the good one (stamp 7), the bad ones are named.
        assert success and answer['posture_stamp_s'] == 7, answer
        assert 'trunk_flexion' in answer['last_rejection'], answer
        assert '-61 deg' in answer['last_rejection'], answer
        assert process.alive()
        # A good posture after them is kept again.
        success, answer = peer.send_until_kept(start, process, sec=10)
        assert success and answer['last_rejection'] is None, answer
        assert 'right_elbow_flexion=1e+300 rad' in process.output()
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()
