"""The teleop_sim node as a process: what it publishes, posture feedback, clutch, reset, end."""
import json

from geometry_msgs.msg import PoseStamped
import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX
from dula_deba_ros.kinematics.human import HumanModel, RIGHT_HAND_FRAME
from dula_deba_ros.kinematics.kuka import JOINT_NAMES

MODULE = 'dula_deba_ros.nodes.teleop_sim'


class SimPeer(Peer):
    """Records the simulator's joint states, poses and states; publishes suggestions."""

    def __init__(self, namespace=''):
        """Subscribe to the outputs."""
        super().__init__('teleop_test_peer', namespace)
        self.human, self.follower, self.states, self.progress = [], [], [], []
        self.hand = []
        self.node.create_subscription(JointState, 'human/joint_states', self.human.append, 50)
        self.node.create_subscription(JointState, 'follower/joint_states',
                                      self.follower.append, 50)
        self.node.create_subscription(PoseStamped, 'human/hand_pose', self.hand.append, 50)
        self.node.create_subscription(
            String, 'teleop/state', lambda m: self.states.append(json.loads(m.data)), 50)
        self.node.create_subscription(Float64, 'teleop/progress',
                                      lambda m: self.progress.append(m.data), 50)
        self.optimal = self.node.create_publisher(
            JointState, 'optimal_posture', QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL))


def test_cell_publishes_takes_feedback_clutches_and_resets(ros_env, tmp_path):
    process = NodeProcess(MODULE, ros_env, tmp_path, {'task': 'welding', 'time_scale': 2.0},
                          namespace='/teleop_test')
    peer = SimPeer('/teleop_test')
    try:
        peer.spin_until(lambda: len(peer.states) > 10 and peer.hand and peer.follower, 60.0,
                        'the simulator', process)
        last = peer.human[-1]
        assert list(last.name) == list(CANONICAL_JOINTS)
        assert list(peer.follower[-1].name) == list(JOINT_NAMES)
        # The hand pose is the model's forward kinematics of the published posture.
        posture = np.array(last.position)
        hand = HumanModel(1.75).forward_kinematics(posture, (RIGHT_HAND_FRAME,))[RIGHT_HAND_FRAME]
        match = [h for h in peer.hand if h.header.stamp == last.header.stamp]
        assert match, 'no hand pose with the stamp of the joint state'
        position = match[0].pose.position
        np.testing.assert_allclose([position.x, position.y, position.z], hand[:3, 3], atol=1e-9)
        times = [s['time_s'] for s in peer.states]
        assert np.all(np.diff(times) > 0) and peer.states[-1]['phase'] == 'task'
        # A far suggestion: the operator clutches and reconfigures, then works on.
        optimal = posture.copy()
        optimal[JOINT_INDEX['trunk_flexion']] = 0.0
        optimal[JOINT_INDEX['neck_flexion']] = 0.0
        msg = JointState(name=list(CANONICAL_JOINTS), position=optimal.tolist())
        peer.optimal.publish(msg)
        peer.spin_until(lambda: peer.states[-1]['suggestions'] == 1
                        and peer.states[-1]['clutches'] == 1, 20.0, 'the suggestion', process)
        peer.spin_until(lambda: any(s['phase'] == 'clutch' for s in peer.states), 10.0,
                        'a clutch', process)
        peer.spin_until(lambda: peer.states[-1]['phase'] == 'task', 20.0,
                        'the end of the reconfiguration', process)
        trunk = peer.human[-1].position[JOINT_INDEX['trunk_flexion']]
        assert abs(trunk) < 0.5 * posture[JOINT_INDEX['trunk_flexion']]
        client = peer.node.create_client(Trigger, 'teleop/reset')
        peer.spin_until(client.service_is_ready, 20.0, 'teleop/reset')
        future = client.call_async(Trigger.Request())
        peer.spin_until(future.done, 20.0, 'the reset answer')
        assert future.result().success
        before = len(peer.states)
        peer.spin_until(lambda: len(peer.states) > before + 3, 10.0, 'states after the reset')
        assert min(s['time_s'] for s in peer.states[before:]) < 0.5
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()


def test_the_task_ends_and_the_process_exits_by_itself(ros_env, tmp_path):
    process = NodeProcess(MODULE, ros_env, tmp_path, {
        'task': 'pick_and_place', 'time_scale': 4.0, 'exit_when_done': True,
        'joint_names': 'human', 'wait_for_subscribers': 1}, namespace='/teleop_end')
    peer = SimPeer('/teleop_end')
    try:
        peer.spin_until(lambda: not process.alive(), 60.0, 'the end of the task')
    finally:
        peer.close()
    assert process.wait(10.0) == 0, process.output()
    assert 'task done in' in process.output()
    assert peer.progress and max(peer.progress) == 1.0
    assert 'right_shoulder_Z' in peer.human[-1].name
