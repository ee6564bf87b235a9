"""``frames.csv``: per frame RULA, REBA, DULA and DEBA of both sides, written as it goes.

Rows are appended chunk by chunk to a temporary file beside the target, renamed into place
when the recording is done; a failed run leaves no partial ``frames.csv``.

Columns (:data:`FRAME_COLUMNS`): ``frame`` (0-based), ``time_s`` (from the first frame),
``rula``/``reba`` (worse side), ``rula_right``, ``rula_left``, ``rula_action_level``,
``reba_right``, ``reba_left``, ``reba_risk_level``; ``dula``, ``deba`` (continuous, worse
side), their ``_right`` and ``_left`` sides and ``dula_rounded``/``deba_rounded`` (the worse
side rounded and clipped to the score range). With part scores, every RULA and REBA part of
both sides follows (``rula_right_upper_arm``, ..., as ``dula-deba assess`` names them).
"""
import csv
import os
import pathlib
import tempfile
from typing import Mapping

import numpy as np

from dula_deba_ros.report.score_table import PART_COLUMNS

FRAME_COLUMNS = (
    'frame', 'time_s', 'rula', 'rula_right', 'rula_left', 'rula_action_level', 'reba',
    'reba_right', 'reba_left', 'reba_risk_level', 'dula', 'dula_right', 'dula_left',
    'dula_rounded', 'deba', 'deba_right', 'deba_left', 'deba_rounded')
SURROGATE_DECIMALS = 4
TIME_DECIMALS = 6


def frame_columns(start: int, time_s: np.ndarray, rula_result, reba_result, dula, deba, *,
                  parts: bool = False) -> dict:
    """Return the columns of a chunk, name to array of shape (m,).

    Args:
        start: 0-based frame number of the first row.
        time_s: Seconds from the first frame, shape (m,).
        rula_result: RulaResult of the chunk.
        reba_result: RebaResult of the chunk.
        dula: SurrogateResult of DULA.
        deba: SurrogateResult of DEBA.
        parts: Add every part score column of both sides.
    """
    columns = {
        'frame': start + np.arange(len(time_s)),
        'time_s': np.round(time_s, TIME_DECIMALS),
        'rula': rula_result.score, 'rula_right': rula_result.right.score,
        'rula_left': rula_result.left.score, 'rula_action_level': rula_result.action_level,
        'reba': reba_result.score, 'reba_right': reba_result.right.score,
        'reba_left': reba_result.left.score, 'reba_risk_level': reba_result.risk_level,
    }
    for name, result in (('dula', dula), ('deba', deba)):
        # float64 first: a float32 rounded to 4 decimals prints as 2.0027999877929688.
        for column, values in ((name, result.value), (f'{name}_right', result.right),
                               (f'{name}_left', result.left)):
            columns[column] = np.round(np.asarray(values, dtype=float), SURROGATE_DECIMALS)
        columns[f'{name}_rounded'] = result.rounded
    if parts:
        for column in PART_COLUMNS:
            method, side, part = column.split('_', 2)
            result = rula_result if method == 'rula' else reba_result
            columns[column] = getattr(result.side(side), part)
    return columns


class FramesCsvWriter:
    """Appends chunks of columns to a CSV file, made visible only by :meth:`commit`.

    Rows are written by ``csv.writer`` (ints as ``str``, floats as ``repr``) in the caller's
    thread, so their cost is the ``frames_csv`` stage's.

    Args:
        path: The CSV file to write (its folder must exist).
        columns: The column names, in order.
    """

    def __init__(self, path, columns=FRAME_COLUMNS):
        """Open a temporary file beside ``path`` and write the header."""
        self.path = pathlib.Path(path)
        self.columns = tuple(columns)
        handle, self.temporary = tempfile.mkstemp(prefix=f'.{self.path.name}.', suffix='.tmp',
                                                  dir=self.path.parent)
        self.stream = os.fdopen(handle, 'w', newline='', encoding='utf-8')
        self.writer = csv.writer(self.stream, lineterminator='\n')
        self.writer.writerow(self.columns)

    def write(self, columns: Mapping[str, np.ndarray]):
        """Append rows: ``columns`` maps every column name to an array of shape (m,)."""
        self.writer.writerows(zip(*(columns[name].tolist() for name in self.columns)))

    def commit(self) -> pathlib.Path:
        """Close the file and rename it into place; return the path."""
        self.stream.close()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.temporary, 0o666 & ~umask)
        os.replace(self.temporary, self.path)
        return self.path

    def abort(self):
        """Close and delete the temporary file."""
        self.stream.close()
        if os.path.exists(self.temporary):
            os.unlink(self.temporary)

    def __enter__(self) -> 'FramesCsvWriter':
        """Return the writer; leaving the block without :meth:`commit` discards the rows."""
        return self

    def __exit__(self, kind, value, traceback):
        """Discard the temporary file unless committed."""
        if os.path.exists(self.temporary):
            self.abort()
