"""The smooth relaxation of RULA and REBA Score C (beyond the paper), batched in numpy.

Every band rule ``x > e`` becomes a soft step ``sigmoid((x - e - d) / T)`` with temperature
``T`` (degrees; tenths of kg for loads) and every table lookup a multilinear interpolation at
the (continuous) part scores. Away from band edges every step is 0 or 1 to within
``sigmoid(-distance / T)``, the part scores are integers and the interpolation returns the
table's cell, so the rounded value equals the exact score by construction. The shift ``d`` of
three temperatures (at most a quarter degree or 0.025 kg) puts inputs exactly on an edge on
the side the spec gives them (edges belong to the lower band, except ``30 <= knee`` and the
``2 <=``, ``5 <=`` kg loads). It takes the same encoded inputs as DULA/DEBA
(``encoding.encode``), so it is a drop-in surrogate with a per-joint gradient everywhere.

This module is the relaxation's one definition: its soft steps are :func:`step_coefficients`,
which :class:`SmoothGradient` (a batch, here) and :class:`~.smooth_scalar.ScalarSmooth` (one
posture in plain floats) read. Here every soft step is one row of a (steps, rows) array, the
step sums are one matrix product and the chain rule runs over blocks of rows small enough to
stay in the CPU cache.
"""
import numpy as np

from dula_deba_ros.ergonomics import tables
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import check_positive
from dula_deba_ros.surrogates.encoding import check_kind, FEATURES, JOINT_FEATURES

# Shift of each soft step into the band its edge does not hold: three temperatures (so an
# input exactly on the edge gets a step of sigmoid(-3) = 0.05), at most a quarter unit.
SHIFT_TEMPERATURES = 3.0
MAX_SHIFT_UNITS = 0.25
# Soft ``abs(x) > threshold``: the steps ``name+`` and ``name-``.
TWO_SIDED = ('rot', 'dev', 'twist', 'neck_twist', 'neck_side', 'trunk_twist', 'trunk_side')


def _step_table(kind: str, t: Thresholds) -> list:
    """(step, feature, sign, edge, unit, edge held by the upper band) of every soft step.

    The step is soft ``sign * x > edge`` (``>=`` when held), spec sections 2-4.
    """
    steps = [
        ('ua>20', 'right_shoulder_flexion', 1, 20.0, 1.0, False),
        ('ua>45', 'right_shoulder_flexion', 1, 45.0, 1.0, False),
        ('ua>90', 'right_shoulder_flexion', 1, 90.0, 1.0, False),
        ('ua<-20', 'right_shoulder_flexion', -1, 20.0, 1.0, False),
        ('la<60', 'right_elbow_flexion', -1, -60.0, 1.0, False),
        ('la>100', 'right_elbow_flexion', 1, 100.0, 1.0, False),
        ('abducted', 'right_shoulder_abduction', 1, t.abduction_deg, 1.0, False),
        ('w>15', 'right_wrist_flexion', 1, 15.0, 1.0, False),
        ('w<-15', 'right_wrist_flexion', -1, 15.0, 1.0, False),
        ('w>n', 'right_wrist_flexion', 1, t.wrist_neutral_deg, 1.0, False),
        ('w<-n', 'right_wrist_flexion', -1, t.wrist_neutral_deg, 1.0, False),
        ('n>10', 'neck_flexion', 1, 10.0, 1.0, False),
        ('n>20', 'neck_flexion', 1, 20.0, 1.0, False),
        ('n<-e', 'neck_flexion', -1, t.neck_extension_deg, 1.0, False),
        ('t>u', 'trunk_flexion', 1, t.trunk_upright_deg, 1.0, False),
        ('t<-u', 'trunk_flexion', -1, t.trunk_upright_deg, 1.0, False),
        ('t>20', 'trunk_flexion', 1, 20.0, 1.0, False),
        ('t<-20', 'trunk_flexion', -1, 20.0, 1.0, False),
        ('t>60', 'trunk_flexion', 1, 60.0, 1.0, False),
        ('load>=2', 'load_kg', 1, 2.0, 0.1, True),
        ('load>=5', 'load_kg', 1, 5.0, 0.1, True),
        ('load>10', 'load_kg', 1, 10.0, 0.1, False),
    ]
    for name, feature, threshold in zip(TWO_SIDED, (
            'right_shoulder_rotation', 'right_wrist_deviation', 'right_forearm_pronation',
            'neck_rotation', 'neck_lateral_bend', 'trunk_rotation', 'trunk_lateral_bend'), (
            t.arm_rotation_deg, t.wrist_deviation_deg, t.wrist_twist_deg, t.neck_twist_deg,
            t.neck_side_bend_deg, t.trunk_twist_deg, t.trunk_side_bend_deg)):
        steps += [(f'{name}+', feature, 1, threshold, 1.0, False),
                  (f'{name}-', feature, -1, threshold, 1.0, False)]
    if kind == 'deba':
        steps += [('k>=30', 'knee_flexion', 1, 30.0, 1.0, True),
                  ('k>60', 'knee_flexion', 1, 60.0, 1.0, False)]
    return [row for row in steps if row[1] in FEATURES[kind]]


def step_coefficients(kind: str, temperature_deg: float,
                      thresholds: Thresholds = Thresholds()) -> dict:
    """Every soft step of the relaxation as ``sigmoid(scale * x[feature] + offset)``.

    Args:
        kind: ``'dula'`` (RULA) or ``'deba'`` (REBA Score C).
        temperature_deg: Softness of the band steps, degrees (loads: tenths of this, kg).
        thresholds: Thresholds of spec section 2.

    Returns:
        Step name to ``(feature index, scale, offset)``, Python ints and floats, in the
        order of the step table.

    Raises:
        ConfigError: A temperature that is not > 0, or an unknown kind.
    """
    check_positive('temperature_deg', temperature_deg)
    index = {name: i for i, name in enumerate(FEATURES[check_kind(kind)])}
    out = {}
    for name, feature, sign, edge, unit, held in _step_table(kind, thresholds):
        temperature = float(temperature_deg) * unit
        shift = min(SHIFT_TEMPERATURES * temperature, MAX_SHIFT_UNITS * unit)
        out[name] = (index[feature], sign / temperature,
                     -(edge + (-shift if held else shift)) / temperature)
    return out


# Rows per block: the (steps, rows) arrays of a block stay in the L2 cache.
BLOCK_ROWS = 4096
# The worksheet tables both relaxations interpolate, by name.
TABLES = {name: getattr(tables, name) for name in (
    'RULA_TABLE_A', 'RULA_TABLE_B', 'RULA_TABLE_C', 'REBA_TABLE_A', 'REBA_TABLE_B',
    'REBA_TABLE_C')}


def _lerp(corners: np.ndarray, fracs: list) -> np.ndarray:
    """Multilinear interpolation of (2, ..., 2, B) corners (one axis per frac)."""
    for frac in fracs:
        corners = corners[0] + frac * (corners[1] - corners[0])
    return corners


class _Table:
    """One RULA/REBA table, flat, with the corner offsets of its cells."""

    def __init__(self, table: np.ndarray, dtype):
        self.flat = np.ascontiguousarray(table, dtype=dtype).reshape(-1)
        self.sizes = table.shape
        k = len(self.sizes)
        self.strides = [int(np.prod(self.sizes[d + 1:])) for d in range(k)]
        # Corner c has bit k - 1 - d for dimension d: reshaped to (2,) * k, axis d is dim d.
        self.offsets = np.array([sum(((c >> (k - 1 - d)) & 1) * self.strides[d]
                                     for d in range(k)) for c in range(2 ** k)])

    def __call__(self, scores: list) -> tuple:
        """Value (B,) at continuous 1-based scores (k arrays (B,)) and the k partials."""
        base, fracs, slopes = 0, [], []
        for size, stride, score in zip(self.sizes, self.strides, scores):
            index = score - 1
            slopes.append((index >= 0) & (index <= size - 1))
            index = np.minimum(np.maximum(index, 0), size - 1)
            low = np.minimum(np.floor(index), size - 2)
            fracs.append(index - low)
            base = base + low.astype(np.intp) * stride
        k = len(scores)
        corners = self.flat[self.offsets[:, None] + base].reshape((2,) * k + (-1,))
        value = _lerp(corners, fracs)
        partials = []
        for d in range(k):
            # The corners' difference along dimension d, interpolated along the others.
            before = (slice(None),) * d
            rest = fracs[:d] + fracs[d + 1:]
            partials.append(_lerp(corners[before + (1,)] - corners[before + (0,)], rest)
                            * slopes[d])
        return value, partials


def _clamp(x: np.ndarray, low: float, high: float) -> tuple:
    """Clamp ``x`` to ``[low, high]``, and its derivative (1 where ``low <= x <= high``)."""
    return np.minimum(np.maximum(x, low), high), (x >= low) & (x <= high)


class SmoothGradient:
    """Smooth RULA grand score (``kind='dula'``) or REBA Score C (``kind='deba'``) of one side.

    Value and joint-feature gradient over encoded rows, :meth:`value_and_gradient`.

    Args:
        kind: ``'dula'`` (RULA) or ``'deba'`` (REBA Score C).
        temperature_deg: Softness of the band steps, degrees (loads: tenths of this, kg).
        thresholds: Thresholds of spec section 2.
    """

    def __init__(self, kind: str, temperature_deg: float, thresholds: Thresholds = Thresholds()):
        """Build the step table (:func:`step_coefficients`) as arrays."""
        coefficients = step_coefficients(kind, temperature_deg, thresholds)
        self.kind = kind
        self.temperature_deg = float(temperature_deg)
        self.thresholds = thresholds
        self.n_joints = n_joints = len(JOINT_FEATURES[kind])
        self.index = {name: i for i, name in enumerate(FEATURES[kind])}
        self.steps = {name: i for i, name in enumerate(coefficients)}
        feature, scale, offset = zip(*coefficients.values())
        # sigmoid(z) = (1 + tanh(z / 2)) / 2.
        self._scale = np.array(scale) / 2
        self._offset = np.array(offset) / 2
        self.feature = np.array(feature)
        # Step sums: rows of ``sums @ steps`` are the linear parts of the part scores.
        names = self._sum_names()
        self._sums = np.zeros((len(names), len(self.steps)))
        for row, terms in enumerate(names.values()):
            for term in terms:
                self._sums[row, self.steps[term]] = 1.0
        self._sum_row = {name: row for row, name in enumerate(names)}
        # Step to joint feature, to gather the steps' gradients (one product).
        self._to_feature = np.zeros((n_joints, len(self.steps)))
        joint_steps = self.feature < n_joints
        self._to_feature[self.feature[joint_steps], np.flatnonzero(joint_steps)] = 1.0
        self._cache = {}

    def _sum_names(self) -> dict:
        pair = {name: (f'{name}+', f'{name}-') for name in TWO_SIDED}
        if self.kind == 'dula':
            return {
                'upper_arm': ('ua>20', 'ua>45', 'ua>90', 'ua<-20', 'abducted'),
                'lower_arm': ('la<60', 'la>100') + pair['rot'],
                'wrist': ('w>n', 'w<-n', 'w>15', 'w<-15') + pair['dev'],
                'wrist_twist': pair['twist'],
                'neck_band': ('n>10', 'n>20'),
                'neck_adjust': pair['neck_twist'] + pair['neck_side'],
                'trunk_band': ('t>u', 't<-u', 't>20', 't>60'),
                'trunk_adjust': pair['trunk_twist'] + pair['trunk_side'],
            }
        return {
            'upper_arm_band': ('ua>20', 'ua>45', 'ua>90', 'ua<-20'),
            'rot': pair['rot'], 'dev': pair['dev'], 'twist': pair['twist'],
            'neck_twist': pair['neck_twist'], 'neck_side': pair['neck_side'],
            'trunk_twist': pair['trunk_twist'], 'trunk_side': pair['trunk_side'],
            'trunk_band': ('t>u', 't<-u', 't>60'), 'wrist_band': ('w>15', 'w<-15'),
            'lower_arm': ('la<60', 'la>100'),
        }

    def _typed(self, dtype) -> dict:
        """The constants in ``dtype``, converted once."""
        if dtype not in self._cache:
            self._cache[dtype] = dict(
                scale=self._scale.astype(dtype)[:, None],
                offset=self._offset.astype(dtype)[:, None],
                sums=self._sums.astype(dtype), to_feature=self._to_feature.astype(dtype),
                tables={name: _Table(t, dtype) for name, t in TABLES.items()})
        return self._cache[dtype]

    def value_and_gradient(self, x: np.ndarray, shaping: float = 0.0) -> tuple:
        """Value and gradient by the joint features.

        Args:
            x: Encoded rows, (B, n_features), float32 or float64 (the arithmetic's).
            shaping: Add ``shaping`` times the sum of the two group scores (RULA Tables A and
                B; REBA Tables A and B), the optimizers' softer stages.

        Returns:
            (values (B,), gradients (B, n_joints)), score and score per degree.
        """
        x = np.asarray(x)
        if x.dtype not in (np.float32, np.float64):
            x = x.astype(np.float64)
        values = np.empty(len(x), dtype=x.dtype)
        grads = np.empty((len(x), self.n_joints), dtype=x.dtype)
        for start in range(0, len(x), BLOCK_ROWS):
            rows = slice(start, start + BLOCK_ROWS)
            values[rows], grads[rows] = self._block(x[rows], shaping)
        return values, grads

    def _block(self, x, shaping):
        c = self._typed(x.dtype)
        xt = np.ascontiguousarray(x.T)                                   # (F, B)
        t = np.tanh(xt[self.feature] * c['scale'] + c['offset'])        # (S, B)
        s = 0.5 + 0.5 * t
        # ds/dx = s (1 - s) sign / T = (1 - t^2) scale / 2.
        ds = (0.5 - 0.5 * t * t) * c['scale']
        u = c['sums'] @ s                                                # (parts, B)
        part = {name: u[row] for name, row in self._sum_row.items()}
        f = {name: xt[i] for name, i in self.index.items()}
        step = {name: s[i] for name, i in self.steps.items()}
        # g_u, g_s: d(value)/d(step sums) and d(value)/d(single steps) beyond the sums.
        g_u = np.zeros_like(u)
        g_s = np.zeros_like(s)
        rule = self._rula if self.kind == 'dula' else self._reba
        value = rule(f, step, part, c['tables'], shaping, g_u, g_s)
        g_s += c['sums'].T @ g_u
        grad = (c['to_feature'] @ (g_s * ds)).T
        return value, grad

    def _rula(self, f, s, p, tables, shaping, g_u, g_s):
        r = self._sum_row
        upper_arm, m_ua = _clamp(1 + p['upper_arm'] + f['shoulder_raised']
                                 - f['arm_supported'], 1, 6)
        lower_arm, m_la = _clamp(1 + p['lower_arm'], 1, 3)
        wrist, m_w = _clamp(1 + p['wrist'], 1, 4)
        table_a, (a_ua, a_la, a_w, a_wt) = tables['RULA_TABLE_A'](
            [upper_arm, lower_arm, wrist, 1 + p['wrist_twist']])
        over_2, over_10 = s['load>=2'], s['load>10']
        sustained = f['load_static'] + f['load_repeated']
        heavy = 3 - f['paper_rule'] * (1 - sustained)
        force = over_2 * (1 - over_10) * (1 + sustained) + over_10 * heavy
        extra = f['muscle_use'] + f['shock'] * 3 + (1 - f['shock']) * force
        extended = s['n<-e']
        neck_band = 1 + p['neck_band']
        neck, m_neck = _clamp(extended * 4 + (1 - extended) * neck_band + p['neck_adjust'],
                              1, 6)
        supported = f['trunk_supported']
        trunk, m_trunk = _clamp(supported + (1 - supported) * (1 + p['trunk_band'])
                                + p['trunk_adjust'], 1, 6)
        table_b, (b_neck, b_trunk, _) = tables['RULA_TABLE_B'](
            [neck, trunk, 2 - f['legs_supported']])
        score_c, m_c = _clamp(table_a + extra, 1, 8)
        score_d, m_d = _clamp(table_b + extra, 1, 7)
        value, (dc, dd) = tables['RULA_TABLE_C']([score_c, score_d])
        g_a = dc * m_c + shaping
        g_b = dd * m_d + shaping
        g_u[r['upper_arm']] = g_a * a_ua * m_ua
        g_u[r['lower_arm']] = g_a * a_la * m_la
        g_u[r['wrist']] = g_a * a_w * m_w
        g_u[r['wrist_twist']] = g_a * a_wt
        g_neck = g_b * b_neck * m_neck
        g_u[r['neck_band']] = g_neck * (1 - extended)
        g_u[r['neck_adjust']] = g_neck
        g_s[self.steps['n<-e']] = g_neck * (4 - neck_band)
        g_trunk = g_b * b_trunk * m_trunk
        g_u[r['trunk_band']] = g_trunk * (1 - supported)
        g_u[r['trunk_adjust']] = g_trunk
        return value + shaping * (table_a + table_b)

    def _reba(self, f, s, p, tables, shaping, g_u, g_s):
        r, steps = self._sum_row, self.steps

        def either(a, b):
            return a + b - a * b

        n_20, extended = s['n>20'], s['n<-e']
        twist, side = p['neck_twist'], p['neck_side']
        neck, m_neck = _clamp(1 + either(n_20, extended) + either(twist, side), 1, 3)
        forward, backward = s['t>20'], s['t<-20']
        t_twist, t_side = p['trunk_twist'], p['trunk_side']
        trunk, m_trunk = _clamp(1 + p['trunk_band'] + either(forward, backward)
                                + either(t_twist, t_side), 1, 5)
        k_30, k_60 = s['k>=30'], s['k>60']
        standing = 1 - f['legs_sitting']
        knee_add = k_30 * (1 - k_60) + 2 * k_60
        legs, m_legs = _clamp(1 + f['legs_unilateral'] + standing * knee_add, 1, 4)
        load_score = s['load>=5'] + s['load>10'] + f['shock']
        table_a, (a_trunk, a_neck, a_legs) = tables['REBA_TABLE_A']([trunk, neck, legs])
        abducted, rotated = s['abducted'], p['rot']
        upper_arm, m_ua = _clamp(1 + p['upper_arm_band'] + either(abducted, rotated)
                                 + f['shoulder_raised'] - f['arm_supported'], 1, 6)
        lower_arm, m_la = _clamp(1 + p['lower_arm'], 1, 2)
        deviated, twisted = p['dev'], p['twist']
        wrist, m_w = _clamp(1 + p['wrist_band'] + either(deviated, twisted), 1, 3)
        table_b, (b_ua, b_la, b_w) = tables['REBA_TABLE_B']([upper_arm, lower_arm, wrist])
        score_a, m_a = _clamp(table_a + load_score, 1, 12)
        score_b, m_b = _clamp(table_b + f['coupling'], 1, 12)
        value, (dc_a, dc_b) = tables['REBA_TABLE_C']([score_a, score_b])
        g_a = dc_a * m_a + shaping
        g_b = dc_b * m_b + shaping
        # either(a, b) = 1 - (1 - a)(1 - b): d/da = 1 - b.
        g_neck = g_a * a_neck * m_neck
        g_s[steps['n>20']] = g_neck * (1 - extended)
        g_s[steps['n<-e']] = g_neck * (1 - n_20)
        g_u[r['neck_twist']] = g_neck * (1 - side)
        g_u[r['neck_side']] = g_neck * (1 - twist)
        g_trunk = g_a * a_trunk * m_trunk
        g_u[r['trunk_band']] = g_trunk
        g_s[steps['t>20']] = g_trunk * (1 - backward)
        g_s[steps['t<-20']] = g_trunk * (1 - forward)
        g_u[r['trunk_twist']] = g_trunk * (1 - t_side)
        g_u[r['trunk_side']] = g_trunk * (1 - t_twist)
        g_legs = g_a * a_legs * m_legs * standing
        g_s[steps['k>=30']] = g_legs * (1 - k_60)
        g_s[steps['k>60']] = g_legs * (2 - k_30)
        g_ua = g_b * b_ua * m_ua
        g_u[r['upper_arm_band']] = g_ua
        g_s[steps['abducted']] = g_ua * (1 - rotated)
        g_u[r['rot']] = g_ua * (1 - abducted)
        g_u[r['lower_arm']] = g_b * b_la * m_la
        g_w = g_b * b_w * m_w
        g_u[r['wrist_band']] = g_w
        g_u[r['dev']] = g_w * (1 - twisted)
        g_u[r['twist']] = g_w * (1 - deviated)
        return value + shaping * (table_a + table_b)
