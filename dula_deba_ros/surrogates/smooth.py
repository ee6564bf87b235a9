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


def interpolate(table: torch.Tensor, scores: list) -> torch.Tensor:
    """Multilinear interpolation of a table at continuous 1-based scores.

    Args:
        table: (n_1, ..., n_k) values.
        scores: k tensors of one batch shape (...), each clamped to 1..n_i.

    Returns:
        Interpolated values, shape (...).
    """
    lows, fracs = [], []
    for dim, score in enumerate(scores):
        index = (score - 1).clamp(0, table.shape[dim] - 1)
        low = index.detach().floor().clamp(max=max(table.shape[dim] - 2, 0))
        lows.append(low.long())
        fracs.append(index - low)
    out = torch.zeros_like(scores[0])
    for corner in range(2 ** len(scores)):
        weight = torch.ones_like(scores[0])
        index = []
        for dim in range(len(scores)):
            upper = (corner >> dim) & 1
            weight = weight * (fracs[dim] if upper else 1 - fracs[dim])
            index.append((lows[dim] + upper).clamp(max=table.shape[dim] - 1))
        out = out + weight * table[tuple(index)]
    return out


class SmoothErgonomics(nn.Module):
    """Smooth RULA grand score (``kind='dula'``) or REBA Score C (``kind='deba'``) of one side.

    Args:
        kind: ``'dula'`` (RULA) or ``'deba'`` (REBA Score C).
        temperature_deg: Softness of the band steps, degrees (loads: tenths of this, kg).
        thresholds: Thresholds of spec section 2.
    """

    def __init__(self, kind: str = 'dula', temperature_deg: float = 1.0,
                 thresholds: Thresholds = Thresholds()):
        """Store the tables as buffers and the thresholds."""
        super().__init__()
        if not temperature_deg > 0:
            raise ConfigError(f'temperature_deg must be > 0, got {temperature_deg}')
        self.kind = check_kind(kind)
        self.temperature_deg = float(temperature_deg)
        self.thresholds = thresholds
        self.index = {name: i for i, name in enumerate(FEATURES[kind])}
        for name in ('RULA_TABLE_A', 'RULA_TABLE_B', 'RULA_TABLE_C', 'REBA_TABLE_A',
                     'REBA_TABLE_B', 'REBA_TABLE_C'):
            self.register_buffer(name.lower(), torch.tensor(getattr(tables, name).astype(float),
                                                            dtype=torch.float32))

    def _above(self, x, edge, unit=1.0, holds_edge=False):
        """Soft ``x > edge`` (or ``x >= edge`` when ``holds_edge``)."""
        temperature = self.temperature_deg * unit
        shift = min(SHIFT_TEMPERATURES * temperature, MAX_SHIFT_UNITS * unit)
        shift = -shift if holds_edge else shift
        return torch.sigmoid((x - edge - shift) / temperature)

    def _beyond(self, x, threshold):
        """Soft ``abs(x) > threshold``."""
        return self._above(x, threshold) + self._above(-x, threshold)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Return the smooth score, (..., n_features) -> (...)."""
        f = {name: x[..., i] for name, i in self.index.items()}
        t = self.thresholds
        a = f['right_shoulder_flexion']
        upper_arm_band = (1 + self._above(a, 20) + self._above(a, 45) + self._above(a, 90)
                          + self._above(-a, 20))
        e = f['right_elbow_flexion']
        lower_arm_band = 1 + self._above(60 - e, 0) + self._above(e, 100)
        rotated = self._beyond(f['right_shoulder_rotation'], t.arm_rotation_deg)
        abducted = self._above(f['right_shoulder_abduction'], t.abduction_deg)
        deviated = self._beyond(f['right_wrist_deviation'], t.wrist_deviation_deg)
        twisted_wrist = self._beyond(f['right_forearm_pronation'], t.wrist_twist_deg)
        w = f['right_wrist_flexion']
        n = f['neck_flexion']
        tr = f['trunk_flexion']
        neck_twist = self._beyond(f['neck_rotation'], t.neck_twist_deg)
        neck_side = self._beyond(f['neck_lateral_bend'], t.neck_side_bend_deg)
        trunk_twist = self._beyond(f['trunk_rotation'], t.trunk_twist_deg)
        trunk_side = self._beyond(f['trunk_lateral_bend'], t.trunk_side_bend_deg)
        extended = self._above(-n, t.neck_extension_deg)
        if self.kind == 'dula':
            return self._rula(f, upper_arm_band, lower_arm_band, rotated, abducted, deviated,
                              twisted_wrist, w, n, tr, neck_twist, neck_side, trunk_twist,
                              trunk_side, extended)
        return self._reba(f, upper_arm_band, lower_arm_band, rotated, abducted, deviated,
                          twisted_wrist, w, n, tr, neck_twist, neck_side, trunk_twist,
                          trunk_side, extended)

    def _force(self, f):
        """Soft RULA force/load score (spec section 3, both rules)."""
        load = f['load_kg']
        over_2 = self._above(load, 2.0, 0.1, holds_edge=True)
        over_10 = self._above(load, 10.0, 0.1)
        sustained = f['load_static'] + f['load_repeated']
        heavy = 3 - f['paper_rule'] * (1 - sustained)
        force = over_2 * (1 - over_10) * (1 + sustained) + over_10 * heavy
        return f['shock'] * 3 + (1 - f['shock']) * force

    def _rula(self, f, upper_arm_band, lower_arm_band, rotated, abducted, deviated,
              twisted_wrist, w, n, tr, neck_twist, neck_side, trunk_twist, trunk_side,
              extended):
        t = self.thresholds
        upper_arm = (upper_arm_band + f['shoulder_raised'] + abducted
                     - f['arm_supported']).clamp(1, 6)
        lower_arm = (lower_arm_band + rotated).clamp(1, 3)
        wrist = (1 + self._beyond(w, t.wrist_neutral_deg) + self._beyond(w, 15.0)
                 + deviated).clamp(1, 4)
        wrist_twist = 1 + twisted_wrist
        table_a = interpolate(self.rula_table_a, [upper_arm, lower_arm, wrist, wrist_twist])
        extra = f['muscle_use'] + self._force(f)
        neck = (extended * 4 + (1 - extended) * (1 + self._above(n, 10) + self._above(n, 20))
                + neck_twist + neck_side).clamp(1, 6)
        trunk_band = (1 + self._beyond(tr, t.trunk_upright_deg) + self._above(tr, 20)
                      + self._above(tr, 60))
        supported = f['trunk_supported']
        trunk = (supported + (1 - supported) * trunk_band + trunk_twist
                 + trunk_side).clamp(1, 6)
        legs = 2 - f['legs_supported']
        table_b = interpolate(self.rula_table_b, [neck, trunk, legs])
        score_c = (table_a + extra).clamp(1, 8)
        score_d = (table_b + extra).clamp(1, 7)
        return interpolate(self.rula_table_c, [score_c, score_d])

    def _reba(self, f, upper_arm_band, lower_arm_band, rotated, abducted, deviated,
              twisted_wrist, w, n, tr, neck_twist, neck_side, trunk_twist, trunk_side,
              extended):
        t = self.thresholds

        def either(p, q):
            return 1 - (1 - p) * (1 - q)

        neck = (1 + either(self._above(n, 20), extended)
                + either(neck_twist, neck_side)).clamp(1, 3)
        trunk = (1 + self._beyond(tr, t.trunk_upright_deg)
                 + either(self._above(tr, 20), self._above(-tr, 20)) + self._above(tr, 60)
                 + either(trunk_twist, trunk_side)).clamp(1, 5)
        k = f['knee_flexion']
        knee_add = (self._above(k, 30, holds_edge=True) * (1 - self._above(k, 60))
                    + 2 * self._above(k, 60))
        legs = (1 + f['legs_unilateral'] + (1 - f['legs_sitting']) * knee_add).clamp(1, 4)
        load = f['load_kg']
        load_score = (self._above(load, 5.0, 0.1, holds_edge=True) + self._above(load, 10.0, 0.1)
                      + f['shock'])
        score_a = (interpolate(self.reba_table_a, [trunk, neck, legs]) + load_score).clamp(1, 12)
        upper_arm = (upper_arm_band + either(abducted, rotated) + f['shoulder_raised']
                     - f['arm_supported']).clamp(1, 6)
        lower_arm = lower_arm_band.clamp(1, 2)
        wrist = (1 + self._beyond(w, 15.0) + either(deviated, twisted_wrist)).clamp(1, 3)
        score_b = (interpolate(self.reba_table_b, [upper_arm, lower_arm, wrist])
                   + f['coupling']).clamp(1, 12)
        return interpolate(self.reba_table_c, [score_a, score_b])
