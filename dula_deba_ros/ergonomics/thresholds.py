"""Thresholds that turn joint angles into ergonomic inputs (spec section 2), in degrees."""
from dataclasses import asdict, dataclass, fields
import math
from typing import Mapping

from dula_deba_ros.exceptions import ConfigError


@dataclass(frozen=True)
class Thresholds:
    """Every configurable threshold of spec section 2, in degrees; recorded with each result.

    A flag is set when the magnitude is strictly greater than its threshold.

    Attributes:
        abduction_deg: Upper arm abducted if ``shoulder_abduction > abduction_deg``.
        arm_rotation_deg: REBA upper arm rotated, and RULA lower arm across the midline or out
            to the side, if ``abs(shoulder_rotation) > arm_rotation_deg``.
        wrist_deviation_deg: Wrist deviated if ``abs(wrist_deviation) > wrist_deviation_deg``.
        wrist_twist_deg: Wrist twisted near the end of its range if
            ``abs(forearm_pronation) > wrist_twist_deg``.
        neck_twist_deg: Neck twisted if ``abs(neck_rotation) > neck_twist_deg``.
        neck_side_bend_deg: Neck side bent if ``abs(neck_lateral_bend) > neck_side_bend_deg``.
        trunk_twist_deg: Trunk twisted if ``abs(trunk_rotation) > trunk_twist_deg``.
        trunk_side_bend_deg: Trunk side bent if
            ``abs(trunk_lateral_bend) > trunk_side_bend_deg``.
        trunk_upright_deg: Trunk upright if ``abs(trunk_flexion) <= trunk_upright_deg``.
        wrist_neutral_deg: RULA wrist neutral if ``abs(wrist_flexion) <= wrist_neutral_deg``.
        neck_extension_deg: Neck extended only if ``neck_flexion < -neck_extension_deg``.
    """

    abduction_deg: float = 30.0
    arm_rotation_deg: float = 45.0
    wrist_deviation_deg: float = 10.0
    wrist_twist_deg: float = 45.0
    neck_twist_deg: float = 10.0
    neck_side_bend_deg: float = 10.0
    trunk_twist_deg: float = 10.0
    trunk_side_bend_deg: float = 10.0
    trunk_upright_deg: float = 5.0
    wrist_neutral_deg: float = 5.0
    neck_extension_deg: float = 5.0

    def __post_init__(self):
        """Check that every threshold is a finite, non-negative number."""
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f'threshold {field.name} must be a number, got {value!r}')
            if not math.isfinite(value) or value < 0:
                raise ConfigError(
                    f'threshold {field.name} must be finite and >= 0, got {value!r}')
            object.__setattr__(self, field.name, float(value))
        # The RULA wrist bands are neutral, <= 15 and > 15 deg: a neutral tolerance past 15
        # would leave band 2 empty and make the rule ambiguous.
        if self.wrist_neutral_deg > 15.0:
            raise ConfigError('threshold wrist_neutral_deg must be <= 15 (RULA wrist band 2), '
                              f'got {self.wrist_neutral_deg}')
        if self.trunk_upright_deg > 20.0:
            raise ConfigError('threshold trunk_upright_deg must be <= 20 (trunk band 2), '
                              f'got {self.trunk_upright_deg}')

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> 'Thresholds':
        """Build thresholds from a mapping, rejecting unknown names."""
        known = {field.name for field in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f'unknown thresholds {unknown}; known: {sorted(known)}')
        return cls(**values)

    def as_dict(self) -> dict:
        """Return the thresholds as a plain dict, for results and reports."""
        return asdict(self)
