"""JointState messages of a ROS 2 bag as chunks of canonical postures, streamed (rosbags, no ROS).

Each distinct joint-name list is checked once, by
:func:`~dula_deba_ros.inputs.joint_state.canonical_posture` (the check the nodes make), and then
mapped for a whole chunk at once, as a file's joint columns are
(:meth:`~dula_deba_ros.inputs.joint_columns.JointColumns.to_canonical_deg`).
"""
from typing import Iterator

import numpy as np

from dula_deba_ros.ergonomics.joints import NUM_JOINTS
from dula_deba_ros.exceptions import InputFileError, JointError
from dula_deba_ros.inputs import progress_bar
from dula_deba_ros.inputs.bags.files import (
    bag_connections, joint_state_messages, qualified_topic)
from dula_deba_ros.inputs.joint_columns import JointColumns
from dula_deba_ros.inputs.joint_state import canonical_posture


class _Chunk:
    """Messages gathered for one chunk: times and (name-list key, positions) per message."""

    def __init__(self, path: str, neutral: tuple):
        self.path, self.neutral = path, neutral
        self.layouts = {}
        self.clear()

    def clear(self):
        self.times, self.keys, self.positions, self.indices = [], [], [], []

    def add(self, index: int, where: str, msg, position: np.ndarray, timestamp_ns: int):
        names = tuple(msg.name)
        if names not in self.layouts:
            try:
                _, name_set = canonical_posture(names, np.zeros(len(names)),
                                                neutral=self.neutral)
            except JointError as error:
                raise InputFileError(self.path, f'{where}: {error}') from None
            self.layouts[names] = JointColumns(names, name_set == 'human', self.neutral)
        stamp = msg.header.stamp
        stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        self.times.append((stamp_ns or timestamp_ns) * 1e-9)
        self.keys.append(names)
        self.positions.append(position)
        self.indices.append(index)

    def angles_deg(self, topic: str) -> np.ndarray:
        """The chunk's postures, shape (m, 22), degrees; raises on a non-finite position."""
        groups = {}
        for row, names in enumerate(self.keys):
            groups.setdefault(names, []).append(row)
        out = np.zeros((len(self.keys), NUM_JOINTS))
        for names, rows in groups.items():
            positions = np.stack([self.positions[r] for r in rows])
            bad = ~np.isfinite(positions)
            if bad.any():
                row, column = np.argwhere(bad)[0]
                raise InputFileError(self.path, f'message {self.indices[rows[row]]} on {topic}: '
                                     f'position of {names[column]} is not finite '
                                     f'({positions[row, column]})')
            out[rows] = self.layouts[names].to_canonical_deg(
                {n: positions[:, j] for j, n in enumerate(names)}, len(rows), radians=True)
        return out


def iter_bag_chunks(path, options) -> Iterator[tuple]:
    """Stream a bag's JointState topic in chunks.

    Args:
        path: A bag directory or storage file.
        options: A :class:`~dula_deba_ros.inputs.sources.SourceOptions` (chunk size, topic,
            neutral joints, progress).

    Yields:
        ``(start, time_s, angles_deg)``: 0-based number of the chunk's first message; times,
        shape (m,), seconds (header stamps, else bag times); postures, shape (m, 22), degrees.

    Raises:
        InputFileError: The topic is missing, empty or not JointState, a message's names or
            positions are bad (the message is named), or the bag is unreadable.
    """
    topic = qualified_topic(options.topic)
    connections = bag_connections(path) if options.progress else None  # None: not counted
    total = None if connections is None else sum(
        c.msgcount for c in connections if c.topic == topic)
    chunk = _Chunk(str(path), options.neutral)
    start = 0
    with progress_bar(total, 'msg', path, options.progress) as bar:
        for index, where, timestamp_ns, msg, position in joint_state_messages(path, topic):
            chunk.add(index, where, msg, position, timestamp_ns)
            if len(chunk.keys) == options.chunk_size:
                yield start, np.array(chunk.times), chunk.angles_deg(topic)
                bar.update(len(chunk.keys))
                start += len(chunk.keys)
                chunk.clear()
        if chunk.keys:
            yield start, np.array(chunk.times), chunk.angles_deg(topic)
            bar.update(len(chunk.keys))
