"""The monitor's outputs reach a plain depth-10 reliable subscriber, every one.

A subscriber in its own process with the QoS users write (reliable, keep-last 10, one decoded
message per callback, ``rclpy.spin_once`` in a loop) listens to the four scores and the
assessment while joint states come at 50 Hz for 8 s. Whatever the monitor published (counted
by a deep raw reader in the test) the naive subscriber must have received too: counts, no
timing. The rate is modest so that a loaded CI machine meets it: a depth-10 reader that is
descheduled for longer than 10 messages' time loses the oldest whatever the publisher does
(200 ms here; on this 2-core machine at load 8-10 it lost 15 of 1,000 at 200 Hz and 2 of
600 at 100 Hz);
``benchmarks/nodes.py`` measures 1 kHz for 60 s.
"""
import json
import pathlib
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer, subprocess_env
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from test_node_ergonomics_monitor import random_postures

from dula_deba_ros.ergonomics import CANONICAL_JOINTS

MONITOR = 'dula_deba_ros.nodes.ergonomics_monitor'
NAMESPACE = '/qos_burst'
# Every score and the assessment (issue 13 item 2).
TOPICS = ['ergonomics/rula', 'ergonomics/reba', 'ergonomics/dula', 'ergonomics/deba',
          'ergonomics/assessment']
RATE_HZ = 50.0
DURATION_S = 8.0


def kind_of(topic):
    """The message type of a monitor output."""
    return (JointState if topic.endswith('_gradient') else
            DiagnosticArray if topic.endswith('assessment') else Float64)


def naive_counts(naive, path, peer, monitor):
    """Ask the naive subscriber for its counts (SIGUSR1); return its answer."""
    count = path.read_text().count('\n') + 1
    naive.send_signal(signal.SIGUSR1)

    def answered():
        assert naive.poll() is None, path.with_suffix('.log').read_text()
        return path.read_text().count('\n') >= count
    peer.spin_until(answered, 30.0, 'the naive counts', monitor)
    return json.loads(path.read_text().splitlines()[count - 1])


def test_a_depth_10_subscriber_gets_every_score_and_assessment(tmp_path):
    env = subprocess_env()
    monitor = NodeProcess(MONITOR, env, tmp_path / 'monitor',
                          {'markers': False, 'skeleton': False}, namespace=NAMESPACE)
    naive_out = open(tmp_path / 'naive.json', 'w')
    naive = subprocess.Popen(
        [sys.executable, str(pathlib.Path(__file__).with_name('naive_subscriber.py')), *TOPICS,
         '--ros-args', '-r', f'__ns:={NAMESPACE}'], env=env, stdout=naive_out,
        stderr=open(tmp_path / 'naive.log', 'w'))
    peer = Peer('qos_burst_peer', NAMESPACE)
    try:
        deep = {topic: 0 for topic in TOPICS}

        def counter(topic):
            def count(_):
                deep[topic] += 1
            return count
        for topic in TOPICS:
            peer.node.create_subscription(kind_of(topic), topic, counter(topic),
                                          QoSProfile(depth=5000), raw=True)
        publisher = peer.node.create_publisher(
            JointState, 'human/joint_states',
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        # Both readers are matched on every topic, and the monitor answers.
        peer.spin_until(lambda: all(peer.node.count_subscribers(f'{NAMESPACE}/{t}') >= 2
                                    for t in TOPICS), 60.0, 'both subscribers', monitor)
        postures = random_postures(int(RATE_HZ * DURATION_S), 0).tolist()

        def answered():
            # Both readers matched by the monitor's writers: probes reach both.
            publisher.publish(JointState(name=list(CANONICAL_JOINTS), position=[0.0] * 22))
            peer.spin_for(0.3)
            return all(deep.values()) and all(naive_counts(
                naive, tmp_path / 'naive.json', peer, monitor).values())
        peer.spin_until(answered, 60.0, 'the monitor to answer both readers', monitor)
        peer.spin_for(1.0)
        # What both readers had before the run (probes, matched at different moments).
        before = naive_counts(naive, tmp_path / 'naive.json', peer, monitor)
        deep_before = dict(deep)
        start = time.monotonic()
        for index, row in enumerate(postures):
            publisher.publish(JointState(name=list(CANONICAL_JOINTS), position=row))
            peer.spin_until(lambda: time.monotonic() >= start + (index + 1) / RATE_HZ, 10.0)
        # Wait until the deep reader's counts stop changing.
        last, still_since = None, time.monotonic()
        deadline = time.monotonic() + 120.0
        while time.monotonic() - still_since < 3.0 and time.monotonic() < deadline:
            peer.spin_for(0.5)
            if dict(deep) != last:
                last, still_since = dict(deep), time.monotonic()
        naive.send_signal(signal.SIGINT)
        naive.wait(timeout=30)
        naive_out.close()
        after = json.loads((tmp_path / 'naive.json').read_text().splitlines()[-1])
        assert monitor.alive()
    finally:
        if naive.poll() is None:
            naive.kill()
        peer.close()
        status = monitor.stop()
    assert status == 0, monitor.output()
    sent = {topic: deep[topic] - deep_before[topic] for topic in TOPICS}
    got = {topic: after[topic] - before[topic] for topic in TOPICS}
    # Most of it scored (the monitor's input is best effort), and every posture scored went
    # out on every topic.
    assert sent['ergonomics/rula'] > 0.9 * len(postures), sent
    assert len(set(sent.values())) == 1, sent
    assert got == sent, (got, sent)
