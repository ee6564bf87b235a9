"""Bags that survive their recorder: a writer that flushes on a period, and the recovery.

:class:`BagWriter` writes a rosbag2 directory (mcap or sqlite3, rosbags' storages) message by
message and makes what it holds durable every ``flush_period_s`` (the flush policy of
``bag_record``):

* mcap: the pending chunk is closed (chunk record and its message indexes written) and the
  file flushed to the operating system; a chunk is also closed at rosbags' 1 MiB;
* sqlite3: the transaction is committed;
* both: ``metadata.yaml`` is rewritten for what is durable (topics, counts, times).

A process killed with SIGKILL leaves every message written more than one period before the
kill: an sqlite3 bag that rosbags and ``ros2 bag`` read as it is, and an MCAP file without its
summary and footer. :func:`recover_bag` (``dula-deba recover``) cuts such a file after its last
whole record and closes it with a data-end record and a footer without summary (the MCAP
specification allows it; readers scan the file), and rewrites ``metadata.yaml`` from the
storage files; :func:`~dula_deba_ros.inputs.bags.files.read_messages` reads an unclosed bag
without changing it. Closing the writer (Ctrl-C, SIGTERM, the end) writes the whole bag.
"""
from dataclasses import dataclass
import io
import pathlib
import sqlite3
import time

from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter
from ruamel.yaml import YAML

from dula_deba_ros.exceptions import check_positive, InputFileError
from dula_deba_ros.inputs.bags.files import (
    close_mcap, connect, new_writer, qualified_topic, unclosed_end)


def _metadata(files: list, storage_id: str, connections: list, counts: dict,
              start_ns: int, end_ns: int) -> str:
    """``metadata.yaml`` text (rosbag2 format 9), as rosbags' Writer writes it at its close."""
    count = sum(counts.values())
    start_ns = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    info = {
        'version': 9, 'storage_identifier': storage_id, 'relative_file_paths': files,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start_ns}, 'message_count': count,
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': c.topic, 'type': c.msgtype,
                'serialization_format': c.ext.serialization_format,
                'offered_qos_profiles': dump_qos_v9(c.ext.offered_qos_profiles),
                'type_description_hash': c.digest},
            'message_count': counts.get(c.id, 0)} for c in connections],
        'compression_format': '', 'compression_mode': '',
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start_ns},
                   'duration': {'nanoseconds': duration}, 'message_count': count}
                  for name in files],
        'custom_data': None, 'ros_distro': 'rosbags'}
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    text = io.StringIO()
    yaml.dump({'rosbag2_bagfile_information': info}, text)
    return text.getvalue()


def _replace_metadata(bag: pathlib.Path, text: str) -> None:
    """Write ``metadata.yaml`` atomically (a kill leaves the old one or the new one)."""
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(text, 'utf8')
    tmp.replace(bag / 'metadata.yaml')


class BagWriter:
    """Write CDR messages to a new bag, durable every ``flush_period_s``.

    Args:
        path: The bag directory to create; it must not exist.
        storage: ``'mcap'`` or ``'sqlite3'``.
        flush_period_s: Longest time a written message stays only in memory, s (> 0).

    Raises:
        FileExistsError: ``path`` exists.
        ConfigError: Unknown storage or a period <= 0.
    """

    def __init__(self, path, *, storage: str = 'mcap', flush_period_s: float = 0.5):
        """Create the bag directory and its storage file."""
        check_positive('flush_period_s', flush_period_s)
        self.path, self.flush_period_s = pathlib.Path(path), flush_period_s
        self._writer = new_writer(self.path, storage)
        self._writer.open()
        self._connections = {}
        self._flushed_at = time.monotonic()
        self._unflushed = 0
        self.written = 0  # messages handed to the storage
        self.durable = 0  # of which flushed

    def write(self, topic: str, timestamp_ns: int, msgtype: str, data: bytes) -> None:
        """Write one message's CDR bytes; flush when the period has passed.

        Raises:
            ConfigError: Unknown message type or a negative timestamp (naming the topic).
        """
        topic = qualified_topic(topic)
        connection = connect(self._writer, self._connections, topic, msgtype, timestamp_ns,
                             topic)
        self._writer.write(connection, int(timestamp_ns), data)
        self.written += 1
        self._unflushed += 1
        self.flush_if_due()

    def flush_if_due(self) -> None:
        """Flush if ``flush_period_s`` has passed since the last flush (call it when idle)."""
        if time.monotonic() - self._flushed_at >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Make every message written so far durable; rewrite ``metadata.yaml``."""
        self._flushed_at = time.monotonic()
        if not self._unflushed:
            return
        storage = self._writer.storage
        if isinstance(storage, McapWriter):
            if any(storage.chunk.msgs.values()):
                storage.close_chunk()
            storage.bio.flush()
        else:
            storage.conn.commit()
        writer = self._writer
        _replace_metadata(self.path, _metadata(
            [storage.path.name], writer.storage_plugin.name.lower(), writer.connections,
            writer.counts, writer.min_timestamp, writer.max_timestamp))
        self.durable, self._unflushed = self.written, 0

    def close(self) -> None:
        """Write the whole bag (MCAP summary and footer, final ``metadata.yaml``)."""
        if self._writer.storage is not None:
            self._writer.close()
            self.durable = self.written

    def __enter__(self) -> 'BagWriter':
        """Use as a context manager: closed at the end."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the bag."""
        self.close()


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_bag` did.

    Attributes:
        bag: The bag directory.
        closed_files: MCAP files that had no footer and were closed.
        dropped_bytes: Bytes cut after the last whole record (an unfinished write).
        messages: Messages in the bag afterwards.
    """

    bag: pathlib.Path
    closed_files: tuple
    dropped_bytes: int
    messages: int


def recover_bag(path) -> Recovery:
    """Make a bag whose recorder was killed whole again, in place.

    Each ``.mcap`` file without a footer is cut after its last whole record and closed (data
    end and footer, no summary); an interrupted sqlite3 transaction is rolled back;
    ``metadata.yaml`` is rewritten from the storage files. A bag that is whole keeps its
    storage files (``metadata.yaml`` rewritten alike).

    Args:
        path: The bag directory.

    Returns:
        What was done, and how many messages the bag holds.

    Raises:
        InputFileError: No bag directory, no storage file, or a file that is not MCAP or
            that rosbags cannot read even after closing.
    """
    bag = pathlib.Path(path)
    if not bag.is_dir():
        raise InputFileError(str(bag), 'no such bag directory')
    mcaps, db3s = sorted(bag.glob('*.mcap')), sorted(bag.glob('*.db3'))
    if not mcaps and not db3s:
        raise InputFileError(str(bag), 'no .mcap or .db3 file in the bag')
    closed, dropped = [], 0
    for mcap in mcaps:
        end = unclosed_end(mcap)
        if end is None:
            continue
        dropped += mcap.stat().st_size - end
        close_mcap(mcap, end)
        closed.append(mcap.name)
    for db3 in db3s:
        # Opening it (not read-only) rolls back a transaction the kill interrupted (a hot
        # journal); rosbags reads the file as immutable and would not.
        connection = sqlite3.connect(db3)
        try:
            check = connection.execute('PRAGMA integrity_check').fetchone()[0]
        except sqlite3.DatabaseError as err:
            raise InputFileError(str(db3), f'damaged database: {err}') from err
        finally:
            connection.close()
        if check != 'ok':
            raise InputFileError(str(db3), f'damaged database: {check}')
    files = mcaps or db3s
    connections, counts, start_ns, end_ns = [], {}, None, 0
    for storage_file in files:
        try:
            with Reader(storage_file) as reader:
                for connection in reader.connections:
                    cid = len(connections) + 1
                    connections.append(connection._replace(id=cid))
                    counts[cid] = connection.msgcount
                if reader.message_count:
                    start_ns = min(reader.start_time, start_ns or reader.start_time)
                    end_ns = max(reader.end_time - 1, end_ns)
        except Exception as err:  # rosbags raises several types for a damaged file
            raise InputFileError(str(storage_file), f'unreadable after closing: {err}') from err
    _replace_metadata(bag, _metadata(
        [f.name for f in files], 'mcap' if mcaps else 'sqlite3', connections, counts,
        start_ns or 0, end_ns))
    return Recovery(bag, tuple(closed), dropped, sum(counts.values()))
