"""Text cells of tabular input files to numbers and task parameter values, cell by cell.

Every parser returns the parsed column and a list of ``(index, reason)`` problems, so that a
reader can report every bad cell with its row and column rather than stop at the first.
"""
from dataclasses import fields
from typing import Sequence

import numpy as np

from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.exceptions import TaskParameterError

TRUE_WORDS = ('true', '1', 'yes')
FALSE_WORDS = ('false', '0', 'no')

# Task parameter name to the Python type of its values; a group-B field (``*_b``, default
# None) has the type of its group-A field.
_DEFAULTS = {f.name: f.default for f in fields(TaskParameters)}
TASK_COLUMNS = {
    name: type(_DEFAULTS[name[:-2]] if default is None else default)
    for name, default in _DEFAULTS.items()
}


def parse_numbers(cells: Sequence[str]) -> tuple[np.ndarray, list]:
    """Parse a column of numbers; empty, non-numeric, NaN and infinite cells are problems.

    Args:
        cells: The column's text cells, length N.

    Returns:
        ``(values, problems)``: values shape (N,), float, NaN where a cell is bad; problems a
        list of ``(index, reason)``.
    """
    try:
        values = np.array(cells, dtype=float)
    except ValueError:
        values = np.full(len(cells), np.nan)
        problems = []
        for index, cell in enumerate(cells):
            try:
                values[index] = float(cell)
            except ValueError:
                reason = 'empty cell' if not cell.strip() else f'not a number: {cell!r}'
                problems.append((index, reason))
        bad = {index for index, _ in problems}
    else:
        problems = []
        bad = set()
    for index in np.flatnonzero(~np.isfinite(values)):
        if index not in bad:
            problems.append((int(index), f'not a finite number: {cells[index]!r}'))
    values[~np.isfinite(values)] = np.nan
    problems.sort()
    return values, problems


class TaskColumnParser:
    """Parses one task parameter column and validates it as :class:`TaskParameters` does.

    Each distinct value is validated once by building ``TaskParameters`` with it, so the
    rules stay those of the scoring core.
    """

    def __init__(self, name: str):
        """Parse the column of task parameter ``name``, a ``TaskParameters`` field."""
        if name not in TASK_COLUMNS:
            raise TaskParameterError(f'unknown task parameter {name!r}')
        self.name = name
        self.kind = TASK_COLUMNS[name]

    def _value(self, cell: str):
        text = cell.strip()
        if not text:
            raise ValueError('empty cell')
        if self.kind is bool:
            # true/false, 1/0 or yes/no, case-insensitively.
            if text.lower() in TRUE_WORDS:
                return True
            if text.lower() in FALSE_WORDS:
                return False
            raise ValueError(f'must be true/false, 1/0 or yes/no, got {text!r}')
        if self.kind is int:
            try:
                return int(text)
            except ValueError:
                raise ValueError(f'must be an integer, got {cell!r}') from None
        if self.kind is float:
            try:
                return float(text)
            except ValueError:
                raise ValueError(f'must be a number, got {cell!r}') from None
        return text.lower()

    def parse(self, cells: Sequence[str]) -> tuple[np.ndarray, list]:
        """Parse and validate the column.

        Args:
            cells: The text cells, length N.

        Returns:
            ``(values, problems)``: values shape (N,) (a bad cell holds the default);
            problems a list of ``(index, reason)``.
        """
        verdicts = {}
        values = []
        problems = []
        for index, cell in enumerate(cells):
            if cell not in verdicts:
                verdicts[cell] = self._check(cell)
            value, reason = verdicts[cell]
            if reason is not None:
                problems.append((index, reason))
            values.append(value)
        return np.array(values, dtype=self.kind), problems

    def _check(self, cell: str):
        default = _DEFAULTS[self.name[:-2]] if self.name.endswith('_b') else _DEFAULTS[self.name]
        try:
            value = self._value(cell)
            TaskParameters.from_mapping({self.name: value})
        except ValueError as error:
            if isinstance(error, TaskParameterError):
                return default, f'bad task value {cell.strip()!r}: {error}'
            return default, str(error)
        return value, None
