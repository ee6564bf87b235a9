"""The 22 canonical human joints: names, order, units and default ranges of motion.

Spec section 1. Angles are radians on every ROS interface and degrees inside the scoring
rules. Flexion is positive, extension negative, and 0 is the anatomical neutral posture
(standing, arms hanging, palms facing the thighs). A posture is an array of shape ``(..., 22)``
in the order of :data:`CANONICAL_JOINTS`.
"""
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from dula_deba_ros.exceptions import ConfigError, JointError

SIDES = ('right', 'left')

AXIAL_JOINTS = (
    'trunk_flexion',
    'trunk_lateral_bend',
    'trunk_rotation',
    'neck_flexion',
    'neck_lateral_bend',
    'neck_rotation',
)

SIDE_JOINTS = (
    'shoulder_flexion',
    'shoulder_abduction',
    'shoulder_rotation',
    'elbow_flexion',
    'forearm_pronation',
    'wrist_flexion',
    'wrist_deviation',
    'knee_flexion',
)

CANONICAL_JOINTS = AXIAL_JOINTS + tuple(
    f'{side}_{joint}' for side in SIDES for joint in SIDE_JOINTS)

NUM_JOINTS = len(CANONICAL_JOINTS)

JOINT_INDEX = {name: index for index, name in enumerate(CANONICAL_JOINTS)}

# Spec section 1, default range of motion (deg) of each joint.
_AXIAL_ROM_DEG = {
    'trunk_flexion': (-30.0, 90.0),
    'trunk_lateral_bend': (-35.0, 35.0),
    'trunk_rotation': (-45.0, 45.0),
    'neck_flexion': (-60.0, 50.0),
    'neck_lateral_bend': (-45.0, 45.0),
    'neck_rotation': (-80.0, 80.0),
}
_SIDE_ROM_DEG = {
    'shoulder_flexion': (-60.0, 180.0),
    'shoulder_abduction': (-30.0, 180.0),
    'shoulder_rotation': (-90.0, 70.0),
    'elbow_flexion': (0.0, 150.0),
    'forearm_pronation': (-85.0, 80.0),
    'wrist_flexion': (-70.0, 80.0),
    'wrist_deviation': (-20.0, 30.0),
    'knee_flexion': (0.0, 140.0),
}
DEFAULT_RANGE_OF_MOTION_DEG = {
    **_AXIAL_ROM_DEG,
    **{f'{side}_{joint}': rom for side in SIDES for joint, rom in _SIDE_ROM_DEG.items()},
}

# How far beyond its range of motion a live input's angle may lie before the message is
# rejected, deg. Real motion capture exceeds the spec's ranges (the Xsens recording
# kicking-003.mvnx by up to 19.8 deg: wrist deviation; shoulder rotation by 7), so the margin
# leaves 10 deg above that; a unit mistake (degrees sent as radians) multiplies an angle by 57 and
# lands far outside: any joint above 3.7 "rad" (210 deg), a wrist deviation above 1.05.
DEFAULT_ROM_MARGIN_DEG = 30.0
# Spec ranges of the canonical joints in canonical order, radians (the live check's bounds).
_LOWER_RAD = np.deg2rad([DEFAULT_RANGE_OF_MOTION_DEG[name][0] for name in CANONICAL_JOINTS])
_UPPER_RAD = np.deg2rad([DEFAULT_RANGE_OF_MOTION_DEG[name][1] for name in CANONICAL_JOINTS])

# Joints whose sign flips when a posture is mirrored left to right: side bends and axial
# twists of the trunk and neck. Scores use their magnitude, so mirroring keeps every score.
MIRROR_SIGN = np.array(
    [-1.0 if name in ('trunk_lateral_bend', 'trunk_rotation', 'neck_lateral_bend',
                      'neck_rotation') else 1.0 for name in CANONICAL_JOINTS])


# Canonical index that each joint takes its value from when a posture is mirrored.
MIRROR_ORDER = np.array(
    list(range(len(AXIAL_JOINTS)))
    + list(range(len(AXIAL_JOINTS) + len(SIDE_JOINTS), NUM_JOINTS))
    + list(range(len(AXIAL_JOINTS), len(AXIAL_JOINTS) + len(SIDE_JOINTS))))


@dataclass(frozen=True)
class RangeOfMotion:
    """Ranges of motion of the canonical joints, in degrees.

    Attributes:
        limits_deg: Joint name to ``(lower, upper)`` in degrees; every canonical joint.
    """

    limits_deg: Mapping[str, tuple[float, float]]

    def __post_init__(self):
        """Validate that every canonical joint has a finite, ordered range."""
        unknown = sorted(set(self.limits_deg) - set(CANONICAL_JOINTS))
        if unknown:
            raise JointError(f'range of motion names unknown joints: {unknown}')
        missing = [name for name in CANONICAL_JOINTS if name not in self.limits_deg]
        if missing:
            raise JointError(f'range of motion is missing joints: {missing}')
        for name, (lower, upper) in self.limits_deg.items():
            if not (np.isfinite(lower) and np.isfinite(upper) and lower < upper):
                raise JointError(f'range of motion of {name} is not a finite interval: '
                                 f'({lower}, {upper})')

    @classmethod
    def default(cls) -> 'RangeOfMotion':
        """Return the spec's default ranges (:data:`DEFAULT_RANGE_OF_MOTION_DEG`)."""
        return cls(dict(DEFAULT_RANGE_OF_MOTION_DEG))

    @property
    def lower_deg(self) -> np.ndarray:
        """Lower limits, shape (22,), degrees."""
        return np.array([self.limits_deg[name][0] for name in CANONICAL_JOINTS])

    @property
    def upper_deg(self) -> np.ndarray:
        """Upper limits, shape (22,), degrees."""
        return np.array([self.limits_deg[name][1] for name in CANONICAL_JOINTS])

    def violations(self, angles_deg: np.ndarray, atol_deg: float = 1e-9) -> np.ndarray:
        """Return a boolean mask of joints outside their range.

        Args:
            angles_deg: Postures, shape (..., 22), degrees.
            atol_deg: Tolerance in degrees, for values converted from radians.

        Returns:
            Boolean array, shape (..., 22): True where a joint is outside its range.
        """
        angles_deg = np.asarray(angles_deg, dtype=float)
        return ((angles_deg < self.lower_deg - atol_deg)
                | (angles_deg > self.upper_deg + atol_deg))


def as_postures(angles) -> np.ndarray:
    """Return postures as a float array, checking their shape (..., 22)."""
    angles = np.asarray(angles, dtype=float)
    if angles.shape[-1:] != (NUM_JOINTS,):
        raise JointError(f'postures must have shape (..., {NUM_JOINTS}), got {angles.shape}')
    return angles


def check_range_of_motion(angles_rad: np.ndarray,
                          margin_deg: float = DEFAULT_ROM_MARGIN_DEG) -> np.ndarray:
    """Check that live postures lie within their ranges of motion, give or take a margin.

    The one check of every live input (the monitor, the optimizer, the Xsens and keypoint
    streams): an angle beyond its range by more than ``margin_deg`` is a bad message, not a
    posture to score. Recordings are not rejected this way; the report counts their
    out-of-range frames (:meth:`RangeOfMotion.violations`).

    Args:
        angles_rad: Postures, shape (..., 22), radians, canonical order.
        margin_deg: Allowance beyond each range, deg (:data:`DEFAULT_ROM_MARGIN_DEG`);
            ``inf`` accepts any finite angle.

    Returns:
        ``angles_rad`` as a float array, unchanged.

    Raises:
        JointError: An angle is NaN or beyond its range by more than the margin; the message
            names the joint, its value in rad and deg, its range and (for a batch) the
            posture's index, up to three joints.
        ConfigError: ``margin_deg`` is negative or NaN.
    """
    angles = as_postures(angles_rad)
    try:
        margin_rad = np.deg2rad(float(margin_deg))
    except (TypeError, ValueError):
        raise ConfigError(f'rom_margin_deg must be a number, got {margin_deg!r}') from None
    if not margin_rad >= 0:
        raise ConfigError(f'rom_margin_deg must be >= 0 deg, got {margin_deg}')
    inside = (angles >= _LOWER_RAD - margin_rad) & (angles <= _UPPER_RAD + margin_rad)
    if inside.all():
        return angles
    bad = np.argwhere(~inside)
    shown = []
    for where in bad[:3]:
        index, joint = tuple(where[:-1]), int(where[-1])
        name = CANONICAL_JOINTS[joint]
        value = float(angles[tuple(where)])
        low, high = DEFAULT_RANGE_OF_MOTION_DEG[name]
        at = f' (posture {index[0] if len(index) == 1 else index})' if index else ''
        shown.append(f'{name}={value:.6g} rad ({np.rad2deg(value):.6g} deg){at} outside '
                     f'{low:g}..{high:g} deg by more than {margin_deg:g} deg')
    more = f' and {len(bad) - 3} more' if len(bad) > 3 else ''
    raise JointError('beyond the range of motion: ' + '; '.join(shown) + more)


def posture_from_mapping(values: Mapping[str, object], *, neutral: tuple[str, ...] = ()
                         ) -> np.ndarray:
    """Build posture arrays from joint name to value(s).

    Args:
        values: Canonical joint name to a scalar or array (all of one shape and unit).
        neutral: Joints to assume 0 when ``values`` lacks them; any other missing joint is an
            error, never filled in silently (spec section 1).

    Returns:
        Postures, shape (..., 22), in the unit of ``values`` (degrees for the scorers).

    Raises:
        JointError: A joint is unknown, or missing and not named in ``neutral``.
    """
    unknown = sorted(set(values) - set(CANONICAL_JOINTS))
    if unknown:
        raise JointError(f'unknown joints: {unknown}')
    bad_neutral = sorted(set(neutral) - set(CANONICAL_JOINTS))
    if bad_neutral:
        raise JointError(f'unknown joints named neutral: {bad_neutral}')
    missing = [n for n in CANONICAL_JOINTS if n not in values and n not in neutral]
    if missing:
        raise JointError(f'missing joints (name them neutral to assume 0): {missing}')
    arrays = {name: np.asarray(value, dtype=float) for name, value in values.items()}
    shape = np.broadcast_shapes(*(a.shape for a in arrays.values())) if arrays else ()
    posture = np.zeros(shape + (NUM_JOINTS,))
    for name, array in arrays.items():
        posture[..., JOINT_INDEX[name]] = array
    return posture


def mirror(angles: np.ndarray) -> np.ndarray:
    """Mirror postures left to right: swap sides and negate side bends and twists.

    Args:
        angles: Postures, shape (..., 22), any angle unit.

    Returns:
        Mirrored postures, shape (..., 22), same unit.
    """
    return np.asarray(angles)[..., MIRROR_ORDER] * MIRROR_SIGN
