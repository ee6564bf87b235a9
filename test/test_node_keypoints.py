"""The keypoints_to_joints node, run as its own process: PoseArray in, JointState out.

A peer node in this process publishes keypoints of known postures (``keypoint_skeleton``) on
``human/keypoints`` and collects ``human/joint_states`` and ``diagnostics``. Bad messages are
counted by kind on the diagnostics status, publish nothing, and the node keeps running; it is
stopped with SIGINT and must exit with status 0.
"""
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, Pose, PoseArray
from keypoint_skeleton import keypoints
import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer, subprocess_env
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX
from dula_deba_ros.inputs.keypoints.geometry import UP_AXES

MODULE = 'dula_deba_ros.nodes.keypoints_to_joints'
NAMESPACE = '/keypoints_test'
TIMEOUT_S = 60.0


def pose_array(points, index: int, frame_id: str = 'camera') -> PoseArray:
    """The PoseArray of (K, 3) points, stamped 100 s + index ms."""
    msg = PoseArray(poses=[Pose(position=Point(x=float(x), y=float(y), z=float(z)))
                           for x, y, z in points])
    msg.header.stamp = Time(sec=100, nanosec=index * 1_000_000)
    msg.header.frame_id = frame_id
    return msg


class KeypointPeer(Peer):
    """Publishes keypoints, records joint states by stamp and the latest diagnostics."""

    def __init__(self):
        """Create the publisher and the subscriptions."""
        super().__init__('keypoints_test_peer', NAMESPACE)
        self.publisher = self.node.create_publisher(
            PoseArray, 'human/keypoints', QoSProfile(depth=100,
                                                     reliability=ReliabilityPolicy.RELIABLE))
        self.states = {}
        self.status = None
        self.node.create_subscription(
            JointState, 'human/joint_states',
            lambda m: self.states.__setitem__(m.header.stamp.nanosec // 1_000_000, m), 100)
        self.node.create_subscription(DiagnosticArray, 'diagnostics', self._on_status, 10)

    def _on_status(self, msg):
        self.status = {kv.key: kv.value for kv in msg.status[0].values}

    def connect(self, process, points):
        """Publish probes (index 900+) until one comes back: both directions work."""
        probe = [900]

        def answered():
            self.publisher.publish(pose_array(points, probe[0]))
            probe[0] += 1
            self.spin_for(0.05)
            return any(k >= 900 for k in self.states)
        self.spin_until(answered, TIMEOUT_S, 'the node to answer', process)
        self.spin_until(lambda: self.status is not None, TIMEOUT_S, 'diagnostics', process)
        self.states.clear()


def test_keypoints_to_joint_states(tmp_path):
    cases = [{'trunk_flexion': 30.0, 'right_elbow_flexion': 80.0,
              'right_forearm_pronation': 40.0},
             {'left_shoulder_abduction': 60.0, 'neck_flexion': 20.0, 'left_knee_flexion': 45.0},
             {'right_wrist_flexion': 30.0, 'left_wrist_deviation': -10.0}]
    # MediaPipe's own world axes: y down (up_axis -y), at a heading.
    frames = [keypoints('mediapipe33', c, 40.0 * i)[0] @ UP_AXES['-y'] for i, c in
              enumerate(cases)]
    process = NodeProcess(MODULE, subprocess_env(), tmp_path / 'node', namespace=NAMESPACE,
                          parameters={'layout': 'mediapipe33', 'up_axis': '-y',
                                      'diagnostics_period_s': 0.1})
    peer = KeypointPeer()
    try:
        peer.connect(process, frames[0])
        for index, points in enumerate(frames):
            peer.publisher.publish(pose_array(points, index))
        bad_nan = frames[0].copy()
        bad_nan[13, 2] = np.nan
        bad_coincident = frames[0].copy()
        bad_coincident[16] = bad_coincident[14]
        for index, points in enumerate((frames[0][:32], bad_nan, bad_coincident, frames[1]),
                                       start=10):
            peer.publisher.publish(pose_array(points, index))
        peer.spin_until(lambda: {0, 1, 2, 13} <= set(peer.states), TIMEOUT_S,
                        'the joint states', process)
        peer.spin_until(lambda: int(peer.status['rejected']) >= 3, TIMEOUT_S,
                        'the rejections counted', process)
        for index, case in enumerate(cases):
            msg = peer.states[index]
            assert list(msg.name) == list(CANONICAL_JOINTS)
            assert msg.header.frame_id == 'camera'
            want = np.deg2rad([case.get(n, 0.0) for n in CANONICAL_JOINTS])
            np.testing.assert_allclose(msg.position, want, atol=1e-6)
        assert not {10, 11, 12} & set(peer.states)
        assert (peer.status['rejected_count'], peer.status['rejected_nan'],
                peer.status['rejected_coincident']) == ('1', '1', '1')
        assert ("coincident: right forearm: landmarks 'right_elbow' and 'right_wrist'"
                in peer.status['last_problem'])
        # The log is throttled: the first bad message's error, not the next two.
        assert ('has 33 landmarks of 3 coordinates, got an array of shape (32, 3); not '
                'published' in process.output())
        assert 'coincide' not in process.output()
        assert process.alive()
    finally:
        peer.close()
        assert process.stop() == 0


def test_undetermined_joints_are_rejected_unless_neutral(tmp_path):
    points, _ = keypoints('coco17', {'right_elbow_flexion': 90.0}, 120.0)
    hand = [f'{s}_{j}' for s in ('right', 'left')
            for j in ('forearm_pronation', 'wrist_flexion', 'wrist_deviation')]
    process = NodeProcess(MODULE, subprocess_env(), tmp_path / 'node', namespace=NAMESPACE,
                          parameters={'layout': 'coco17', 'diagnostics_period_s': 0.1,
                                      'neutral_joints': hand[:3], 'frame_id': 'body'})
    peer = KeypointPeer()
    try:
        peer.spin_until(lambda: peer.status is not None, TIMEOUT_S, 'diagnostics', process)
        peer.spin_until(lambda: peer.publisher.get_subscription_count() > 0, TIMEOUT_S,
                        'the subscription', process)
        for index in range(3):
            peer.publisher.publish(pose_array(points, index))
            peer.spin_for(0.1)
        peer.spin_until(lambda: int(peer.status['rejected_undetermined']) >= 1, TIMEOUT_S,
                        'an undetermined rejection', process)
        assert not peer.states and process.alive()
        assert 'left_forearm_pronation' in peer.status['last_problem']
    finally:
        peer.close()
        assert process.stop() == 0
    process = NodeProcess(MODULE, subprocess_env(), tmp_path / 'node2', namespace=NAMESPACE,
                          parameters={'layout': 'coco17', 'neutral_joints': hand,
                                      'frame_id': 'body'})
    peer = KeypointPeer()
    try:
        peer.connect(process, points)
        peer.publisher.publish(pose_array(points, 5))
        peer.spin_until(lambda: 5 in peer.states, TIMEOUT_S, 'the joint state', process)
        msg = peer.states[5]
        assert msg.header.frame_id == 'body'
        assert abs(msg.position[JOINT_INDEX['right_elbow_flexion']] - np.deg2rad(90.0)) < 1e-8
        assert all(msg.position[JOINT_INDEX[j]] == 0.0 for j in hand)
    finally:
        peer.close()
        assert process.stop() == 0


def test_bad_layout_exits_with_status_2(tmp_path):
    process = NodeProcess(MODULE, subprocess_env(), tmp_path / 'node',
                          parameters={'layout': 'openpose25'})
    assert process.wait(TIMEOUT_S) == 2
    assert "unknown keypoint layout 'openpose25'" in process.output()


def test_angles_beyond_the_range_of_motion_are_rejected(tmp_path):
    # Trunk extension of 75 deg lies 45 deg beyond the range's -30: more than the 30 deg margin.
    far, _ = keypoints('mediapipe33', {'trunk_flexion': -75.0}, 30.0)
    near, _ = keypoints('mediapipe33', {'trunk_flexion': -45.0}, 30.0)
    process = NodeProcess(MODULE, subprocess_env(), tmp_path / 'node', namespace=NAMESPACE,
                          parameters={'layout': 'mediapipe33', 'diagnostics_period_s': 0.1})
    peer = KeypointPeer()
    try:
        peer.connect(process, near)
        peer.publisher.publish(pose_array(far, 1))
        peer.publisher.publish(pose_array(near, 2))
        peer.spin_until(lambda: 2 in peer.states, TIMEOUT_S, 'the joint state', process)
        peer.spin_until(lambda: int(peer.status['rejected_out_of_range']) >= 1, TIMEOUT_S,
                        'the rejection counted', process)
        assert 1 not in peer.states
        assert 'trunk_flexion' in peer.status['last_problem']
        assert abs(peer.states[2].position[JOINT_INDEX['trunk_flexion']]
                   - np.deg2rad(-45.0)) < 1e-6
        assert process.alive()
    finally:
        peer.close()
        assert process.stop() == 0
