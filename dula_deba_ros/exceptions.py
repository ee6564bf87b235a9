"""The package's exceptions: one module, each error carrying the context that locates it."""
import math
import numbers
from typing import Optional


def _where(place: str, **context) -> str:
    """``place`` followed by each context value that is not None, e.g. ``a.csv, row 3``."""
    return place + ''.join(f', {name} {value}' for name, value in context.items()
                           if value is not None)


class DulaDebaError(Exception):
    """Base class of every error raised by dula_deba_ros."""


class JointError(DulaDebaError, ValueError):
    """A joint is unknown, missing, or has a value outside its range of motion."""


class ConfigError(DulaDebaError, ValueError):
    """A threshold, task parameter or other configuration value is invalid."""


class TaskParameterError(ConfigError):
    """A task parameter (spec section 5) has a bad name, type or value."""


class InputFileError(DulaDebaError):
    """A row or cell of an input file is bad.

    Attributes:
        path: The file.
        row: 1-based data row (the header is row 0), or None for the whole file.
        column: The column name, or None.
        reason: What was wrong.
    """

    def __init__(self, path: str, reason: str, *, row: Optional[int] = None,
                 column: Optional[str] = None):
        """Build the error; the message names file, row and column."""
        self.path = path
        self.row = row
        self.column = column
        self.reason = reason
        where = _where(str(path), row=row, column=None if column is None else repr(column))
        super().__init__(f'{where}: {reason}')


def check_positive(name: str, value) -> float:
    """Return ``value`` as a float if it is a finite number > 0, else raise ConfigError.

    The one check of every positive setting (rates, deadlines, tolerances, spreads); the error
    names the setting and the value it got. Booleans are not numbers here.
    """
    if isinstance(value, bool) or not (isinstance(value, numbers.Real) and math.isfinite(value)
                                       and value > 0):
        raise ConfigError(f'{name} must be a finite number > 0, got {value!r}')
    return float(value)


class CheckpointError(DulaDebaError):
    """A model checkpoint is missing, corrupt, or of another format version or joint set."""


class InputFileErrorGroup(InputFileError):
    """Several bad rows or cells of one input file, reported together.

    The message is the first error's, plus how many more there are.

    Attributes:
        errors: The errors found, each an :class:`InputFileError` (at most a reader's limit).
        total: How many errors were found in all (may exceed ``len(errors)``).
    """

    def __init__(self, errors, *, total: Optional[int] = None):
        """Group ``errors`` (a non-empty sequence of InputFileError) of one file."""
        self.errors = tuple(errors)
        self.total = len(self.errors) if total is None else total
        first = self.errors[0]
        super().__init__(first.path, first.reason, row=first.row, column=first.column)
        if self.total > 1:
            self.args = (f'{self.args[0]} (and {self.total - 1} more)',)


class StreamError(DulaDebaError, ValueError):
    """A datagram of a live stream (the Xsens MVN network protocol) is malformed.

    Attributes:
        reason: What was wrong (short datagram, wrong magic, payload size, segment id, ...).
        message_type: The datagram's two-digit message type, or None where unknown.
        sample_counter: The datagram's sample counter, or None where unknown.
    """

    def __init__(self, reason: str, *, message_type: Optional[str] = None,
                 sample_counter: Optional[int] = None):
        """Build the error; the message names the message type and sample where known."""
        self.reason = reason
        self.message_type = message_type
        self.sample_counter = sample_counter
        where = 'datagram' + ('' if message_type is None else f' MXTP{message_type}')
        super().__init__(f'{_where(where, sample=sample_counter)}: {reason}')


class KeypointError(DulaDebaError, ValueError):
    """A set of 3D keypoints is bad: wrong count, NaN, coincident landmarks, a degenerate frame.

    Attributes:
        kind: ``'count'``, ``'nan'``, ``'coincident'`` or ``'degenerate'``.
        reason: What was wrong, naming the landmarks or the segment frame.
        frame: 0-based frame of the batch, or None for the whole batch.
    """

    def __init__(self, kind: str, reason: str, *, frame: Optional[int] = None):
        """Build the error; the message names the frame (if any) and the reason."""
        self.kind = kind
        self.reason = reason
        self.frame = frame
        super().__init__(reason if frame is None else f'frame {frame}: {reason}')
