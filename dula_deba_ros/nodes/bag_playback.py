"""The timing and byte handling of bag replay and recording, without ROS.

:func:`schedule` turns a bag (through :mod:`dula_deba_ros.inputs.bags.files`) into serialized
messages
with their play-back times: the recorded spacing divided by the rate. Messages travel as CDR
bytes (rosbags' serialization is the middleware's), so the replay publishes any message type
without converting it, and the recorder writes what it receives. :func:`message_class` finds the
rclpy class of a type name for the node that creates publishers and subscriptions.
"""
from dataclasses import dataclass
import importlib
from typing import Iterable, Iterator, Optional

from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.inputs.bags.files import read_messages, TYPESTORE


@dataclass(frozen=True)
class Scheduled:
    """One message of a replay.

    Attributes:
        offset_s: When to publish it, seconds after the first message's turn.
        topic: Fully qualified topic (``/human/joint_states``).
        msgtype: Type name, ``pkg/msg/Name``.
        data: The CDR-serialized message.
    """

    offset_s: float
    topic: str
    msgtype: str
    data: bytes


def check_rate(rate: float) -> float:
    """Return ``rate`` if it is a finite multiple > 0 of the recorded rate."""
    return check_positive('parameter rate', rate)


def schedule(path, topics: Optional[Iterable[str]] = None, rate: float = 1.0
             ) -> Iterator[Scheduled]:
    """Yield a bag's messages, serialized, with their replay times.

    Args:
        path: A bag directory or storage file.
        topics: Topics to play (all when None).
        rate: Multiple of the recorded rate (2.0 plays twice as fast).

    Yields:
        :class:`Scheduled` messages in bag time order.

    Raises:
        InputFileError: The bag is missing, lacks a topic, or is truncated or damaged; the
            messages before the damage are yielded first.
    """
    rate = check_rate(rate)
    first_ns = None
    for topic, timestamp_ns, msgtype, msg in read_messages(path, topics):
        if first_ns is None:
            first_ns = timestamp_ns
        yield Scheduled((timestamp_ns - first_ns) * 1e-9 / rate, topic, msgtype,
                        bytes(TYPESTORE.serialize_cdr(msg, msgtype)))


def message_class(msgtype: str):
    """Return the generated Python class of ``pkg/msg/Name`` (imports ``pkg.msg``).

    Raises:
        ConfigError: The name is malformed or its package is not installed.
    """
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise ConfigError(f'message type {msgtype!r} is not of the form pkg/msg/Name')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError):
        raise ConfigError(f'message type {msgtype} is not installed') from None
