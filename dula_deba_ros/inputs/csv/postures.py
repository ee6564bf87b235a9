"""Posture CSV files: one posture per row; joints, task parameters and an ``id`` as columns.

Joint columns are the canonical joints (degrees, or radians with ``radians=True``) or the
human model's joints (radians, as in the model). Task parameter columns are named as the
:class:`~dula_deba_ros.ergonomics.task.TaskParameters` fields. Every bad cell is reported with
file, row and column; nothing is filled in silently (spec section 1).
"""
import csv
from dataclasses import dataclass
import os
from typing import Callable, Iterable, Iterator, Mapping, Optional, Sequence

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, RangeOfMotion
from dula_deba_ros.exceptions import InputFileError, InputFileErrorGroup
from dula_deba_ros.inputs import progress_bar
from dula_deba_ros.inputs.csv.cells import parse_numbers, TASK_COLUMNS, TaskColumnParser
from dula_deba_ros.inputs.joint_columns import JointColumns

# Errors listed in one report; the count of the rest is given.
MAX_ERRORS = 20
# Radians written with 4 decimals are off by up to 5e-5 rad; a limit is not "outside" by less.
RADIANS_TOLERANCE_DEG = float(np.rad2deg(1e-4))
ID_COLUMN = 'id'
# The optional times of the files read in chunks (recordings, keypoints), seconds.
TIME_COLUMN = 'time_s'


@dataclass(frozen=True)
class PostureTable:
    """The good rows of a posture file, ready to be scored in one vectorized call.

    Attributes:
        source: The file name, for messages.
        rows: 1-based data row of each posture (the header is row 0), shape (N,), int.
        ids: The ``id`` cell of each posture, or None when the file has no ``id`` column.
        angles_deg: Postures, shape (N, 22), degrees, canonical order.
        task_columns: Task parameter name to its per-row values, shape (N,).
        skipped: Errors of the rows left out (lenient reading), at most ``MAX_ERRORS``.
        skipped_rows: 1-based data rows left out, in order.
        skipped_total: How many errors the left-out rows have in all.
    """

    source: str
    rows: np.ndarray
    ids: Optional[tuple[str, ...]]
    angles_deg: np.ndarray
    task_columns: Mapping[str, np.ndarray]
    skipped: tuple[InputFileError, ...] = ()
    skipped_rows: tuple[int, ...] = ()
    skipped_total: int = 0

    def __len__(self) -> int:
        """Return the number of postures."""
        return len(self.rows)


def read_posture_csv(path: str, *, radians: bool = False, neutral: Sequence[str] = (),
                     range_of_motion: Optional[RangeOfMotion] = None,
                     lenient: bool = False) -> PostureTable:
    """Read a posture CSV file.

    Args:
        path: The file.
        radians: Canonical joint columns are radians (human model columns always are).
        neutral: Joints (canonical or human model names) to assume 0 when there is no column.
        range_of_motion: Limits every posture must lie in; default the spec's.
        lenient: Leave bad rows out (listed in ``skipped``) instead of raising.

    Returns:
        The good rows.

    Raises:
        InputFileError: The file cannot be read, or is empty.
        InputFileErrorGroup: Bad header (unknown, duplicate or missing columns), bad cells
            (unless ``lenient``), or no good row at all.
    """
    try:
        with open(path, newline='', encoding='utf-8-sig') as stream:
            return parse_posture_records(
                csv.reader(stream), str(path), radians=radians, neutral=neutral,
                range_of_motion=range_of_motion, lenient=lenient)
    except OSError as error:
        raise InputFileError(str(path), f'cannot read the file: {error.strerror}') from None
    except UnicodeDecodeError as error:
        raise InputFileError(str(path), f'not a UTF-8 text file ({error.reason})') from None


def iter_csv_chunks(path, chunk_size: int, parser_of: Callable, *, what: str,
                    progress: bool = False) -> Iterator:
    """Stream the rows of a CSV file in chunks, each parsed by the parser its header makes.

    A blank line is skipped but keeps its row number (the header is row 0); a row of another
    length than the header is an error. Memory holds one chunk of rows.

    Args:
        path: The file (UTF-8, a byte order mark allowed).
        chunk_size: Rows per chunk (the last may be shorter).
        parser_of: Called with the header's cells (stripped); returns an object whose
            ``parse(start, records)`` turns a chunk (the 0-based number of its first row and
            its ``(row, cells)`` records) into what is yielded.
        what: What the rows hold (``'postures'``, ``'frames'``), for the empty file's error.
        progress: Show a tqdm bar over the file's bytes on stderr.

    Yields:
        The parsed chunks in file order; a file with a header and no rows gives one chunk of
        no records (its parser says what is wrong).

    Raises:
        InputFileError: The file cannot be read, is not UTF-8 CSV, has no header or a row of
            the wrong length; the message names the file and the row.
    """
    source = str(path)
    try:
        stream = open(path, newline='', encoding='utf-8-sig')
    except OSError as error:
        raise InputFileError(source, f'cannot read the file: {error.strerror}') from None
    bar = progress_bar(os.path.getsize(path), 'B', path, progress)
    with stream, bar:
        records = csv.reader(stream)
        try:
            header = _header(records, source, what)
            parser = parser_of(header)
            start, pending = 0, []
            for row, cells in enumerate(records, start=1):
                if not any(c.strip() for c in cells):
                    continue
                if len(cells) != len(header):
                    raise InputFileError(source, f'has {len(cells)} cells, the header has '
                                         f'{len(header)}', row=row)
                pending.append((row, cells))
                if len(pending) == chunk_size:
                    yield parser.parse(start, pending)
                    bar.update(sum(len(c) for _, cells in pending for c in cells) + len(
                        pending) * len(header))
                    start, pending = start + len(pending), []
        except csv.Error as error:
            raise InputFileError(source, f'not a CSV file: {error}') from None
        except UnicodeDecodeError as error:
            raise InputFileError(source, f'not a UTF-8 text file ({error.reason})') from None
        if pending or start == 0:
            yield parser.parse(start, pending)


def _raise_group(errors: list):
    raise InputFileErrorGroup(errors[:MAX_ERRORS], total=len(errors))


def _sort(errors: list, header: Sequence[str]):
    """Sort errors by row, then by column in file order (``a+b`` sorts as ``a``)."""
    order = {name: index for index, name in enumerate(header)}

    def key(error):
        column = (error.column or '').split('+')[0]
        return (-1 if error.row is None else error.row, order.get(column, -1))

    errors.sort(key=key)


def _header(records, source: str, what: str = 'postures') -> list:
    """The first row that is not blank, its cells stripped."""
    try:
        for header in records:
            if any(cell.strip() for cell in header):
                return [cell.strip() for cell in header]
    except csv.Error as error:
        raise InputFileError(source, f'not a CSV file: {error}', row=0) from None
    raise InputFileError(source, f'empty file: no header row and no {what}')


def _data_rows(records, header: list, source: str, errors: list) -> tuple[list, dict]:
    """Return the rows and column cells of the records that have one cell per column.

    A blank line is skipped but keeps its row number; a row of another length is an error.
    """
    good_records = []
    rows = []
    row = 0
    try:
        for row, record in enumerate(records, start=1):
            if not any(cell.strip() for cell in record):
                continue
            if len(record) != len(header):
                errors.append(InputFileError(
                    source, f'has {len(record)} cells, the header has {len(header)}', row=row))
                continue
            rows.append(row)
            good_records.append(record)
    except csv.Error as error:
        raise InputFileError(source, f'not a CSV file: {error}', row=row + 1) from None
    if not good_records:
        return rows, {name: [] for name in header}
    return rows, dict(zip(header, map(list, zip(*good_records))))


def parse_posture_records(records: Iterable[Sequence[str]], source: str, *,
                          radians: bool = False, neutral: Sequence[str] = (),
                          range_of_motion: Optional[RangeOfMotion] = None,
                          lenient: bool = False) -> PostureTable:
    """Parse posture CSV records (lists of cells, the header first) as :func:`read_posture_csv`.

    Rows are numbered as the records come (the header's row 0, then 1, 2, ...); ``source``
    names them in errors.
    """
    records = iter(records)
    header = _header(records, source)
    errors = []
    seen = set()
    for name in header:
        if not name:
            errors.append(InputFileError(source, 'empty column name in the header', row=0))
        elif name in seen:
            errors.append(InputFileError(source, 'duplicate column', row=0, column=name))
        seen.add(name)
    joint_names = [n for n in header if n and n != ID_COLUMN and n not in TASK_COLUMNS]
    joints, header_errors = JointColumns.classify(joint_names, neutral, source)
    errors += header_errors
    if errors:
        _sort(errors, header)
        _raise_group(errors)
    rows, cells = _data_rows(records, header, source, errors)
    if not rows and not errors:
        raise InputFileError(source, 'no postures: the file has a header but no data rows')
    rows = np.array(rows, dtype=int)
    bad = np.zeros(len(rows), dtype=bool)

    def report(index, column, reason):
        bad[index] = True
        errors.append(InputFileError(source, reason, row=int(rows[index]), column=column))

    values = {}
    for name in joints.columns:
        numbers, problems = parse_numbers(cells[name])
        for index, reason in problems:
            report(index, name, reason)
        values[name] = numbers
    angles_deg = joints.to_canonical_deg(values, len(rows), radians=radians)
    rom = range_of_motion or RangeOfMotion.default()
    tolerance = RADIANS_TOLERANCE_DEG if (radians or joints.human) else 1e-9
    outside = rom.violations(np.where(np.isnan(angles_deg), 0.0, angles_deg), tolerance)
    for index, joint in zip(*np.nonzero(outside)):
        name = CANONICAL_JOINTS[joint]
        lower, upper = rom.limits_deg[name]
        report(index, joints.column_of(name),
               f'{name} = {angles_deg[index, joint]:.6g} deg is outside the range of motion '
               f'[{lower:g}, {upper:g}] deg')
    task_columns = {}
    for name in (n for n in header if n in TASK_COLUMNS):
        parsed, problems = TaskColumnParser(name).parse(cells[name])
        for index, reason in problems:
            report(index, name, reason)
        task_columns[name] = parsed
    _sort(errors, header)
    if errors and not lenient:
        _raise_group(errors)
    good = ~bad
    if not good.any():
        _raise_group(errors)
    skipped_rows = sorted({e.row for e in errors})
    ids = tuple(c for c, ok in zip(cells[ID_COLUMN], good) if ok) if ID_COLUMN in cells else None
    return PostureTable(
        source=source, rows=rows[good], ids=ids, angles_deg=angles_deg[good],
        task_columns={name: array[good] for name, array in task_columns.items()},
        skipped=tuple(errors[:MAX_ERRORS]), skipped_rows=tuple(skipped_rows),
        skipped_total=len(errors))
