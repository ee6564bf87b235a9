"""The teleoperation cell across two hosts over a lossy link, printed as JSON (issue 13 item 3).

Two network namespaces stand for two hosts: ``ergonomics_monitor`` and ``posture_optimizer`` in
one ("A"), ``teleop_sim`` and ``bag_record`` in the other ("B"), joined by a veth pair with
addresses from TEST-NET-1 (192.0.2.1 and 192.0.2.2 /24). The script creates them with
iproute2, removes them at the end (try/finally; names unique to the process and run), and sets
random loss with nftables: an output rule ``oifname <veth> numgen random mod 100 lt N drop`` in
each namespace, so N % of the packets are lost each way (the kernel has no netem). Discovery
is the default DDS multicast discovery over the pair: ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``,
loopback up in each namespace, a multicast route on the veth, and Fast DDS on UDP only
(``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``; its shared-memory transport would carry the data
between the namespaces past the link). Every process gets ``config/fastdds_lossy_link.xml`` as
its Fast DDS default profile (reliable writers' heartbeat every 100 ms instead of 3 s, so a lost
sample is resent within a tenth of a second); ``--dds-profile none`` runs with Fast DDS's own
defaults.

A probe process in each namespace listens: in A, the scores the monitor sends (over A's
loopback) and the postures that arrive; in B, the scores that arrive, the postures sent and
``teleop/state`` (task progress, feedback requests, answers, timeouts, round trips). The cell
starts once both sides see the monitor's score topics with bag_record subscribed. Each run
reports task completion, optimizations asked and answered, the service round trip p50/p99,
scores sent and received, and the messages in the bag against those bag_record says it
received.

Usage (root, iproute2 and nftables installed): ``python benchmarks/hosts.py [--loss 0 5 20]
[--time-scale 1] [--feedback-period-s 2] [--service-timeout-s 2] [--service-retries 2]
[--dds-profile FILE|none]``.
"""
import argparse
import contextlib
import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

ADDRESSES = ('192.0.2.1/24', '192.0.2.2/24')  # TEST-NET-1 (RFC 5737): never routed
SCORE_TOPICS = ('ergonomics/rula', 'ergonomics/reba')
BAG_TOPICS = ('human/joint_states', *SCORE_TOPICS, 'optimal_posture')
READY_TIMEOUT_S = 90.0
SETTLE_S = 3.0
LOSSY_LINK_PROFILE = REPO_ROOT / 'config' / 'fastdds_lossy_link.xml'


def ensure_nftables() -> str:
    """Return the path of ``nft``; install the Debian package ``nftables`` when missing.

    Raises:
        RuntimeError: It is missing and apt-get cannot install it (the output says why).
    """
    found = shutil.which('nft')
    if found:
        return found
    for command in (['apt-get', 'update'], ['apt-get', 'install', '-y', 'nftables']):
        done = subprocess.run(command, capture_output=True, text=True,
                              env={**os.environ, 'DEBIAN_FRONTEND': 'noninteractive'})
        if done.returncode != 0:
            raise RuntimeError(f'{" ".join(command)} failed ({done.returncode}): '
                               f'{done.stderr[-2000:]}')
    found = shutil.which('nft')
    if not found:
        raise RuntimeError('apt-get installed nftables, but there is no nft on PATH')
    return found


def sh(*command: str) -> None:
    """Run a command; raise with its output if it fails."""
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f'{" ".join(command)} failed: {done.stderr.strip()}')


class LinkedNamespaces:
    """Two network namespaces joined by a veth pair, with N % random loss each way.

    Args:
        tag: Makes the names unique (process id and run number); letters and digits.
        loss_percent: Packets dropped at each side's output to the pair, 0..99.
    """

    def __init__(self, tag: str, loss_percent: int):
        """Name them; nothing is created before :meth:`__enter__`."""
        if not 0 <= loss_percent <= 99:
            raise ValueError(f'loss_percent must be in 0..99, got {loss_percent}')
        self.names = (f'dd{tag}a', f'dd{tag}b')
        self.links = (f'dv{tag}a'[:15], f'dv{tag}b'[:15])
        self.loss_percent = loss_percent

    def __enter__(self) -> 'LinkedNamespaces':
        """Create the namespaces, the pair, addresses, routes and loss rules."""
        try:
            for name in self.names:
                sh('ip', 'netns', 'add', name)
            sh('ip', 'link', 'add', self.links[0], 'type', 'veth', 'peer', 'name', self.links[1])
            for name, link, address in zip(self.names, self.links, ADDRESSES):
                sh('ip', 'link', 'set', link, 'netns', name)
                sh('ip', '-n', name, 'addr', 'add', address, 'dev', link)
                sh('ip', '-n', name, 'link', 'set', 'lo', 'up')
                sh('ip', '-n', name, 'link', 'set', link, 'multicast', 'on', 'up')
                # DDS discovery is multicast (239.255.0.1): without a route it cannot be sent.
                sh('ip', '-n', name, 'route', 'add', '224.0.0.0/4', 'dev', link)
                if self.loss_percent:
                    nft = ['ip', 'netns', 'exec', name, 'nft']
                    sh(*nft, 'add', 'table', 'inet', 'lossy')
                    sh(*nft, 'add', 'chain', 'inet', 'lossy', 'out',
                       '{ type filter hook output priority 0; }')
                    sh(*nft, 'add', 'rule', 'inet', 'lossy', 'out', 'oifname', link, 'numgen',
                       'random', 'mod', '100', 'lt', str(self.loss_percent), 'drop')
        except BaseException:
            self.remove()
            raise
        return self

    def remove(self) -> None:
        """Delete the namespaces (the pair goes with them); never raises."""
        for name in self.names:
            subprocess.run(['ip', 'netns', 'del', name], capture_output=True)

    def __exit__(self, *exc) -> None:
        """Remove everything."""
        self.remove()

    def command(self, side: int, *command: str) -> list:
        """``command`` run inside namespace ``side`` (0: A, 1: B)."""
        return ['ip', 'netns', 'exec', self.names[side], *command]


def cell_environment(domain_id: int, dds_profile=LOSSY_LINK_PROFILE) -> dict:
    """The environment of every process of the cell: subnet discovery, UDP only.

    Args:
        domain_id: The ROS domain.
        dds_profile: Fast DDS XML profile file; None: Fast DDS's defaults.
    """
    env = dict(os.environ)
    env.update({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': str(domain_id),
                'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'PYTHONUNBUFFERED': '1'})
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if dds_profile is not None:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(dds_profile)
    env.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='dula_deba_hosts_log_'))
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get('PYTHONPATH')) if p)
    return env


def node_command(module: str, parameters: dict) -> list:
    """``python -m dula_deba_ros.nodes.<module> --ros-args -p ...``."""
    command = [sys.executable, '-m', f'dula_deba_ros.nodes.{module}', '--ros-args']
    for name, value in parameters.items():
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            value = '[' + ', '.join(value) + ']'
        command += ['-p', f'{name}:={value}']
    return command


def probe(side: str, out_path: str, ready_path: str) -> int:
    """``--probe``: count what this namespace's side sends and receives until SIGINT; write JSON.

    Side A counts the monitor's scores (sent, on A's loopback) and the postures that arrive;
    side B the scores that arrive, the postures sent, and ``teleop/state``. Each writes
    ``ready_path`` once its side sees the score publishers and all three score listeners
    (both probes and bag_record: A learns of B's two across the lossy link).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    rclpy.init()
    node = rclpy.create_node(f'hosts_probe_{side.lower()}')
    counts = {topic: 0 for topic in (*SCORE_TOPICS, 'human/joint_states')}
    states = []
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

    def counter(topic):
        def count(_):
            counts[topic] += 1
        return count

    for topic in SCORE_TOPICS:
        node.create_subscription(Float64, topic, counter(topic), reliable, raw=True)
    node.create_subscription(JointState, 'human/joint_states', counter('human/joint_states'),
                             reliable, raw=True)
    if side == 'B':
        node.create_subscription(String, 'teleop/state',
                                 lambda m: states.append(json.loads(m.data)), reliable)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    ready = False
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
            if not ready and all(node.count_publishers(t) >= 1 for t in SCORE_TOPICS) and all(
                    node.count_subscribers(t) >= 3 for t in SCORE_TOPICS):
                ready = True
                pathlib.Path(ready_path).write_text('ready')
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        trips, answers = [], 0
        for state in states:
            feedback = state.get('feedback', {})
            if feedback.get('answers', 0) > answers:
                answers = feedback['answers']
                trips.append(feedback['round_trip_ms'])
        pathlib.Path(out_path).write_text(json.dumps({
            'counts': counts, 'last_state': states[-1] if states else None,
            'round_trips_ms': trips}))
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _percentile(values, q):
    import numpy as np
    return round(float(np.percentile(values, q)), 1) if len(values) else None


def run_cell(loss_percent: int, *, tag: str, task: str = 'pick_and_place',
             time_scale: float = 1.0, feedback_period_s: float = 2.0,
             service_timeout_s: float = 2.0, service_retries: int = 2,
             task_timeout_s: float = 300.0, domain_id: int = 42,
             dds_profile=LOSSY_LINK_PROFILE) -> dict:
    """One run of the cell across the two namespaces; return its figures.

    Args:
        loss_percent: Random loss each way, percent.
        tag: Makes the namespace and link names unique.
        task: The teleop task.
        time_scale: Simulated seconds per second of the cell.
        feedback_period_s: How often the cell asks for a posture, simulated s.
        service_timeout_s: teleop_sim's timeout of a call, s.
        service_retries: teleop_sim's retries after a timeout.
        task_timeout_s: Longest wait for the task's end, s.
        domain_id: ROS domain (the namespaces are a network of their own).
        dds_profile: Fast DDS XML profile of every process; None: Fast DDS's defaults.

    Returns:
        The run's figures (see the module docstring), with ``exit_status`` of every node.
    """
    from dula_deba_ros.inputs.bags.files import read_messages

    folder = pathlib.Path(tempfile.mkdtemp(prefix=f'dula_deba_hosts_{loss_percent}_'))
    env = cell_environment(domain_id, dds_profile)
    bag = folder / 'bag'
    processes = {}

    def start(name, side, command):
        log = open(folder / f'{name}.log', 'w')
        processes[name] = subprocess.Popen(namespaces.command(side, *command), env=env,
                                           stdout=log, stderr=subprocess.STDOUT, cwd=folder)

    def probe_command(side):
        return [sys.executable, str(pathlib.Path(__file__).resolve()), '--probe', side,
                str(folder / f'probe_{side}.json'), str(folder / f'ready_{side}')]

    result = {'loss_percent_each_way': loss_percent,
              'dds_profile': None if dds_profile is None else pathlib.Path(dds_profile).name}
    with LinkedNamespaces(tag, loss_percent) as namespaces:
        try:
            start('ergonomics_monitor', 0, node_command('ergonomics_monitor', {}))
            start('posture_optimizer', 0, node_command('posture_optimizer', {'model': 'dula'}))
            start('probe_A', 0, probe_command('A'))
            start('bag_record', 1, node_command('bag_record', {
                'bag': str(bag), 'topics': list(BAG_TOPICS)}))
            start('probe_B', 1, probe_command('B'))
            begin = time.monotonic()
            while not all((folder / f'ready_{side}').exists() for side in 'AB'):
                dead = [n for n, p in processes.items() if p.poll() is not None]
                if dead or time.monotonic() - begin > READY_TIMEOUT_S:
                    raise RuntimeError(f'no discovery across the pair after '
                                       f'{time.monotonic() - begin:.0f} s (exited: {dead})')
                time.sleep(0.1)
            result['discovery_s'] = round(time.monotonic() - begin, 2)
            # The probes' participants have seen every endpoint; the nodes' own participants
            # learn of them by their own (lossy) discovery traffic: give them a moment.
            time.sleep(SETTLE_S)
            start('teleop_sim', 1, node_command('teleop_sim', {
                'task': task, 'time_scale': time_scale, 'feedback_period_s': feedback_period_s,
                'service_timeout_s': service_timeout_s, 'service_retries': service_retries,
                'exit_when_done': True, 'wait_for_subscribers': 5, 'wait_for_optimizer': True}))
            begin = time.monotonic()
            try:
                teleop_status = processes['teleop_sim'].wait(timeout=task_timeout_s)
            except subprocess.TimeoutExpired:
                teleop_status = None
            result['task_wall_s'] = round(time.monotonic() - begin, 1)
            time.sleep(6.0)  # repairs of the last losses (two heartbeat periods of Fast DDS)
            crashed = {n: p.returncode for n, p in processes.items()
                       if n != 'teleop_sim' and p.poll() is not None}
        finally:
            for process in processes.values():
                if process.poll() is None:
                    process.send_signal(signal.SIGINT)
            statuses = {}
            for name, process in processes.items():
                try:
                    statuses[name] = process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
                    statuses[name] = process.wait()
    logs = {name: (folder / f'{name}.log').read_text() for name in processes}
    probe_a = json.loads((folder / 'probe_A.json').read_text())
    probe_b = json.loads((folder / 'probe_B.json').read_text())
    state = probe_b['last_state'] or {}
    feedback = state.get('feedback', {})
    trips = probe_b['round_trips_ms']
    received = re.search(r'received (\{.*?\}); wrote (\d+) messages', logs['bag_record'])
    in_bag = {}
    for topic, *_ in read_messages(bag):
        in_bag[topic] = in_bag.get(topic, 0) + 1
    bag_received = json.loads(received.group(1)) if received else None
    result.update({
        'task_completed': teleop_status == 0 and 'task done in' in logs['teleop_sim']
        and state.get('progress') == 1.0,
        'task_simulated_s': state.get('time_s'),
        'optimizations': {'asked': feedback.get('requests'),
                          'answered': feedback.get('answers'),
                          'timeouts': feedback.get('timeouts'),
                          'retries': feedback.get('retries'),
                          'postures_accepted': state.get('suggestions')},
        'service_round_trip_ms': {'p50': _percentile(trips, 50), 'p99': _percentile(trips, 99),
                                  'max': max(trips) if trips else None},
        'scores': {topic: {'sent': probe_a['counts'][topic],
                           'received': probe_b['counts'][topic]} for topic in SCORE_TOPICS},
        'postures': {'sent': probe_b['counts']['human/joint_states'],
                     'received': probe_a['counts']['human/joint_states']},
        'bag': {'received': bag_received, 'messages': in_bag,
                'written': int(received.group(2)) if received else None,
                'holds_every_received': bag_received is not None
                and {t: n for t, n in bag_received.items() if n} == in_bag},
        'crashed_before_stop': crashed, 'exit_status': statuses,
        # The end of the log of every process that did not exit 0, to tell why.
        'failed_logs': {name: logs[name][-2000:] for name, code in statuses.items() if code}})
    shutil.rmtree(folder, ignore_errors=True)
    return result


def main() -> int:
    """Run the cell at each loss and print JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--loss', type=int, nargs='+', default=[0, 5, 20],
                        help='random loss each way, percent (one run each)')
    parser.add_argument('--task', default='pick_and_place')
    parser.add_argument('--time-scale', type=float, default=1.0)
    parser.add_argument('--feedback-period-s', type=float, default=2.0)
    parser.add_argument('--service-timeout-s', type=float, default=2.0)
    parser.add_argument('--service-retries', type=int, default=2)
    parser.add_argument('--dds-profile', default=str(LOSSY_LINK_PROFILE),
                        help='Fast DDS XML profile of every node; "none": Fast DDS defaults')
    parser.add_argument('--probe', nargs=3, metavar=('SIDE', 'OUT', 'READY'),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.probe:
        return probe(*args.probe)
    ensure_nftables()
    runs = []
    load = [round(os.getloadavg()[0], 2)]
    for number, loss in enumerate(args.loss):
        runs.append(run_cell(loss, tag=f'{os.getpid() % 100000}{number}', task=args.task,
                             time_scale=args.time_scale,
                             feedback_period_s=args.feedback_period_s,
                             service_timeout_s=args.service_timeout_s,
                             service_retries=args.service_retries,
                             dds_profile=None if args.dds_profile == 'none' else args.dds_profile))
        load.append(round(os.getloadavg()[0], 2))
    print(json.dumps({'runs': runs, 'load_average_1min': load, 'cpus': os.cpu_count()},
                     indent=2))
    return 0


if __name__ == '__main__':
    with contextlib.suppress(BrokenPipeError):
        raise SystemExit(main())
