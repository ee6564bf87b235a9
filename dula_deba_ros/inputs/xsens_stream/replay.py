"""Replay an MVNX recording as a live MVN network stream (UDP): the live path without a suit.

Each data frame becomes one pose sample (type 02: the 23 segments' ``<position>`` and
``<orientation>`` as read by :mod:`dula_deba_ros.inputs.mvnx.reader`), optionally followed by a
joint-angle sample (type 20: the frame's ``<jointAngle>``, with local point ids 0: a receiver
matches joints by their segments). Frame ``k`` of a pass goes out ``k / (frame rate * rate)``
seconds after the pass started; sample counters count every sample sent from 0, across loops,
and the time code is the frame's ``time`` (ms) plus the length of the passes before it.
"""
from dataclasses import dataclass
import socket
import threading
import time
from typing import Iterator, Optional

import numpy as np

from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.inputs.xsens_stream import DEFAULT_HOST, protocol

# MVNX 3 names of MVNX 4's joints (the stream's names are MVNX 4's).
JOINT_ALIASES = {'jRightC7Shoulder': 'jRightT4Shoulder', 'jLeftC7Shoulder': 'jLeftT4Shoulder'}

# Longest single sleep, s, so that a stop request is seen soon.
_MAX_SLEEP_S = 0.1


@dataclass(frozen=True)
class ReplayResult:
    """What :func:`replay_mvnx` sent.

    Attributes:
        samples: Pose samples sent (frames, over every pass).
        datagrams: UDP datagrams sent, of both types.
        passes: Passes over the recording begun (more than 1 with ``loop``).
        duration_s: Wall-clock time of the replay, s.
    """

    samples: int
    datagrams: int
    passes: int
    duration_s: float


def _joint_angle_frames(path) -> Iterator[dict]:
    """Each data frame's ``<jointAngle>`` as MVN joint name to (x, y, z) degrees, file order.

    The MVNX reader keeps the segments only, so the joint angles are read here, one frame at a
    time, with ElementTree (for ``--joint-angles`` alone).
    """
    from xml.etree import ElementTree
    names = []
    for _, elem in ElementTree.iterparse(str(path)):
        tag = elem.tag.rsplit('}', 1)[-1]
        if tag == 'joint' and elem.get('label'):
            names.append(JOINT_ALIASES.get(elem.get('label'), elem.get('label')))
        elif tag == 'frame':
            if elem.get('type', 'normal') == 'normal':
                text = next((c.text for c in elem if c.tag.rsplit('}', 1)[-1] == 'jointAngle'),
                            None)
                values = np.array((text or '').split(), dtype=float).reshape(-1, 3)
                yield {name: values[k] for k, name in enumerate(names)
                       if name in protocol.JOINT_SEGMENTS and k < len(values)}
            elem.clear()


def replay_mvnx(path, port: int, *, host: str = DEFAULT_HOST, rate: float = 1.0,
                loop: bool = False, joint_angles: bool = False, character_id: int = 0,
                max_payload: int = protocol.MAX_PAYLOAD,
                stop: Optional[threading.Event] = None) -> ReplayResult:
    """Send an MVNX recording to ``host``:``port`` as the MVN network streaming protocol.

    Args:
        path: The ``.mvnx`` file.
        port: UDP port of the receiver (``xsens_stream``'s ``port``).
        host: Receiver's address.
        rate: Multiple of the recorded frame rate (2: twice as fast).
        loop: Start again at the end, until ``stop`` is set (or Ctrl-C).
        joint_angles: Also send each frame's joint angles (type 20).
        character_id: Character id written in every header.
        max_payload: Largest payload of one datagram, bytes (smaller splits samples).
        stop: Set to end the replay early.

    Returns:
        What was sent.

    Raises:
        InputFileError: The recording is missing or malformed (frames read before the damage
            have been sent).
        ConfigError: ``rate`` or ``port`` is invalid.
    """
    from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_frames
    rate = float(rate)
    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f'rate must be a positive number (1: the recorded speed), got {rate}')
    if not 1 <= int(port) <= 65535:
        raise ConfigError(f'port must be 1..65535, got {port}')
    stop = stop or threading.Event()
    sample, datagrams, passes = 0, 0, 0
    offset_ms = 0
    fields = {'character_id': int(character_id), 'max_payload': int(max_payload)}
    started = time.monotonic()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        address = (host, int(port))
        while not stop.is_set():
            passes += 1
            pass_start, frame, period_s, last_ms = time.monotonic(), 0, None, 0
            angles = _joint_angle_frames(path) if joint_angles else None
            for chunk in iter_mvnx_frames(path):
                period_s = 1.0 / chunk.header.frame_rate_hz / rate
                time_ms = np.round(chunk.time_s * 1000.0).astype(np.int64)
                # The reader's segments are in mvn_body.SEGMENTS order: the stream's id order.
                for row in range(len(time_ms)):
                    due = pass_start + frame * period_s
                    while not stop.is_set() and time.monotonic() < due:
                        time.sleep(max(0.0, min(_MAX_SLEEP_S, due - time.monotonic())))
                    if stop.is_set():
                        break
                    time_code = int(time_ms[row]) + offset_ms
                    packets = protocol.encode_pose(
                        sample, chunk.segment_positions_m[row], chunk.segment_quats_wxyz[row],
                        time_code_ms=time_code, **fields)
                    frame_angles = {} if angles is None else next(angles, {})
                    if frame_angles:
                        packets += protocol.encode_joint_angles(
                            sample, frame_angles, time_code_ms=time_code, **fields)
                    for packet in packets:
                        sock.sendto(packet, address)
                    datagrams += len(packets)
                    sample += 1
                    frame += 1
                    last_ms = int(time_ms[row])
                if stop.is_set():
                    break
            if not loop or frame == 0:
                break
            offset_ms += last_ms + int(round(period_s * rate * 1000.0))
    return ReplayResult(sample, datagrams, passes, time.monotonic() - started)
