"""Joint names of the example-robot-data ``human`` model, mapped onto the 22 canonical joints.

Numpy only (no Pinocchio), so a CLI can accept CSV columns named by the model's joints.
Angles are radians in and out. The mapping is affine and per joint::

    canonical = sum over its rows of  sign * (model - offset)
    model     = offset + sign * weight * canonical

The weights of the rows of one canonical joint sum to 1, so
``human_to_canonical(canonical_to_human(x)) == x``. The converse holds only where a canonical
joint has one model joint: trunk flexion and trunk lateral bend are split over the lumbar and
thoracic joints, and a posture's own split is not kept.

Frames (checked by forward kinematics in ``test/test_kinematics_human.py``): every joint of the
model is aligned with the pelvis frame, which is x forward, y up, z to the right; the model
loader turns it into the world's x forward, y left, z up. Joints ``*_Z`` turn about the
left-right axis (sagittal plane), ``*_X`` about the forward axis (frontal plane), ``*_Y`` about
the vertical axis; their axis signs differ between left and right, hence the signs below.

Sign conventions (spec section 1 leaves the sides of bends and twists open): trunk and neck
lateral bend are + toward the right shoulder; trunk and neck rotation are + when the chest (or
face) turns to the right. Shoulder rotation is + internal, forearm rotation + pronation, wrist
deviation + ulnar.

Neutral: at the model's ``q = neutral`` it stands with straight legs and the arms hanging, but
the palms face forward (anatomical position: the fingers of the hand mesh curl forward and the
forearm's range is -20..180 deg of pronation). The canonical neutral has the palms facing the
thighs, so forearm pronation has an offset of +90 deg: canonical 0 is model ``elbow_Y = pi/2``.
The wrist joints follow the forearm, so wrist flexion then moves the palm toward the thigh.

============================  ===========================  ====  ======  ==========
model joint                   canonical joint              sign  weight  offset
============================  ===========================  ====  ======  ==========
middle_lumbar_Z               trunk_flexion                +1    0.6     0
middle_thoracic_Z             trunk_flexion                +1    0.4     0
middle_lumbar_X               trunk_lateral_bend           +1    0.5     0
middle_thoracic_X             trunk_lateral_bend           +1    0.5     0
middle_thoracic_Y             trunk_rotation               -1    1       0
middle_cervical_Z             neck_flexion                 +1    1       0
middle_cervical_X             neck_lateral_bend            +1    1       0
middle_cervical_Y             neck_rotation                -1    1       0
{side}_shoulder_Z             {side}_shoulder_flexion      +1    1       0
{side}_shoulder_X             {side}_shoulder_abduction    +1    1       0
{side}_shoulder_Y             {side}_shoulder_rotation     +1    1       0
{side}_elbow_Z                {side}_elbow_flexion         +1    1       0
{side}_elbow_Y                {side}_forearm_pronation     +1    1       pi/2
{side}_wrist_Z                {side}_wrist_flexion         +1    1       0
{side}_wrist_X                {side}_wrist_deviation       -1    1       0
{side}_knee_Z                 {side}_knee_flexion          +1    1       0
============================  ===========================  ====  ======  ==========

The lumbar/thoracic split (0.6/0.4 in flexion) follows the larger lumbar share of trunk
flexion and keeps the canonical range (-30..90 deg) inside the model's limits. The model has a
joint for every canonical joint, so :data:`CANONICAL_FROM_HUMAN` holds all 22; none is filled
in. Hips, ankles, clavicles and the free-flyer root (:data:`UNMAPPED_HUMAN_JOINTS`) have no
canonical joint and are held at 0 by the kinematic model.
"""
from dataclasses import dataclass
import math
from typing import Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, JOINT_INDEX, NUM_JOINTS, posture_from_mapping, SIDES)
from dula_deba_ros.exceptions import JointError


@dataclass(frozen=True)
class MappingRow:
    """One row of the table: a model joint's share of a canonical joint.

    Attributes:
        model_joint: Joint name in the ``human`` model.
        canonical: Canonical joint name.
        sign: +1 or -1, model axis direction against the canonical sign convention.
        weight: Share of the canonical angle given to this model joint (rows sum to 1).
        offset_rad: Model angle at canonical 0, radians.
    """

    model_joint: str
    canonical: str
    sign: float
    weight: float = 1.0
    offset_rad: float = 0.0


_SIDE_ROWS = (
    ('shoulder_Z', 'shoulder_flexion', 1.0, 0.0),
    ('shoulder_X', 'shoulder_abduction', 1.0, 0.0),
    ('shoulder_Y', 'shoulder_rotation', 1.0, 0.0),
    ('elbow_Z', 'elbow_flexion', 1.0, 0.0),
    ('elbow_Y', 'forearm_pronation', 1.0, math.pi / 2),
    ('wrist_Z', 'wrist_flexion', 1.0, 0.0),
    ('wrist_X', 'wrist_deviation', -1.0, 0.0),
    ('knee_Z', 'knee_flexion', 1.0, 0.0),
)

MAPPING_TABLE = (
    MappingRow('middle_lumbar_Z', 'trunk_flexion', 1.0, 0.6),
    MappingRow('middle_thoracic_Z', 'trunk_flexion', 1.0, 0.4),
    MappingRow('middle_lumbar_X', 'trunk_lateral_bend', 1.0, 0.5),
    MappingRow('middle_thoracic_X', 'trunk_lateral_bend', 1.0, 0.5),
    MappingRow('middle_thoracic_Y', 'trunk_rotation', -1.0),
    MappingRow('middle_cervical_Z', 'neck_flexion', 1.0),
    MappingRow('middle_cervical_X', 'neck_lateral_bend', 1.0),
    MappingRow('middle_cervical_Y', 'neck_rotation', -1.0),
) + tuple(
    MappingRow(f'{side}_{model}', f'{side}_{canonical}', sign, 1.0, offset)
    for side in SIDES for model, canonical, sign, offset in _SIDE_ROWS)

HUMAN_MODEL_JOINTS = tuple(row.model_joint for row in MAPPING_TABLE)

UNMAPPED_HUMAN_JOINTS = ('root_joint',) + tuple(
    f'{side}_{joint}' for side in ('left', 'right')
    for joint in ('hip_Z', 'hip_X', 'hip_Y', 'ankle_Z', 'ankle_X', 'clavicle_joint_X'))

CANONICAL_FROM_HUMAN = frozenset(row.canonical for row in MAPPING_TABLE)

HUMAN_OFFSETS_RAD = np.array([row.offset_rad for row in MAPPING_TABLE])
"""Model angles at the canonical neutral, shape (n_model,), radians."""

HUMAN_FROM_CANONICAL_MATRIX = np.zeros((len(MAPPING_TABLE), NUM_JOINTS))
"""``model = HUMAN_OFFSETS_RAD + HUMAN_FROM_CANONICAL_MATRIX @ canonical``, (n_model, 22)."""

CANONICAL_FROM_HUMAN_MATRIX = np.zeros((NUM_JOINTS, len(MAPPING_TABLE)))
"""``canonical = CANONICAL_FROM_HUMAN_MATRIX @ (model - HUMAN_OFFSETS_RAD)``, (22, n_model)."""

for _i, _row in enumerate(MAPPING_TABLE):
    HUMAN_FROM_CANONICAL_MATRIX[_i, JOINT_INDEX[_row.canonical]] = _row.sign * _row.weight
    CANONICAL_FROM_HUMAN_MATRIX[JOINT_INDEX[_row.canonical], _i] = _row.sign
for _array in (HUMAN_OFFSETS_RAD, HUMAN_FROM_CANONICAL_MATRIX, CANONICAL_FROM_HUMAN_MATRIX):
    _array.flags.writeable = False

# Human model joint to the canonical joint it gives (spec section 1).
CANONICAL_OF_HUMAN = {row.model_joint: row.canonical for row in MAPPING_TABLE}


def human_to_canonical(values: Mapping[str, ArrayLike], *, neutral: Iterable[str] = (),
                       strict: bool = True) -> dict[str, np.ndarray]:
    """Convert model joint angles to the 22 canonical joint angles.

    Args:
        values: Model joint name (:data:`HUMAN_MODEL_JOINTS`) to a scalar or array of angles,
            radians; all arrays broadcast to one shape.
        neutral: Canonical joints whose model joints may be absent; an absent model joint then
            sits at the canonical neutral. Any other absent model joint is an error.
        strict: If True, a model joint without a canonical joint (:data:`UNMAPPED_HUMAN_JOINTS`,
            e.g. ``left_hip_Z``) is an error; if False it is ignored.

    Returns:
        Canonical joint name to angles (radians), every one of the 22, each of the
        broadcast shape.

    Raises:
        JointError: An unknown name, an unmapped joint with ``strict``, or a missing joint.
    """
    neutral = frozenset(neutral)
    unknown = sorted(neutral - set(CANONICAL_JOINTS))
    if unknown:
        raise JointError(f'unknown canonical joints named neutral: {unknown}')
    names = set(values)
    unknown = sorted(names - set(HUMAN_MODEL_JOINTS) - set(UNMAPPED_HUMAN_JOINTS))
    if unknown:
        raise JointError(f'unknown human model joints: {unknown}')
    unmapped = sorted(names & set(UNMAPPED_HUMAN_JOINTS))
    if unmapped and strict:
        raise JointError(f'human model joints without a canonical joint: {unmapped} '
                         '(pass strict=False to ignore them)')
    missing = [name for name in HUMAN_MODEL_JOINTS
               if name not in names and CANONICAL_OF_HUMAN[name] not in neutral]
    if missing:
        raise JointError(f'missing human model joints (name their canonical joints neutral '
                         f'to assume 0): {missing}')
    arrays = {n: np.asarray(v, dtype=float) for n, v in values.items() if n in CANONICAL_OF_HUMAN}
    shape = np.broadcast_shapes(*(a.shape for a in arrays.values())) if arrays else ()
    # Model angles in table order; an absent (neutral) joint sits at its offset.
    model = np.broadcast_to(HUMAN_OFFSETS_RAD, shape + (len(HUMAN_MODEL_JOINTS),)).copy()
    for index, name in enumerate(HUMAN_MODEL_JOINTS):
        if name in arrays:
            model[..., index] = arrays[name]
    canonical = (model - HUMAN_OFFSETS_RAD) @ CANONICAL_FROM_HUMAN_MATRIX.T
    return {name: canonical[..., index] for index, name in enumerate(CANONICAL_JOINTS)}


def canonical_to_human(values: Mapping[str, ArrayLike], *, neutral: Iterable[str] = ()
                       ) -> dict[str, np.ndarray]:
    """Convert canonical joint angles to the model joint angles of the table.

    Args:
        values: Canonical joint name to a scalar or array of angles, radians.
        neutral: Canonical joints to assume 0 when ``values`` lacks them.

    Returns:
        Model joint name (:data:`HUMAN_MODEL_JOINTS`) to angles, radians.

    Raises:
        JointError: A name is not canonical, or a canonical joint is missing and not neutral.
    """
    canonical = posture_from_mapping(values, neutral=tuple(neutral))
    model = HUMAN_OFFSETS_RAD + canonical @ HUMAN_FROM_CANONICAL_MATRIX.T
    return {name: model[..., index] for index, name in enumerate(HUMAN_MODEL_JOINTS)}
