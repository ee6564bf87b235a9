"""The posture_optimizer node as a process: optimize_posture, optimal_posture, continuous mode."""
import json
import time

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from dula_deba_ros.ergonomics import CANONICAL_JOINTS, JOINT_INDEX, rula
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel, RIGHT_HAND_FRAME
from dula_deba_ros.nodes.optimizer_core import build_continuous
from dula_deba_ros.simulation.cell import default_start_rad

MODULE = 'dula_deba_ros.nodes.posture_optimizer'
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class OptimizerPeer(Peer):
    """Publishes postures and calls the service."""

    def __init__(self, namespace):
        """Create the publisher and the client."""
        super().__init__('optimizer_test_peer', namespace)
        self.publisher = self.node.create_publisher(JointState, 'human/joint_states', 10)
        self.client = self.node.create_client(Trigger, 'optimize_posture')

    def call(self, process, timeout_s=30.0):
        """Call optimize_posture; return (success, parsed JSON message)."""
        self.spin_until(self.client.service_is_ready, 60.0, 'optimize_posture', process)
        future = self.client.call_async(Trigger.Request())
        self.spin_until(future.done, timeout_s, 'the optimize_posture answer', process)
        return future.result().success, json.loads(future.result().message)

    def send(self, posture, sec=7):
        """Publish a canonical posture (rad) stamped ``sec``."""
        msg = JointState(name=list(CANONICAL_JOINTS), position=[float(v) for v in posture])
        msg.header.stamp.sec = sec
        self.publisher.publish(msg)

    def send_until_kept(self, posture, process, sec=7):
        """Publish until the node has the posture (its answer names the posture's stamp).

        Returns:
            ``(success, answer)`` of the first call that optimized this posture.
        """
        answers = []

        def kept():
            self.send(posture, sec)
            self.spin_for(0.2)
            answers.append(self.call(process))
            return answers[-1][1].get('posture_stamp_s') == sec

        self.spin_until(kept, 30.0, 'the posture to be kept', process)
        return answers[-1]


def hand(posture):
    """Right palm position (3,) of a canonical posture, m."""
    return HumanModel(1.75).forward_kinematics(posture, (RIGHT_HAND_FRAME,))[RIGHT_HAND_FRAME][
        :3, 3]


def test_optimize_posture_answers_and_publishes_a_better_posture(ros_env, tmp_path):
    process = NodeProcess(MODULE, ros_env, tmp_path, {'model': 'dula', 'deadline_s': 5.0},
                          namespace='/optimizer_test')
    peer = OptimizerPeer('/optimizer_test')
    try:
        success, answer = peer.call(process)
        assert not success and 'no posture' in answer['message']
        start = default_start_rad()
        success, answer = peer.send_until_kept(start, process)
        assert success and answer['status'] == 'optimal', answer
        # A subscriber that comes after the answer still gets the posture (transient local).
        got = []
        peer.node.create_subscription(JointState, 'optimal_posture', got.append, LATCHED)
        peer.spin_until(lambda: got, 20.0, 'optimal_posture', process)
        assert list(got[0].name) == list(CANONICAL_JOINTS) and got[0].header.stamp.sec == 7
        optimal = np.array(got[0].position)
        before = rula(np.rad2deg(start)).right.score
        after = rula(np.rad2deg(optimal)).right.score
        assert answer['exact_before'] == before and answer['exact_after'] == after
        assert after < before
        error = np.linalg.norm(hand(optimal) - hand(start))
        assert error <= 0.005 + 1e-6
        assert answer['hand_error_m'] == round(error, 6)
        assert answer['iterations'] > 0 and 0 < answer['time_s'] < 5.0
        # The left arm is not a free joint: it stays.
        left = [JOINT_INDEX[n] for n in CANONICAL_JOINTS if n.startswith('left_')]
        np.testing.assert_allclose(optimal[left], start[left], atol=1e-12)
        # A start outside the ranges of motion (within the input's rom_margin_deg, 30 deg,
        # else the message is rejected on arrival) is refused with the joint named.
        outside = start.copy()
        outside[JOINT_INDEX['right_elbow_flexion']] = np.deg2rad(-20.0)
        success, answer = peer.send_until_kept(outside, process, sec=8)
        assert not success and answer['status'] == 'outside_range'
        assert 'right_elbow_flexion' in answer['message']
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()


def test_a_missed_deadline_is_a_failure_with_its_reason(ros_env, tmp_path):
    process = NodeProcess(MODULE, ros_env, tmp_path, {'model': 'deba', 'deadline_s': 1e-4},
                          namespace='/deadline_test')
    peer = OptimizerPeer('/deadline_test')
    try:
        success, answer = peer.send_until_kept(default_start_rad(), process)
        assert not success and answer['status'] == 'deadline', answer
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()


def test_bad_solver_settings_stop_the_node_with_a_clear_error(ros_env, tmp_path):
    process = NodeProcess(MODULE, ros_env, tmp_path, {'model': 'rula', 'solver': 'slsqp'})
    assert process.wait(60.0) == 2
    assert 'piecewise constant' in process.output()


class ContinuousPeer(OptimizerPeer):
    """Also records optimal_posture and optimizer/state."""

    def __init__(self, namespace):
        """Subscribe to the continuous outputs."""
        super().__init__(namespace)
        self.optimal, self.states = [], []
        self.node.create_subscription(JointState, 'optimal_posture', self.optimal.append,
                                      QoSProfile(depth=100,
                                                 reliability=ReliabilityPolicy.RELIABLE))
        self.node.create_subscription(String, 'optimizer/state',
                                      lambda m: self.states.append(json.loads(m.data)), 100)

    def stream(self, process, duration_s, rate_hz=50.0, first_sec=100, until=None):
        """Publish a slowly moving posture at ``rate_hz`` for ``duration_s`` (wall clock).

        With ``until``, publish until ``until()`` is true instead (failing after
        ``duration_s``).

        Returns:
            The stamps sent, s.
        """
        self.spin_until(lambda: self.publisher.get_subscription_count() > 0, 60.0,
                        'the optimizer to subscribe', process)
        start, sent = time.monotonic(), []
        posture = default_start_rad()
        trunk = JOINT_INDEX['trunk_flexion']
        while until is None or not until():
            if time.monotonic() - start > duration_s:
                if until is None:
                    break
                raise AssertionError(f'timed out after {duration_s} s streaming postures:\n'
                                     f'{process.output()}')
            i = len(sent)
            moving = posture.copy()
            moving[trunk] += 0.05 * np.sin(0.5 * i / rate_hz)
            msg = JointState(name=list(CANONICAL_JOINTS), position=moving.tolist())
            # Stamps 20 ms apart, whatever the rate.
            stamp_ns = first_sec * 1_000_000_000 + i * 20_000_000
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            sent.append(stamp_ns * 1e-9)
            self.publisher.publish(msg)
            self.spin_for(1.0 / rate_hz)
        return sent


def stamp_s(msg):
    """A message's header stamp, s."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_continuous_mode_follows_the_posture_warm_started_and_the_service_stays(
        ros_env, tmp_path):
    rate_hz = 20.0
    process = NodeProcess(MODULE, ros_env, tmp_path, {
        'model': 'dula', 'mode': 'continuous', 'rate_hz': rate_hz, 'deadline_s': 5.0},
        namespace='/continuous_test')
    peer = ContinuousPeer('/continuous_test')
    try:
        sent = peer.stream(process, 60.0, until=lambda: peer.states)  # the first solve
        # The rate, once the first (cold) solve is done: 3 s of 50 Hz input.
        first = len(peer.states)
        began = time.monotonic()
        sent += peer.stream(process, 3.0, first_sec=200)
        elapsed_s = time.monotonic() - began
        # The service answers in continuous mode too, from the latest posture.
        success, answer = peer.call(process)
        assert success and answer['status'] == 'optimal', answer
        assert answer['posture_stamp_s'] in {round(t, 6) for t in sent if t >= 200}
        peer.spin_for(0.5)
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()
    solves = len(peer.states) - first
    # At most one solve per timer tick; about rate_hz (the machine may be busy).
    assert 0.4 * rate_hz * elapsed_s <= solves <= rate_hz * elapsed_s + 2, (solves, elapsed_s)
    published = [s for s in peer.states if s['published']]
    assert len(published) == len(peer.states) and published[-1]['late'] == 0
    # Each solve takes the newest posture: stamps rise, and each is one that was sent.
    stamps = [s['posture_stamp_s'] for s in published]
    assert np.all(np.diff(stamps) > 0)
    assert set(stamps) <= {round(t, 6) for t in sent}
    # optimal_posture carries the input's stamp: one per published solve (plus the service's).
    got = [round(stamp_s(m), 6) for m in peer.optimal]
    assert set(got) <= {round(t, 6) for t in sent} and len(got) >= len(published) - 1
    # The first solve is cold, every later one warm-started: fewer iterations.
    assert published[0]['warm'] is False
    assert all(s['warm'] for s in published[1:])
    assert max(s['iterations'] for s in published[1:]) < published[0]['iterations']
    for state in published:
        assert state['exact_after'] <= state['exact_before']
        assert state['hand_error_m'] <= 0.005 + 1e-6


def test_continuous_mode_publishes_nothing_past_its_deadline(ros_env, tmp_path):
    process = NodeProcess(MODULE, ros_env, tmp_path, {
        'model': 'dula', 'mode': 'continuous', 'deadline_s': 1e-4},
        namespace='/continuous_late')
    peer = ContinuousPeer('/continuous_late')
    try:
        peer.stream(process, 60.0, until=lambda: len(peer.states) >= 5)
        peer.spin_for(0.3)
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()
    assert not any(s['published'] for s in peer.states)
    assert peer.states[-1]['late'] == peer.states[-1]['solves'] >= 5
    assert peer.optimal == []


def test_continuous_mode_needs_slsqp_and_a_deadline():
    from dula_deba_ros.nodes.posture_optimizer import parameter_specs
    values = {spec.name: spec.default for spec in parameter_specs()}
    human = HumanModel(1.75)
    continuous = build_continuous({**values, 'mode': 'continuous'}, human)
    # The node's timer paces the solves: the solver itself does not skip any.
    assert continuous.rate_hz is None and continuous.deadline_s == values['deadline_s']
    for change, message in (({'solver': 'cem'}, 'needs solver slsqp'),
                            ({'deadline_s': 0.0}, 'needs deadline_s > 0'),
                            ({'rate_hz': float('nan')}, 'rate_hz'),
                            ({'rate_hz': 0.0}, 'rate_hz')):
        with pytest.raises(ConfigError, match=message):
            build_continuous({**values, **change}, human)


TELEOP = 'dula_deba_ros.nodes.teleop_sim'


def teleop_states(peer):
    """Record teleop/state on ``peer``; return the list it fills."""
    states = []
    peer.node.create_subscription(String, 'teleop/state',
                                  lambda m: states.append(json.loads(m.data)), 100)
    return states


def test_teleop_sim_with_continuous_feedback_completes_its_task(ros_env, tmp_path):
    optimizer = NodeProcess(MODULE, ros_env, tmp_path / 'optimizer', {
        'model': 'dula', 'mode': 'continuous', 'deadline_s': 5.0}, namespace='/cont_teleop')
    cell = NodeProcess(TELEOP, ros_env, tmp_path / 'cell', {
        'task': 'pick_and_place', 'time_scale': 2.0, 'feedback_mode': 'continuous',
        'feedback_period_s': 1.0, 'suggestion_max_age_s': 1.0, 'exit_when_done': True,
        'wait_for_subscribers': 1}, namespace='/cont_teleop')
    peer = Peer('cont_teleop_peer', '/cont_teleop')
    states = teleop_states(peer)
    try:
        peer.spin_until(lambda: not cell.alive(), 120.0, 'the end of the task', optimizer)
        peer.spin_for(0.2)
    finally:
        peer.close()
        status = optimizer.stop()
    assert cell.wait(10.0) == 0, cell.output()
    assert status == 0, optimizer.output()
    assert 'task done in' in cell.output()
    last = states[-1]
    assert last['progress'] == 1.0
    # Suggestions came continuously; the operator took some, without a service call.
    assert last['feedback']['received'] > last['suggestions'] >= 1, last
    assert last['feedback']['requests'] == 0 and last['clutches'] >= 1


def test_teleop_sim_takes_only_a_recent_suggestion_in_continuous_mode(ros_env, tmp_path):
    cell = NodeProcess(TELEOP, ros_env, tmp_path, {
        'task': 'welding', 'feedback_mode': 'continuous', 'feedback_period_s': 0.0,
        'suggestion_max_age_s': 2.0, 'time_scale': 0.25}, namespace='/cont_stale')
    peer = Peer('cont_stale_peer', '/cont_stale')
    states = teleop_states(peer)
    publisher = peer.node.create_publisher(JointState, 'optimal_posture', LATCHED)
    try:
        peer.spin_until(lambda: any(s['time_s'] > 0.6 for s in states), 60.0,
                        'the task to run', cell)
        peer.spin_until(lambda: publisher.get_subscription_count() > 0, 30.0, 'teleop_sim', cell)
        optimal = default_start_rad()
        optimal[JOINT_INDEX['trunk_flexion']] = 0.0
        optimal[JOINT_INDEX['neck_flexion']] = 0.0
        msg = JointState(name=list(CANONICAL_JOINTS), position=optimal.tolist())
        msg.header.stamp = peer.node.get_clock().now().to_msg()
        msg.header.stamp.sec -= 5  # 5 s old: stale
        publisher.publish(msg)
        peer.spin_until(lambda: states and states[-1]['feedback']['stale'] == 1, 20.0,
                        'the stale suggestion', cell)
        assert states[-1]['suggestions'] == 0 and states[-1]['clutches'] == 0
        msg.header.stamp = peer.node.get_clock().now().to_msg()
        publisher.publish(msg)
        peer.spin_until(lambda: states[-1]['suggestions'] == 1, 20.0, 'the fresh one', cell)
        assert states[-1]['clutches'] == 1 and states[-1]['feedback']['received'] == 2
    finally:
        peer.close()
        status = cell.stop()
    assert status == 0, cell.output()
