"""``xsens_stream``: a live Xsens MVN suit's network stream as human joint states.

Receives the MVN real-time network streaming protocol over UDP (MVN Analyze/Animate's Network
Streamer, "Position + Orientation (Quaternion)": type 02; :mod:`dula_deba_ros.inputs.
xsens_stream`) on ``bind_address``:``port`` and publishes, for every complete pose sample of
``character_id``, ``human/joint_states`` (sensor_msgs/JointState: the 22 canonical names,
positions in radians, sensor-data QoS) through the MVN segment mapping the MVNX reader uses.
Joint-angle datagrams (type 20) are decoded and counted; other types are counted and ignored.

A receive thread blocks on the socket and decodes, maps and publishes each sample as it
arrives (no timer between a datagram and its joint state). Once a second (``diagnostics_period_s``)
a diagnostic_msgs/DiagnosticArray on ``/diagnostics`` reports the counts of
:class:`~dula_deba_ros.inputs.xsens_stream.decoder.StreamDecoder` (samples, lost, reordered,
malformed, ignored types, ...), the samples beyond the ranges of motion, the sample rate, the
processing time and the bound port (``port`` 0 picks a free one). A malformed datagram or a
bad sample publishes nothing: it is counted and logged (throttled); the node keeps running.
"""
import array
import select
import socket
import threading
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, check_range_of_motion, DEFAULT_ROM_MARGIN_DEG)
from dula_deba_ros.exceptions import ConfigError, DulaDebaError, JointError
from dula_deba_ros.inputs import mvn_body
from dula_deba_ros.inputs.xsens_stream.decoder import StreamDecoder
from dula_deba_ros.inputs.xsens_stream.protocol import DEFAULT_PORT
from dula_deba_ros.nodes.diagnostic_cdr import diagnostic_array, OK, StatusContent, WARN
from dula_deba_ros.nodes.runner import declare, ParameterSpec, run_nodes, sensor_data_qos

NODE_NAME = 'xsens_stream'
OUTPUT_TOPIC = 'human/joint_states'
DIAGNOSTICS_TOPIC = '/diagnostics'
STAMPS = ('receipt', 'stream')
# The receive thread wakes this often to see whether the node is closing, s.
POLL_S = 0.1
# A UDP datagram is at most this long.
MAX_DATAGRAM = 65535
# At most this many queued datagrams are taken at once.
MAX_BATCH = 64
# Processing times kept for the diagnostics' percentiles.
TIMES_KEPT = 4096

PARAMETERS = (
    ParameterSpec('port', DEFAULT_PORT, "UDP port of MVN's Network Streamer (0: a free port, "
                  'reported in the diagnostics)', read_only=True, at_least=0, at_most=65535),
    ParameterSpec('bind_address', '0.0.0.0', 'local address to receive on (0.0.0.0: every '
                  'interface, for a suit streamed from another PC; 127.0.0.1: this machine '
                  'only)', read_only=True),
    ParameterSpec('character_id', 0, 'MVN character (avatar) whose samples are published; '
                  'others are counted and ignored', read_only=True, at_least=0, at_most=255),
    ParameterSpec('stamp', 'receipt', f'joint state stamps, one of {STAMPS}: the ROS clock '
                  "when the datagram arrived, or MVN's time code (ms since the recording "
                  'started)', read_only=True, choices=STAMPS),
    ParameterSpec('frame_id', 'xsens', 'header frame_id of the joint states', read_only=True),
    ParameterSpec('rom_margin_deg', DEFAULT_ROM_MARGIN_DEG, 'a sample with a joint beyond its '
                  'range of motion by more than this is bad (not published), degrees; .inf: '
                  'no check', read_only=True, at_least=0),
    ParameterSpec('diagnostics_period_s', 1.0, 'seconds between diagnostics', read_only=True,
                  above=0),
    ParameterSpec('error_throttle_s', 1.0, 'at most one error log per this many seconds',
                  at_least=0),
    ParameterSpec('receive_buffer_bytes', 1 << 20, 'socket receive buffer (SO_RCVBUF), bytes',
                  read_only=True, above=0),
)


class XsensStream(Node):
    """The stream receiver node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Declare the parameters, bind the socket, start the receive thread."""
        super().__init__(NODE_NAME, **kwargs)
        self._values = values = declare(self, PARAMETERS)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF,
                                    values['receive_buffer_bytes'])
            self._socket.bind((values['bind_address'], values['port']))
        except OSError as error:
            self._socket.close()
            raise ConfigError(f'cannot receive on {values["bind_address"]}:{values["port"]}: '
                              f'{error.strerror or error}') from None
        # Non-blocking: the thread waits in select (POLL_S) and then drains the backlog without
        # waiting (a socket with a timeout waits for readability even with MSG_DONTWAIT).
        self._socket.setblocking(False)
        self.port = self._socket.getsockname()[1]
        self.decoder = StreamDecoder(values['character_id'])
        self._publisher = self.create_publisher(JointState, OUTPUT_TOPIC, sensor_data_qos(100))
        self._diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._msg = JointState(name=list(CANONICAL_JOINTS))
        self._msg.header.frame_id = values['frame_id']
        self.published = 0
        self.out_of_range = 0
        self.bad_samples = 0
        self.processing_s = np.zeros(TIMES_KEPT)
        self._last_problem = ''
        self._period_start = (time.monotonic(), 0, 0)
        # Warm the mapping up (imports, first-call caches) before the first datagram.
        self._warm_up()
        self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._receive, name=NODE_NAME, daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'receiving MVN network stream (character {values["character_id"]}) on '
            f'udp://{values["bind_address"]}:{self.port}, publishing {OUTPUT_TOPIC}')

    def _warm_up(self) -> None:
        quats = np.zeros((1, 23, 4))
        quats[..., 0] = 1.0
        positions = np.zeros((1, 23, 3))
        positions[..., 2] = np.linspace(0.0, 1.7, 23)
        try:
            mvn_body.canonical_from_segments(positions, quats)
        except DulaDebaError:
            pass

    def _receive(self) -> None:
        """The receive thread: datagrams decoded, mapped and published as they arrive."""
        while not self._stop.is_set():
            try:
                if not select.select([self._socket], [], [], POLL_S)[0]:
                    continue
                datagrams = [self._socket.recv(MAX_DATAGRAM)]
            except BlockingIOError:
                continue
            except (OSError, ValueError) as error:
                if not self._stop.is_set():
                    self._problem(f'socket: {error}')
                    self._stop.wait(POLL_S)
                continue
            received_s = [time.perf_counter()]
            # A backlog (the thread was held up) is taken at once and mapped in one call,
            # which costs about what one sample does: the node catches up instead of lagging.
            while len(datagrams) < MAX_BATCH:
                try:
                    datagrams.append(self._socket.recv(MAX_DATAGRAM, socket.MSG_DONTWAIT))
                except OSError:
                    break
                received_s.append(time.perf_counter())
            try:
                self._handle(datagrams, received_s)
            except Exception as error:  # noqa: B902 - a bad datagram must never end the thread
                self.bad_samples += 1
                self._problem(f'unexpected error on a datagram: {error!r}')

    def _handle(self, datagrams: list, received_s: list) -> None:
        """Decode ``datagrams``; map their complete samples in one call; publish each."""
        # ROS time now, and the perf_counter time it corresponds to (receipts are dated back).
        now_ns, now_s = self.get_clock().now().nanoseconds, time.perf_counter()
        samples, times = [], []
        for data, when in zip(datagrams, received_s):
            try:
                sample = self.decoder.feed(data)
            except DulaDebaError as error:
                self._problem(str(error))
                continue
            if sample is not None:
                samples.append(sample)
                times.append(when)
        if not samples:
            return
        positions = np.stack([s.pose.positions_m for s in samples])
        quats = np.stack([s.pose.quats_wxyz for s in samples])
        angles_rad = np.radians(mvn_body.canonical_from_segments(positions, quats))
        for row, (sample, when) in enumerate(zip(samples, times)):
            try:
                stamp_ns = (sample.time_code_ms * 1_000_000 if self._values['stamp'] == 'stream'
                            else now_ns - int((now_s - when) * 1e9))
                stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
                self._publish(sample, angles_rad[row], stamp, positions, quats, row)
            except DulaDebaError as error:
                self._problem(str(error))
                continue
            self.processing_s[self.published % TIMES_KEPT] = time.perf_counter() - when
            self.published += 1

    def _publish(self, sample, angles_rad: np.ndarray, stamp, positions, quats, row) -> None:
        """Check one sample's angles and publish them.

        Raises:
            JointError: The sample is bad (a degenerate segment pose, an angle beyond its range
                of motion by more than the margin); it is counted, not published.
        """
        if np.isnan(angles_rad).any():
            self.bad_samples += 1
            raise JointError(f'sample {sample.sample_counter}: '
                             f'{mvn_body.describe_bad(positions, quats, row)}; not published')
        try:
            check_range_of_motion(angles_rad, self._values['rom_margin_deg'])
        except JointError as error:
            self.out_of_range += 1
            self.bad_samples += 1
            raise JointError(f'sample {sample.sample_counter}: {error}; not published') from None
        msg = self._msg
        msg.header.stamp = stamp
        msg.position = array.array('d', angles_rad)
        self._publisher.publish(msg)

    def _problem(self, text: str) -> None:
        self._last_problem = text
        self.get_logger().error(f'{text}', throttle_duration_sec=self._values['error_throttle_s'])

    def _publish_diagnostics(self) -> None:
        counts = self.decoder.counts
        now = time.monotonic()
        start_s, start_published, start_bad = self._period_start
        rate = (self.published - start_published) / max(now - start_s, 1e-9)
        new_problems = (counts.malformed + self.bad_samples) > start_bad
        self._period_start = (now, self.published, counts.malformed + self.bad_samples)
        times = self.processing_s[:min(self.published, TIMES_KEPT)]
        if self.published - start_published == 0:
            level, message = WARN, f'no samples on port {self.port}'
        elif new_problems:
            level, message = WARN, self._last_problem
        else:
            level, message = OK, f'{rate:.1f} samples/s'
        values = counts.as_pairs() + [
            ('published', str(self.published)), ('out_of_range', str(self.out_of_range)),
            ('bad_samples', str(self.bad_samples)), ('rate_hz', f'{rate:.2f}'),
            ('port', str(self.port)), ('character_id', str(self._values['character_id'])),
            ('processing_p50_ms', f'{np.percentile(times, 50) * 1e3:.3f}' if len(times) else ''),
            ('processing_p99_ms', f'{np.percentile(times, 99) * 1e3:.3f}' if len(times) else ''),
            ('last_problem', self._last_problem)]
        status = StatusContent(f'{self.get_name()}: input', level, message, tuple(values))
        self._diagnostics.publish(diagnostic_array(
            [status], self.get_clock().now().to_msg(), 'xsens_mvn'))

    def close(self) -> None:
        """Stop the receive thread, wait for it and close the socket."""
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._socket.close()


def main(args=None) -> int:
    """Run the node until Ctrl-C or shutdown; return the exit status."""
    return run_nodes([XsensStream], args, one_math_thread=True)


if __name__ == '__main__':
    raise SystemExit(main())
