"""Vectorized band rules shared by RULA and REBA, and the action and risk levels.

A stated band edge belongs to the lower band ("20-45" holds 45; "> 90" starts above 90),
spec section 3. Every function takes arrays of any shape and returns int8 arrays.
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


def _i8(mask):
    return np.asarray(mask, dtype=np.int8)


def upper_arm_band(angle_deg):
    """Upper arm base score, RULA step 1 and REBA step 7: 1..4.

    ``-20 <= a <= 20`` -> 1; ``a < -20`` or ``20 < a <= 45`` -> 2; ``45 < a <= 90`` -> 3;
    ``a > 90`` -> 4.
    """
    a = angle_deg
    return 1 + _i8(a > 20) + _i8(a > 45) + _i8(a > 90) + _i8(a < -20)


def lower_arm_band(angle_deg):
    """Lower arm base score, RULA step 2 and REBA step 8: ``60 <= e <= 100`` -> 1, else 2."""
    return 1 + _i8((angle_deg < 60) | (angle_deg > 100))


def rula_action_level(score):
    """RULA action level 1..4 of grand scores 1..7 (1-2, 3-4, 5-6, 7)."""
    return _i8((np.asarray(score) + 1) // 2)


def reba_risk_level(score):
    """REBA risk level 0..4 of scores 1..15 (negligible, low, medium, high, very high)."""
    return _REBA_RISK_BY_SCORE[np.asarray(score, dtype=np.intp)]
