"""The skeleton, ghost and KUKA markers of the monitor, the optimizer and the cell, over ROS.

Each node runs as its own process (``ros_harness.NodeProcess``); a peer in this process
publishes postures or calls services and checks the markers against the kinematics and the
exact scorers.
"""
from builtin_interfaces.msg import Time
import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer, subprocess_env
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, NUM_JOINTS
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.kinematics.skeleton import RISK_COLORS, SEGMENT_NAMES, SkeletonModel

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
START_TIMEOUT_S = 60.0


def _posture() -> np.ndarray:
    angles = np.zeros(NUM_JOINTS)
    for name, degrees in (('right_shoulder_flexion', 120), ('right_shoulder_abduction', 60),
                          ('right_elbow_flexion', 80), ('left_elbow_flexion', 80)):
        angles[JOINT_INDEX[name]] = np.deg2rad(degrees)
    return angles


def _rgba(color) -> tuple:
    return tuple(round(v, 3) for v in (color.r, color.g, color.b, color.a))


def test_monitor_publishes_the_risk_coloured_skeleton(tmp_path):
    """A raised right arm: its segment red, the left arm green, points from the kinematics."""
    process = NodeProcess('dula_deba_ros.nodes.ergonomics_monitor', subprocess_env(),
                          tmp_path, {'methods': ['rula', 'reba'], 'markers_max_rate_hz': 0.0},
                          namespace='/skeleton_test')
    peer = Peer('skeleton_peer', namespace='/skeleton_test')
    try:
        got, descriptions = [], []
        peer.node.create_subscription(MarkerArray, 'ergonomics/skeleton', got.append, 10)
        peer.node.create_subscription(String, 'human/robot_description', descriptions.append,
                                      LATCHED)
        publisher = peer.node.create_publisher(JointState, 'human/joint_states', 10)
        angles = _posture()
        msg = JointState(name=list(CANONICAL_JOINTS), position=angles.tolist())
        msg.header.stamp = Time(sec=7, nanosec=5)
        peer.spin_until(lambda: publisher.get_subscription_count() > 0, START_TIMEOUT_S,
                        'the monitor subscribing', process)

        def answered():
            publisher.publish(msg)
            peer.spin_for(0.1)
            return bool(got) and bool(descriptions)
        peer.spin_until(answered, START_TIMEOUT_S, 'a skeleton and the description', process)
        markers = {m.id: m for m in got[-1].markers}
        lines = markers[0]
        assert lines.type == Marker.LINE_LIST and lines.header.frame_id == 'world'
        assert (lines.header.stamp.sec, lines.header.stamp.nanosec) == (7, 5)
        figure = SkeletonModel(HumanModel(1.75)).figure(angles)
        points = np.array([[p.x, p.y, p.z] for p in lines.points])
        np.testing.assert_allclose(points[0::2], figure.start_m, atol=1e-9)
        np.testing.assert_allclose(points[1::2], figure.end_m, atol=1e-9)
        colours = [_rgba(c) for c in lines.colors[0::2]]
        red, green = (tuple(round(v, 3) for v in RISK_COLORS[i]) for i in (3, 0))
        assert colours[SEGMENT_NAMES.index('right_upper_arm')] == red
        assert colours[SEGMENT_NAMES.index('left_upper_arm')] == green
        # RULA of this posture: upper arm 5, lower arm 1, wrist 1 -> grand score 4 (level 2).
        assert markers[2].type == Marker.TEXT_VIEW_FACING
        assert markers[2].text == 'RULA 4 (right): investigate further'
        assert '<robot' in descriptions[0].data and 'human' in descriptions[0].data
        assert process.alive()
    finally:
        peer.close()
        assert process.stop() == 0, process.output()


def test_cell_markers_and_optimizer_ghost(tmp_path):
    """teleop_sim draws both arms and the target; the optimizer's answer comes as a ghost."""
    env = subprocess_env()
    cell = NodeProcess('dula_deba_ros.nodes.teleop_sim', env, tmp_path / 'cell',
                       {'rate_hz': 20.0}, namespace='/ghost_test')
    optimizer = NodeProcess('dula_deba_ros.nodes.posture_optimizer', env, tmp_path / 'opt',
                            {}, namespace='/ghost_test')
    peer = Peer('ghost_peer', namespace='/ghost_test')
    try:
        arms, ghosts, urdfs = [], [], []
        peer.node.create_subscription(MarkerArray, 'teleop/markers', arms.append, 10)
        peer.node.create_subscription(MarkerArray, 'ergonomics/suggested_skeleton',
                                      ghosts.append, LATCHED)
        peer.node.create_subscription(String, 'follower/robot_description', urdfs.append,
                                      LATCHED)
        peer.spin_until(lambda: arms and urdfs, START_TIMEOUT_S, 'the cell markers', cell)
        namespaces = {(m.ns, m.type) for m in arms[-1].markers}
        assert {('leader', Marker.LINE_STRIP), ('follower', Marker.LINE_STRIP),
                ('target', Marker.SPHERE)} <= namespaces
        leader = next(m for m in arms[-1].markers if m.ns == 'leader' and m.id == 0)
        assert len(leader.points) == 9
        assert 'lwr_joint_7' in urdfs[0].data
        client = peer.node.create_client(Trigger, 'optimize_posture')
        peer.spin_until(client.service_is_ready, START_TIMEOUT_S, 'optimize_posture', optimizer)
        answers = []

        def answered_with_a_posture():
            # The service can be up before the optimizer has matched the cell's
            # human/joint_states: that answer says so, and the call is made again.
            future = client.call_async(Trigger.Request())
            peer.spin_until(future.done, START_TIMEOUT_S, 'the optimizer answer', optimizer)
            answers.append(future.result())
            if 'no posture received' not in answers[-1].message:
                return True
            peer.spin_for(0.2)
            return False
        peer.spin_until(answered_with_a_posture, START_TIMEOUT_S, 'a posture at the optimizer',
                        optimizer)
        assert answers[-1].success, answers[-1].message
        peer.spin_until(lambda: ghosts, 10.0, 'the suggested skeleton', optimizer)
        lines = ghosts[-1].markers[0]
        assert lines.ns == 'suggested' and lines.type == Marker.LINE_LIST
        assert all(abs(c.a - 0.35) < 1e-6 for c in lines.colors)
    finally:
        peer.close()
        assert optimizer.stop() == 0, optimizer.output()
        assert cell.stop() == 0, cell.output()
