"""From UDP datagrams to samples: join split datagrams, count what is lost or malformed.

:class:`StreamDecoder` takes the datagrams of one MVN network stream as they arrive and returns
each complete pose (type 02) sample of one character once, in sample-counter order, with the
counts a receiver reports:

* ``samples``: pose samples returned;
* ``lost``: pose samples never received (gaps in the sample counter, less late arrivals);
* ``reordered``: pose samples that arrived after a later one; they are dropped (a joint state
  never goes back in time), so ``lost + reordered`` is every gap;
* ``duplicates``: a sample or a datagram received twice (the second is dropped);
* ``restarts``: the sample counter went back by more than :data:`REORDER_WINDOW` or ahead by
  more than :data:`MAX_GAP` (MVN started a new recording): counting starts over;
* ``malformed``: datagrams that :mod:`.protocol` rejects;
* ``ignored_types``: datagrams of message types other than 02 and 20, by type;
* ``other_characters``: datagrams of another character id;
* ``joint_angle_samples``: type-20 samples decoded and checked (not kept: the canonical angles
  come from the segments, :func:`dula_deba_ros.inputs.mvn_body.canonical_from_segments`).

A sample split over several datagrams (datagram counter 0, 1, ..., the last with bit 0x80) is
complete when all of them are in; they may arrive in any order. At most
:data:`MAX_PENDING` incomplete samples are kept; an older one is dropped (and counted lost).
"""
from dataclasses import dataclass, field, fields
from typing import Optional

from dula_deba_ros.exceptions import StreamError
from dula_deba_ros.inputs.xsens_stream import protocol

# A sample counter this far behind the newest is a late sample; farther, a new recording.
REORDER_WINDOW = 1000
# A jump ahead by more than this many samples (7 min at 240 Hz) is a new recording, not a loss.
MAX_GAP = 100_000
MAX_PENDING = 8
_WRAP = 1 << 32


@dataclass
class StreamCounts:
    """The decoder's counters (module docstring); plain ints, read by the node's diagnostics."""

    datagrams: int = 0
    samples: int = 0
    lost: int = 0
    reordered: int = 0
    duplicates: int = 0
    restarts: int = 0
    malformed: int = 0
    other_characters: int = 0
    joint_angle_samples: int = 0
    ignored_types: dict = field(default_factory=dict)

    def as_pairs(self) -> list:
        """The counts as ``(name, text)`` pairs, ignored types as ``ignored_type_<tt>``."""
        pairs = [(f.name, str(getattr(self, f.name))) for f in fields(self)
                 if f.name != 'ignored_types']
        pairs.append(('ignored_types', str(sum(self.ignored_types.values()))))
        pairs += [(f'ignored_type_{kind}', str(n)) for kind, n in sorted(
            self.ignored_types.items())]
        return pairs


@dataclass(frozen=True)
class StreamSample:
    """One complete pose sample.

    Attributes:
        sample_counter: The sample's number.
        time_code_ms: MVN's clock at the sample, milliseconds since the recording started.
        character_id: The character.
        pose: The 23 body segments.
    """

    sample_counter: int
    time_code_ms: int
    character_id: int
    pose: protocol.Pose


class _Pending:
    """The datagrams of one sample received so far."""

    __slots__ = ('parts', 'last_index')

    def __init__(self):
        self.parts = {}
        self.last_index = None


class StreamDecoder:
    """Decode one character's stream (module docstring).

    Args:
        character_id: The character whose samples are returned; others are counted.
    """

    def __init__(self, character_id: int = 0):
        """Start with no samples and every count 0."""
        self.character_id = int(character_id)
        self.counts = StreamCounts()
        self._newest = None
        self._missing = set()
        self._pending = {}

    def feed(self, data) -> Optional[StreamSample]:
        """Take one datagram; return the pose sample it completes, if any.

        Returns:
            The sample, or None (another type, an incomplete, late or duplicate sample).

        Raises:
            StreamError: The datagram (or the sample it completes) is malformed; it is counted
                in ``counts.malformed`` and the decoder stays usable.
        """
        self.counts.datagrams += 1
        try:
            return self._feed(data)
        except StreamError:
            self.counts.malformed += 1
            raise

    def _feed(self, data) -> Optional[StreamSample]:
        header = protocol.parse_header(data)
        kind = header.message_type
        if kind not in (protocol.POSE_QUATERNION, protocol.JOINT_ANGLES):
            self.counts.ignored_types[kind] = self.counts.ignored_types.get(kind, 0) + 1
            return None
        if header.character_id != self.character_id:
            self.counts.other_characters += 1
            return None
        payload = self._join(header, memoryview(data)[protocol.HEADER_SIZE:])
        if payload is None:
            return None
        if kind == protocol.JOINT_ANGLES:
            protocol.decode_joint_angles(payload, header)
            self.counts.joint_angle_samples += 1
            return None
        pose = protocol.decode_pose(payload, header)
        if not self._in_order(header.sample_counter):
            return None
        self.counts.samples += 1
        return StreamSample(header.sample_counter, header.time_code_ms, header.character_id,
                            pose)

    def _join(self, header: protocol.Header, payload):
        """The whole payload of the sample once all its datagrams are in, else None."""
        if header.last and header.datagram_index == 0:
            return payload
        key = (header.message_type, header.sample_counter)
        pending = self._pending.get(key)
        if pending is None:
            if len(self._pending) >= MAX_PENDING:
                # The oldest incomplete sample will not complete any more.
                del self._pending[next(iter(self._pending))]
            pending = self._pending[key] = _Pending()
        if header.datagram_index in pending.parts:
            self.counts.duplicates += 1
            return None
        if pending.last_index is not None and header.datagram_index > pending.last_index:
            raise StreamError(f'datagram {header.datagram_index} after the last one '
                              f'({pending.last_index})', message_type=header.message_type,
                              sample_counter=header.sample_counter)
        pending.parts[header.datagram_index] = bytes(payload)
        if header.last:
            pending.last_index = header.datagram_index
        if pending.last_index is None or len(pending.parts) != pending.last_index + 1:
            return None
        del self._pending[key]
        return b''.join(pending.parts[index] for index in range(pending.last_index + 1))

    def _in_order(self, sample: int) -> bool:
        """Count ``sample`` against the newest so far; whether it is new (to be returned)."""
        if self._newest is None:
            self._newest = sample
            return True
        ahead = (sample - self._newest) % _WRAP
        if ahead == 0:
            self.counts.duplicates += 1
            return False
        if ahead <= MAX_GAP:
            self.counts.lost += ahead - 1
            self._missing.update((self._newest + k) % _WRAP
                                 for k in range(max(1, ahead - REORDER_WINDOW), ahead))
            self._newest = sample
            if len(self._missing) > 2 * REORDER_WINDOW:
                self._missing = {s for s in self._missing
                                 if (sample - s) % _WRAP <= REORDER_WINDOW}
            return True
        behind = (self._newest - sample) % _WRAP
        if behind <= REORDER_WINDOW:
            if sample in self._missing:
                self._missing.discard(sample)
                self.counts.lost -= 1
                self.counts.reordered += 1
            else:
                self.counts.duplicates += 1
            return False
        self.counts.restarts += 1
        self._newest = sample
        self._missing.clear()
        return True
