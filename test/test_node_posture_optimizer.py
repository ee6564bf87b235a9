"""The posture_optimizer node as a process: answers of optimize_posture and optimal_posture."""
import json

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from dula_deba_ros.ergonomics import CANONICAL_JOINTS, JOINT_INDEX, rula
from dula_deba_ros.kinematics.human import HumanModel, RIGHT_HAND_FRAME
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
