"""Dashboard latency and CPU: joint state published -> score shown in the browser's DOM.

Runs the ergonomics monitor (all four methods) and the dashboard as their own processes, a
headless Chromium with ``--clients`` tabs on the page, and publishes joint states at
``--rate-hz`` (each stamped with the wall clock at publication, postures changing every
message). The page records, for every frame it renders, the frame's joint-state stamp and
``Date.now()`` right after the DOM was updated (``window.dashboardShown``); the latency of a
shown value is the difference (same machine, same clock). The dashboard's CPU use is its
process's user + system time over the measured window, as a share of one core.

Prints one JSON object: p50/p99/max latency over every shown value of every tab, how many
were shown, frames per second per tab, and the dashboard's CPU share, with the goals (p99 <=
100 ms, CPU <= 15 % of one core).

    python benchmarks/dashboard.py --clients 5 --rate-hz 100 --duration-s 20
"""
import argparse
import json
import os
import pathlib
import re
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT / 'test'))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='dashboard_bench_ros_log_'))

from browser_harness import Chromium  # noqa: E402 - after the path and the ROS variables
from builtin_interfaces.msg import Time  # noqa: E402
import numpy as np  # noqa: E402
from ros_harness import NodeProcess, Peer, subprocess_env  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX  # noqa: E402

P99_GOAL_MS = 100.0
CPU_GOAL = 0.15


def _cpu_s(pid: int) -> float:
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def main() -> int:
    """Run the benchmark; print its JSON."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--clients', type=int, default=5)
    parser.add_argument('--rate-hz', type=float, default=100.0)
    parser.add_argument('--duration-s', type=float, default=20.0)
    parser.add_argument('--warm-up-s', type=float, default=5.0)
    args = parser.parse_args()
    work = pathlib.Path(tempfile.mkdtemp(prefix='dashboard_bench_'))
    env = subprocess_env()
    namespace = '/dashboard_bench'
    monitor = NodeProcess('dula_deba_ros.nodes.ergonomics_monitor', env, work / 'monitor',
                          {}, namespace=namespace)
    dashboard = NodeProcess('dula_deba_ros.nodes.ergonomics_dashboard', env,
                            work / 'dashboard', {'port': 0}, namespace=namespace)
    peer = Peer('dashboard_bench_peer', namespace=namespace)
    browser = None
    try:
        url = ''

        def address():
            nonlocal url
            found = re.search(r'ergonomics_dashboard: open (\S+)', dashboard.output())
            url = found.group(1) if found else ''
            return url
        peer.spin_until(address, 60.0, 'the dashboard address', dashboard)
        publisher = peer.node.create_publisher(JointState, 'human/joint_states', 10)
        peer.spin_until(lambda: publisher.get_subscription_count() > 0, 60.0, 'the monitor',
                        monitor)
        browser = Chromium(size=(1280, 700))
        tabs = [browser.open(url) for _ in range(args.clients)]
        msg = JointState(name=list(CANONICAL_JOINTS), position=[0.0] * len(CANONICAL_JOINTS))
        arm = JOINT_INDEX['right_shoulder_flexion']
        period_s = 1.0 / args.rate_hz
        sent = 0

        def publish_for(duration_s):
            nonlocal sent
            next_s = time.monotonic()
            end_s = next_s + duration_s
            while time.monotonic() < end_s:
                sent += 1
                position = [0.0] * len(CANONICAL_JOINTS)
                position[arm] = 0.5 + 0.5 * np.sin(sent * 0.05)
                msg.position = position
                now_ns = time.time_ns()
                msg.header.stamp = Time(sec=now_ns // 1_000_000_000,
                                        nanosec=now_ns % 1_000_000_000)
                publisher.publish(msg)
                next_s += period_s
                peer.executor.spin_once(timeout_sec=max(0.0, next_s - time.monotonic()))
        publish_for(args.warm_up_s)
        for tab in tabs:
            browser.evaluate('window.dashboardShown.length = 0; window.dashboardFrames = 0', tab)
        start_ns, cpu0 = time.time_ns(), _cpu_s(dashboard.process.pid)
        wall0 = time.monotonic()
        publish_for(args.duration_s)
        cpu = (_cpu_s(dashboard.process.pid) - cpu0) / (time.monotonic() - wall0)
        latencies, to_server, per_tab = [], [], []
        for tab in tabs:
            shown = browser.evaluate('window.dashboardShown', tab)
            rows = [(s, t, m) for s, t, m in shown if s >= start_ns]
            per_tab.append(len(rows) / args.duration_s)
            latencies += [t - s / 1e6 for s, t, _ in rows]
            to_server += [m - s / 1e6 for s, _, m in rows]
        latencies, to_server = np.array(latencies), np.array(to_server)
        result = {
            'command': 'python benchmarks/dashboard.py ' + ' '.join(sys.argv[1:]),
            'clients': args.clients, 'input_rate_hz': args.rate_hz,
            'duration_s': args.duration_s, 'published': sent,
            'shown_values': int(latencies.size),
            'frames_per_s_per_client': [round(v, 1) for v in per_tab],
            'latency_ms': {'p50': round(float(np.percentile(latencies, 50)), 1),
                           'p99': round(float(np.percentile(latencies, 99)), 1),
                           'max': round(float(latencies.max()), 1)},
            # Of which: joint state -> frame built (monitor, ROS, dashboard) and the rest
            # (WebSocket, browser).
            'stamp_to_frame_built_ms': {
                'p50': round(float(np.percentile(to_server, 50)), 1),
                'p99': round(float(np.percentile(to_server, 99)), 1)},
            'frame_built_to_dom_ms': {
                'p50': round(float(np.percentile(latencies - to_server, 50)), 1),
                'p99': round(float(np.percentile(latencies - to_server, 99)), 1)},
            'dashboard_cpu_share_of_one_core': round(cpu, 3),
            'goals': {'p99_ms': P99_GOAL_MS, 'cpu_share': CPU_GOAL},
            'goals_met': bool(np.percentile(latencies, 99) <= P99_GOAL_MS and cpu <= CPU_GOAL),
            'cpus': os.cpu_count(),
        }
        print(json.dumps(result, indent=2))
        return 0
    finally:
        if browser is not None:
            browser.close()
        peer.close()
        dashboard.stop()
        monitor.stop()


if __name__ == '__main__':
    raise SystemExit(main())
