"""Killed and restarted monitor: how soon scores come again (issue 13 item 4), as JSON.

A peer in this process publishes joint states at 100 Hz on ``human/joint_states`` and listens
to ``ergonomics/rula`` (best effort). ``ergonomics_monitor`` is started, scores for a second,
is killed with SIGKILL and started again, ``--restarts`` times. For each start: the delay from
the monitor's start-up line (logged once its models are loaded, with its wall-clock stamp) to
the first score the peer receives, and, relative to the same line, when the peer's graph first
listed the new monitor node and when the peer's publisher and subscriber matched it (the
killed monitor stays listed until its DDS lease ends, so a restart shows as a count going up;
null where a lease ended in the same tick).
``test/test_node_kill.py`` asserts the 2 s of the issue once; this measures the spread.

Usage: ``python benchmarks/restart.py [--restarts 10]``. Each restart takes about the
monitor's start-up time (3-5 s here).
"""
import argparse
import json
import os
import pathlib
import platform
import re
import signal
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))
sys.path.insert(0, str(ROOT))

from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from ros_harness import NodeProcess, Peer  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS  # noqa: E402

MONITOR = 'dula_deba_ros.nodes.ergonomics_monitor'
NAMESPACE = '/restart_bench'
# The monitor's last start-up line, with its wall-clock stamp (s).
STARTED = re.compile(r'\[INFO\] \[(\d+\.\d+)\] \[[^\]]*ergonomics_monitor\]: scoring ')


class RestartPeer(Peer):
    """Publishes neutral postures at 100 Hz; records scores and the graph's changes."""

    def __init__(self):
        """Create the publisher, the subscriber and the 100 Hz timer."""
        super().__init__('restart_bench_peer', NAMESPACE)
        self.scores, self.events, self._last = [], [], None
        self.subscriber = self.node.create_subscription(
            Float64, 'ergonomics/rula', lambda _: self.scores.append(time.time()),
            qos_profile_sensor_data)
        self.publisher = self.node.create_publisher(JointState, 'human/joint_states',
                                                    qos_profile_sensor_data)
        self.node.create_timer(0.01, self._tick)

    def _tick(self):
        msg = JointState(name=list(CANONICAL_JOINTS), position=[0.0] * len(CANONICAL_JOINTS))
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(msg)
        state = (sum(name == 'ergonomics_monitor' for name in self.node.get_node_names()),
                 self.publisher.get_subscription_count(), self.subscriber.get_publisher_count())
        if state != self._last:
            self.events.append((time.time(), state))
            self._last = state

    def first_rise(self, what: int, since: float):
        """When item ``what`` of the state (listed, matched, matched) rose after ``since``."""
        for (_, previous), (t, state) in zip(self.events, self.events[1:]):
            if t >= since and state[what] > previous[what]:
                return t
        return None


def restart_once(peer: RestartPeer, env: dict, folder: pathlib.Path) -> dict:
    """Start the monitor, wait for its scores, kill it; the delays of this start, s."""
    started = time.time()
    monitor = NodeProcess(MONITOR, env, folder, namespace=NAMESPACE)
    try:
        peer.spin_until(lambda: STARTED.search(monitor.output()), 120.0, 'start-up', monitor)
        up = float(STARTED.search(monitor.output()).group(1))
        peer.spin_until(lambda: peer.scores and peer.scores[-1] > up, 30.0, 'scores', monitor)
        first = min(t for t in peer.scores if t > up)
        result = {'start_to_up_s': round(up - started, 3), 'first_score_s': round(first - up, 3)}
        for index, key in enumerate(('node_listed_s', 'publisher_matched_s',
                                     'subscriber_matched_s')):
            rise = peer.first_rise(index, started)
            result[key] = None if rise is None else round(rise - up, 3)
        peer.spin_for(1.0)
    finally:
        monitor.process.send_signal(signal.SIGKILL)
        monitor.wait(20.0)
    peer.spin_for(1.0)
    return result


def main(argv=None) -> int:
    """Run the restarts and print the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--restarts', type=int, default=10, help='starts of the monitor')
    args = parser.parse_args(argv)
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(ROOT), env.get('PYTHONPATH')) if p)
    folder = pathlib.Path(tempfile.mkdtemp(prefix='dula_deba_restart_bench_'))
    peer = RestartPeer()
    try:
        runs = [{'after_a_kill': i > 0, **restart_once(peer, env, folder / f'monitor_{i}')}
                for i in range(args.restarts)]
    finally:
        peer.close()
    delays = sorted(run['first_score_s'] for run in runs if run['after_a_kill']) or [0.0]
    print(json.dumps({
        'benchmark': 'first score after a SIGKILLed ergonomics_monitor is started again',
        'restarts': runs,
        'first_score_s': {'min': delays[0], 'median': delays[len(delays) // 2],
                          'max': delays[-1]},
        'over_2_s': sum(d > 2.0 for d in delays),
        'goal_s': 2.0,
        'machine': {'python': platform.python_version(), 'cpus': os.cpu_count(),
                    'load_1min': os.getloadavg()[0]},
    }, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
