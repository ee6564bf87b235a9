"""Speed of the live human inputs, printed as JSON: one section per input, each a function.

Sections (``--sections``, default all):

* ``xsens_latency``: starts the ``xsens_stream`` node as a separate process (as ``ros2 run``
  does) on loopback in a domain of its own, sends kicking-003's frames to it as MVN pose
  datagrams at 240 Hz for ``--latency-s`` seconds (looping over the recording) and takes, in a
  peer node of this process (its own context and executor thread), the time from each
  datagram's ``sendto`` to the arrival of its ``human/joint_states`` (matched by the stamp: the
  node runs with ``stamp:=stream`` and each datagram's time code is its number; taken on the
  raw bytes, before the peer decodes them): median, p99, max, ms, and the node's own receipt-to-
  publish p50/p99 from its diagnostics. Goal (issue 11): p99 <= 2 ms.
* ``xsens_decode_map``: decoding MVN pose datagrams (23 segments) and mapping them to the 22
  canonical joints, samples per second: one datagram at a time through ``StreamDecoder.feed``
  and the mapping of one sample, and a backlog as the node takes it (each datagram through
  ``StreamDecoder.feed``, the samples mapped in one call). Goal (issue 11): >= 20,000 samples/s.
* ``keypoints``: 3D keypoints (MediaPipe's 33 landmarks) to the 22 canonical joints, batched
  frames per second and one frame's time (``benchmarks/inputs_keypoints.py``). Goals (issue
  11): >= 200,000 frames/s batched, <= 0.1 ms for one frame.

Usage: ``python benchmarks/inputs.py [--sections xsens_latency xsens_decode_map keypoints]
[--latency-s 10]``. A section is a function ``(args) -> dict`` in :data:`SECTIONS`; another
input adds its own with one line there.
"""
import argparse
import json
import os
import pathlib
import platform
import socket
import subprocess
import sys
import tempfile
import threading
import time

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 100 + 1))
os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='dula_deba_bench_log_'))

import numpy as np  # noqa: E402

KICKING = REPO_ROOT / '..' / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'
STREAM_HZ = 240.0


def _kicking_segments():
    """kicking-003's segment positions (n, 23, 3) and quaternions (n, 23, 4), MVN order."""
    from dula_deba_ros.inputs.mvnx.reader import read_mvnx
    recording = read_mvnx(KICKING)
    return recording.segment_positions_m, recording.segment_quats_wxyz


def _percentiles_ms(seconds) -> dict:
    ms = np.asarray(seconds) * 1e3
    return {'median': round(float(np.median(ms)), 3),
            'p99': round(float(np.percentile(ms, 99)), 3),
            'max': round(float(ms.max()), 3), 'n': int(len(ms))}


def xsens_latency(args) -> dict:
    """Datagram to published joint state at 240 Hz (module docstring)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from dula_deba_ros.inputs.xsens_stream import protocol

    positions, quats = _kicking_segments()
    node = subprocess.Popen(
        [sys.executable, '-m', 'dula_deba_ros.nodes.xsens_stream', '--ros-args',
         '-p', 'port:=0', '-p', 'bind_address:=127.0.0.1', '-p', 'stamp:=stream',
         '-p', 'rom_margin_deg:=.inf', '-p', 'diagnostics_period_s:=0.5'],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    peer = rclpy.create_node('inputs_benchmark', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(peer)
    arrivals, diagnostics = {}, []

    def on_state(raw: bytes):
        # CDR: 4 bytes of encapsulation, then the stamp's sec (int32) and nanosec (uint32).
        now = time.perf_counter()
        sec, nanosec = np.frombuffer(raw, dtype='<i4', count=2, offset=4)
        arrivals[int(sec) * 1000 + int(nanosec) // 1_000_000] = now

    peer.create_subscription(JointState, 'human/joint_states', on_state,
                             QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, depth=1000),
                             raw=True)
    peer.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: diagnostics.extend(
                                 s for s in m.status if s.name.endswith('xsens_stream: input')),
                             10)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.05)
                                               for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        deadline = time.monotonic() + 60.0
        while not (diagnostics and peer.count_publishers('human/joint_states')):
            if time.monotonic() > deadline or node.poll() is not None:
                raise RuntimeError(f'xsens_stream did not start: {node.stderr.read()}')
            time.sleep(0.05)
        port = int({kv.key: kv.value for kv in diagnostics[-1].values}['port'])
        count = int(args.latency_s * STREAM_HZ)
        datagrams = [protocol.encode_pose(k, positions[k % len(positions)],
                                          quats[k % len(quats)], time_code_ms=k)[0]
                     for k in range(count)]
        sent = np.zeros(count)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            start = time.perf_counter()
            for k, datagram in enumerate(datagrams):
                due = start + k / STREAM_HZ
                while time.perf_counter() < due - 0.001:
                    time.sleep(0.0005)
                while time.perf_counter() < due:
                    pass
                sent[k] = time.perf_counter()
                sock.sendto(datagram, ('127.0.0.1', port))
        time.sleep(1.0)
        got = sorted(arrivals)
        latency = [arrivals[k] - sent[k] for k in got]
        node_values = {kv.key: kv.value for kv in diagnostics[-1].values}
        return {'rate_hz': STREAM_HZ, 'sent': count, 'received': len(got),
                'latency_ms': _percentiles_ms(latency),
                'node_processing_ms': {'p50': float(node_values['processing_p50_ms']),
                                       'p99': float(node_values['processing_p99_ms'])},
                'node_counts': {key: int(node_values[key]) for key in (
                    'datagrams', 'samples', 'published', 'lost', 'malformed')},
                'goal_p99_ms': 2.0,
                'goal_met': bool(np.percentile(np.asarray(latency) * 1e3, 99) <= 2.0)}
    finally:
        stop.set()
        spinner.join()
        node.send_signal(2)
        node.wait(timeout=20)
        executor.shutdown()
        peer.destroy_node()
        rclpy.try_shutdown(context=context)


def xsens_decode_map(args) -> dict:
    """MVN samples decoded and mapped per second (module docstring)."""
    from dula_deba_ros.inputs.xsens_stream import protocol
    from dula_deba_ros.inputs.mvn_body import canonical_from_segments as canonical_deg
    from dula_deba_ros.inputs.xsens_stream.decoder import StreamDecoder

    positions, quats = _kicking_segments()
    repeat = max(1, args.samples // len(positions))
    datagrams = [protocol.encode_pose(k, positions[k % len(positions)], quats[k % len(quats)])[0]
                 for k in range(repeat * len(positions))]
    n = len(datagrams)

    def best(function, runs=3):
        times = []
        for _ in range(runs):
            start = time.perf_counter()
            function()
            times.append(time.perf_counter() - start)
        return min(times)

    def feed_all():
        decoder = StreamDecoder()
        return [decoder.feed(d) for d in datagrams]

    samples = feed_all()
    one = min(n, 2000)
    feed_s = best(feed_all)
    map_one_s = best(lambda: [canonical_deg(s.pose.positions_m[None], s.pose.quats_wxyz[None])
                              for s in samples[:one]])
    # A backlog as the node maps it: the decoded samples stacked and mapped in one call.
    batch_map_s = best(lambda: canonical_deg(np.stack([s.pose.positions_m for s in samples]),
                                             np.stack([s.pose.quats_wxyz for s in samples])))
    batch_total = n / (feed_s + batch_map_s)
    return {
        'samples': n, 'segments': 23, 'joints': 22,
        'one_at_a_time': {'decode_per_s': round(n / feed_s),
                          'map_per_s': round(one / map_one_s),
                          'decode_and_map_per_s': round(1.0 / (feed_s / n + map_one_s / one)),
                          'decode_us': round(feed_s / n * 1e6, 1),
                          'map_us': round(map_one_s / one * 1e6, 1)},
        'batched': {'decode_per_s': round(n / feed_s),
                    'map_per_s': round(n / batch_map_s),
                    'decode_and_map_per_s': round(batch_total)},
        'goal_per_s': 20000, 'goal_met': bool(batch_total >= 20000),
    }


def keypoints(args) -> dict:
    """Keypoints to canonical joints (module docstring)."""
    from inputs_keypoints import keypoint_figures
    return keypoint_figures()


SECTIONS = {
    'xsens_latency': xsens_latency,
    'xsens_decode_map': xsens_decode_map,
    'keypoints': keypoints,
}


def main(argv=None) -> int:
    """Run the chosen sections and print their figures as one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n', 1)[0])
    parser.add_argument('--sections', nargs='+', choices=list(SECTIONS), default=list(SECTIONS))
    parser.add_argument('--latency-s', type=float, default=10.0,
                        help='seconds of 240 Hz stream for the latency (default: 10)')
    parser.add_argument('--samples', type=int, default=5400,
                        help='MVN samples decoded and mapped (default: 5400)')
    args = parser.parse_args(argv)
    out = {'machine': {'python': platform.python_version(), 'cpus': os.cpu_count(),
                       'load_1min': round(os.getloadavg()[0], 2)}}
    for name in args.sections:
        out[name] = SECTIONS[name](args)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
