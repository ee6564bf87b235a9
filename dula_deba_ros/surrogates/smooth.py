"""An analytic smooth relaxation of RULA and REBA Score C (beyond the paper).

Every band rule ``x > e`` becomes a soft step ``sigmoid((x - e - d) / T)`` with temperature
``T`` (degrees; tenths of kg for loads) and every table lookup a multilinear interpolation at
the (continuous) part scores. Away from band edges every step is 0 or 1 to within
``sigmoid(-distance / T)``, the part scores are integers and the interpolation returns the
table's cell, so the rounded value equals the exact score by construction. The shift ``d`` of
three temperatures (at most a quarter degree or 0.025 kg) puts inputs exactly on an edge on
the side the spec gives them (edges belong to the lower band, except ``30 <= knee`` and the
``2 <=``, ``5 <=`` kg loads).

It takes the same encoded inputs as DULA/DEBA (``encoding.encode``), so it is a drop-in
surrogate with a per-joint gradient everywhere.
"""
import functools

import numpy as np
import torch
from torch import nn

from dula_deba_ros.ergonomics import tables
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.encoding import check_kind, FEATURES

# Shift of each soft step into the band its edge does not hold: three temperatures (so an
# input exactly on the edge gets a step of sigmoid(-3) = 0.05), at most a quarter unit.
SHIFT_TEMPERATURES = 3.0
MAX_SHIFT_UNITS = 0.25


@functools.lru_cache(maxsize=None)
def _corner_layout(sizes: tuple) -> tuple:
    """Strides of a C-ordered table and the flat offsets of its 2**k cell corners.

    Corner ``c`` has bit ``k - 1 - d`` of ``c`` for dimension ``d``, the order in which
    :func:`interpolate` builds its weights by outer products.
    """
    k = len(sizes)
    strides = [int(np.prod(sizes[d + 1:])) for d in range(k)]
    offsets = [sum(((c >> (k - 1 - d)) & 1) * strides[d] for d in range(k))
               for c in range(2 ** k)]
    return strides, torch.tensor(offsets)


def interpolate(table: torch.Tensor, scores: list) -> torch.Tensor:
    """Multilinear interpolation of a table at continuous 1-based scores.

    All ``2**k`` corners are gathered in one indexing of the flat table, with weights built
    as outer products of the per-dimension ``(1 - frac, frac)`` pairs.

    Args:
        table: (n_1, ..., n_k) values, every n_i >= 2.
        scores: k tensors of one batch shape (...), each clamped to 1..n_i.

    Returns:
        Interpolated values, shape (...).
    """
    strides, offsets = _corner_layout(tuple(table.shape))
    base, weights = 0, None
    for d, score in enumerate(scores):
        index = (score - 1).clamp(0, table.shape[d] - 1)
        low = index.detach().floor().clamp(max=table.shape[d] - 2)
        frac = index - low
        base = base + low.long() * strides[d]
        pair = torch.stack([1 - frac, frac], dim=-1)                     # (..., 2)
        weights = pair if weights is None else (
            weights[..., :, None] * pair[..., None, :]).flatten(-2)      # (..., 2**(d+1))
    return (weights * table.reshape(-1)[base[..., None] + offsets]).sum(-1)


class SmoothErgonomics(nn.Module):
    """Smooth RULA grand score (``kind='dula'``) or REBA Score C (``kind='deba'``) of one side.

    Args:
        kind: ``'dula'`` (RULA) or ``'deba'`` (REBA Score C).
        temperature_deg: Softness of the band steps, degrees (loads: tenths of this, kg).
        thresholds: Thresholds of spec section 2.
    """

    def __init__(self, kind: str = 'dula', temperature_deg: float = 1.0,
                 thresholds: Thresholds = Thresholds()):
        """Store the tables as buffers, and every soft step as one row of a step table."""
        super().__init__()
        if not temperature_deg > 0:
            raise ConfigError(f'temperature_deg must be > 0, got {temperature_deg}')
        self.kind = check_kind(kind)
        self.temperature_deg = float(temperature_deg)
        self.thresholds = thresholds
        self.index = {name: i for i, name in enumerate(FEATURES[kind])}
        for name in ('RULA_TABLE_A', 'RULA_TABLE_B', 'RULA_TABLE_C', 'REBA_TABLE_A',
                     'REBA_TABLE_B', 'REBA_TABLE_C'):
            table = torch.tensor(getattr(tables, name).astype(float), dtype=torch.float32)
            self.register_buffer(name.lower(), table, persistent=False)
        t = thresholds
        # (step name, feature, sign, edge, unit, edge held by the upper band): the step is
        # soft ``sign * x > edge`` (``>=`` when held), spec sections 2-4.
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
        for name, feature, threshold in (
                ('rot', 'right_shoulder_rotation', t.arm_rotation_deg),
                ('dev', 'right_wrist_deviation', t.wrist_deviation_deg),
                ('twist', 'right_forearm_pronation', t.wrist_twist_deg),
                ('neck_twist', 'neck_rotation', t.neck_twist_deg),
                ('neck_side', 'neck_lateral_bend', t.neck_side_bend_deg),
                ('trunk_twist', 'trunk_rotation', t.trunk_twist_deg),
                ('trunk_side', 'trunk_lateral_bend', t.trunk_side_bend_deg)):
            steps += [(f'{name}+', feature, 1, threshold, 1.0, False),
                      (f'{name}-', feature, -1, threshold, 1.0, False)]
        if kind == 'deba':
            steps += [('k>=30', 'knee_flexion', 1, 30.0, 1.0, True),
                      ('k>60', 'knee_flexion', 1, 60.0, 1.0, False)]
        steps = [row for row in steps if row[1] in self.index]
        self.steps = {row[0]: i for i, row in enumerate(steps)}
        self._constant('step_feature', torch.tensor([self.index[r[1]] for r in steps]))
        self._constant('step_sign', torch.tensor([float(r[2]) for r in steps]))
        self._constant('step_edge', torch.tensor([r[3] for r in steps]))
        self._constant('step_unit', torch.tensor([r[4] for r in steps]))
        self._constant('step_held', torch.tensor([-1.0 if r[5] else 1.0 for r in steps]))

    def _constant(self, name, value):
        """Register a buffer that is rebuilt from the spec, not saved in checkpoints."""
        self.register_buffer(name, value, persistent=False)

    def _steps(self, x):
        """All soft steps at once, (..., n_features) -> (..., n_steps)."""
        temperature = self.temperature_deg * self.step_unit
        shift = torch.minimum(SHIFT_TEMPERATURES * temperature, MAX_SHIFT_UNITS * self.step_unit)
        z = x[..., self.step_feature] * self.step_sign
        return torch.sigmoid((z - self.step_edge - shift * self.step_held) / temperature)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Return the smooth score, (..., n_features) -> (...)."""
        # unbind: one backward node for all columns (per-column indexing would fill a full-size
        # zero gradient for each of them).
        f = dict(zip(self.index, x.unbind(-1)))
        s = dict(zip(self.steps, self._steps(x).unbind(-1)))
        for name in ('rot', 'dev', 'twist', 'neck_twist', 'neck_side', 'trunk_twist',
                     'trunk_side'):
            s[name] = s[f'{name}+'] + s[f'{name}-']
        return self._rula(f, s) if self.kind == 'dula' else self._reba(f, s)

    def _force(self, f, s):
        """Soft RULA force/load score (spec section 3, both rules)."""
        over_2, over_10 = s['load>=2'], s['load>10']
        sustained = f['load_static'] + f['load_repeated']
        heavy = 3 - f['paper_rule'] * (1 - sustained)
        force = over_2 * (1 - over_10) * (1 + sustained) + over_10 * heavy
        return f['shock'] * 3 + (1 - f['shock']) * force

    @staticmethod
    def _upper_arm_band(s):
        return 1 + s['ua>20'] + s['ua>45'] + s['ua>90'] + s['ua<-20']

    def _rula(self, f, s):
        upper_arm = (self._upper_arm_band(s) + f['shoulder_raised'] + s['abducted']
                     - f['arm_supported']).clamp(1, 6)
        lower_arm = (1 + s['la<60'] + s['la>100'] + s['rot']).clamp(1, 3)
        wrist = (1 + s['w>n'] + s['w<-n'] + s['w>15'] + s['w<-15'] + s['dev']).clamp(1, 4)
        wrist_twist = 1 + s['twist']
        table_a = interpolate(self.rula_table_a, [upper_arm, lower_arm, wrist, wrist_twist])
        extra = f['muscle_use'] + self._force(f, s)
        extended = s['n<-e']
        neck = (extended * 4 + (1 - extended) * (1 + s['n>10'] + s['n>20'])
                + s['neck_twist'] + s['neck_side']).clamp(1, 6)
        trunk_band = 1 + s['t>u'] + s['t<-u'] + s['t>20'] + s['t>60']
        supported = f['trunk_supported']
        trunk = (supported + (1 - supported) * trunk_band + s['trunk_twist']
                 + s['trunk_side']).clamp(1, 6)
        legs = 2 - f['legs_supported']
        table_b = interpolate(self.rula_table_b, [neck, trunk, legs])
        score_c = (table_a + extra).clamp(1, 8)
        score_d = (table_b + extra).clamp(1, 7)
        return interpolate(self.rula_table_c, [score_c, score_d])

    def _reba(self, f, s):
        def either(p, q):
            return 1 - (1 - p) * (1 - q)

        neck = (1 + either(s['n>20'], s['n<-e'])
                + either(s['neck_twist'], s['neck_side'])).clamp(1, 3)
        trunk = (1 + s['t>u'] + s['t<-u'] + either(s['t>20'], s['t<-20']) + s['t>60']
                 + either(s['trunk_twist'], s['trunk_side'])).clamp(1, 5)
        knee_add = s['k>=30'] * (1 - s['k>60']) + 2 * s['k>60']
        legs = (1 + f['legs_unilateral'] + (1 - f['legs_sitting']) * knee_add).clamp(1, 4)
        load_score = s['load>=5'] + s['load>10'] + f['shock']
        score_a = (interpolate(self.reba_table_a, [trunk, neck, legs]) + load_score).clamp(1, 12)
        upper_arm = (self._upper_arm_band(s) + either(s['abducted'], s['rot'])
                     + f['shoulder_raised'] - f['arm_supported']).clamp(1, 6)
        lower_arm = (1 + s['la<60'] + s['la>100']).clamp(1, 2)
        wrist = (1 + s['w>15'] + s['w<-15'] + either(s['dev'], s['twist'])).clamp(1, 3)
        score_b = (interpolate(self.reba_table_b, [upper_arm, lower_arm, wrist])
                   + f['coupling']).clamp(1, 12)
        return interpolate(self.reba_table_c, [score_a, score_b])
