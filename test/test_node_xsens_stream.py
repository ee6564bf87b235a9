"""The ``xsens_stream`` node over real rclpy and UDP loopback, fed by ``dula-deba stream``."""
import itertools
import pathlib
import socket
import subprocess
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, DEFAULT_ROM_MARGIN_DEG, RangeOfMotion)
from dula_deba_ros.inputs.mvnx.reader import read_mvnx
from dula_deba_ros.inputs.xsens_stream import protocol
from dula_deba_ros.inputs.xsens_stream.replay import replay_mvnx

MVNX = pathlib.Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'xsens' / \
    'kicking-003.mvnx'
MODULE = 'dula_deba_ros.nodes.xsens_stream'
TIMEOUT_S = 30.0
_NAMESPACES = itertools.count()


class StreamNode:
    """The node in its own process on a free port, and a peer listening to it."""

    def __init__(self, env, folder, namespace, **parameters):
        """Start the node (port 0: it picks one) and wait for its first diagnostics."""
        parameters = {'port': 0, 'bind_address': '127.0.0.1', 'stamp': 'stream',
                      'diagnostics_period_s': 0.2, **parameters}
        self.process = NodeProcess(MODULE, env, folder, parameters, namespace=namespace)
        self.peer = Peer('xsens_stream_test', namespace=namespace)
        self.states, self.diagnostics = [], []
        # Best effort as the node publishes, deep enough for a whole recording's burst.
        qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, depth=1000)
        self.peer.node.create_subscription(JointState, 'human/joint_states', self.states.append,
                                           qos)
        self.peer.node.create_subscription(DiagnosticArray, '/diagnostics',
                                           self._on_diagnostics, 50)
        self.peer.spin_until(lambda: self.diagnostics, TIMEOUT_S, 'the first diagnostics',
                             self.process)
        self.peer.spin_until(
            lambda: self.peer.node.count_publishers('human/joint_states') > 0, TIMEOUT_S,
            'the joint state publisher', self.process)
        self.port = int(self.values()['port'])
        self.socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name.endswith('xsens_stream: input'):
                self.diagnostics.append(status)

    def values(self) -> dict:
        """The key-values of the newest diagnostics status."""
        return {kv.key: kv.value for kv in self.diagnostics[-1].values}

    def send(self, *datagrams):
        """Send raw datagrams to the node."""
        for datagram in datagrams:
            self.socket.sendto(datagram, ('127.0.0.1', self.port))

    def wait_for(self, what, predicate):
        """Spin until ``predicate(values)`` holds for the newest diagnostics."""
        self.peer.spin_until(lambda: predicate(self.values()), TIMEOUT_S, what, self.process)

    def close(self):
        """Stop the node (it must exit cleanly) and the peer."""
        self.socket.close()
        self.peer.close()
        assert self.process.stop() == 0, self.process.output()


@pytest.fixture
def stream_node(ros_env, tmp_path):
    nodes = []

    def start(**parameters):
        namespace = f'/xsens_test_{next(_NAMESPACES)}'
        nodes.append(StreamNode(ros_env, tmp_path / f'node{len(nodes)}', namespace,
                                **parameters))
        return nodes[-1]

    yield start
    for node in nodes:
        node.close()


def _pose(sample, time_code_ms=0, quat=None):
    quats = np.tile([1.0, 0.0, 0.0, 0.0], (23, 1))
    if quat is not None:
        quats[4] = quat
    # A body standing upright: every segment's origin above the last (no two coincide).
    positions = np.zeros((23, 3))
    positions[:, 2] = np.linspace(1.7, 0.0, 23)
    return protocol.encode_pose(sample, positions, quats, time_code_ms=time_code_ms)


def test_stream_of_kicking_gives_the_file_angles(stream_node):
    recording = read_mvnx(MVNX)
    angles_deg = recording.angles_deg
    # The default check: a joint beyond its range of motion by more than 30 deg is a bad sample.
    rom = RangeOfMotion.default()
    margin = DEFAULT_ROM_MARGIN_DEG
    kept = ~((angles_deg < rom.lower_deg - margin) | (angles_deg > rom.upper_deg + margin)).any(1)
    assert 500 < kept.sum() <= 540
    node = stream_node()
    done = {}
    sender = threading.Thread(target=lambda: done.update(result=replay_mvnx(
        MVNX, node.port, rate=2.0, joint_angles=True, max_payload=512)))
    sender.start()
    sender.join()
    assert done['result'].samples == len(recording.time_s) == 540
    node.wait_for('the node to take every frame',
                  lambda v: v['samples'] == '540' and v['published'] == str(kept.sum()))
    node.peer.spin_until(lambda: len(node.states) >= kept.sum(), 5.0,
                         'every published joint state', node.process)
    states = node.states
    assert all(list(s.name) == list(CANONICAL_JOINTS) for s in states)
    assert all(s.header.frame_id == 'xsens' for s in states)
    stamps = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states])
    np.testing.assert_allclose(stamps, np.round(recording.time_s[kept], 3), atol=1e-9)
    got = np.array([s.position for s in states])
    # The stream carries float32 positions and quaternions: the same angles to that precision.
    np.testing.assert_allclose(got, np.radians(angles_deg[kept]), rtol=0, atol=1e-4)
    values = node.values()
    # 512-byte payloads split each pose (23 x 32 bytes) in two datagrams; the joint angles
    # (22 x 20 bytes) fit in one.
    assert values['datagrams'] == str(done['result'].datagrams) == str(3 * 540)
    assert (values['lost'], values['reordered'], values['malformed']) == ('0', '0', '0')
    assert values['joint_angle_samples'] == '540'
    assert values['out_of_range'] == str(540 - kept.sum())


def test_lost_reordered_and_malformed_counted_node_keeps_running(stream_node):
    node = stream_node(error_throttle_s=0.0)
    nan_quat = _pose(104, quat=[np.nan, 0.0, 0.0, 1.0])[0]
    node.send(*_pose(100, 1000), *_pose(101, 1010), *_pose(104, 1040), *_pose(102, 1020))
    node.send(b'MXTP02 too short', b'XXXX' + _pose(105)[0][4:], nan_quat)
    node.send(_pose(106)[0][:-32])
    node.send(protocol.encode_header('13', 1, 0, True, 1, 4) + bytes(4))
    node.send(*_pose(107, 1070))
    node.wait_for('the counts', lambda v: v['samples'] == '4' and v['malformed'] == '4')
    values = node.values()
    # 102 came late (reordered, not published); 103 never came, 105 and 106 were malformed:
    # three samples lost.
    assert values['lost'] == '3' and values['reordered'] == '1'
    assert values['ignored_type_13'] == '1'
    assert values['published'] == '4'
    # Only the samples in order were published, stamped with their time codes.
    node.peer.spin_until(lambda: len(node.states) == 4, TIMEOUT_S, 'four joint states')
    assert [s.header.stamp.sec * 1000 + s.header.stamp.nanosec // 1_000_000
            for s in node.states] == [1000, 1010, 1040, 1070]
    output = node.process.output()
    for reason in ('short datagram', "wrong magic b'XXXX'", 'quaternion of segment 5 (T8) is not '
                   'finite', 'payload size 736 in the header, but 704 bytes follow it'):
        assert reason in output
    assert node.process.alive()


def test_a_sample_beyond_the_range_of_motion_is_not_published(stream_node):
    node = stream_node(error_throttle_s=0.0, rom_margin_deg=5.0)
    # The head turned 180 deg about the vertical: neck rotation far beyond 80 deg.
    node.send(*_pose(1, 10))
    turned = np.tile([1.0, 0.0, 0.0, 0.0], (23, 1))
    turned[6] = [0.0, 0.0, 0.0, 1.0]
    positions = np.zeros((23, 3))
    positions[:, 2] = np.linspace(1.7, 0.0, 23)
    node.send(*protocol.encode_pose(2, positions, turned, time_code_ms=20))
    node.send(*_pose(3, 30))
    node.wait_for('the bad sample', lambda v: v['out_of_range'] == '1' and v['published'] == '2')
    assert 'neck_rotation' in node.values()['last_problem']
    assert 'not published' in node.process.output()


def test_bad_parameter_exits_with_status_2(ros_env, tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', MODULE, '--ros-args', '-p', 'stamp:=gps', '-p', 'port:=0'],
        env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "parameter stamp must be one of ('receipt', 'stream'), got 'gps'" in result.stderr


def test_port_in_use_exits_with_status_2(ros_env):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(('127.0.0.1', 0))
        port = taken.getsockname()[1]
        result = subprocess.run(
            [sys.executable, '-m', MODULE, '--ros-args', '-p', f'port:={port}',
             '-p', 'bind_address:=127.0.0.1'],
            env=ros_env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert f'cannot receive on 127.0.0.1:{port}: Address already in use' in result.stderr
