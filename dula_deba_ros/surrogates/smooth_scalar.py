"""The smooth relaxation of one posture in plain Python floats, with its gradient.

The same function as :class:`~dula_deba_ros.surrogates.smooth_numpy.SmoothGradient` (the
soft steps of its :func:`~dula_deba_ros.surrogates.smooth_numpy.step_coefficients`, the same
clamps and multilinear table interpolation; ``test_surrogates_fast`` holds values and
gradients equal), written for one posture at a time: an optimizer calls it a few hundred times
a solve, and these float operations take tens of microseconds. The gradient is the chain rule
written out: each part score is a sum of soft steps of one to three joints, each table lookup a
multilinear interpolation with its partial derivatives, and the grand score a lookup of the two
group scores.
"""
import itertools
import math
from typing import Sequence

from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.surrogates.encoding import FEATURES
from dula_deba_ros.surrogates.smooth_numpy import step_coefficients, TABLES


def _clamp(x: float, low: float, high: float) -> tuple[float, float]:
    """Clamp ``x`` to ``[low, high]``, and its derivative: 1 inside, else 0."""
    if x < low:
        return low, 0.0
    if x > high:
        return high, 0.0
    return x, 1.0


def _lerp2(v: list, f0: float, f1: float) -> float:
    """Bilinear interpolation of 4 corners (index bit 0: dimension 0)."""
    a = v[0] + f0 * (v[1] - v[0])
    return a + f1 * (v[2] + f0 * (v[3] - v[2]) - a)


def _grad2(v: list, f0: float, f1: float) -> tuple:
    """Bilinear interpolation of 4 corners and its two partial derivatives."""
    a0, b0 = v[1] - v[0], v[3] - v[2]
    a, b = v[0] + f0 * a0, v[2] + f0 * b0
    return a + f1 * (b - a), a0 + f1 * (b0 - a0), b - a


def _reduce(v: list, f0: float) -> tuple[list, list]:
    """Interpolate dimension 0 away: the pairs' values at ``f0`` and their differences."""
    d = [b - a for a, b in zip(v[0::2], v[1::2])]
    return [a + f0 * e for a, e in zip(v[0::2], d)], d


def _grad3(v: list, f0: float, f1: float, f2: float) -> tuple:
    """Trilinear interpolation of 8 corners and its three partial derivatives."""
    r, d = _reduce(v, f0)
    value, d1, d2 = _grad2(r, f1, f2)
    return value, _lerp2(d, f1, f2), d1, d2


def _grad4(v: list, f0: float, f1: float, f2: float, f3: float) -> tuple:
    """Quadrilinear interpolation of 16 corners and its four partial derivatives."""
    r, d = _reduce(v, f0)
    value, d1, d2, d3 = _grad3(r, f1, f2, f3)
    e, _ = _reduce(d, f1)
    return value, _lerp2(e, f2, f3), d1, d2, d3


_GRADIENTS = {2: _grad2, 3: _grad3, 4: _grad4}


def _interpolate(table, scores: Sequence[float]) -> tuple[float, list]:
    """Multilinear interpolation at continuous 1-based scores, as ``smooth_numpy._Table``.

    Args:
        table: ``(cells, dimensions)`` of :func:`_table`.
        scores: One score per table dimension (2 to 4 of them).

    Returns:
        ``(value, partials)``: the interpolated value and its derivative by each score (0
        where the score is clamped to the table).
    """
    cells, dimensions = table
    lows, fracs, slopes = [], [], []
    for score, (top, top_low) in zip(scores, dimensions):
        index = score - 1.0
        slope = True
        if index < 0.0:
            index, slope = 0.0, False
        elif index > top:
            index, slope = float(top), False
        low = min(int(index), top_low)
        lows.append(low)
        fracs.append(index - low)
        slopes.append(slope)
    value, *partials = _GRADIENTS[len(scores)](cells[tuple(lows)], *fracs)
    return value, [p if slope else 0.0 for p, slope in zip(partials, slopes)]


def _table(array) -> tuple:
    """``(cells, dimensions)`` of a numpy table, as Python floats and ints.

    ``cells`` maps the lower corner of each cell (one index per dimension) to the values at
    its 2^d corners, dimension 0 in the lowest bit of the corner's position (the order the
    ``_grad`` functions read). Each dimension is ``(last index, last lower corner of a cell)``.
    """
    shape = array.shape
    tops = [size - 1 for size in shape]
    top_lows = [max(size - 2, 0) for size in shape]
    cells = {}
    for low in itertools.product(*(range(top_low + 1) for top_low in top_lows)):
        corners = []
        for corner in range(2 ** len(shape)):
            index = tuple(l + ((corner >> d) & 1 if l < tops[d] else 0)
                          for d, l in enumerate(low))
            corners.append(float(array[index]))
        cells[low] = corners
    return cells, tuple(zip(tops, top_lows))


_TABLES = {name: _table(table) for name, table in TABLES.items()}


class ScalarSmooth:
    """Smooth RULA grand score (``'dula'``) or REBA Score C (``'deba'``) of one encoded side.

    Args:
        kind: ``'dula'`` or ``'deba'``.
        temperature_deg: Softness of the band steps, degrees (loads: tenths of this, kg).
        thresholds: Thresholds of spec section 2.
    """

    def __init__(self, kind: str, temperature_deg: float, thresholds: Thresholds = Thresholds()):
        """Read the soft steps; raise ConfigError for a temperature that is not > 0."""
        # Step name to (scale, offset): the step is sigmoid(scale * x + offset).
        self._steps = {name: (scale, offset) for name, (_, scale, offset)
                       in step_coefficients(kind, temperature_deg, thresholds).items()}
        self.kind = kind
        self.temperature_deg = float(temperature_deg)
        self.thresholds = thresholds
        self.features = FEATURES[kind]
        self._index = {name: i for i, name in enumerate(self.features)}

    def _step(self, name: str, x: float) -> tuple[float, float]:
        """Soft step ``name`` at ``x`` and its derivative by ``x``."""
        scale, offset = self._steps[name]
        z = x * scale + offset
        if z >= 0:
            s = 1.0 / (1.0 + math.exp(-z))
        else:
            e = math.exp(z)
            s = e / (1.0 + e)
        return s, s * (1.0 - s) * scale

    def _pair(self, x: float, plus: str, minus: str) -> tuple[float, float]:
        """The sum of two soft steps at ``x`` (say ``abs(x) > threshold``), its derivative."""
        p, dp = self._step(plus, x)
        m, dm = self._step(minus, x)
        return p + m, dp + dm

    def value_and_gradient(self, inputs: Sequence[float], joints: int, shaping: float = 0.0
                           ) -> tuple[float, dict]:
        """Score one encoded side.

        Args:
            inputs: Encoded features (``encoding.encode`` order), degrees and kg, as floats.
            joints: How many leading features carry a gradient (the joint features).
            shaping: Add ``shaping`` times the sum of the two group scores (RULA Tables A and
                B, REBA Tables A and B): where Table C is flat (say RULA 7 at any Score D from
                7 up) the groups still show which way is better. 0 gives the relaxation itself.

        Returns:
            ``(value, gradient)``: the smooth score and d score / d feature (per degree) of
            the first ``joints`` features, a list of floats.
        """
        f = dict(zip(self.features, inputs))
        arm = self._arm(f)
        if self.kind == 'dula':
            value, grad = self._rula(f, arm, shaping)
        else:
            value, grad = self._reba(f, arm, shaping)
        dense = [0.0] * joints
        for name, d in grad.items():
            if self._index[name] < joints:
                dense[self._index[name]] = d
        return value, dense

    def _arm(self, f: dict) -> dict:
        """Soft steps both scores share: (value, derivative by its joint) of each."""
        step, pair = self._step, self._pair
        a = f['right_shoulder_flexion']
        s20, d20 = step('ua>20', a)
        s45, d45 = step('ua>45', a)
        s90, d90 = step('ua>90', a)
        back, dback = step('ua<-20', a)
        e = f['right_elbow_flexion']
        bent, dbent = step('la<60', e)
        over, dover = step('la>100', e)
        return {
            'upper_arm_band': (1.0 + s20 + s45 + s90 + back, d20 + d45 + d90 + dback),
            'lower_arm_band': (1.0 + bent + over, dover + dbent),
            'rotated': pair(f['right_shoulder_rotation'], 'rot+', 'rot-'),
            'abducted': step('abducted', f['right_shoulder_abduction']),
            'deviated': pair(f['right_wrist_deviation'], 'dev+', 'dev-'),
            'twisted_wrist': pair(f['right_forearm_pronation'], 'twist+', 'twist-'),
            'neck_twist': pair(f['neck_rotation'], 'neck_twist+', 'neck_twist-'),
            'neck_side': pair(f['neck_lateral_bend'], 'neck_side+', 'neck_side-'),
            'trunk_twist': pair(f['trunk_rotation'], 'trunk_twist+', 'trunk_twist-'),
            'trunk_side': pair(f['trunk_lateral_bend'], 'trunk_side+', 'trunk_side-'),
            'extended': step('n<-e', f['neck_flexion']),
        }

    def _force(self, f: dict) -> float:
        """Soft RULA force/load score; the task features are constants here."""
        load = f['load_kg']
        over_2 = self._step('load>=2', load)[0]
        over_10 = self._step('load>10', load)[0]
        sustained = f['load_static'] + f['load_repeated']
        heavy = 3 - f['paper_rule'] * (1 - sustained)
        force = over_2 * (1 - over_10) * (1 + sustained) + over_10 * heavy
        return f['shock'] * 3 + (1 - f['shock']) * force

    def _rula(self, f: dict, c: dict, shaping: float) -> tuple[float, dict]:
        band, dband = c['upper_arm_band']
        abducted, dabducted = c['abducted']
        upper_arm, pass_ua = _clamp(band + f['shoulder_raised'] + abducted
                                    - f['arm_supported'], 1, 6)
        lower_band, dlower_band = c['lower_arm_band']
        rotated, drotated = c['rotated']
        lower_arm, pass_la = _clamp(lower_band + rotated, 1, 3)
        w = f['right_wrist_flexion']
        w_neutral, dw_neutral = self._pair(w, 'w>n', 'w<-n')
        w_15, dw_15 = self._pair(w, 'w>15', 'w<-15')
        deviated, ddeviated = c['deviated']
        wrist, pass_wr = _clamp(1.0 + w_neutral + w_15 + deviated, 1, 4)
        twisted, dtwisted = c['twisted_wrist']
        table_a, (da_ua, da_la, da_wr, da_wt) = _interpolate(
            _TABLES['RULA_TABLE_A'], [upper_arm, lower_arm, wrist, 1.0 + twisted])
        extra = f['muscle_use'] + self._force(f)
        n = f['neck_flexion']
        extended, dextended = c['extended']
        n_10, dn_10 = self._step('n>10', n)
        n_20, dn_20 = self._step('n>20', n)
        flexed = 1.0 + n_10 + n_20
        neck_twist, dneck_twist = c['neck_twist']
        neck_side, dneck_side = c['neck_side']
        neck, pass_neck = _clamp(extended * 4.0 + (1.0 - extended) * flexed + neck_twist
                                 + neck_side, 1, 6)
        tr = f['trunk_flexion']
        upright, dupright = self._pair(tr, 't>u', 't<-u')
        tr_20, dtr_20 = self._step('t>20', tr)
        tr_60, dtr_60 = self._step('t>60', tr)
        supported = f['trunk_supported']
        trunk_twist, dtrunk_twist = c['trunk_twist']
        trunk_side, dtrunk_side = c['trunk_side']
        trunk, pass_trunk = _clamp(supported + (1 - supported) * (1.0 + upright + tr_20 + tr_60)
                                   + trunk_twist + trunk_side, 1, 6)
        table_b, (db_neck, db_trunk, _) = _interpolate(
            _TABLES['RULA_TABLE_B'], [neck, trunk, 2 - f['legs_supported']])
        score_c, pass_c = _clamp(table_a + extra, 1, 8)
        score_d, pass_d = _clamp(table_b + extra, 1, 7)
        value, (dc_c, dc_d) = _interpolate(_TABLES['RULA_TABLE_C'], [score_c, score_d])
        g_a = dc_c * pass_c + shaping
        g_b = dc_d * pass_d + shaping
        g_ua = g_a * da_ua * pass_ua
        g_la = g_a * da_la * pass_la
        g_wr = g_a * da_wr * pass_wr
        g_neck = g_b * db_neck * pass_neck
        g_trunk = g_b * db_trunk * pass_trunk
        grad = {
            'right_shoulder_flexion': g_ua * dband,
            'right_shoulder_abduction': g_ua * dabducted,
            'right_elbow_flexion': g_la * dlower_band,
            'right_shoulder_rotation': g_la * drotated,
            'right_wrist_flexion': g_wr * (dw_neutral + dw_15),
            'right_wrist_deviation': g_wr * ddeviated,
            'right_forearm_pronation': g_a * da_wt * dtwisted,
            'neck_flexion': g_neck * (dextended * (4.0 - flexed)
                                      + (1.0 - extended) * (dn_10 + dn_20)),
            'neck_rotation': g_neck * dneck_twist,
            'neck_lateral_bend': g_neck * dneck_side,
            'trunk_flexion': g_trunk * (1 - supported) * (dupright + dtr_20 + dtr_60),
            'trunk_rotation': g_trunk * dtrunk_twist,
            'trunk_lateral_bend': g_trunk * dtrunk_side,
        }
        return value + shaping * (table_a + table_b), grad

    def _reba(self, f: dict, c: dict, shaping: float) -> tuple[float, dict]:
        n_20, dn_20 = self._step('n>20', f['neck_flexion'])
        extended, dextended = c['extended']
        neck_twist, dneck_twist = c['neck_twist']
        neck_side, dneck_side = c['neck_side']
        # either(p, q) = 1 - (1 - p)(1 - q): d/dp = 1 - q.
        neck, pass_neck = _clamp(1.0 + 1.0 - (1.0 - n_20) * (1.0 - extended)
                                 + 1.0 - (1.0 - neck_twist) * (1.0 - neck_side), 1, 3)
        tr = f['trunk_flexion']
        upright, dupright = self._pair(tr, 't>u', 't<-u')
        forward, dforward = self._step('t>20', tr)
        backward, dbackward = self._step('t<-20', tr)
        tr_60, dtr_60 = self._step('t>60', tr)
        trunk_twist, dtrunk_twist = c['trunk_twist']
        trunk_side, dtrunk_side = c['trunk_side']
        trunk, pass_trunk = _clamp(
            1.0 + upright + 1.0 - (1.0 - forward) * (1.0 - backward) + tr_60
            + 1.0 - (1.0 - trunk_twist) * (1.0 - trunk_side), 1, 5)
        k = f['knee_flexion']
        k_60, dk_60 = self._step('k>60', k)
        k_30, dk_30 = self._step('k>=30', k)
        knee_add = k_30 * (1.0 - k_60) + 2.0 * k_60
        standing = 1 - f['legs_sitting']
        legs, pass_legs = _clamp(1.0 + f['legs_unilateral'] + standing * knee_add, 1, 4)
        load = f['load_kg']
        load_score = (self._step('load>=5', load)[0] + self._step('load>10', load)[0]
                      + f['shock'])
        band, dband = c['upper_arm_band']
        abducted, dabducted = c['abducted']
        rotated, drotated = c['rotated']
        upper_arm, pass_ua = _clamp(band + 1.0 - (1.0 - abducted) * (1.0 - rotated)
                                    + f['shoulder_raised'] - f['arm_supported'], 1, 6)
        lower_band, dlower_band = c['lower_arm_band']
        lower_arm, pass_la = _clamp(lower_band, 1, 2)
        w_15, dw_15 = self._pair(f['right_wrist_flexion'], 'w>15', 'w<-15')
        deviated, ddeviated = c['deviated']
        twisted, dtwisted = c['twisted_wrist']
        wrist, pass_wr = _clamp(1.0 + w_15 + 1.0 - (1.0 - deviated) * (1.0 - twisted), 1, 3)
        table_a, (da_trunk, da_neck, da_legs) = _interpolate(
            _TABLES['REBA_TABLE_A'], [trunk, neck, legs])
        table_b, (db_ua, db_la, db_wr) = _interpolate(
            _TABLES['REBA_TABLE_B'], [upper_arm, lower_arm, wrist])
        score_a, pass_a = _clamp(table_a + load_score, 1, 12)
        score_b, pass_b = _clamp(table_b + f['coupling'], 1, 12)
        value, (dc_a, dc_b) = _interpolate(_TABLES['REBA_TABLE_C'], [score_a, score_b])
        g_a = dc_a * pass_a + shaping
        g_b = dc_b * pass_b + shaping
        g_neck = g_a * da_neck * pass_neck
        g_trunk = g_a * da_trunk * pass_trunk
        g_ua = g_b * db_ua * pass_ua
        g_wr = g_b * db_wr * pass_wr
        grad = {
            'neck_flexion': g_neck * ((1.0 - extended) * dn_20 + (1.0 - n_20) * dextended),
            'neck_rotation': g_neck * (1.0 - neck_side) * dneck_twist,
            'neck_lateral_bend': g_neck * (1.0 - neck_twist) * dneck_side,
            'trunk_flexion': g_trunk * (dupright + (1.0 - backward) * dforward
                                        + (1.0 - forward) * dbackward + dtr_60),
            'trunk_rotation': g_trunk * (1.0 - trunk_side) * dtrunk_twist,
            'trunk_lateral_bend': g_trunk * (1.0 - trunk_twist) * dtrunk_side,
            'knee_flexion': g_a * da_legs * pass_legs * standing * (
                dk_30 * (1.0 - k_60) - k_30 * dk_60 + 2.0 * dk_60),
            'right_shoulder_flexion': g_ua * dband,
            'right_shoulder_abduction': g_ua * (1.0 - rotated) * dabducted,
            'right_shoulder_rotation': g_ua * (1.0 - abducted) * drotated,
            'right_elbow_flexion': g_b * db_la * pass_la * dlower_band,
            'right_wrist_flexion': g_wr * dw_15,
            'right_wrist_deviation': g_wr * (1.0 - twisted) * ddeviated,
            'right_forearm_pronation': g_wr * (1.0 - deviated) * dtwisted,
        }
        return value + shaping * (table_a + table_b), grad
