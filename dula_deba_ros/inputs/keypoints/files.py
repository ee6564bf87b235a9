"""Keypoint CSV files: one frame of 3D landmarks per row, read as canonical joint angles.

Columns: ``<landmark>_x``, ``<landmark>_y``, ``<landmark>_z`` for the layout's landmarks (metres,
z up unless the options say otherwise, any heading), an optional ``time_s`` (seconds) and an
optional ``id`` (copied to ``dula-deba assess``'s output). Columns of landmarks the layout does
not use may be left out or empty; any other column is an error. The file is read in chunks, so
memory stays flat with its length; every error names the file, the row (the header is row 0)
and, where one is to blame, the column.
"""
from dataclasses import dataclass
from typing import Iterator, Optional

import numpy as np

from dula_deba_ros.exceptions import InputFileError, KeypointError
from dula_deba_ros.inputs.csv.cells import parse_numbers
from dula_deba_ros.inputs.csv.postures import (
    ID_COLUMN, iter_csv_chunks, PostureTable, TIME_COLUMN)
from dula_deba_ros.inputs.keypoints.angles import keypoint_angles_deg, KeypointOptions

AXES = ('x', 'y', 'z')


@dataclass(frozen=True)
class KeypointRows:
    """Consecutive rows of a keypoint file, as canonical angles.

    Attributes:
        start: 0-based frame number of the first row.
        rows: 1-based file row of each frame, shape (m,), int.
        time_s: ``time_s`` of each frame, shape (m,), or None without the column.
        ids: The ``id`` cells, or None without the column.
        angles_deg: Canonical postures, shape (m, 22), degrees.
    """

    start: int
    rows: np.ndarray
    time_s: Optional[np.ndarray]
    ids: Optional[tuple]
    angles_deg: np.ndarray


class _Header:
    """Where each landmark coordinate, the time and the id are in a file's rows."""

    def __init__(self, source: str, names: list, options: KeypointOptions):
        self.source, self.options = source, options
        plan = options._plan
        landmarks = plan.layout.landmarks
        self.used = set(int(i) for i in plan.used)
        wanted = {f'{name}_{axis}': (k, a) for k, name in enumerate(landmarks)
                  for a, axis in enumerate(AXES)}
        seen = {}
        for position, name in enumerate(names):
            if name in seen:
                raise InputFileError(source, 'duplicate column', row=0, column=name)
            if name not in wanted and name not in (TIME_COLUMN, ID_COLUMN):
                raise InputFileError(source, f'unknown column for layout {options.layout} '
                                     '(expected <landmark>_x, _y, _z, time_s, id)', row=0,
                                     column=name)
            seen[name] = position
        for column, (k, _) in wanted.items():
            if k in self.used and column not in seen:
                raise InputFileError(source, f'missing column: layout {options.layout} uses '
                                     f'landmark {landmarks[k]!r}', row=0, column=column)
        self.coordinates = [(seen[c], k, a, c) for c, (k, a) in wanted.items() if c in seen]
        self.time_index = seen.get(TIME_COLUMN)
        self.id_index = seen.get(ID_COLUMN)
        self.size = len(landmarks)

    def parse(self, start: int, records: list) -> KeypointRows:
        """Parse ``(row, cells)`` records into canonical angles."""
        if not records:
            raise InputFileError(self.source, 'no frames: the file has a header only')
        rows = np.array([row for row, _ in records], dtype=int)
        points = np.full((len(records), self.size, 3), np.nan)
        for position, k, a, column in self.coordinates:
            cells = [cells[position] for _, cells in records]
            values = self._numbers(cells, rows, column, required=k in self.used)
            points[:, k, a] = values
        time_s = None
        if self.time_index is not None:
            time_s, problems = parse_numbers([cells[self.time_index] for _, cells in records])
            if problems:
                index, reason = problems[0]
                raise InputFileError(self.source, reason, row=int(rows[index]),
                                     column=TIME_COLUMN)
        ids = (tuple(cells[self.id_index] for _, cells in records)
               if self.id_index is not None else None)
        try:
            angles = keypoint_angles_deg(points, self.options)
        except KeypointError as error:
            raise InputFileError(self.source, error.reason,
                                 row=int(rows[error.frame or 0])) from None
        return KeypointRows(start, rows, time_s, ids, angles)

    def _numbers(self, cells: list, rows: np.ndarray, column: str, required: bool):
        """One coordinate column; empty cells are NaN, which a used landmark may not be."""
        values, problems = parse_numbers(cells)
        for index, reason in problems:
            if reason.startswith('not a number'):
                raise InputFileError(self.source, reason, row=int(rows[index]), column=column)
        if required and problems:
            raise InputFileError(self.source, 'empty, NaN or infinite, and the layout uses '
                                 'this landmark', row=int(rows[problems[0][0]]), column=column)
        return values


def iter_keypoint_rows(path, options: KeypointOptions, *,
                       chunk_size: int = 4096) -> Iterator[KeypointRows]:
    """Stream a keypoint CSV file (module docstring) in chunks of ``chunk_size`` frames.

    Raises:
        InputFileError: The file is missing, not CSV, has a bad header, a bad cell or a bad
            frame (the message names file, row and column), or has no frames.
        JointError: The layout cannot determine a joint that ``options`` does not name neutral.
    """
    options.check_determined()
    yield from iter_csv_chunks(path, chunk_size, lambda names: _Header(str(path), names, options),
                               what='frames')


def read_keypoint_file(path, options: KeypointOptions):
    """Read a whole keypoint file as a posture table (``dula-deba assess --keypoints``).

    Returns:
        A :class:`~dula_deba_ros.inputs.csv.postures.PostureTable` (no task columns).
    """
    parts = list(iter_keypoint_rows(path, options))
    ids = parts[0].ids
    return PostureTable(
        source=str(path), rows=np.concatenate([p.rows for p in parts]),
        ids=None if ids is None else tuple(i for p in parts for i in p.ids),
        angles_deg=np.concatenate([p.angles_deg for p in parts]), task_columns={})
