"""CSV rows as bytes, built with array operations, exactly as ``csv.writer`` writes them.

``csv.writer`` writes an int as ``str(int)`` and a float as ``repr(float)``, one Python call
per cell: a few microseconds per row of ``frames.csv``. Here each column becomes a matrix of
characters (one row per CSV row, unused places 0), the matrices are laid side by side with the
commas and newlines, and the zeros are dropped: no Python per row.

Integer columns are written in full. A float column takes this path when every value is a
whole number of millionths (``frames.csv`` rounds to 4 or 6 decimals): for ``v == k / 10**6``
with ``1e-4 <= |v| < 1e9`` (or ``v == 0``), ``repr(v)`` is the decimal ``k / 10**6`` with its
trailing zeros dropped (but one), because any shorter decimal differs from it by at least
``1e-6``, far more than ``v``'s rounding interval. Any other column (a bool, a string, a float
with more decimals, ``nan``, a value that ``repr`` writes with an exponent) makes the rows go
through ``csv.writer`` instead, so the bytes are the same either way.
"""
import csv
import io
from typing import Sequence

import numpy as np

DECIMALS = 6
_SCALE = 10.0 ** DECIMALS
# Below this, repr switches to an exponent (1e-05); above, the millionths leave int64 safety.
_SMALLEST, _LARGEST = 1e-4, 1e9
_COMMA, _NEWLINE, _MINUS, _POINT, _ZERO = (ord(c) for c in ',\n-.0')


def _table(strings) -> np.ndarray:
    """Strings of up to 4 bytes as uint32 whose memory holds them, padded with 0."""
    return np.frombuffer(b''.join(s.encode().ljust(4, b'\0') for s in strings), dtype=np.uint32)


# Characters of 0..999 without leading zeros; three digits with them; three digits without
# trailing zeros (the decimals of a fraction; '' for 0); as _PLAIN but '' for 0.
_PLAIN = _table([str(n) for n in range(1000)])
_PADDED = _table([f'{n:03d}' for n in range(1000)])
_STRIPPED = _table([f'{n:03d}'.rstrip('0') for n in range(1000)])
_LEADING = _table([''] + [str(n) for n in range(1, 1000)])


def _chars(codes: np.ndarray) -> np.ndarray:
    """Table entries (...) as their characters (..., 4) uint8."""
    return np.ascontiguousarray(codes).view(np.uint8).reshape(codes.shape + (4,))


def _digits(magnitude: np.ndarray, lead: np.ndarray = _PLAIN) -> np.ndarray:
    """Decimal digits of non-negative ints, (...) -> (..., width) uint8, leading zeros as 0.

    ``lead`` writes the leading group of three digits; its 0 is ``'0'`` at the top, nothing
    below (where a higher group is written).
    """
    if magnitude.size == 0 or magnitude.max() < 1000:
        return _chars(lead.take(magnitude))
    high, low = np.divmod(magnitude, 1000)
    return np.concatenate([_digits(high, _LEADING),
                           _chars(np.where(high == 0, lead.take(low), _PADDED.take(low)))],
                          axis=-1)


def _sign(negative: np.ndarray) -> list:
    """A '-' place where ``negative`` (shape (...)), as a list of (..., 1); none if never."""
    return [(negative * _MINUS).astype(np.uint8)[..., None]] if negative.any() else []


def _int_chars(values: np.ndarray) -> np.ndarray:
    """``str(int)`` of each value, (...) -> (..., width) uint8."""
    values = values.astype(np.int64)
    return np.concatenate(_sign(values < 0) + [_digits(np.abs(values))], axis=-1)


def _float_chars(values: np.ndarray):
    """``repr(float)`` of each value, (...) -> (..., width) uint8; None if one needs repr."""
    values = values.astype(np.float64, copy=False)
    magnitude = np.abs(values)
    if not np.all((magnitude == 0) | ((magnitude >= _SMALLEST) & (magnitude < _LARGEST))):
        return None  # also nan (every comparison False)
    millionths = np.rint(magnitude * _SCALE)
    if not np.array_equal(millionths / _SCALE, magnitude):
        return None
    whole, fraction = np.divmod(millionths.astype(np.int64), 10 ** DECIMALS)
    high, low = np.divmod(fraction, 1000)
    # Trailing zeros go, but the first decimal stays: 2.0, 2.5, 2.0028.
    decimals = np.concatenate([
        _chars(np.where(low == 0, _STRIPPED.take(high), _PADDED.take(high))),
        _chars(_STRIPPED.take(low))], axis=-1)
    decimals[..., 0] = np.maximum(decimals[..., 0], _ZERO)
    point = np.full(values.shape + (1,), _POINT, dtype=np.uint8)
    return np.concatenate(_sign(np.signbit(values)) + [_digits(whole), point, decimals],
                          axis=-1)


def _with_csv_module(columns: Sequence[np.ndarray]) -> bytes:
    stream = io.StringIO()
    csv.writer(stream, lineterminator='\n').writerows(zip(*(c.tolist() for c in columns)))
    return stream.getvalue().encode('utf-8')


def csv_rows(columns: Sequence[np.ndarray]) -> bytes:
    """Return the CSV rows of equally long columns, as ``csv.writer`` writes them (LF ends).

    Integer columns are formatted together, and so are float columns (fewer, larger array
    operations).

    Args:
        columns: One array of shape (m,) per CSV column, in order.

    Returns:
        The m rows, UTF-8.
    """
    columns = [np.asarray(c).ravel() for c in columns]
    if not columns or len(columns[0]) == 0:
        return b''
    kinds = [c.dtype.kind if c.dtype.kind in 'iuf' else None for c in columns]
    if None in kinds:
        return _with_csv_module(columns)
    # Floats together; ints by their width in groups of three digits (a wide frame column
    # would widen the small scores).
    keys = ['f' if kind == 'f' else len(str(int(np.abs(c).max()))) // 3
            for kind, c in zip(kinds, columns)]
    if any(k != 'f' and k > 5 for k in keys):
        return _with_csv_module(columns)  # beyond 10**18: int64 arithmetic is not safe
    groups = {}
    for key in set(keys):
        members = [j for j, k in enumerate(keys) if k == key]
        formatter = _float_chars if key == 'f' else _int_chars
        chars = formatter(np.stack([columns[j] for j in members], axis=-1))
        if chars is None:
            return _with_csv_module(columns)
        groups.update({j: chars[:, i] for i, j in enumerate(members)})
    m = len(columns[0])
    comma = np.full((m, 1), _COMMA, dtype=np.uint8)
    pieces = [piece for j in range(len(columns)) for piece in (groups[j], comma)]
    pieces[-1] = np.full((m, 1), _NEWLINE, dtype=np.uint8)
    text = np.hstack(pieces).ravel()
    return text[text != 0].tobytes()
