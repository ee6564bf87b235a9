"""``diagnostic_msgs/DiagnosticArray`` of status contents: as a message, or as CDR bytes.

:func:`diagnostic_array` builds the message (every node's diagnostics, and the monitor's
assessment where the direct bytes do not read back).

The monitor's assessment has about a hundred key-values. rclpy converts a Python message to C
field by field before serializing it, about 1.2 us a key-value, a large share of one
message's time. :class:`DiagnosticSerializer` writes the same bytes from the statuses'
strings: every string's CDR bytes (uint32 length with the NUL, the UTF-8 bytes, NUL) are
cached by its text, and the keys, names and short values of a live stream repeat, so a message
is mostly a join of cached blocks and alignment padding.

The layout is plain (XCDR1) little-endian CDR after the 4-byte encapsulation header, as
``rclpy.serialization.serialize_message`` gives it (the only difference: padding bytes are
zero here, whatever they are there). :func:`serializer_matches` checks that against the
running RMW at start-up (:func:`reads_back`, the check of the monitor's gradient bytes too);
where it does not match, the monitor publishes messages instead.
"""
from dataclasses import dataclass
import struct
from typing import Sequence

from dula_deba_ros.inputs.bags import CDR_LE, STAMP

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels

_PACK_UINT32 = struct.Struct('<I').pack
# Strings (and key-value pairs) cached at most. Keys, names, messages and part scores repeat
# and fill the first entries; continuous scores ('5.123') rarely repeat and are written anew
# once the cache is full, so that its memory stays bounded (about 0.5 MB).
_MAX_CACHED = 2048


_PADS = (b'', b'\x00', b'\x00' * 2, b'\x00' * 3)


def _block(text: str) -> tuple:
    """A CDR string (uint32 length with the NUL, UTF-8, NUL) and the padding it leaves."""
    data = text.encode('utf-8') + b'\x00'
    return _PACK_UINT32(len(data)) + data, _PADS[-len(data) % 4]


@dataclass(frozen=True)
class StatusContent:
    """The contents of one ``diagnostic_msgs/DiagnosticStatus``.

    Attributes:
        name: Status name, e.g. ``'ergonomics: rula'``.
        level: :data:`OK`, :data:`WARN` or :data:`ERROR`.
        message: One readable line.
        values: ``(key, value)`` string pairs.
    """

    name: str
    level: int
    message: str
    values: tuple


def diagnostic_array(statuses: Sequence, stamp, hardware_id: str = ''):
    """The DiagnosticArray of ``statuses``, stamped ``stamp``.

    Args:
        statuses: :class:`StatusContent` (or objects with its fields).
        stamp: Header stamp (``builtin_interfaces/Time``).
        hardware_id: ``hardware_id`` of every status.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    array = DiagnosticArray(status=[DiagnosticStatus(
        level=bytes((s.level,)), name=s.name, message=s.message, hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in s.values]) for s in statuses])
    array.header.stamp = stamp
    return array


class DiagnosticSerializer:
    """Serializes DiagnosticArrays from status contents.

    Args:
        hardware_id: ``hardware_id`` of every status.
    """

    def __init__(self, hardware_id: str = ''):
        """Start with an empty string cache."""
        self._blocks = {}
        self._pairs = {}
        self.hardware_id = hardware_id
        self._hardware_id = _block(hardware_id)

    def _string(self, text: str) -> tuple:
        block = self._blocks.get(text)
        if block is None:
            block = _block(text)
            if len(self._blocks) < _MAX_CACHED:
                self._blocks[text] = block
        return block

    def _pair(self, pair: tuple) -> tuple:
        """A key-value as one block (the key's padding inside) and the value's padding."""
        key, key_pad = self._string(pair[0])
        value, value_pad = self._string(pair[1])
        block = (key + key_pad + value, value_pad)
        if len(self._pairs) < _MAX_CACHED:
            self._pairs[pair] = block
        return block

    def serialize(self, statuses: Sequence, sec: int, nanosec: int,
                  frame_id: str = '') -> bytes:
        """Return the serialized DiagnosticArray.

        Args:
            statuses: :class:`StatusContent` (or objects with its fields; level 0..3).
            sec: Header stamp, seconds.
            nanosec: Header stamp, nanoseconds.
            frame_id: Header frame id.

        Returns:
            The bytes ``serialize_message`` gives for the same message (up to padding).
        """
        string = self._string
        # A string's length (uint32) is 4-aligned: the padding a string leaves is written only
        # when a string or a uint32 follows; the status level (an octet) follows unaligned.
        frame, pad = string(frame_id)
        parts = [CDR_LE, STAMP.pack(sec, nanosec), frame, pad, _PACK_UINT32(len(statuses))]
        pad = b''
        for status in statuses:
            name, name_pad = string(status.name)
            message, message_pad = string(status.message)
            hardware, hardware_pad = self._hardware_id
            parts += (bytes((status.level,)), _PADS[(len(pad) - 1) % 4], name, name_pad,
                      message, message_pad, hardware, hardware_pad,
                      _PACK_UINT32(len(status.values)))
            pad = b''
            pairs = self._pairs
            for pair in status.values:
                block = pairs.get(pair) or self._pair(pair)
                parts += (pad, block[0])
                pad = block[1]
        return b''.join(parts)


def reads_back(data: bytes, msg) -> bool:
    """Whether CDR ``data`` reads back as ``msg``, at the length rclpy serializes it to.

    The check of every message the monitor writes directly, at its start-up.
    """
    from rclpy.serialization import deserialize_message, serialize_message
    try:
        return (len(data) == len(serialize_message(msg))
                and deserialize_message(data, type(msg)) == msg)
    except Exception:  # noqa: B902 - any failure means: do not publish raw
        return False


def serializer_matches(serializer: DiagnosticSerializer, statuses: Sequence) -> bool:
    """Whether ``serializer``'s bytes of sample ``statuses`` read back as the same message."""
    from builtin_interfaces.msg import Time
    msg = diagnostic_array(statuses, Time(sec=1, nanosec=2), serializer.hardware_id)
    msg.header.frame_id = 'frame'
    return reads_back(serializer.serialize(statuses, 1, 2, 'frame'), msg)
