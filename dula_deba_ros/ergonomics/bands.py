"""Vectorized band rules, table lookups and levels shared by RULA and REBA.

A stated band edge belongs to the lower band ("20-45" holds 45; "> 90" starts above 90),
spec section 3. Every function takes arrays of any shape (broadcasting together) and returns
int8 arrays; the rule helpers (:func:`as_int8`, :func:`maximum`, :func:`table_lookup` and the
bands) also take plain Python numbers and then return plain ints, so that the same rules score
one posture without numpy's per-call overhead (:class:`~dula_deba_ros.ergonomics.inputs.
PostureBatch`'s small-batch path).
"""
import numpy as np

from dula_deba_ros.ergonomics.tables import _frozen

RULA_ACTION_LEVELS = {
    1: 'acceptable',
    2: 'investigate further',
    3: 'investigate and change soon',
    4: 'investigate and change now',
}
REBA_RISK_LEVELS = {
    0: 'negligible',
    1: 'low',
    2: 'medium',
    3: 'high',
    4: 'very high',
}
# Spec section 4: REBA 1 negligible; 2-3 low; 4-7 medium; 8-10 high; 11-15 very high.
_REBA_RISK_BY_SCORE = _frozen((0, 0, 1, 1, 2, 2, 2, 2, 3, 3, 3, 4, 4, 4, 4, 4))


def as_int8(mask):
    """Return ``mask`` as int8 (True -> 1); a boolean array is viewed, not copied.

    A Python bool or int gives a Python int.
    """
    if type(mask) is bool or type(mask) is int:
        return int(mask)
    array = np.asarray(mask)
    return array.view(np.int8) if array.dtype == bool else array.astype(np.int8, copy=False)


def upper_arm_band(angle_deg):
    """Upper arm base score, RULA step 1 and REBA step 7: 1..4.

    ``-20 <= a <= 20`` -> 1; ``a < -20`` or ``20 < a <= 45`` -> 2; ``45 < a <= 90`` -> 3;
    ``a > 90`` -> 4.
    """
    a = angle_deg
    return 1 + as_int8(a > 20) + as_int8(a > 45) + as_int8(a > 90) + as_int8(a < -20)


def maximum(a, b):
    """Elementwise maximum; Python numbers (finite) give a Python number."""
    if (type(a) is int or type(a) is float) and (type(b) is int or type(b) is float):
        return max(a, b)
    return np.maximum(a, b)


def lower_arm_band(angle_deg):
    """Lower arm base score, RULA step 2 and REBA step 8: ``60 <= e <= 100`` -> 1, else 2."""
    return 1 + as_int8((angle_deg < 60) | (angle_deg > 100))


def table_lookup(table, *scores):
    """Look scores up in a worksheet table: ``table[s1 - 1, s2 - 1, ...]``.

    One ``take`` on the flattened table with an int16 flat index is several times faster
    than indexing with one int8 array per axis.

    Args:
        table: A read-only int8 table, one axis per score.
        *scores: One 1-based integer score array per axis, broadcasting together.

    Returns:
        The table values, int8, of the broadcast shape of ``scores``; a Python int where
        every score is a Python int.
    """
    if all(type(score) is int for score in scores):
        flat = 0  # The flat index, range-checked (a negative one would wrap around).
        for size, score in zip(table.shape, scores):
            if not 1 <= score <= size:
                raise IndexError(f'score {score} outside the table axis 1..{size}')
            flat = flat * size + score - 1
        return table.item(flat)
    index = np.asarray(scores[0], dtype=np.int16)
    offset = 1  # The same Horner sum of the scores (1, 1, ...), which must land on 0.
    for size, score in zip(table.shape[1:], scores[1:]):
        index = index * size + score
        offset = offset * size + 1
    return table.reshape(-1).take(index - offset)


def rula_action_level(score):
    """RULA action level 1..4 of grand scores 1..7 (1-2, 3-4, 5-6, 7)."""
    return np.asarray((np.asarray(score) + 1) // 2, dtype=np.int8)


def reba_risk_level(score):
    """REBA risk level 0..4 of scores 1..15 (negligible, low, medium, high, very high)."""
    return _REBA_RISK_BY_SCORE[np.asarray(score, dtype=np.intp)]
