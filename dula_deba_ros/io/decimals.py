"""Space-separated decimal numbers parsed with array operations, exactly as ``float`` would.

Xsens writes every value of a frame as ``-?digits.digits`` (``%f``), one space between values.
Parsing a million of them with ``float`` takes about 0.2 s; here the bytes of each token are
loaded as two 8-byte words (the digits before and after the point), converted with SWAR
arithmetic (eight digits per word with three multiplications), and ``M / 10**F`` gives the
value: for ``M < 2**53`` and ``F <= 22`` both are exact doubles, so the one correctly rounded
division is the correctly rounded decimal, the value ``float`` returns. Text in any other form
(other whitespace, an exponent, no point, more than 8 digits on a side) is refused, and the
caller parses it another way.
"""
from typing import Optional

import numpy as np

_WORD = 8
_ZEROS = np.uint64(0x3030303030303030)
_POWERS = 10.0 ** np.arange(_WORD + 1)
_ALLOWED = b'0123456789.- '


def _swar_digits(words: np.ndarray) -> np.ndarray:
    """Eight ASCII digits per uint64 (first digit in the lowest byte) to their value."""
    v = words - _ZEROS
    v = (v * np.uint64(10) + (v >> np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    v = (v * np.uint64(100) + (v >> np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    return (v * np.uint64(10000) + (v >> np.uint64(32))) & np.uint64(0xFFFFFFFF)


def _words_at(padded: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """The 8 bytes of ``padded`` from each start, as uint64 (little-endian loads)."""
    windows = np.lib.stride_tricks.as_strided(padded, (len(padded) - _WORD + 1, _WORD),
                                              (1, 1))
    return np.ascontiguousarray(windows[starts]).view('<u8')[:, 0]


def parse_decimals(text: bytes) -> Optional[np.ndarray]:
    """Parse ``text``: tokens ``-?d.d`` (1-8 digits a side, 15 in all), single spaces between.

    Args:
        text: The tokens, ASCII; no leading or trailing space.

    Returns:
        The values, float64, equal to ``float`` of each token; None if ``text`` is in any other
        form (then nothing is known about it).
    """
    if not text or text.translate(None, _ALLOWED):
        return None
    raw = np.frombuffer(text, dtype=np.uint8)
    spaces = np.flatnonzero(raw == 32)
    points = np.flatnonzero(raw == 46)
    starts = np.concatenate([[0], spaces + 1])
    ends = np.concatenate([spaces, [len(raw)]])
    if len(points) != len(starts) or np.any(points <= starts) or np.any(points >= ends - 1):
        return None  # one point per token, with digits after it (empty tokens fail too)
    negative = raw[starts] == 45
    whole_digits = points - starts - negative
    fraction_digits = ends - points - 1
    if (np.any(whole_digits < 1) or whole_digits.max() > _WORD
            or fraction_digits.max() > _WORD or np.max(whole_digits + fraction_digits) > 15):
        return None  # 15 digits at most: the integer of all digits stays below 2**53
    if np.count_nonzero(raw == 45) != np.count_nonzero(negative):
        return None  # a '-' inside a token; so the rest are digits (and the one point)
    padded = np.concatenate([np.full(_WORD, 48, np.uint8), raw, np.full(_WORD, 48, np.uint8)])
    # Digits before the point, right-aligned in a word (the lowest bytes are padding zeros).
    before = _words_at(padded, points)
    keep = (np.uint64(8) * whole_digits.astype(np.uint64))
    fill = np.where(keep < 64, _ZEROS >> keep, np.uint64(0))
    before = (before >> (np.uint64(64) - keep)) << (np.uint64(64) - keep) | fill
    # Digits after the point, left-aligned (the highest bytes are padding zeros).
    after = _words_at(padded, points + 1 + _WORD)
    keep = np.uint64(8) * fraction_digits.astype(np.uint64)
    mask = np.where(keep < 64, (np.uint64(1) << keep) - np.uint64(1), ~np.uint64(0))
    after = (after & mask) | (_ZEROS & ~mask)
    whole = _swar_digits(before).astype(np.int64)
    fraction = _swar_digits(after).astype(np.int64) // (10 ** (_WORD - fraction_digits))
    values = (whole * (10 ** fraction_digits) + fraction) / _POWERS[fraction_digits]
    return np.where(negative, -values, values)


def _unaligned_words(padded: np.ndarray) -> np.ndarray:
    """Every 8-byte window of ``padded`` as a little-endian uint64 (a view, no copy)."""
    return np.ndarray((len(padded) - _WORD + 1,), dtype='<u8', buffer=padded, strides=(1,))


def _keep_tables(keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per token length, (mask, fill): keep the last ``keep`` bytes of a word, '0' before."""
    shift = (np.uint64(8) * (np.uint64(_WORD) - keep.astype(np.uint64)))
    mask = np.where(keep > 0, ~np.uint64(0) << np.minimum(shift, np.uint64(63)),
                    np.uint64(0))
    return mask, _ZEROS & ~mask


# Indexed by a token's digit count (at most 14): the low word holds its last 8 digits, the
# high word the ones before them.
_LOW = _keep_tables(np.minimum(np.arange(15), _WORD))
_HIGH = _keep_tables(np.maximum(np.arange(15) - _WORD, 0))
_SIGNS_AS_ZEROS = bytes.maketrans(b' -', b'00')


def parse_micro_decimals(text: bytes) -> Optional[np.ndarray]:
    """Parse ``text`` of tokens ``-?d.dddddd`` (``%f``: 1-8 digits, point, 6 digits), fast.

    The points are removed, so each token is the integer ``M = value * 10**6`` (at most 14
    digits, below 2**53); two right-aligned 8-byte loads and SWAR give ``M`` and the one
    correctly rounded division ``M / 10**6`` gives what ``float`` gives.

    Args:
        text: The tokens, ASCII, single spaces between; no leading or trailing space.

    Returns:
        The values, float64; None if any token is in another form (then
        :func:`parse_decimals` may still read it).
    """
    if not text or text.translate(None, _ALLOWED):
        return None
    digits = text.replace(b'.', b'')
    raw = np.frombuffer(digits, dtype=np.uint8)
    ends = np.flatnonzero(raw == 32)
    n = len(ends) + 1
    ends = np.append(ends, len(raw))
    starts = np.empty_like(ends)
    starts[0], starts[1:] = 0, ends[:-1] + 1
    negative = raw[starts] == 45
    length = ends - starts - negative
    if np.any(length < 7) or length.max() > 14 or (
            digits.count(b'-') != np.count_nonzero(negative)):
        return None  # a digit before the point; 14 digits at most; '-' only in front
    # One point per token (the count), each six digits before the token's end.
    original = np.frombuffer(text, dtype=np.uint8)
    if len(text) - len(digits) != n or np.any(
            original[ends + np.arange(1, n + 1) - 7] != 46):
        return None
    # Signs and spaces read as '0': every token has 7 digits or more, so the 8 bytes before its
    # end hold its last digits and at most its sign or the space before it.
    zeroed = np.frombuffer(digits.translate(_SIGNS_AS_ZEROS), dtype=np.uint8)
    words = _unaligned_words(np.concatenate([np.full(2 * _WORD, 48, np.uint8), zeroed]))
    values = _swar_digits(words[ends + _WORD])
    # The digits before the last eight, of the tokens that have them.
    long = np.flatnonzero(length > _WORD)
    if len(long):
        at, keep = ends[long], length[long]
        values[long] += np.uint64(10 ** _WORD) * _swar_digits(
            (words[at] & _HIGH[0][keep]) | _HIGH[1][keep])
    values = values.astype(np.float64) / 1e6
    return values * (1.0 - 2.0 * negative)
