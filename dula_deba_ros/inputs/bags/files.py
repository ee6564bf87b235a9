"""ROS 2 bags (rosbags, no rclpy): write and read JointState recordings and any common message.

Bags are rosbag2 directories (``metadata.yaml`` plus one ``.mcap`` or ``.db3`` file), written in
format version 9 with the ROS 2 Jazzy typestore, so ``ros2 bag`` reads them. Messages are
rosbags dataclasses (``TYPESTORE.types['sensor_msgs/msg/JointState']`` and so on), never rclpy
messages. Topics are stored fully qualified: ``'human/joint_states'`` is ``/human/joint_states``.
Joint positions are radians, as on every ROS interface; times are seconds in the API and
nanoseconds in the bag (the header stamp and the bag timestamp are the same instant).

A bag whose recorder died has no MCAP footer (and often no ``metadata.yaml``); rosbags will not
open it. :func:`read_messages` then reads a copy of the ``.mcap`` file cut after its last whole
record and closed (as ``dula-deba recover`` closes the file itself), so it yields every message
of the complete chunks. A file that ends after a whole record is an unclosed bag (its
recorder was killed between two flushes, :mod:`dula_deba_ros.inputs.bags.recording`): a
warning, and ``dula-deba recover`` closes it in place. A file that ends inside a record is
truncated: :class:`InputFileError` says how many messages were read. An sqlite3 bag without
``metadata.yaml`` is read from its ``.db3`` file.
"""
import logging
import pathlib
import shutil
import struct
import tempfile
from typing import Iterable, Iterator, Optional

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.inputs.bags import CDR_LE, STAMP

_LOG = logging.getLogger(__name__)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
_MCAP_MAGIC = b'\x89MCAP0\r\n'


def qualified_topic(topic: str) -> str:
    """Return ``topic`` with a leading ``/``, as ROS 2 records it."""
    return topic if topic.startswith('/') else '/' + topic


def new_writer(path: pathlib.Path, storage: Optional[str]) -> Writer:
    """A rosbags Writer (format 9) for a new bag, of the storage named or the suffix implies.

    Raises:
        ConfigError: An unknown storage.
        FileExistsError: ``path`` exists.
    """
    if storage is None:
        storage = 'sqlite3' if path.suffix in ('.db3', '.sqlite3') else 'mcap'
    if storage not in STORAGES:
        raise ConfigError(f'storage {storage!r} is not one of {sorted(STORAGES)}')
    if path.exists():
        raise FileExistsError(f'{path}: exists already; not overwriting a bag')
    return Writer(path, version=9, storage_plugin=STORAGES[storage])


def write_messages(path, messages: Iterable[tuple], *,
                   storage: Optional[str] = None) -> pathlib.Path:
    """Write messages of any ROS 2 Jazzy type to a new bag.

    Args:
        path: The bag directory to create; it must not exist.
        messages: ``(topic, timestamp_ns, msgtype, msg)`` tuples, ``msg`` a rosbags message of
            ``msgtype`` (e.g. ``'geometry_msgs/msg/PoseStamped'``).
        storage: ``'mcap'`` or ``'sqlite3'``; by default from the suffix (``.db3``: sqlite3).

    Returns:
        The bag directory.

    Raises:
        FileExistsError: ``path`` exists.
        ConfigError: A message type is unknown, a timestamp negative, or a message does not
            match its type; the message names the message's index and topic.
    """
    path = pathlib.Path(path)
    connections = {}
    with new_writer(path, storage) as writer:
        for index, (topic, timestamp_ns, msgtype, msg) in enumerate(messages):
            topic = qualified_topic(topic)
            where = f'message {index} on {topic}'
            connection = connect(writer, connections, topic, msgtype, timestamp_ns, where)
            try:
                data = TYPESTORE.serialize_cdr(msg, msgtype)
            except Exception as err:  # rosbags raises several types for a bad field
                raise ConfigError(f'{where}: cannot serialize as {msgtype}: {err}') from err
            writer.write(connection, int(timestamp_ns), data)
    return path


def connect(writer: Writer, connections: dict, topic: str, msgtype: str, timestamp_ns: int,
            where: str):
    """The writer's connection for ``(topic, msgtype)`` in ``connections``, added at first use.

    Raises ConfigError, naming ``where``, for an unknown type or a negative timestamp.
    """
    if (topic, msgtype) not in connections:
        if msgtype not in TYPESTORE.types:
            raise ConfigError(f'{where}: unknown message type {msgtype!r}')
        connections[topic, msgtype] = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
    if int(timestamp_ns) < 0:
        raise ConfigError(f'{where}: negative timestamp {timestamp_ns} ns')
    return connections[topic, msgtype]


def write_joint_states(path, time_s, names, positions_rad, *, topic: str = 'human/joint_states',
                       frame_id: str = '', storage: Optional[str] = None) -> pathlib.Path:
    """Write a trajectory of joint positions as ``sensor_msgs/msg/JointState`` messages.

    Args:
        path: The bag directory to create.
        time_s: Times, shape (n,), seconds (>= 0), used for the header stamp and bag time.
        names: Joint names, length k, unique.
        positions_rad: Positions, shape (n, k), radians.
        topic: The topic.
        frame_id: The header's frame_id.
        storage: ``'mcap'`` or ``'sqlite3'``; by default from the suffix.

    Returns:
        The bag directory.

    Raises:
        ConfigError: Shapes disagree, names repeat, or a value is not finite or negative time.
    """
    time_s = np.asarray(time_s, dtype=float)
    positions_rad = np.asarray(positions_rad, dtype=float)
    names = [str(name) for name in names]
    if time_s.ndim != 1:
        raise ConfigError(f'time_s must have shape (n,), got {time_s.shape}')
    if positions_rad.shape != (len(time_s), len(names)):
        raise ConfigError(f'positions_rad has shape {positions_rad.shape}, expected '
                          f'({len(time_s)}, {len(names)}) from time_s and names')
    if len(set(names)) != len(names):
        raise ConfigError(f'joint names repeat: {names}')
    if not (np.all(np.isfinite(time_s)) and np.all(time_s >= 0)):
        raise ConfigError('time_s must be finite and >= 0')
    if not np.all(np.isfinite(positions_rad)):
        row = int(np.flatnonzero(~np.isfinite(positions_rad).all(axis=1))[0])
        raise ConfigError(f'positions_rad row {row} is not finite')
    stamps_ns = np.round(time_s * 1e9).astype(np.int64).tolist()
    return write_messages(path, ((topic, stamp_ns, JOINT_STATE,
                                  joint_state(stamp_ns, names, row.copy(), frame_id))
                                 for stamp_ns, row in zip(stamps_ns, positions_rad)),
                          storage=storage)


def joint_state(stamp_ns: int, names: list, position_rad, frame_id: str = ''):
    """A ``sensor_msgs/msg/JointState`` stamped ``stamp_ns`` (>= 0), no velocities or efforts."""
    types = TYPESTORE.types
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return types[JOINT_STATE](
        header=types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id=frame_id),
        name=names, position=position_rad, velocity=np.zeros(0), effort=np.zeros(0))


def bag_connections(path) -> Optional[list]:
    """The connections (topic, msgtype, msgcount) of a bag rosbags opens, else None.

    A damaged bag (no footer, no ``metadata.yaml``) is left to :func:`read_messages`, which
    reads what it can and says what is wrong.
    """
    try:
        with AnyReader([pathlib.Path(path)], default_typestore=TYPESTORE) as reader:
            return list(reader.connections)  # closing the reader empties its list
    except Exception:  # rosbags raises several types for a damaged bag
        return None


def read_messages(path, topics: Optional[Iterable[str]] = None) -> Iterator[tuple]:
    """Iterate over a bag's messages in time order.

    Args:
        path: A bag directory, or a single ``.mcap`` or ``.db3`` file.
        topics: Topics to read (all when None); each must be in the bag.

    Yields:
        ``(topic, timestamp_ns, msgtype, msg)``, ``msg`` a deserialized rosbags message.

    Raises:
        InputFileError: The bag is missing, lacks a topic asked for, or is truncated or
            unreadable; the messages read before the failure are yielded first, and the
            message says how many there were.
    """
    path = pathlib.Path(path)
    wanted = None if topics is None else {qualified_topic(t) for t in topics}
    if not path.exists():
        raise InputFileError(str(path), 'no such bag')
    try:
        reader = AnyReader([path], default_typestore=TYPESTORE)
        reader.open()
    except Exception as err:  # rosbags raises several types for a damaged bag
        mcaps = [path] if path.suffix == '.mcap' else sorted(path.glob('*.mcap'))
        db3s = [] if mcaps or not path.is_dir() else sorted(path.glob('*.db3'))
        if len(db3s) == 1 and not (path / 'metadata.yaml').exists():
            _LOG.warning('%s: no metadata.yaml; reading %s', path, db3s[0].name)
            yield from read_messages(db3s[0], topics)
            return
        if not mcaps:
            raise InputFileError(str(path), f'unreadable bag (0 messages read): {err}') from err
        _LOG.warning('%s: rosbags cannot open it (%s); reading %s', path, err, mcaps)
        yield from _read_unclosed(path, mcaps, wanted, err)
        return
    try:
        yield from _read_open(path, reader, wanted)
    finally:
        reader.close()


def _read_open(path: pathlib.Path, reader: AnyReader, wanted) -> Iterator[tuple]:
    """Yield the messages of an open reader, return their count; a failure: InputFileError."""
    present = {c.topic for c in reader.connections}
    if wanted is not None and not wanted <= present:
        raise InputFileError(str(path), f'no topic {sorted(wanted - present)}; the bag has '
                             f'{sorted(present)}')
    connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
    count = 0
    stream = reader.messages(connections=connections)
    joint_states = JointStateDecoder(reader.deserialize)
    while True:
        try:
            connection, timestamp_ns, raw = next(stream)
            if connection.msgtype == JOINT_STATE:
                msg = joint_states(raw)
            else:
                msg = reader.deserialize(raw, connection.msgtype)
        except StopIteration:
            return count
        except Exception as err:  # any failure of the storage or decoder
            raise InputFileError(str(path), f'unreadable after {count} messages: '
                                 f'{err}') from err
        yield connection.topic, timestamp_ns, connection.msgtype, msg
        count += 1


_ARRAYS = ('position', 'velocity', 'effort')


class _Layout:
    """Where the fields of JointState CDR bytes of one layout lie, checked against rosbags.

    ``fixed``: (start, bytes) of everything but the stamp and the float arrays (lengths,
    names, padding); a message with the same length and these bytes has the same names,
    frame id and array lengths, and its floats at ``arrays`` (offset, count each).
    """

    def __init__(self, raw: bytes, frame_id: str, names: list, arrays: list, end: int):
        self.frame_id, self.names, self.arrays = frame_id, names, arrays
        cuts = [(0, 4), (12, arrays[0][0])]
        for (offset, count), (following, _) in zip(arrays, arrays[1:] + [(end, 0)]):
            cuts.append((offset + 8 * count, following))
        cuts.append((end, len(raw)))
        self.fixed = [(a, raw[a:b]) for a, b in cuts if b > a]

    @classmethod
    def of(cls, raw: bytes, msg) -> Optional['_Layout']:
        """The layout of ``raw`` if parsing it gives exactly ``msg`` (rosbags' decoding)."""
        if raw[:4] != CDR_LE:
            return None
        for pad_empty in (True, False):
            try:
                layout = cls._parse(raw, pad_empty)
            except (struct.error, UnicodeDecodeError, ValueError):
                continue
            if layout is not None and layout._decodes_as(raw, msg):
                # rosbags' classes for this reader (it may build its own from the bag).
                layout.types = type(msg), type(msg.header), type(msg.header.stamp)
                return layout
        return None

    @classmethod
    def _parse(cls, raw: bytes, pad_empty: bool) -> Optional['_Layout']:
        """Parse by the CDR rules (alignment from the byte after the encapsulation header)."""
        def align(at, size):
            return 4 + -(-(at - 4) // size) * size

        def string(at):
            at = align(at, 4)
            (length,) = struct.unpack_from('<I', raw, at)
            if length < 1 or raw[at + 3 + length] != 0:
                raise ValueError('not a CDR string')
            return raw[at + 4:at + 3 + length].decode('utf-8'), at + 4 + length

        frame_id, at = string(12)
        at = align(at, 4)
        (count,) = struct.unpack_from('<I', raw, at)
        at += 4
        names = []
        for _ in range(count):
            name, at = string(at)
            names.append(name)
        arrays = []
        for _ in _ARRAYS:
            at = align(at, 4)
            (count,) = struct.unpack_from('<I', raw, at)
            at += 4
            if count or pad_empty:
                at = align(at, 8)
            arrays.append((at, count))
            at += 8 * count
        return cls(raw, frame_id, names, arrays, at) if at <= len(raw) else None

    def _decodes_as(self, raw: bytes, msg) -> bool:
        stamp = STAMP.unpack_from(raw, 4)
        if (stamp != (msg.header.stamp.sec, msg.header.stamp.nanosec)
                or self.frame_id != msg.header.frame_id or self.names != list(msg.name)):
            return False
        return all(
            np.asarray(getattr(msg, field)).dtype == np.float64
            and np.asarray(getattr(msg, field)).tobytes() == raw[at:at + 8 * count]
            for field, (at, count) in zip(_ARRAYS, self.arrays))

    def matches(self, raw: bytes) -> bool:
        """Whether ``raw`` (of this layout's length) has this layout."""
        return all(raw.startswith(part, at) for at, part in self.fixed)

    def decode(self, raw: bytes):
        """The message, as rosbags decodes it (arrays as read-only views of ``raw``)."""
        joint_state, header, time = self.types
        sec, nanosec = STAMP.unpack_from(raw, 4)
        arrays = [np.frombuffer(raw, dtype=np.float64, count=count, offset=at)
                  for at, count in self.arrays]
        return joint_state(header=header(stamp=time(sec=sec, nanosec=nanosec),
                                         frame_id=self.frame_id),
                           name=list(self.names), position=arrays[0], velocity=arrays[1],
                           effort=arrays[2])


class JointStateDecoder:
    """Decodes ``sensor_msgs/msg/JointState`` CDR bytes as rosbags does, fast when they repeat.

    rosbags' generated decoder takes some 35 microseconds a message. A recording's messages
    mostly share one layout (the same frame id and joint names): the first message of each
    length is decoded by rosbags and parsed here; where the two agree, later messages of that
    length whose every byte but the stamp and the float values is the same are decoded by
    slicing (the same values and types). Anything else goes to rosbags.

    Args:
        deserialize: rosbags' ``deserialize(raw, msgtype)``.
    """

    MOST = 16  # most layouts kept

    def __init__(self, deserialize):
        """Start with no layouts."""
        self.deserialize = deserialize
        self.layouts = {}
        self.sliced = 0  # messages decoded by slicing

    def __call__(self, raw: bytes):
        """Decode one message."""
        if not isinstance(raw, bytes):
            raw = bytes(raw)
        layout = self.layouts.get(len(raw))
        if layout is not None and layout.matches(raw):
            self.sliced += 1
            return layout.decode(raw)
        msg = self.deserialize(raw, JOINT_STATE)
        if len(raw) not in self.layouts and len(self.layouts) < self.MOST:
            # Learnt once per length; None: messages of this length all go to rosbags.
            self.layouts[len(raw)] = _Layout.of(raw, msg)
        return msg


def joint_state_messages(path, topic: str) -> Iterator[tuple]:
    """Yield ``(index, where, timestamp_ns, msg, position)`` of a JointState topic, checked.

    ``where`` names the message for errors (``'message 3 on /human/joint_states'``);
    ``position`` is float, one per name. InputFileError: the topic is missing, empty or not
    JointState, a message's position count disagrees with its names, or the bag is unreadable.
    """
    index = -1
    for index, (name, timestamp_ns, msgtype, msg) in enumerate(read_messages(path, [topic])):
        where = f'message {index} on {name}'
        if msgtype != JOINT_STATE:
            raise InputFileError(str(path), f'{where} is {msgtype}, not {JOINT_STATE}')
        position = np.asarray(msg.position, dtype=float)
        if len(position) != len(msg.name):
            raise InputFileError(str(path), f'{where}: {len(msg.name)} names but '
                                 f'{len(position)} positions')
        yield index, where, timestamp_ns, msg, position
    if index < 0:
        raise InputFileError(str(path), f'topic {qualified_topic(topic)} has no messages')


def read_joint_states(path, topic: str = 'human/joint_states') -> tuple:
    """Read a topic of ``sensor_msgs/msg/JointState`` into arrays.

    Args:
        path: A bag directory or storage file.
        topic: The topic.

    Returns:
        ``(time_s, names, positions)``: header stamps, shape (n,), seconds; the joint names of
        the first message (a tuple, length k); positions, shape (n, k), radians, each message
        reordered to those names.

    Raises:
        InputFileError: The topic is missing, empty or not JointState, a message's names or
            position count disagree with the first message, or the bag is unreadable.
    """
    times, rows, names = [], [], None
    for _, where, _, msg, position in joint_state_messages(path, topic):
        if names is None:
            names = tuple(msg.name)
        elif tuple(msg.name) != names:
            if sorted(msg.name) != sorted(names):
                raise InputFileError(str(path), f'{where}: joint names {list(msg.name)} differ '
                                     f"from the first message's {list(names)}")
            position = position[[list(msg.name).index(n) for n in names]]
        times.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        rows.append(position)
    return np.array(times), names, np.stack(rows)


# The closing records of an MCAP file without summary: DataEnd (crc 0), then the Footer
# (summary start 0, summary offset start 0, crc 0) and the magic (MCAP spec, "Footer").
_DATA_END = b'\x0f' + (4).to_bytes(8, 'little') + bytes(4)
_FOOTER = b'\x02' + (20).to_bytes(8, 'little') + bytes(20) + _MCAP_MAGIC


def unclosed_end(mcap: pathlib.Path) -> Optional[int]:
    """Where the last whole record of an MCAP file without footer ends; None if it is closed.

    Only the records' headers are read (opcode, length; each record's content is skipped), so
    a recording of any size costs no memory.

    Args:
        mcap: The ``.mcap`` file.

    Raises:
        InputFileError: The file does not start with the MCAP magic.
    """
    size = mcap.stat().st_size
    with mcap.open('rb') as handle:
        if handle.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
            raise InputFileError(str(mcap), 'not an MCAP file (no magic at its start)')
        if size >= len(_MCAP_MAGIC) + len(_FOOTER):
            handle.seek(size - len(_FOOTER))
            tail = handle.read(len(_FOOTER))  # the footer's opcode and length, then the magic
            if tail[:9] == _FOOTER[:9] and tail.endswith(_MCAP_MAGIC):
                return None
        end = len(_MCAP_MAGIC)  # then records: opcode (1 byte), length (8), content
        while end + 9 <= size:
            handle.seek(end + 1)
            record_end = end + 9 + int.from_bytes(handle.read(8), 'little')
            if record_end > size:
                break
            end = record_end
    return end


def close_mcap(mcap: pathlib.Path, end: int) -> None:
    """Cut an MCAP file after ``end`` (:func:`unclosed_end`) and close it (data end, footer)."""
    with mcap.open('r+b') as handle:
        handle.truncate(end)
        handle.seek(end)
        handle.write(_DATA_END + _FOOTER)


def _read_unclosed(path: pathlib.Path, mcaps, wanted, cause) -> Iterator[tuple]:
    """Yield the messages of MCAP files rosbags cannot open; raise unless they are whole.

    A file without footer (its recorder was stopped) is read from a copy (on disk, in the
    temporary directory) closed as ``dula-deba recover`` closes it: its whole records, then
    the closing records.
    """
    unclosed, cut = [], []
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for mcap in mcaps:
            try:
                end = unclosed_end(mcap)
            except InputFileError as err:
                raise InputFileError(str(path), f'{mcap.name} is not an MCAP file '
                                     f'(0 messages read): {cause}') from err
            if end is None:
                files.append(mcap)
                continue
            (unclosed if end == mcap.stat().st_size else cut).append(mcap.name)
            files.append(pathlib.Path(tmp, mcap.name))
            shutil.copyfile(mcap, files[-1])
            close_mcap(files[-1], end)
        try:
            reader = AnyReader(files, default_typestore=TYPESTORE)
            reader.open()
        except Exception as err:  # rosbags raises several types for a damaged file
            raise InputFileError(str(path), f'damaged bag (0 messages read): {err}') from err
        try:
            count = yield from _read_open(path, reader, wanted)
        finally:
            reader.close()
    if cut:
        raise InputFileError(str(path), f'truncated bag: {count} messages read from the '
                             f'complete MCAP chunks of {", ".join(cut)}') from cause
    if unclosed:
        _LOG.warning('%s: %s was not closed (no footer; its recorder was stopped): read its '
                     '%d messages; `dula-deba recover %s` closes it', path, ', '.join(unclosed),
                     count, path)
