"""RULA and REBA results as a table: one row per posture, every part score per side.

The table is built in memory and then written as CSV, JSON or aligned text, so a failed run
leaves no partial file behind (:func:`write_text_atomic`, :func:`atomic_open`).
"""
import contextlib
import csv
import io
import json
import os
import tempfile
from typing import Mapping, Optional, Sequence

import numpy as np

from dula_deba_ros.ergonomics.bands import REBA_RISK_LEVELS, RULA_ACTION_LEVELS
from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.ergonomics.reba import REBA_PARTS, RebaResult
from dula_deba_ros.ergonomics.rula import RULA_PARTS, RulaResult

PART_COLUMNS = tuple(
    [f'rula_{side}_{part}' for side in SIDES for part in RULA_PARTS]
    + [f'reba_{side}_{part}' for side in SIDES for part in REBA_PARTS])
# The columns of the aligned text table (the rest are in CSV and JSON only).
TEXT_COLUMNS = ('rula', 'rula_right', 'rula_left', 'rula_action', 'reba', 'reba_right',
                'reba_left', 'reba_risk')


def _level_names(names: Mapping[int, str], levels: np.ndarray) -> np.ndarray:
    """Return the name of each level, an object array of the shape of ``levels``."""
    lookup = np.empty(max(names) + 1, dtype=object)
    for level, name in names.items():
        lookup[level] = name
    return lookup[levels]


def score_columns(rula_result: RulaResult, reba_result: RebaResult) -> dict:
    """Return the score columns: the worse side, both sides, level; then :data:`PART_COLUMNS`.

    Args:
        rula_result: RULA of N postures (arrays of shape (N,)).
        reba_result: REBA of the same postures.

    Returns:
        Column name to an array of shape (N,): int scores and levels, str level names.
    """
    rula_level = np.asarray(rula_result.action_level)
    reba_level = np.asarray(reba_result.risk_level)
    columns = {
        'rula': rula_result.score,
        'rula_right': rula_result.right.score,
        'rula_left': rula_result.left.score,
        'rula_action_level': rula_level,
        'rula_action': _level_names(RULA_ACTION_LEVELS, rula_level),
        'reba': reba_result.score,
        'reba_right': reba_result.right.score,
        'reba_left': reba_result.left.score,
        'reba_risk_level': reba_level,
        'reba_risk': _level_names(REBA_RISK_LEVELS, reba_level),
    }
    columns.update(part_columns(rula_result, reba_result))
    return columns


def part_columns(rula_result: RulaResult, reba_result: RebaResult) -> dict:
    """Return every part score of both sides, :data:`PART_COLUMNS` name to array (N,)."""
    results = {'rula': rula_result, 'reba': reba_result}
    return {column: getattr(results[method].side(side), part) for column in PART_COLUMNS
            for method, side, part in [column.split('_', 2)]}


def output_table(columns: Mapping[str, np.ndarray], *, rows: Sequence[int],
                 ids: Optional[Sequence[str]] = None) -> dict:
    """Return the output table: ``id`` (if given), ``row``, then the score columns.

    Args:
        columns: Column name to an array of shape (N,).
        rows: The 1-based input row of each posture, length N.
        ids: The input ``id`` of each posture, or None.

    Returns:
        Column name to a list of N plain Python values (int, str), in output order.
    """
    table = {'id': list(ids)} if ids is not None else {}
    table['row'] = np.asarray(rows).tolist()
    table.update((name, np.asarray(values).tolist()) for name, values in columns.items())
    return table


def format_csv(table: Mapping[str, Sequence]) -> str:
    """Return the table as CSV text with a header row."""
    stream = io.StringIO()
    writer = csv.writer(stream, lineterminator='\n')
    writer.writerow(table)
    writer.writerows(zip(*table.values()))
    return stream.getvalue()


def format_json(table: Mapping[str, Sequence], **metadata) -> str:
    """Return ``{**metadata, 'postures': [one object per posture]}`` as indented JSON text."""
    records = [dict(zip(table, values)) for values in zip(*table.values())]
    return json.dumps({**metadata, 'postures': records}, indent=2) + '\n'


def format_text(table: Mapping[str, Sequence], columns: Sequence[str] = TEXT_COLUMNS) -> str:
    """Return an aligned text table of the main scores (``id`` or ``row``, then ``columns``).

    The DULA and DEBA values follow the RULA and REBA sides when the table has them.
    """
    extra = {'rula_left': 'dula', 'reba_left': 'deba'}
    columns = [name for column in columns
               for name in (column, extra.get(column)) if name in table]
    names = ['id' if 'id' in table else 'row', *columns]
    cells = [[str(value) for value in table[name]] for name in names]
    widths = [max([len(name)] + [len(cell) for cell in column])
              for name, column in zip(names, cells)]

    def line(values):
        return '  '.join(v.ljust(w) for v, w in zip(values, widths)).rstrip()

    return '\n'.join([line(names), line(['-' * w for w in widths])]
                     + [line(row) for row in zip(*cells)]) + '\n'


@contextlib.contextmanager
def atomic_open(path):
    """Open a text file that appears at ``path`` whole, when the ``with`` block completes.

    The stream is a temporary file in the same folder, renamed to ``path`` at the end of the
    block; an exception deletes it instead. A reader of ``path`` sees the old file or the
    whole new one, never a part, and a failed run leaves no partial file.
    """
    folder = os.path.dirname(os.path.abspath(path))
    handle, temporary = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.tmp',
                                         dir=folder)
    try:
        with os.fdopen(handle, 'w', encoding='utf-8', newline='') as stream:
            yield stream
        # mkstemp makes the file private; give it the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def write_text_atomic(path: str, text: str):
    """Write ``text`` to ``path`` through a temporary file and a rename (:func:`atomic_open`)."""
    with atomic_open(path) as stream:
        stream.write(text)
