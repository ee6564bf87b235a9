"""Recordings as a stream of chunks of canonical postures: MVNX files, ROS 2 bags, CSV files.

Every reader yields :class:`RecordingChunk` in recording order and holds one chunk at a time,
so memory stays flat with the recording's length. Angles are as recorded, never clipped to a
range of motion (the report counts the frames outside). Joints named neutral are 0 in every
frame and need not be in the input.

* MVNX (``.mvnx``): :func:`~dula_deba_ros.inputs.mvnx.reader.iter_mvnx_frames`; times from
  the first data frame.
* Bags (a directory with ``metadata.yaml``, or a ``.mcap``/``.db3`` file):
  ``sensor_msgs/msg/JointState`` on one topic, canonical or human model joint names, radians;
  times are the header stamps (the bag time where a stamp is zero).
* CSV (``.csv``): posture rows as :mod:`~dula_deba_ros.inputs.csv.postures` reads them (canonical
  joints in degrees, or radians with ``radians``; human model joints; task parameter columns;
  ``id``), plus an optional ``time_s`` column; without it, times are ``frame / rate_hz``.
"""
from dataclasses import dataclass, field
import pathlib
from typing import Iterator, Mapping, Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, RangeOfMotion
from dula_deba_ros.exceptions import ConfigError, InputFileError, InputFileErrorGroup
from dula_deba_ros.inputs.csv.cells import parse_numbers
from dula_deba_ros.inputs.csv.postures import (
    iter_csv_chunks, parse_posture_records, TIME_COLUMN)
from dula_deba_ros.inputs.joint_columns import check_neutral

KINDS = ('mvnx', 'bag', 'csv')
DEFAULT_TOPIC = 'human/joint_states'
# The report scores angles as recorded; this range lets the CSV reader accept any finite value.
UNBOUNDED = RangeOfMotion({name: (-1e9, 1e9) for name in CANONICAL_JOINTS})


@dataclass(frozen=True)
class SourceOptions:
    """How to read a recording.

    Attributes:
        chunk_size: Frames per chunk.
        topic: Bags: the JointState topic.
        neutral: Joints (canonical, or human model names) scored at 0, present or not.
        radians: CSV: canonical joint columns are radians.
        rate_hz: CSV without a ``time_s`` column: frame rate for the times (default 1 Hz,
            so times are frame numbers).
        trunk_reference: MVNX: ``'vertical'`` or ``'pelvis'``.
        shoulder_reference: MVNX: ``'trunk'`` or ``'shoulder_segment'``.
        progress: Show a tqdm bar on stderr.
        keypoints_layout: CSV: the file holds 3D keypoints of this layout (``mediapipe33``,
            ...; :mod:`~dula_deba_ros.inputs.keypoints.files`), not joint angles.
    """

    chunk_size: int = 4096
    topic: str = DEFAULT_TOPIC
    neutral: tuple = ()
    radians: bool = False
    rate_hz: Optional[float] = None
    trunk_reference: str = 'vertical'
    shoulder_reference: str = 'trunk'
    progress: bool = False
    keypoints_layout: Optional[str] = None

    def __post_init__(self):
        """Validate the chunk size and rate; map neutral joints to canonical names."""
        if int(self.chunk_size) < 1:
            raise ConfigError(f'chunk_size must be at least 1, got {self.chunk_size}')
        if self.rate_hz is not None and not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ConfigError(f'rate_hz must be a positive number, got {self.rate_hz}')
        object.__setattr__(self, 'neutral', check_neutral(tuple(self.neutral)))


@dataclass(frozen=True)
class RecordingChunk:
    """Consecutive frames of a recording.

    Attributes:
        start: 0-based frame number of the first row.
        time_s: Frame times as recorded, shape (m,), seconds.
        angles_deg: Canonical postures, shape (m, 22), degrees.
        task_columns: CSV task parameter name to per-frame values, shape (m,); else empty.
    """

    start: int
    time_s: np.ndarray
    angles_deg: np.ndarray
    task_columns: Mapping[str, np.ndarray] = field(default_factory=dict)


def recording_kind(path) -> str:
    """Return ``'mvnx'``, ``'bag'`` or ``'csv'`` for a recording path.

    Raises:
        InputFileError: The path does not exist or is of no known kind.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise InputFileError(str(path), 'no such file or directory')
    if path.is_dir():
        if (path / 'metadata.yaml').is_file() or any(path.glob('*.mcap')) or any(
                path.glob('*.db3')):
            return 'bag'
        raise InputFileError(str(path), 'a directory without metadata.yaml, .mcap or .db3 '
                             'files is not a bag')
    suffix = path.suffix.lower()
    kinds = {'.mvnx': 'mvnx', '.csv': 'csv', '.mcap': 'bag', '.db3': 'bag'}
    if suffix not in kinds:
        raise InputFileError(str(path), f'unknown recording type {suffix or "(no suffix)"!r}; '
                             'expected .mvnx, .csv, or a bag (directory, .mcap or .db3)')
    return kinds[suffix]


def _neutralized(angles_deg: np.ndarray, neutral: tuple) -> np.ndarray:
    if neutral:
        angles_deg[:, [JOINT_INDEX[name] for name in neutral]] = 0.0
    return angles_deg


def iter_recording(path, options: SourceOptions = SourceOptions(), *,
                   kind: Optional[str] = None) -> Iterator[RecordingChunk]:
    """Stream a recording in chunks of frames.

    Args:
        path: The recording.
        options: How to read it.
        kind: ``'mvnx'``, ``'bag'`` or ``'csv'``; by default from the path.

    Yields:
        :class:`RecordingChunk` in recording order.

    Raises:
        InputFileError: The recording is missing, of no known kind, malformed, truncated or
            empty; the message names the file and the frame, message or row.
    """
    kind = kind or recording_kind(path)
    if kind not in KINDS:
        raise ConfigError(f'recording kind {kind!r} is not one of {KINDS}')
    if kind == 'mvnx':
        from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_frames
        for chunk in iter_mvnx_frames(path, options.chunk_size,
                                      trunk_reference=options.trunk_reference,
                                      shoulder_reference=options.shoulder_reference,
                                      progress=options.progress):
            yield RecordingChunk(chunk.start, chunk.time_s,
                                 _neutralized(chunk.angles_deg, options.neutral))
    elif kind == 'bag':
        from dula_deba_ros.inputs.bags.chunks import iter_bag_chunks
        for start, time_s, angles_deg in iter_bag_chunks(path, options):
            yield RecordingChunk(start, time_s, _neutralized(angles_deg, options.neutral))
    elif options.keypoints_layout is not None:
        yield from _keypoint_chunks(path, options)
    else:
        yield from iter_csv_chunks(path, options.chunk_size,
                                   lambda header: _CsvChunker(path, options, header),
                                   what='postures', progress=options.progress)


def _keypoint_chunks(path, options: SourceOptions) -> Iterator[RecordingChunk]:
    """Stream a keypoint CSV file as canonical chunks; times as for posture CSV files."""
    from dula_deba_ros.inputs.keypoints.files import iter_keypoint_rows, KeypointOptions
    keypoints = KeypointOptions(options.keypoints_layout, neutral=options.neutral)
    for part in iter_keypoint_rows(path, keypoints, chunk_size=int(options.chunk_size)):
        time_s = part.time_s
        if time_s is None:
            time_s = (part.start + np.arange(len(part.rows))) / (options.rate_hz or 1.0)
        yield RecordingChunk(part.start, time_s, part.angles_deg)


def _remapped(error: InputFileError, rows: list) -> InputFileError:
    """The error with chunk rows (1-based) turned back into file rows."""
    if isinstance(error, InputFileErrorGroup):
        return InputFileErrorGroup([_remapped(e, rows) for e in error.errors], total=error.total)
    row = error.row
    if row is not None and 1 <= row <= len(rows):
        row = rows[row - 1]
    return InputFileError(error.path, error.reason, row=row, column=error.column)


class _CsvChunker:
    """Cuts a posture CSV file into chunks the posture reader parses, with file row numbers."""

    def __init__(self, path, options: SourceOptions, header: list):
        self.options, self.source = options, str(path)
        times = [i for i, name in enumerate(header) if name == TIME_COLUMN]
        if len(times) > 1:
            raise InputFileError(self.source, 'duplicate column', row=0, column=TIME_COLUMN)
        self.time_index = times[0] if times else None
        self.header = [n for i, n in enumerate(header) if i != self.time_index]

    def parse(self, start: int, records: list) -> RecordingChunk:
        """Parse ``(row, cells)`` records (non-blank, right length) into a chunk."""
        rows = [row for row, _ in records]
        t = self.time_index
        cells = [self.header] + [
            cells if t is None else cells[:t] + cells[t + 1:] for _, cells in records]
        try:
            table = parse_posture_records(cells, self.source, radians=self.options.radians,
                                          neutral=self.options.neutral,
                                          range_of_motion=UNBOUNDED)
        except InputFileError as error:
            raise _remapped(error, rows) from None
        if t is None:
            time_s = (start + np.arange(len(rows))) / (self.options.rate_hz or 1.0)
        else:
            time_s, problems = parse_numbers([cells[t] for _, cells in records])
            if problems:
                index, reason = problems[0]
                raise InputFileError(self.source, reason, row=rows[index], column=TIME_COLUMN)
        return RecordingChunk(start, time_s, _neutralized(table.angles_deg,
                                                          self.options.neutral),
                              dict(table.task_columns))
