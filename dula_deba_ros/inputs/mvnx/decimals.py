"""``%f`` decimals (``-?d.dddddd``) separated by single spaces, parsed with array operations.

Xsens writes every value of a frame as ``%f``, one space between values. The report on the
100-times MVNX file takes about 27 CPU us a frame with this parser and twice that with
``np.fromstring(text, sep=' ')`` or ``np.array(text.split(), float)`` (``docs/speed.md``,
``benchmarks/mvnx_values.py``): without it the 30,000 frames/s goal is not met. Text in
another form is refused (None), and the MVNX scanner hands the file to the XML reader.
"""
from typing import Optional

import numpy as np

_WORD = 8
_ZEROS = np.uint64(0x3030303030303030)


def _unaligned_pairs(padded: np.ndarray) -> np.ndarray:
    """Every 16-byte window of ``padded`` as a raw item (a view, no copy; gathered fastest)."""
    return np.ndarray((len(padded) - 2 * _WORD + 1,), dtype='V16', buffer=padded, strides=(1,))


def _swar_in_place(v: np.ndarray) -> np.ndarray:
    """Eight digit values per uint64 (first digit in the lowest byte) to their value, in place.

    One multiplication a step: it adds ten (a hundred, ten thousand) times each lane to the
    next, and the shift keeps those sums.
    """
    for scale, shift, mask in _SWAR_STEPS:
        v *= scale
        v >>= shift
        if mask is not None:
            v &= mask
    return v


# (multiplier, shift, mask) per step; after the last shift there is nothing to mask.
_SWAR_STEPS = ((np.uint64(10 << 8 | 1), np.uint64(8), np.uint64(0x00FF00FF00FF00FF)),
               (np.uint64(100 << 16 | 1), np.uint64(16), np.uint64(0x0000FFFF0000FFFF)),
               (np.uint64(10000 << 32 | 1), np.uint64(32), None))
_PAD = np.full(2 * _WORD, 48, np.uint8)
# Times ``1 << 8 * j`` (a word with one space, in byte j): j + 1 in the highest byte.
_SPACE_AFTER = np.uint64(0x0102030405060708)
# Per integer digit count less one (0-7): those highest bytes of the 8 before the point.
_INTEGER = np.array([(1 << 64) - (1 << 8 * (_WORD - j)) for j in range(1, _WORD + 1)], np.uint64)
# The lowest byte read against '.' instead of '0' (in the fraction word, the point).
_POINT = np.uint64(0x2E ^ 0x30)
_POINT_ZEROS = _ZEROS ^ _POINT
_FRACTION = np.uint64(0x00FFFFFFFFFFFFFF)  # the point and the 6 digits, not the byte after
# Added to each byte value: 10 or more (or a byte that is no digit) sets its highest bit.
_CARRIES = np.uint64(0x7676767676767676)
_HIGH_BITS = np.uint64(0x8080808080808080)


def parse_micro_decimals(text: bytes) -> Optional[np.ndarray]:
    """Parse ``text`` of tokens ``-?d.dddddd`` (``%f``: 1-8 digits, point, 6 digits), fast.

    The text is copied once, padded, and read where its tokens end. A valid token is 8-16
    bytes, so an aligned 8-byte word holds at most one space: the words with one give the ends
    (the space's byte by a multiplication). A token's length less its sign gives its integer
    digit count ``k``; one 16-byte load per token holds the 8 bytes ending at its point (the
    ``k`` digits in the highest) and the 8 from its point (the point, the 6 digits, the byte
    after). Read against '0' (the point against '.'), every byte of every token but the sign
    must be a value below 10 (SWAR), and the point's 0; SWAR gives the integer ``I`` and ten
    times the fraction ``10 * F``, and the one correctly rounded division
    ``(I * 10**7 + 10 * F) / 10**7`` (below 2**53, both exact; the quotient ``M / 10**6`` of
    the ``%f`` digits) is what ``float`` gives.

    Args:
        text: The tokens, ASCII, single spaces between; no leading or trailing space.

    Returns:
        The values, float64; None if any token is in another form.
    """
    if not text:
        return None
    raw = np.frombuffer(text, dtype=np.uint8)
    padded = np.concatenate([_PAD, raw, _PAD[len(raw) % _WORD:]])  # a whole number of words
    blocks = (padded == 32).view(np.uint64)[2:]  # from the text's first byte
    with_space = np.flatnonzero(blocks != 0)
    # Each token's end (the space after it, or the end of the text) less 15, in ``padded``:
    # where its 16 bytes start; and 0 before the first token. A word with two spaces gives one
    # end, wrong, and leaves a space inside a token: the text is refused below (an end out of
    # the text too, as the take of first bytes clips it).
    bounds = np.empty(len(with_space) + 2, np.intp)
    bounds[0], bounds[-1] = 0, len(raw) + 1
    starts = bounds[1:-1]
    np.left_shift(with_space, 3, out=starts)
    starts += ((blocks.take(with_space) * _SPACE_AFTER) >> np.uint64(56)).view(np.intp)
    first = padded[2 * _WORD:].take(bounds[:-1], mode='clip')  # each token's first byte
    negative = first == 45
    # Integer digits less one: the token's length (0 for an empty token) less 8, less the sign.
    digits = np.diff(bounds)
    digits -= 9
    digits -= negative
    most = digits.view(np.uintp).max()
    if most > _WORD - 1:
        return None  # 1-8 integer digits (an empty token, a sign only, 17 bytes or more fail)
    ends = bounds[1:]
    words = _unaligned_pairs(padded)[ends].view(np.uint64).reshape(-1, 2)
    words ^= _POINT_ZEROS  # digits to their values, and the point (the fraction's first byte)
    integer, fraction = words[:, 0], words[:, 1]
    if most == _WORD - 1:
        integer ^= _POINT  # a first byte of 8 integer digits, a digit too
    integer &= _INTEGER.take(digits)
    fraction &= _FRACTION
    check = words + _CARRIES
    check |= words
    if np.bitwise_or.reduce(check, axis=None) & _HIGH_BITS:
        return None  # a byte other than a digit, or than one of 10 in the point's place
    _swar_in_place(words)
    if fraction.max() >= 10 ** 7:
        return None  # the point 7 bytes before a token's end: it read as 0, not 1-9
    integer *= np.uint64(10 ** 7)
    integer += fraction
    values = integer.view(np.int64).astype(np.float64)  # below 2**53: exact
    values /= 1e7
    # Negated where negative (-0.0 for '-0.000000'): the sign of '-' less 46.5, of a digit's not.
    signs = first.astype(np.float64)
    signs -= 46.5
    return np.copysign(values, signs, out=values)
