"""Latency, drops, memory and service round trip of the nodes, printed as JSON.

Starts ``ergonomics_monitor`` (all four methods, gradients and markers, its defaults) and
``posture_optimizer`` (for the service run only, unless ``--optimizer-throughout``; not in the
soak) as separate processes, like ``ros2 run``, on this machine's loopback in a domain of their
own, and drives them from a peer node in this process (its own context and
SingleThreadedExecutor), as the node tests do. In the 100 Hz run the peer listens to every
output (the score, gradient and marker topics counted as raw bytes), so the monitor publishes
all of them, as when a lab plots the scores and shows the arrows (``--assessment-only``: the
assessment alone); at 1 kHz it listens to the assessment only. Measured:

* ``latency_100hz``: publish of a ``human/joint_states`` message (header stamp = send time) to
  arrival of its ``ergonomics/assessment`` (same stamp; taken on the raw bytes, before the peer
  decodes them) at 100 Hz: median, p99, max, ms.
* ``transport_floor_100hz`` (``--floor-s``, 10 by default; 0 skips it): the same 100 Hz run
  through a relay process (:func:`run_relay`: the monitor's input and output QoS, publishing
  each message's bytes as it takes them) instead of the monitor: what two rclpy hops on this
  machine take with nothing computed in between, the share of ``latency_100hz`` that is not
  the monitor's. The two alternate in pieces of ``SEGMENT_S``, so both see the same minutes;
  each reports the share of CPU time the hypervisor gave to other guests meanwhile
  (``cpu_steal_percent``, /proc/stat), where the tail comes from.
* ``drops_1khz``: messages published at 1 kHz for ``--kilohertz-s`` seconds (30 by default)
  against the assessments that came back (counted as serialized bytes, so the peer does not
  become the bottleneck), and the monitor's batch sizes.
* ``memory_1khz``: the monitor's resident set size before and after that run, MB (the monitor
  scores a batch of every size class once at start-up, so what it allocates for them is in
  "before").
* ``service``: round trip of ``optimize_posture`` (DULA, SLSQP), median and p90, ms.
* ``soak_1khz`` (``--soak SECONDS``, run alone; issue 13 item 7): 1 kHz for SECONDS with
  every output listened to (the assessment timed by the driver, the other topics counted by a
  listener process): drops per topic, the monitor's resident memory each minute, latency p99
  of each minute (goal: no drops, growth < 5 MB, last minute's p99 within 20 % of the first).

* ``bad_messages_100hz``: at 100 Hz, every tenth message bad (positions 1e300 rad, an angle
  beyond its range of motion, NaN, an unknown joint, in turn): latency of their ERROR
  assessments against the good messages' of the same run (goal, issue 13: the bad ones' p99,
  and their first five, within the good ones' p99).
* ``naive_peer_1khz``: 1 kHz for ``--naive-s`` seconds (60 by default; 0 skips it) while a plain
  rclpy subscriber in its own process (reliable, keep-last 10, the QoS users write, one
  callback per message, ``rclpy.spin``) listens to every score and the assessment
  (``--naive-gradients``: the two gradient topics too): messages the driver sent against what
  that peer received on each topic (goal: all of them), the monitor's own count of what it
  scored, and the machine's load during the run. ``--naive-own-core``: the peer alone on one
  CPU, the monitor and the driver on the other (does the peer lose what it has no core for,
  or what arrives faster than it takes it?).

The 1 kHz runs (naive peer, soak) report where each message went (``stages``): sent by the
driver; taken by the monitor (its own counts, from its input status) and so lost at its input,
split into what the middleware reported lost before the monitor's queue (``message_lost``
events) and what its keep-last queue overwrote; scored and published on each topic; received
by each reader, its loss split the same way (before its history, or overwritten in it). And
the CPU each process used over the run (``cpu_percent_of_one_core``: 100 is one core, the
machine has ``machine_capacity``; ``others``: every other process on the machine), and the
monitor's CPU milliseconds per posture.

Goals (issues 5 and 13): p99 <= 5 ms at 100 Hz, no drops at 1 kHz, memory growth < 5 MB,
service median <= 50 ms, bad messages within the good p99, the naive peer losing nothing.
Usage: ``python benchmarks/nodes.py [--latency-s 10] [--kilohertz-s 30] [--naive-s 60]
[--assessment-only]``.
"""
import argparse
import contextlib
import gc
import json
import os
import pathlib
import platform
import signal
import subprocess
import sys
import tempfile
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='dula_deba_bench_log_'))

from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.event_handler import (  # noqa: E402
    PublisherEventCallbacks, SubscriptionEventCallbacks)
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, RangeOfMotion  # noqa: E402
from dula_deba_ros.inputs.bags import STAMP  # noqa: E402
from dula_deba_ros.simulation.cell import default_start_rad  # noqa: E402

OTHER_TOPICS = ([(f'ergonomics/{m}', Float64) for m in ('rula', 'reba', 'dula', 'deba')]
                + [(f'ergonomics/{m}_gradient', JointState) for m in ('dula', 'deba')]
                + [('ergonomics/markers', MarkerArray)])
GOALS = {'latency_p99_ms': 5.0, 'drops': 0, 'memory_growth_mb': 5.0, 'service_median_ms': 50.0}


def start(module: str, log_dir: pathlib.Path, *parameters: str) -> subprocess.Popen:
    """Start a node module as its own process, output to ``log_dir``."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get('PYTHONPATH')) if p)
    command = [sys.executable, '-m', f'dula_deba_ros.nodes.{module}', '--ros-args']
    for parameter in parameters:
        command += ['-p', parameter]
    log = open(log_dir / f'{module}.log', 'w')
    return subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)


def stamp_ns(data: bytes) -> int:
    """The header stamp of a serialized message, ns (after the 4-byte encapsulation header)."""
    sec, nanosec = STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def summary_ms(values) -> dict:
    """Median, p99 and max of latencies, ms."""
    values = np.asarray(values)
    return {'median_ms': round(float(np.median(values)), 3),
            'p99_ms': round(float(np.percentile(values, 99)), 3),
            'max_ms': round(float(values.max()), 3)}


def cpu_times() -> list:
    """The machine's CPU time by state so far (Linux /proc/stat: user ... steal), ticks."""
    return [int(v) for v in pathlib.Path('/proc/stat').read_text().split('\n', 1)[0].split()[1:9]]


def steal_percent(before: list, after: list) -> float:
    """Share of the CPUs' time the hypervisor gave to other guests between two readings, %.

    The tail latencies need the vCPU when a message comes: time stolen shows there first.
    """
    spent = [b - a for a, b in zip(before, after)]
    return round(100.0 * spent[7] / max(sum(spent), 1), 1)


def pin(pid: int, cpus: set) -> None:
    """Run every thread of process ``pid`` on ``cpus`` only."""
    for thread in os.listdir(f'/proc/{pid}/task'):
        os.sched_setaffinity(int(thread), cpus)


CLOCK_TICKS = os.sysconf('SC_CLK_TCK')


def cpu_s(pid: int) -> float:
    """CPU time (user + system) a process has used so far, s (Linux /proc)."""
    try:
        fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def machine_busy_s() -> float:
    """CPU time every process on the machine has used so far, s (all cores, /proc/stat)."""
    fields = [int(v) for v in pathlib.Path('/proc/stat').read_text().split('\n')[0].split()[1:]]
    return (sum(fields[:8]) - fields[3] - fields[4]) / CLOCK_TICKS


class CpuMeter:
    """CPU used by each of the benchmark's processes and by the whole machine over a run.

    ``percent()`` gives percent of one core per process (the machine has ``os.cpu_count()``
    cores, so 100 * cores is all of it) and ``others`` (everything else on the machine: the
    other engineers' jobs), so a figure says whether the processes had the CPU they needed.
    """

    def __init__(self, pids: dict):
        """Start measuring ``{name: pid}``."""
        self.pids = dict(pids)
        self.start_s = time.monotonic()
        self.start = {name: cpu_s(pid) for name, pid in self.pids.items()}
        self.start_machine = machine_busy_s()

    def percent(self) -> dict:
        """Percent of one core used by each process since the start, and by the others."""
        elapsed = time.monotonic() - self.start_s
        used = {name: cpu_s(pid) - self.start[name] for name, pid in self.pids.items()}
        machine = machine_busy_s() - self.start_machine
        out = {name: round(100.0 * v / elapsed, 1) for name, v in used.items()}
        out['others'] = round(100.0 * (machine - sum(used.values())) / elapsed, 1)
        out['machine_capacity'] = 100 * os.cpu_count()
        self.used_s = used
        return out

    def ms_per(self, name: str, count: int) -> float:
        """CPU milliseconds ``name`` used per item of ``count`` (after :meth:`percent`)."""
        return round(1e3 * self.used_s[name] / count, 3) if count else float('nan')


def rss_mb(pid: int) -> float:
    """Resident set size of a process, MB (Linux /proc)."""
    for line in pathlib.Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


class AssessmentTally:
    """A raw ``ergonomics/assessment`` callback: counts them, keeps the last one's bytes.

    The monitor's input status in each assessment carries its own counts (``scored N joint
    states``, ``rejected``, ``lost``: what the middleware reported lost on its input), so the
    last assessment of a run tells how many postures the monitor took and scored.
    """

    def __init__(self):
        """Nothing counted yet."""
        self.count, self.last = 0, None

    def __call__(self, data: bytes):
        """Count one assessment (raw bytes)."""
        self.count += 1
        self.last = data

    def monitor_counts(self) -> dict:
        """The monitor's own counts as of the last assessment: scored, rejected, lost."""
        counts = {'scored': 0, 'rejected': 0, 'lost': 0}
        if self.last is not None:
            for status in deserialize_message(self.last, DiagnosticArray).status:
                if status.name == 'ergonomics: input':
                    values = {kv.key: kv.value for kv in status.values}
                    counts = {'scored': int(status.message.split()[1]),
                              'rejected': int(values['rejected']),
                              'lost': int(values.get('lost', 0))}
        return counts

    def reset(self) -> dict:
        """Start counting a run; return the monitor's counts so far."""
        self.count = 0
        return self.monitor_counts()


def monitor_counts(driver: 'Driver') -> tuple:
    """Ask the monitor for its counts: probes until one is answered; (counts, probes sent).

    Subscribes only while asking, so that no reader of the driver's costs CPU during a run.
    """
    tally = AssessmentTally()
    subscription = driver.node.create_subscription(
        DiagnosticArray, 'ergonomics/assessment', tally, QoSProfile(depth=100), raw=True)
    probes, end = 0, time.monotonic() + 60.0
    while tally.last is None:
        if time.monotonic() > end:
            raise RuntimeError('the monitor did not answer a probe')
        driver.publish()
        probes += 1
        driver.spin_for(0.2)
    driver.spin_for(1.0)  # the answers of every probe sent
    driver.node.destroy_subscription(subscription)
    return tally.monitor_counts(), probes


def stages(sent: int, before: dict, after: dict) -> dict:
    """Where a run's postures went, from the driver to the monitor's writers.

    ``before`` and ``after``: the monitor's own counts (:meth:`AssessmentTally.monitor_counts`)
    at the run's start and end.
    """
    scored = after['scored'] - before['scored']
    taken = scored + after['rejected'] - before['rejected']
    reported = after['lost'] - before['lost']
    return {'sent_by_driver': sent, 'taken_by_monitor': taken,
            'monitor_input_lost': sent - taken,
            'monitor_input_lost_before_its_history': reported,
            'monitor_input_overwritten_in_its_queue': sent - taken - reported,
            'scored': scored, 'published_per_topic': scored}


class Driver:
    """The peer: publishes postures, receives assessments, calls the service."""

    def __init__(self, assessment_only: bool = False):
        """Create the context, node, publisher, subscriptions and client."""
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('benchmark_driver', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.publisher = self.node.create_publisher(
            JointState, 'human/joint_states',
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.latencies_ms, self.batches = {}, []
        # Raw: the arrival time is taken before the peer decodes the message (a hundred
        # key-values, ~0.2 ms in rclpy), which is the peer's cost, not the monitor's.
        self.decoding = self.node.create_subscription(
            DiagnosticArray, 'ergonomics/assessment', self._on_assessment, 1000, raw=True)
        # Every other output has a listener too (counted, not decoded), as when a lab plots
        # the scores and shows the arrows: the monitor publishes all of them.
        self.other_counts = {topic: 0 for topic, _ in OTHER_TOPICS}
        self.others = [] if assessment_only else [
            self.node.create_subscription(kind, topic, self._counter(topic),
                                          QoSProfile(depth=5000), raw=True)
            for topic, kind in OTHER_TOPICS]
        self.client = self.node.create_client(Trigger, 'optimize_posture')
        rom = RangeOfMotion.default()
        noise = np.random.default_rng(0).normal(0, 0.05, (50, 22))
        postures = np.clip(default_start_rad() + noise, np.deg2rad(rom.lower_deg),
                           np.deg2rad(rom.upper_deg))
        self.postures = [p.tolist() for p in postures]
        # Each posture's message serialized once; publish() writes the stamp into a copy: the
        # driver (a sensor's stand-in) takes less of the CPU the monitor and its readers need.
        self.serialized = [serialize_message(JointState(name=list(CANONICAL_JOINTS),
                                                        position=p)) for p in self.postures]
        self.sent = 0
        self.batches, self.processing_ms = [], []
        # The peer's own garbage collections are not the monitor's latency (the nodes do the
        # same after start-up, nodes/runner.py).
        gc.collect()
        gc.freeze()

    def _counter(self, topic):
        def count(_):
            self.other_counts[topic] += 1
        return count

    def _on_assessment(self, data: bytes):
        now_ns = time.time_ns()
        sent_ns = stamp_ns(data)
        self.latencies_ms[sent_ns] = (now_ns - sent_ns) * 1e-6
        self.note_batch(deserialize_message(data, DiagnosticArray))

    def note_batch(self, msg):
        """Keep the batch size the monitor reports in its input status."""
        for status in msg.status:
            if status.name == 'ergonomics: input':
                values = {kv.key: kv.value for kv in status.values}
                self.batches.append(int(values.get('batch', 1)))
                self.processing_ms.append(float(values.get('processing_ms', 'nan')))

    def spin_for(self, seconds: float):
        """Spin for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.001)

    def publish(self):
        """Publish the next posture stamped with the wall-clock time now."""
        data = bytearray(self.serialized[self.sent % len(self.serialized)])
        now_ns = time.time_ns()
        # The header stamp (sec, nanosec) follows the 4-byte encapsulation header.
        STAMP.pack_into(data, 4, now_ns // 1_000_000_000, now_ns % 1_000_000_000)
        self.publisher.publish(bytes(data))
        self.sent += 1

    def drive(self, rate_hz: float, seconds: float):
        """Publish at ``rate_hz`` for ``seconds``, spinning in between; return the count."""
        start, first = time.monotonic(), self.sent
        while time.monotonic() - start < seconds:
            due = int((time.monotonic() - start) * rate_hz) + 1
            while self.sent - first < due:
                self.publish()
            # Wait for messages until the next one is due (no busy loop: the monitor needs
            # the CPU more than we do).
            wait_s = start + (self.sent - first) / rate_hz - time.monotonic()
            self.executor.spin_once(timeout_sec=max(wait_s, 0.0))
        return self.sent - first

    def connect(self, answered=None, what: str = 'the monitor', timeout_s: float = 120.0):
        """Publish probes until ``answered()`` (default: assessments came back)."""
        answered = answered or (lambda: self.latencies_ms)
        end = time.monotonic() + timeout_s
        while not answered():
            if time.monotonic() > end:
                raise RuntimeError(f'{what} did not answer')
            self.publish()
            self.spin_for(0.1)


# The 100 Hz runs through the monitor and through the relay alternate in pieces this long, so
# that both see the same minutes of the machine.
SEGMENT_S = 5.0


def drive_piece(driver: Driver, seconds: float) -> tuple:
    """Drive at 100 Hz for ``seconds``, then wait for the last answers.

    Returns:
        ``(messages sent, share of the CPU time stolen while driving, %)``.
    """
    cpu = cpu_times()
    sent = driver.drive(100.0, seconds)
    stolen = steal_percent(cpu, cpu_times())
    driver.spin_for(0.5)
    return sent, stolen


def latency(driver: Driver, seconds: float, relay: 'Relay' = None,
            floor_s: float = 0.0) -> dict:
    """Latency publish -> assessment at 100 Hz; with ``relay``, ``floor_s`` through it between."""
    driver.latencies_ms.clear()
    driver.processing_ms = []
    counted = dict(driver.other_counts)
    pieces = max(1, round(seconds / SEGMENT_S))
    sent, steal = 0, []
    for _ in range(pieces):
        piece_sent, stolen = drive_piece(driver, seconds / pieces)
        sent += piece_sent
        steal.append(stolen)
        if relay is not None:
            relay.run(floor_s / pieces)
    others = {topic: n - counted[topic] for topic, n in driver.other_counts.items()}
    values = np.array(list(driver.latencies_ms.values()))
    # The monitor's own time from taking a message to publishing it (no transport, no
    # waiting for the CPU before the callback): what the node costs.
    processing = np.array(driver.processing_ms)
    return {'rate_hz': 100, 'sent': sent, 'received': int(len(values)), **summary_ms(values),
            'monitor_processing_median_ms': round(float(np.median(processing)), 3),
            'monitor_processing_p99_ms': round(float(np.percentile(processing, 99)), 3),
            'other_topics_received': others if driver.others else 'not subscribed',
            'cpu_steal_percent': round(float(np.mean(steal)), 1)}


RELAY_IN, RELAY_OUT = 'benchmark/relay_in', 'benchmark/relay_out'


def run_relay() -> int:
    """``--relay``: publish every joint state taken on RELAY_IN, as it is, on RELAY_OUT.

    The monitor's transport with nothing in between: its input's QoS (best effort, keep-last
    1000) and its outputs' (reliable, keep-last 1000), raw bytes, one SingleThreadedExecutor.
    """
    rclpy.init()
    node = rclpy.create_node('benchmark_relay')
    events = PublisherEventCallbacks(use_default_callbacks=False)
    publisher = node.create_publisher(JointState, RELAY_OUT, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE), event_callbacks=events)
    node.create_subscription(JointState, RELAY_IN, publisher.publish, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True,
        event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


class Relay:
    """The 100 Hz run through :func:`run_relay` instead of the monitor: the transport's share.

    The driver's messages, stamps and loop; publish to arrival of the relayed bytes. What the
    monitor's latency is above this, the monitor costs. The relay process runs from here to
    :meth:`close`; :meth:`run` drives it.
    """

    def __init__(self, driver: Driver, log_dir: pathlib.Path):
        """Start the relay process and wait until it answers."""
        self.driver = driver
        self.process = subprocess.Popen(
            [sys.executable, str(pathlib.Path(__file__).resolve()), '--relay'],
            env=dict(os.environ), stdout=open(log_dir / 'relay.log', 'w'),
            stderr=subprocess.STDOUT)
        self.arrivals, self.sent, self.steal = {}, 0, []
        self.publisher = driver.node.create_publisher(JointState, RELAY_IN, QoSProfile(
            depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.subscription = driver.node.create_subscription(
            JointState, RELAY_OUT, self._back, QoSProfile(depth=1000), raw=True)

        def answered():
            if self.process.poll() is not None:
                raise RuntimeError('the relay exited (relay.log)')
            return self.arrivals
        with self._driving():
            driver.connect(answered, 'the relay')
            driver.drive(100.0, 1.0)  # warm-up
            driver.spin_for(0.5)
        self.arrivals.clear()

    def _back(self, data: bytes):
        now_ns = time.time_ns()
        sent_ns = stamp_ns(data)
        self.arrivals[sent_ns] = (now_ns - sent_ns) * 1e-6

    @contextlib.contextmanager
    def _driving(self):
        """The driver's messages go to the relay (not the monitor) inside the block."""
        monitor_input, self.driver.publisher = self.driver.publisher, self.publisher
        try:
            yield
        finally:
            self.driver.publisher = monitor_input

    def run(self, seconds: float):
        """Drive the relay at 100 Hz for ``seconds``."""
        with self._driving():
            sent, stolen = drive_piece(self.driver, seconds)
        self.sent += sent
        self.steal.append(stolen)

    def result(self) -> dict:
        """Latency of what came back so far: median, p99, max, ms."""
        return {'rate_hz': 100, 'sent': self.sent, 'received': len(self.arrivals),
                **summary_ms(list(self.arrivals.values())),
                'cpu_steal_percent': round(float(np.mean(self.steal)), 1)}

    def close(self):
        """Stop the relay process."""
        self.driver.node.destroy_publisher(self.publisher)
        self.driver.node.destroy_subscription(self.subscription)
        self.process.send_signal(signal.SIGINT)
        self.process.wait(timeout=30)


def kilohertz(driver: Driver, seconds: float, monitor_pid: int) -> tuple:
    """Drops and memory at 1 kHz.

    Assessments are counted as serialized bytes (one in 100 is decoded for the monitor's batch
    size), so that decoding a hundred key-values a message does not make the driver the
    bottleneck.
    """
    counter = {'n': 0}

    def count(data):
        counter['n'] += 1
        if counter['n'] % 100 == 0:
            driver.note_batch(deserialize_message(data, DiagnosticArray))

    driver.node.destroy_subscription(driver.decoding)
    # At 1 kHz this peer could not count eight topics' messages (8,000 callbacks a second
    # in Python) and would starve the monitor of the CPU: the assessment alone is counted.
    for subscription in driver.others:
        driver.node.destroy_subscription(subscription)
    driver.others = []
    driver.batches = []
    raw = driver.node.create_subscription(DiagnosticArray, 'ergonomics/assessment', count,
                                          QoSProfile(depth=5000), raw=True)
    driver.spin_for(1.0)
    before_mb = rss_mb(monitor_pid)
    counter['n'] = 0
    sent = driver.drive(1000.0, seconds)
    driver.spin_for(3.0)
    after_mb = rss_mb(monitor_pid)
    driver.node.destroy_subscription(raw)
    drops = {'rate_hz': 1000, 'seconds': seconds, 'sent': sent, 'received': counter['n'],
             'dropped': max(0, sent - counter['n'])}
    memory = {'rss_before_mb': round(before_mb, 1), 'rss_after_mb': round(after_mb, 1),
              'growth_mb': round(after_mb - before_mb, 2)}
    return drops, memory


def service(driver: Driver, calls: int) -> dict:
    """Round trip of optimize_posture, once the optimizer takes the driver's joint states."""
    end = time.monotonic() + 120.0
    # The service and the optimizer's subscription (beside the monitor's) are discovered
    # apart: a call before the latter matched is answered "no posture received yet".
    while (not driver.client.service_is_ready()
           or driver.publisher.get_subscription_count() < 2):
        if time.monotonic() > end:
            raise RuntimeError('optimize_posture did not appear')
        driver.spin_for(0.1)
    times_ms, successes, failures = [], 0, {}
    for i in range(calls):
        driver.publish()
        driver.spin_for(0.05)
        start = time.perf_counter()
        future = driver.client.call_async(Trigger.Request())
        while not future.done():
            driver.executor.spin_once(timeout_sec=0.001)
        times_ms.append((time.perf_counter() - start) * 1e3)
        successes += bool(future.result().success)
        if not future.result().success:
            status = json.loads(future.result().message).get('status', '?')
            failures[status] = failures.get(status, 0) + 1
    times = np.array(times_ms[1:])  # the first call also loads caches
    return {'calls': calls, 'succeeded': successes, 'failures': failures,
            'median_ms': round(float(np.median(times)), 2),
            'p90_ms': round(float(np.percentile(times, 90)), 2),
            'first_ms': round(times_ms[0], 2)}


def soak_listener(out_path: str) -> int:
    """``--soak-listener``: count every non-assessment output (raw) until SIGINT; write JSON.

    A process of its own beside the driver, so that six thousand callbacks a second do not
    share the driver's interpreter with the latency measurement.
    """
    rclpy.init()
    node = rclpy.create_node('soak_listener')
    counts = {topic: 0 for topic, _ in OTHER_TOPICS}
    lost = {topic: 0 for topic, _ in OTHER_TOPICS}

    def counter(topic):
        def count(_):
            counts[topic] += 1
        return count

    def loss(topic):
        return lambda status: lost.__setitem__(topic, status.total_count)

    for topic, kind in OTHER_TOPICS:
        # No default QoS event handlers (the executor visits each on every wait).
        node.create_subscription(kind, topic, counter(topic), QoSProfile(depth=5000), raw=True,
                                 event_callbacks=SubscriptionEventCallbacks(
                                     message_lost=loss(topic), use_default_callbacks=False))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    # SIGUSR1: the counts so far to FILE.start (the driver's mark of the run's start). Python
    # runs a signal handler between bytecodes, so the wait has a timeout.
    signal.signal(signal.SIGUSR1, lambda *_: pathlib.Path(out_path + '.start').write_text(
        json.dumps(counts)))
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        pathlib.Path(out_path).write_text(json.dumps({'received': counts,
                                                      'middleware_lost': lost}))
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def soak(driver: Driver, seconds: float, processes: dict, log_dir: pathlib.Path) -> dict:
    """``--soak``: 1 kHz for ``seconds`` with every output listened to (issue 13 item 7).

    The driver times every assessment (stamp to arrival, on the raw bytes); a listener process
    counts the score, gradient and marker topics. Reports drops per topic, the monitor's
    resident memory each minute, and the latency p99 of the first and the last minute.
    """
    counts_path = log_dir / 'soak_counts.json'
    listener = subprocess.Popen(
        [sys.executable, str(pathlib.Path(__file__).resolve()), '--soak-listener',
         str(counts_path)], env=dict(os.environ), stdout=open(log_dir / 'soak.log', 'w'),
        stderr=subprocess.STDOUT)
    arrivals = []  # latency (ns) of every assessment
    tally = AssessmentTally()
    monitor_pid = processes['monitor']

    def on_assessment(data):
        arrivals.append(time.time_ns() - stamp_ns(data))
        tally.last = data

    driver.node.destroy_subscription(driver.decoding)
    for subscription in driver.others:
        driver.node.destroy_subscription(subscription)
    driver.others = []
    raw = driver.node.create_subscription(DiagnosticArray, 'ergonomics/assessment',
                                          on_assessment, QoSProfile(depth=5000), raw=True)
    end = time.monotonic() + 60.0
    while any(driver.node.count_subscribers(topic) < 1 for topic, _ in OTHER_TOPICS):
        if time.monotonic() > end or listener.poll() is not None:
            raise RuntimeError('the soak listener did not subscribe')
        driver.spin_for(0.1)

    def settle():
        """Until the monitor has published its backlog (no assessment for a second)."""
        end, seen = time.monotonic() + 60.0, -1
        while seen != len(arrivals) and time.monotonic() < end:
            seen = len(arrivals)
            driver.spin_for(1.0)
    driver.drive(1000.0, 2.0)  # warm-up with every topic published
    settle()
    start_path = pathlib.Path(str(counts_path) + '.start')
    listener.send_signal(signal.SIGUSR1)
    end = time.monotonic() + 30.0
    while not start_path.exists():
        if time.monotonic() > end or listener.poll() is not None:
            raise RuntimeError('the soak listener did not give its counts')
        driver.spin_for(0.1)
    driver.spin_for(0.2)
    at_start = json.loads(start_path.read_text())
    arrivals.clear()
    before = tally.reset()
    rss = [round(rss_mb(monitor_pid), 2)]
    sent, minutes = 0, []
    load = [round(os.getloadavg()[0], 2)]
    cpu = CpuMeter(processes | {'listener': listener.pid})
    start_ns = time.time_ns()
    for minute in range(int(np.ceil(seconds / 60.0))):
        first = len(arrivals)
        sent += driver.drive(1000.0, min(60.0, seconds - 60.0 * minute))
        minutes.append((first, len(arrivals)))
        rss.append(round(rss_mb(monitor_pid), 2))
        load.append(round(os.getloadavg()[0], 2))
    cpu_percent = cpu.percent()
    settle()
    driver.spin_for(0.5)
    listener.send_signal(2)
    listener.wait(timeout=30)
    answer = json.loads(counts_path.read_text())
    counts = {topic: n - at_start[topic] for topic, n in answer['received'].items()}
    driver.node.destroy_subscription(raw)
    counted = stages(sent, before, tally.monitor_counts())
    counted['assessments_received_by_driver'] = len(arrivals)
    counted['monitor_cpu_ms_per_posture'] = cpu.ms_per('monitor', counted['taken_by_monitor'])
    counted['listener'] = {topic: {
        'received': n, 'lost_before_its_history': answer['middleware_lost'][topic],
        'lost_in_its_history': counted['published_per_topic'] - n
        - answer['middleware_lost'][topic]}
        for topic, n in counts.items() if topic != 'ergonomics/markers'}
    latencies = np.array(arrivals, dtype=float) * 1e-6

    def p99(span):
        values = latencies[span[0]:span[1]]
        return round(float(np.percentile(values, 99)), 3) if len(values) else float('nan')

    first_p99, last_p99 = p99(minutes[0]), p99(minutes[-1])
    # Markers are rate-limited (markers_max_rate_hz): counted, not a drop.
    dropped = {'ergonomics/assessment': sent - len(latencies)}
    dropped.update({topic: sent - n for topic, n in counts.items()
                    if topic != 'ergonomics/markers'})
    return {
        'rate_hz': 1000, 'seconds': seconds, 'sent': sent,
        'received': {'ergonomics/assessment': int(len(latencies)), **counts},
        'dropped': dropped, 'rss_mb_per_minute': rss,
        'rss_growth_mb': round(rss[-1] - rss[0], 2),
        'latency_p99_ms_per_minute': [p99(m) for m in minutes],
        'latency_median_ms': round(float(np.median(latencies)), 3),
        'first_minute_p99_ms': first_p99, 'last_minute_p99_ms': last_p99,
        'stages': counted, 'cpu_percent_of_one_core': cpu_percent,
        'load_average_1min_per_minute': load,
        'elapsed_s': round((time.time_ns() - start_ns) * 1e-9, 1),
        'met': {'drops': all(v == 0 for v in dropped.values()),
                'memory': rss[-1] - rss[0] < 5.0,
                'latency': last_p99 <= 1.2 * first_p99}}


NAIVE_TOPICS = ([(f'ergonomics/{m}', Float64) for m in ('rula', 'reba', 'dula', 'deba')]
                + [('ergonomics/assessment', DiagnosticArray)])
NAIVE_GRADIENTS = [(f'ergonomics/{m}_gradient', JointState) for m in ('dula', 'deba')]
BAD_POSITIONS = ('1e300', 'beyond_rom', 'nan', 'unknown_joint')


def naive_peer_main() -> int:
    """The naive peer (``--naive-peer [--naive-gradients]``): count every message until SIGINT.

    A plain rclpy subscriber as a user writes one: reliable, keep-last 10, decoded messages,
    ``rclpy.spin``. Prints ``{topic: count}`` as JSON when interrupted.
    """
    rclpy.init()
    node = rclpy.create_node('naive_peer')
    topics = NAIVE_TOPICS + (NAIVE_GRADIENTS if '--naive-gradients' in sys.argv else [])
    counts = {topic: 0 for topic, _ in topics}
    # What the middleware reports lost before this reader's history (a gap in the writer's
    # sequence numbers): the rest of a loss is the reader's own keep-last 10 overwriting.
    lost = {topic: 0 for topic, _ in topics}

    def counter(topic):
        def count(_):
            counts[topic] += 1
        return count

    def loss(topic):
        return lambda status: lost.__setitem__(topic, status.total_count)

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for topic, kind in topics:
        node.create_subscription(kind, topic, counter(topic), qos, event_callbacks=(
            SubscriptionEventCallbacks(message_lost=loss(topic))))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    print(json.dumps({'received': counts, 'middleware_lost': lost}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def bad_message(kind: str) -> JointState:
    """A JointState the monitor must reject, stamped now: one of :data:`BAD_POSITIONS`."""
    position = [0.1] * len(CANONICAL_JOINTS)
    names = list(CANONICAL_JOINTS)
    if kind == '1e300':
        position = [1e300] * len(names)
    elif kind == 'beyond_rom':
        position[names.index('right_elbow_flexion')] = np.deg2rad(150.0 + 45.0)
    elif kind == 'nan':
        position[0] = float('nan')
    else:
        names[0] = 'tail_flexion'
    msg = JointState(name=names, position=position)
    now_ns = time.time_ns()
    msg.header.stamp = Time(sec=now_ns // 1_000_000_000, nanosec=now_ns % 1_000_000_000)
    return msg


def bad_messages(driver: 'Driver', seconds: float) -> dict:
    """Latency of the ERROR assessments of bad messages beside good ones, at 100 Hz."""
    # The 1 kHz run took the decoding subscription down: a raw one again, as at 100 Hz.
    subscription = driver.node.create_subscription(
        DiagnosticArray, 'ergonomics/assessment', driver._on_assessment, 1000, raw=True)
    driver.spin_for(1.0)
    driver.drive(100.0, 1.0)
    driver.spin_for(0.5)
    driver.latencies_ms.clear()
    bad_stamps = []
    start, sent = time.monotonic(), 0
    while time.monotonic() - start < seconds:
        due = int((time.monotonic() - start) * 100.0) + 1
        while sent < due:
            if sent % 10 == 9:
                msg = bad_message(BAD_POSITIONS[(sent // 10) % len(BAD_POSITIONS)])
                bad_stamps.append(msg.header.stamp.sec * 1_000_000_000
                                  + msg.header.stamp.nanosec)
                driver.publisher.publish(msg)
            else:
                driver.publish()
            sent += 1
        wait_s = start + sent / 100.0 - time.monotonic()
        driver.executor.spin_once(timeout_sec=max(wait_s, 0.0))
    driver.spin_for(1.0)
    driver.node.destroy_subscription(subscription)
    bad = set(bad_stamps)
    good = np.array([v for k, v in driver.latencies_ms.items() if k not in bad])
    got_bad = [driver.latencies_ms[k] for k in bad_stamps if k in driver.latencies_ms]
    bad_values = np.array(got_bad)
    good_p99 = float(np.percentile(good, 99))
    return {'rate_hz': 100, 'bad_sent': len(bad_stamps), 'bad_answered': len(got_bad),
            'good_median_ms': round(float(np.median(good)), 3),
            'good_p99_ms': round(good_p99, 3),
            'bad_median_ms': round(float(np.median(bad_values)), 3),
            'bad_p99_ms': round(float(np.percentile(bad_values, 99)), 3),
            'bad_first_five_ms': [round(float(v), 3) for v in got_bad[:5]],
            'bad_within_good_p99': bool(np.percentile(bad_values, 99) <= good_p99
                                        and max(got_bad[:5]) <= good_p99)}


def naive_peer(driver: 'Driver', seconds: float, log_dir: pathlib.Path, processes: dict,
               gradients: bool = False, own_core: bool = False) -> dict:
    """1 kHz with the naive peer listening: sent against received, per topic.

    ``own_core``: the peer (every thread) on the last CPU, the monitor and the driver on the
    others during the run, so that the peer never waits for a core.
    """
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get('PYTHONPATH')) if p)
    # What the monitor scored (and so published on every topic the peer listens to) is the
    # monitor's own count, asked before the peer exists and after it is gone: no reader of
    # the driver's takes CPU during the run.
    before, _ = monitor_counts(driver)
    out = open(log_dir / 'naive_peer.json', 'w')
    topics = NAIVE_TOPICS + (NAIVE_GRADIENTS if gradients else [])
    peer = subprocess.Popen([sys.executable, str(pathlib.Path(__file__).resolve()),
                             '--naive-peer'] + (['--naive-gradients'] if gradients else []),
                            env=env, stdout=out, stderr=open(log_dir / 'naive_peer.log', 'w'))
    every_cpu = os.sched_getaffinity(0)
    if own_core:
        last = max(every_cpu)
        pin(peer.pid, {last})
        for pid in processes.values():
            pin(pid, every_cpu - {last})
    end = time.monotonic() + 60.0
    while not all(driver.node.count_subscribers(t) >= 1 for t, _ in topics):
        if time.monotonic() > end:
            raise RuntimeError('the naive peer did not appear')
        driver.spin_for(0.1)
    # The monitor looks up its listeners five times a second, and the peer's discovery of
    # the monitor's writers may lag ours: nothing is published until the run.
    driver.spin_for(2.0)
    load = [round(os.getloadavg()[0], 2)]
    cpu = CpuMeter(processes | {'naive_peer': peer.pid})
    sent = driver.drive(1000.0, seconds)
    cpu_percent = cpu.percent()
    load.append(round(os.getloadavg()[0], 2))
    driver.spin_for(3.0)
    peer.send_signal(2)
    peer.wait(timeout=30)
    out.close()
    if own_core:  # the runs after this one on every CPU again
        for pid in processes.values():
            pin(pid, every_cpu)
    after, probes = monitor_counts(driver)
    after['scored'] -= probes
    answer = json.loads((log_dir / 'naive_peer.json').read_text())
    received = answer['received']
    counts = stages(sent, before, after)
    counts['monitor_cpu_ms_per_posture'] = cpu.ms_per('monitor', counts['taken_by_monitor'])
    published = counts['published_per_topic']
    counts['naive_peer'] = {topic: {
        'received': n, 'lost': published - n,
        'lost_before_its_history': answer['middleware_lost'][topic],
        'overwritten_in_its_keep_last_10': published - n - answer['middleware_lost'][topic]}
        for topic, n in received.items()}
    return {'rate_hz': 1000, 'seconds': seconds, 'sent': sent, 'scored': counts['scored'],
            'received': received,
            'lost': {topic: max(0, sent - n) for topic, n in received.items()},
            'stages': counts, 'cpu_percent_of_one_core': cpu_percent,
            'peer_qos': 'reliable, keep-last 10, plain rclpy.spin',
            'peer_on_its_own_core': own_core,
            'load_average_1min': load}


def main() -> int:
    """Run the benchmark and print JSON."""
    if '--naive-peer' in sys.argv:
        return naive_peer_main()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--latency-s', type=float, default=10.0)
    parser.add_argument('--kilohertz-s', type=float, default=30.0)
    parser.add_argument('--service-calls', type=int, default=30,
                        help='optimize_posture calls, at least 2 (the first is reported apart)')
    parser.add_argument('--naive-s', type=float, default=60.0,
                        help='seconds of the 1 kHz run with the naive peer (0: skip)')
    parser.add_argument('--naive-gradients', action='store_true',
                        help='the naive peer also listens to the two gradient topics')
    parser.add_argument('--naive-own-core', action='store_true',
                        help='the naive peer alone on the last CPU, the monitor and the driver '
                        'on the others')
    parser.add_argument('--bad-s', type=float, default=10.0,
                        help='seconds of the 100 Hz run with bad messages (0: skip)')
    parser.add_argument('--assessment-only', action='store_true',
                        help='subscribe to ergonomics/assessment only (the monitor then skips '
                        'its other topics)')
    parser.add_argument('--optimizer-throughout', action='store_true',
                        help='posture_optimizer runs from the start (it keeps the newest '
                        'posture during every run); by default it starts for the service run')
    parser.add_argument('--soak', type=float, metavar='SECONDS',
                        help='only the soak: 1 kHz for SECONDS, every output listened to')
    parser.add_argument('--soak-listener', metavar='FILE', help=argparse.SUPPRESS)
    parser.add_argument('--relay', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--floor-s', type=float, default=10.0,
                        help='seconds of the 100 Hz run through a relay (0 skips it)')
    args = parser.parse_args()
    if args.service_calls < 2:
        parser.error('--service-calls must be at least 2 (the first call is reported apart)')
    if args.soak_listener:
        return soak_listener(args.soak_listener)
    if args.relay:
        return run_relay()
    log_dir = pathlib.Path(tempfile.mkdtemp(prefix='dula_deba_bench_'))
    load_before, cpu_before = os.getloadavg()[0], cpu_times()
    monitor = start('ergonomics_monitor', log_dir)
    # The optimizer takes every joint state to keep the newest, about a third of a core at
    # 1 kHz on this machine (measured: 31 %): by default it runs for the service run only
    # (and not in the soak), so that the 1 kHz runs measure the monitor and its readers.
    nodes = [monitor]
    processes = {'monitor': monitor.pid, 'driver': os.getpid()}

    def start_optimizer():
        nodes.append(start('posture_optimizer', log_dir, 'model:=dula'))
        processes['optimizer'] = nodes[-1].pid
    if args.optimizer_throughout and not args.soak:
        start_optimizer()
    driver = Driver(args.assessment_only)
    try:
        driver.connect()
        driver.drive(100.0, 2.0)  # warm-up
        driver.spin_for(0.5)
        if args.soak:
            result = {'soak_1khz': soak(driver, args.soak, processes, log_dir),
                      'machine': {'cpus': os.cpu_count(), 'platform': platform.platform(),
                                  'load_average_1min_before': round(load_before, 2)}}
            print(json.dumps(result, indent=2))
            return 0
        relay = Relay(driver, log_dir) if args.floor_s > 0 else None
        try:
            result = {'latency_100hz': latency(driver, args.latency_s, relay, args.floor_s)}
            if relay is not None:
                result['transport_floor_100hz'] = relay.result()
        finally:
            if relay is not None:
                relay.close()
        result['drops_1khz'], result['memory_1khz'] = kilohertz(driver, args.kilohertz_s,
                                                                monitor.pid)
        batches = np.array(driver.batches or [1])
        result['drops_1khz']['batch_median'] = float(np.median(batches))
        result['drops_1khz']['batch_max'] = int(batches.max())
        if args.bad_s > 0:
            result['bad_messages_100hz'] = bad_messages(driver, args.bad_s)
        if args.naive_s > 0:
            result['naive_peer_1khz'] = naive_peer(driver, args.naive_s, log_dir, processes,
                                                   args.naive_gradients, args.naive_own_core)
        if len(nodes) == 1:
            start_optimizer()
        result['service'] = service(driver, args.service_calls)
        result['optimizer_during_1khz_runs'] = bool(args.optimizer_throughout)
    finally:
        driver.executor.shutdown()
        driver.node.destroy_node()
        rclpy.try_shutdown(context=driver.context)
        for process in nodes:
            process.send_signal(2)
        statuses = [process.wait(timeout=30) for process in nodes]
    result['goals'] = {
        'latency_p99_ms': [result['latency_100hz']['p99_ms'], GOALS['latency_p99_ms']],
        'dropped': [result['drops_1khz']['dropped'], GOALS['drops']],
        'memory_growth_mb': [result['memory_1khz']['growth_mb'], GOALS['memory_growth_mb']],
        'service_median_ms': [result['service']['median_ms'], GOALS['service_median_ms']]}
    result['met'] = {
        'latency': result['latency_100hz']['p99_ms'] <= GOALS['latency_p99_ms'],
        'drops': result['drops_1khz']['dropped'] == 0,
        'memory': result['memory_1khz']['growth_mb'] < GOALS['memory_growth_mb'],
        'service': result['service']['median_ms'] <= GOALS['service_median_ms']}
    if 'bad_messages_100hz' in result:
        result['met']['bad_within_good_p99'] = result['bad_messages_100hz'][
            'bad_within_good_p99']
    if 'naive_peer_1khz' in result:
        result['met']['naive_peer_lost_none'] = not any(
            result['naive_peer_1khz']['lost'].values())
    result['exit_status'] = statuses
    # The tail latency needs a free core: a load above the cores' count (other jobs) shows
    # in the p99 first. Before: the machine without this benchmark; after: with it.
    result['machine'] = {'python': platform.python_version(), 'cpus': os.cpu_count(),
                         'platform': platform.platform(),
                         'load_average_1min': [round(load_before, 2),
                                               round(os.getloadavg()[0], 2)],
                         'cpu_steal_percent': steal_percent(cpu_before, cpu_times())}
    print(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
