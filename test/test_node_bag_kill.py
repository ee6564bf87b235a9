"""bag_record killed at a random moment of a 100 Hz recording, and stopped by SIGINT/SIGTERM.

A peer publishes ``human/joint_states`` at 100 Hz, each message numbered in its frame id and
stamped with its send time. After a SIGKILL, every message sent more than 1 s before the kill
must be in the bag (flush policy: ``flush_period_s`` 0.5 s), readable by the package's reader,
``dula-deba report``, ``bag_replay`` and rosbags (an MCAP bag after ``dula-deba recover``).
"""
import csv
import random
import signal
import subprocess
import sys
import time

from builtin_interfaces.msg import Time
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.inputs.bags.files import read_messages, TYPESTORE
from dula_deba_ros.simulation.cell import default_start_rad

RECORD = 'dula_deba_ros.nodes.bag_record'
REPLAY = 'dula_deba_ros.nodes.bag_replay'
RATE_HZ = 100.0


class Publisher(Peer):
    """Publishes numbered postures at 100 Hz; remembers each one's send time, ns."""

    def __init__(self, namespace):
        """Create the reliable publisher."""
        super().__init__('bag_kill_peer', namespace)
        self.publisher = self.node.create_publisher(
            JointState, 'human/joint_states',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.posture = default_start_rad().tolist()
        self.sent_ns = []

    def publish_for(self, seconds):
        """Publish at RATE_HZ for ``seconds`` (paced on the schedule, not on sleeps)."""
        start = time.monotonic()
        while time.monotonic() - start < seconds:
            due = int((time.monotonic() - start) * RATE_HZ) + 1
            while len(self.sent_ns) < self.first + due:
                now_ns = time.time_ns()
                msg = JointState(name=list(CANONICAL_JOINTS), position=self.posture)
                msg.header.stamp = Time(sec=now_ns // 10**9, nanosec=now_ns % 10**9)
                msg.header.frame_id = str(len(self.sent_ns))
                self.publisher.publish(msg)
                self.sent_ns.append(now_ns)
            self.executor.spin_once(timeout_sec=0.002)

    def start(self, recorder):
        """Wait until the recorder subscribes."""
        self.spin_until(lambda: self.publisher.get_subscription_count() > 0, 60.0,
                        'bag_record to subscribe', recorder)
        self.first = len(self.sent_ns)


def numbers(bag):
    """The frame-id numbers of the bag's messages, as the package's reader reads them."""
    return [int(msg.header.frame_id) for _, _, _, msg in read_messages(bag)]


def rosbags_numbers(bag):
    """The same, read by rosbags' own reader."""
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        return [int(reader.deserialize(raw, c.msgtype).header.frame_id)
                for c, _, raw in reader.messages()]


def recorder(ros_env, folder, bag, storage, namespace):
    """Start bag_record on human/joint_states."""
    return NodeProcess(RECORD, ros_env, folder, {
        'bag': str(bag), 'topics': ['human/joint_states'], 'storage': storage},
        namespace=namespace)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkill_at_a_random_moment_keeps_what_came_a_second_before(
        ros_env, tmp_path, storage):
    seed = random.randrange(10**6)
    run_s = random.Random(seed).uniform(2.0, 4.0)
    namespace = f'/bag_kill_{storage}'
    bag = tmp_path / 'killed'
    process = recorder(ros_env, tmp_path / 'record', bag, storage, namespace)
    peer = Publisher(namespace)
    try:
        peer.start(process)
        peer.publish_for(run_s)
        kill_ns = time.time_ns()
        process.process.send_signal(signal.SIGKILL)
        assert process.wait(20.0) == -signal.SIGKILL
    finally:
        peer.close()
        if process.alive():
            process.stop()
    # Every message sent (so received, on loopback) more than 1 s before the kill.
    wanted = sum(1 for t in peer.sent_ns if t < kill_ns - 1_000_000_000)
    where = f'seed {seed}, killed after {run_s:.2f} s, {len(peer.sent_ns)} sent'
    got = numbers(bag)
    assert got == list(range(len(got))), where
    assert len(got) >= wanted > 0.9 * RATE_HZ * (run_s - 1.0), where
    # dula-deba report reads the killed bag as it is.
    report = subprocess.run(
        [sys.executable, '-m', 'dula_deba_ros.cli', 'report', str(bag), '-o',
         str(tmp_path / 'report'), '--topic', f'{namespace}/human/joint_states', '--no-html',
         '--no-progress'], env=ros_env,
        capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr
    with open(tmp_path / 'report' / 'frames.csv', newline='') as stream:
        assert sum(1 for _ in csv.DictReader(stream)) == len(got)
    # bag_replay plays it whole (exit 0), without changing it.
    replay = NodeProcess(REPLAY, ros_env, tmp_path / 'replay', {'bag': str(bag), 'rate': 50.0},
                         namespace=namespace + '_replay')
    assert replay.wait(60.0) == 0, replay.output()
    assert f'played {len(got)} messages' in replay.output()
    # rosbags: sqlite3 as it is; MCAP once `dula-deba recover` has closed the file.
    if storage == 'mcap':
        with pytest.raises(Exception):
            rosbags_numbers(bag)
        recover = subprocess.run(
            [sys.executable, '-m', 'dula_deba_ros.cli', 'recover', str(bag)], env=ros_env,
            capture_output=True, text=True, timeout=60)
        assert recover.returncode == 0, recover.stderr
        assert 'killed.mcap' in recover.stdout and f'{len(got)} messages' in recover.stdout
    assert rosbags_numbers(bag) == got
    assert numbers(bag) == got


@pytest.mark.parametrize('storage,stop', [('mcap', signal.SIGINT), ('sqlite3', signal.SIGTERM)])
def test_sigint_and_sigterm_close_the_bag_with_every_message(ros_env, tmp_path, storage, stop):
    namespace = f'/bag_stop_{storage}_{stop.name.lower()}'
    bag = tmp_path / 'stopped'
    process = recorder(ros_env, tmp_path / 'record', bag, storage, namespace)
    peer = Publisher(namespace)
    try:
        peer.start(process)
        peer.publish_for(1.0)
        peer.spin_for(0.5)  # the last reliable messages arrive
        process.process.send_signal(stop)
        status = process.wait(30.0)
    finally:
        peer.close()
        if process.alive():
            process.stop()
    assert status == 0, process.output()
    sent = len(peer.sent_ns)
    assert f'received {{"/{namespace[1:]}/human/joint_states": {sent}}}; wrote {sent}' \
        in process.output()
    # Closed: rosbags opens it (footer and final metadata.yaml written).
    assert rosbags_numbers(bag) == list(range(sent))
