"""Ergonomic inputs of one side: the worksheet's angles and flags (spec section 2)."""
from dataclasses import dataclass, fields

import numpy as np

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, NUM_JOINTS, SIDES
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import JointError

_ANGLE_FIELDS = ('upper_arm', 'lower_arm', 'wrist', 'neck', 'trunk', 'knee')
_FLAG_FIELDS = ('abducted', 'upper_arm_rotated', 'midline_or_side', 'wrist_deviated',
                'wrist_twist_end', 'neck_twisted', 'neck_side_bent', 'trunk_twisted',
                'trunk_side_bent')


@dataclass(frozen=True)
class ErgonomicInputs:
    """The worksheet inputs of one side, each an array over the batch shape.

    Angles are degrees (flexion positive); flags are booleans. Fields broadcast together.

    Attributes:
        upper_arm: Upper arm (shoulder) flexion, deg.
        lower_arm: Elbow flexion, deg (0 = straight arm).
        wrist: Wrist flexion, deg (+ flexion, - extension).
        neck: Neck flexion, deg.
        trunk: Trunk flexion, deg.
        knee: REBA knee angle, deg: the larger knee flexion of both legs.
        abducted: Upper arm abducted.
        upper_arm_rotated: REBA upper arm rotated.
        midline_or_side: RULA lower arm working across the midline or out to the side.
        wrist_deviated: Wrist deviated (radial or ulnar).
        wrist_twist_end: Wrist twisted near the end of its range.
        neck_twisted: Neck twisted.
        neck_side_bent: Neck side bent.
        trunk_twisted: Trunk twisted.
        trunk_side_bent: Trunk side bent.
    """

    upper_arm: object = 0.0
    lower_arm: object = 80.0
    wrist: object = 0.0
    neck: object = 0.0
    trunk: object = 0.0
    knee: object = 0.0
    abducted: object = False
    upper_arm_rotated: object = False
    midline_or_side: object = False
    wrist_deviated: object = False
    wrist_twist_end: object = False
    neck_twisted: object = False
    neck_side_bent: object = False
    trunk_twisted: object = False
    trunk_side_bent: object = False

    def __post_init__(self):
        """Store every field as an array: angles as finite floats, flags as booleans."""
        for name in _ANGLE_FIELDS:
            array = np.asarray(getattr(self, name), dtype=float)
            if not np.isfinite(array).all():
                raise JointError(f'ergonomic input {name} is not finite')
            object.__setattr__(self, name, array)
        for name in _FLAG_FIELDS:
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=bool))

    @property
    def shape(self) -> tuple:
        """The batch shape all fields broadcast to."""
        return np.broadcast_shapes(*(np.shape(getattr(self, f.name)) for f in fields(self)))

    @classmethod
    def from_angles(cls, angles_deg: np.ndarray, side: str,
                    thresholds: Thresholds = Thresholds()) -> 'ErgonomicInputs':
        """Derive one side's inputs from canonical joint angles (spec section 2).

        Args:
            angles_deg: Postures, shape (..., 22), degrees, canonical order.
            side: ``'right'`` or ``'left'``.
            thresholds: The flag thresholds.

        Returns:
            The inputs of ``side``, each field of shape (...).
        """
        if side not in SIDES:
            raise JointError(f'unknown side {side!r}; expected one of {SIDES}')
        angles_deg = np.asarray(angles_deg, dtype=float)
        if angles_deg.shape[-1:] != (NUM_JOINTS,):
            raise JointError(f'postures must have shape (..., {NUM_JOINTS}), '
                             f'got {angles_deg.shape}')

        def joint(name):
            return angles_deg[..., JOINT_INDEX[name]]

        def sided(name):
            return joint(f'{side}_{name}')

        t = thresholds
        rotation = np.abs(sided('shoulder_rotation')) > t.arm_rotation_deg
        return cls(
            upper_arm=sided('shoulder_flexion'),
            lower_arm=sided('elbow_flexion'),
            wrist=sided('wrist_flexion'),
            neck=joint('neck_flexion'),
            trunk=joint('trunk_flexion'),
            knee=np.maximum(joint('right_knee_flexion'), joint('left_knee_flexion')),
            abducted=sided('shoulder_abduction') > t.abduction_deg,
            upper_arm_rotated=rotation,
            midline_or_side=rotation,
            wrist_deviated=np.abs(sided('wrist_deviation')) > t.wrist_deviation_deg,
            wrist_twist_end=np.abs(sided('forearm_pronation')) > t.wrist_twist_deg,
            neck_twisted=np.abs(joint('neck_rotation')) > t.neck_twist_deg,
            neck_side_bent=np.abs(joint('neck_lateral_bend')) > t.neck_side_bend_deg,
            trunk_twisted=np.abs(joint('trunk_rotation')) > t.trunk_twist_deg,
            trunk_side_bent=np.abs(joint('trunk_lateral_bend')) > t.trunk_side_bend_deg,
        )
