"""Anatomical joint angles from body-segment geometry: the one definition of each canonical joint.

Every source that sees the body's segments (an Xsens MVNX file, the live MVN stream, 3D
keypoints) describes them as a :class:`BodyGeometry` and gets its 22 canonical angles here, so
each joint has one definition whatever the sensor (spec section 1).

Frames. Every vector and frame is in one global frame with z up (any heading). A segment frame
is a rotation matrix whose columns are the segment's anatomical axes (x anterior, y left, z up)
expressed in the global frame, *as they are in the neutral posture* (standing, arms hanging,
palms facing the thighs): in that posture every segment frame equals the trunk's. Long axes
point from the proximal joint to the distal one (shoulder to elbow, elbow to wrist, hip to knee,
knee to ankle), unit length.
"""
from dataclasses import dataclass
import math
import numbers
from typing import Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import (AXIAL_JOINTS, JOINT_INDEX, NUM_JOINTS,
                                             SIDE_JOINTS, SIDES)
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.inputs import rotations


@dataclass(frozen=True)
class SideGeometry:
    """One side's limb segments, m frames.

    Attributes:
        upper_arm_axis: Shoulder to elbow, shape (m, 3), unit.
        forearm_axis: Elbow to wrist, shape (m, 3), unit.
        thigh_axis: Hip to knee, shape (m, 3), unit.
        shank_axis: Knee to ankle, shape (m, 3), unit.
        upper_arm_frame: The upper-arm segment's frame as its sensor reports it, shape (m, 3, 3),
            or None: its twist about the long axis sets the humeral rotation where the elbow
            is straight (where the elbow is flexed, the arm's plane sets it).
        forearm_frame: The forearm's frame, shape (m, 3, 3), or None: its twist about the
            forearm's long axis sets the pronation; wrist angles are the hand in this frame.
        hand_frame: The hand's frame, shape (m, 3, 3), or None (no wrist angles).
    """

    upper_arm_axis: np.ndarray
    forearm_axis: np.ndarray
    thigh_axis: np.ndarray
    shank_axis: np.ndarray
    upper_arm_frame: Optional[np.ndarray] = None
    forearm_frame: Optional[np.ndarray] = None
    hand_frame: Optional[np.ndarray] = None


@dataclass(frozen=True)
class BodyGeometry:
    """The segments of a body, m frames, in one global frame with z up (module docstring).

    Attributes:
        trunk_frame: The thorax (Xsens T8, or from shoulders and hips), shape (m, 3, 3).
        right: The right side's limbs.
        left: The left side's limbs.
        pelvis_frame: The pelvis, shape (m, 3, 3), or None: trunk rotation is the trunk's twist
            relative to it (undetermined without it).
        head_frame: The head, shape (m, 3, 3), or None.
        head_axis: Where ``head_frame`` is None: neck base to head, shape (m, 3), unit, or None
            (neck flexion and lateral bend from it; neck rotation undetermined).
    """

    trunk_frame: np.ndarray
    right: SideGeometry
    left: SideGeometry
    pelvis_frame: Optional[np.ndarray] = None
    head_frame: Optional[np.ndarray] = None
    head_axis: Optional[np.ndarray] = None


TRUNK_REFERENCES = ('vertical', 'pelvis')

_AXIAL = {name: JOINT_INDEX[name] for name in AXIAL_JOINTS}
# Column of each side joint in the (m, 2, 8) limb block: canonical order is the axial joints,
# then the right side's SIDE_JOINTS, then the left's.
_LIMB = {name: index for index, name in enumerate(SIDE_JOINTS)}
_LIMB_START = len(AXIAL_JOINTS)
# Body-axes y flips for the left side: its vectors are reflected through the trunk's sagittal
# plane, so the right side's formulas give the left's angles with the same signs.
_MIRROR = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 1.0]])
_SIDE_FIELDS = ('upper_arm_axis', 'forearm_axis', 'thigh_axis', 'shank_axis')
# Where the forearm plane is this short (|sin| of the elbow angle), it gives no direction.
_TINY = 1e-12
# (d.x0, d.z0) of a direction with no twist: the reference's own x axis.
_NO_TWIST = np.array([1.0, 0.0])
# (sin c, cos c) from the blend's (cos c, -sin c) reversed: the hinge is sin c x0 + cos c z0.
_HINGE_SIGNS = np.array([-1.0, 1.0])
# The directions read across the humerus: the forearm, and the upper-arm frame's x if any.
_ACROSS = (slice(1, 2), [1, 4])
_ALWAYS = [_LIMB[name] for name in ('shoulder_flexion', 'shoulder_abduction',
                                    'shoulder_rotation', 'elbow_flexion', 'knee_flexion')]


@dataclass(frozen=True)
class AnatomyOptions:
    """How :func:`joint_angles` references the trunk and blends the humeral rotation.

    Attributes:
        trunk_reference: ``'vertical'`` (trunk flexion and lateral bend vs gravity, heading
            removed: the spec's "trunk vs vertical") or ``'pelvis'`` (vs the pelvis frame;
            undetermined without one).
        hinge_full_deg: Elbow flexion at and above which humeral rotation (and the hinge frame
            that pronation is read against) comes wholly from the plane of the upper-arm and
            forearm axes, degrees.
        hinge_none_deg: Elbow flexion at and below which it comes wholly from the upper-arm
            frame's twist (or is 0 without one), degrees; ``0 <= none < full <= 90``. Between
            them the weight of the plane is the smoothstep ``3t^2 - 2t^3`` of
            ``t = (elbow - none) / (full - none)``, applied to unit vectors on the circle.

    Raises:
        ConfigError: A field is invalid; the message names it.
    """

    trunk_reference: str = 'vertical'
    hinge_full_deg: float = 30.0
    hinge_none_deg: float = 10.0

    def __post_init__(self):
        """Validate every field (ConfigError naming it)."""
        if self.trunk_reference not in TRUNK_REFERENCES:
            raise ConfigError(f'AnatomyOptions.trunk_reference {self.trunk_reference!r} is not '
                              f'one of {TRUNK_REFERENCES}')
        for name in ('hinge_none_deg', 'hinge_full_deg'):
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, numbers.Real)
                    or not math.isfinite(value)):
                raise ConfigError(f'AnatomyOptions.{name} must be a finite number of degrees, '
                                  f'got {value!r}')
        if not 0.0 <= self.hinge_none_deg < self.hinge_full_deg <= 90.0:
            raise ConfigError(
                'AnatomyOptions.hinge_none_deg and hinge_full_deg must satisfy 0 <= none < full '
                f'<= 90, got none={self.hinge_none_deg!r}, full={self.hinge_full_deg!r}')


@dataclass(frozen=True)
class JointAngles:
    """The canonical joint angles of m frames of body geometry.

    Attributes:
        angles_deg: Shape (m, 22), canonical order
            (:data:`dula_deba_ros.ergonomics.joints.CANONICAL_JOINTS`), degrees; NaN
            where the geometry of that frame is degenerate or NaN (zero-length axis).
        determined: Shape (22,), bool: False for joints the geometry's fields cannot determine
            (a frame it lacks); their angles are 0.
    """

    angles_deg: np.ndarray
    determined: np.ndarray


_DEFAULT_OPTIONS = AnatomyOptions()


def joint_angles(geometry: BodyGeometry,
                 options: AnatomyOptions = _DEFAULT_OPTIONS) -> JointAngles:
    """The 22 canonical joint angles of body geometry (definitions in ``docs/anatomy.md``).

    Vectorized over the m frames; the left side is mirrored into the right side's axes and both
    are computed in one pass.

    Args:
        geometry: The segments, m frames.
        options: Trunk reference and humeral-rotation blend.

    Returns:
        The angles and which joints are determined. Degenerate input (a zero-length axis, NaN)
        gives NaN for the joints it feeds, in those frames only; it never raises.

    Raises:
        JointError: A field has the wrong shape; the message names it and the joints it feeds.
    """
    trunk = _array(geometry.trunk_frame, 'trunk_frame', None, (3, 3), 'every joint')
    m = trunk.shape[0]
    out = np.zeros((m, NUM_JOINTS))
    determined = np.zeros(NUM_JOINTS, dtype=bool)
    with np.errstate(invalid='ignore', divide='ignore'):
        _axial(geometry, trunk, options, out, determined)
        _limbs(geometry, trunk, options, out, determined)
    np.rad2deg(out, out=out)
    if not determined.all():
        out[:, ~determined] = 0.0
    return JointAngles(angles_deg=out, determined=determined)


def _array(value, name: str, m: Optional[int], shape: tuple, feeds: str) -> np.ndarray:
    """``value`` as a float array of shape (m,) + shape, or JointError naming the field."""
    array = np.asarray(value, dtype=float)
    if array.ndim != len(shape) + 1 or array.shape[1:] != shape or (
            m is not None and array.shape[0] != m):
        want = ', '.join(str(n) for n in ((m if m is not None else 'm'),) + shape)
        raise JointError(f'BodyGeometry.{name} (for {feeds}) has shape {array.shape}, '
                         f'expected ({want})')
    return array


def _axial(geometry: BodyGeometry, trunk: np.ndarray, options: AnatomyOptions,
           out: np.ndarray, determined: np.ndarray):
    """Trunk and neck angles, radians, into ``out`` (m, 22); flags into ``determined``."""
    m = trunk.shape[0]
    vertical = options.trunk_reference == 'vertical'
    if geometry.pelvis_frame is not None:
        pelvis = _array(geometry.pelvis_frame, 'pelvis_frame', m, (3, 3), 'the trunk')
        # The trunk in the pelvis' axes; spine signs as in the MVNX mapping: flexion is -z.
        z, x, y = rotations.frame_zxy_rad(np.matmul(pelvis.swapaxes(1, 2), trunk))
        out[:, _AXIAL['trunk_rotation']] = y
        determined[_AXIAL['trunk_rotation']] = True
        if not vertical:
            out[:, _AXIAL['trunk_flexion']] = -z
            out[:, _AXIAL['trunk_lateral_bend']] = x
    if vertical:
        pitch, roll = rotations.tilt_rad(trunk)
        out[:, _AXIAL['trunk_flexion']] = pitch
        out[:, _AXIAL['trunk_lateral_bend']] = roll
    if vertical or geometry.pelvis_frame is not None:
        determined[_AXIAL['trunk_flexion']] = determined[_AXIAL['trunk_lateral_bend']] = True
    if geometry.head_frame is not None:
        head = _array(geometry.head_frame, 'head_frame', m, (3, 3), 'the neck')
        z, x, y = rotations.frame_zxy_rad(np.matmul(trunk.swapaxes(1, 2), head))
        out[:, _AXIAL['neck_rotation']] = y
        determined[_AXIAL['neck_rotation']] = True
    elif geometry.head_axis is not None:
        axis = _array(geometry.head_axis, 'head_axis', m, (3,), 'the neck')
        axis = np.matmul(axis[:, None, :], trunk)[:, 0]
        # The angles only need the direction; dividing by the squared length turns a zero
        # axis into NaN.
        axis /= np.vecdot(axis, axis)[:, None]
        z = np.arctan2(-axis[:, 0], axis[:, 2])
        x = np.arctan2(-axis[:, 1], np.hypot(axis[:, 0], axis[:, 2]))
    else:
        return
    out[:, _AXIAL['neck_flexion']] = -z
    out[:, _AXIAL['neck_lateral_bend']] = x
    determined[_AXIAL['neck_flexion']] = determined[_AXIAL['neck_lateral_bend']] = True


def _side_vectors(geometry: BodyGeometry, trunk: np.ndarray):
    """The limb vectors in the trunk's axes, left mirrored, and which frames each side has.

    Returns:
        ``(vectors, hand, has)``: ``vectors`` shape (m, 2, n, 3): the four long axes (unit),
        then the x columns of the upper-arm and forearm frames where either side has them (NaN
        for a side without); ``hand``, shape (m, 2, 3), the hand frame's z column in the
        forearm frame's axes where either side has both (else None); ``has``, field name to a
        bool per side.
    """
    m = trunk.shape[0]
    sides = (geometry.right, geometry.left)
    has = {field: (getattr(sides[0], field) is not None, getattr(sides[1], field) is not None)
           for field in ('upper_arm_frame', 'forearm_frame', 'hand_frame')}
    vectors, frames = [], {}
    for index, (name, side) in enumerate(zip(SIDES, sides)):
        vectors += [_array(getattr(side, field), f'{name}.{field}', m, (3,), f'the {name} limbs')
                    for field in _SIDE_FIELDS]
        for field in ('upper_arm_frame', 'forearm_frame'):
            if has[field][index]:
                frames[field, index] = _array(getattr(side, field), f'{name}.{field}', m,
                                              (3, 3), f'the {name} arm')
                vectors.append(frames[field, index][:, :, 0])
            elif any(has[field]):
                vectors.append(np.full((m, 3), np.nan))
    # One matmul takes every vector into the trunk's axes: row v times T is (T^T v)^T.
    count = len(vectors) // 2
    stacked = np.matmul(np.concatenate(vectors, axis=1).reshape(m, 2 * count, 3), trunk)
    stacked = stacked.reshape(m, 2, count, 3)
    stacked *= _MIRROR[:, None, :]
    axes = stacked[:, :, :4]
    axes /= np.sqrt(np.vecdot(axes, axes))[:, :, :, None]
    hand = None
    has['hand_frame'] = tuple(has['hand_frame'][i] and has['forearm_frame'][i] for i in (0, 1))
    if any(has['hand_frame']):
        hand = np.full((m, 2, 3), np.nan)
        for index, name in enumerate(SIDES):
            if has['hand_frame'][index]:
                frame = _array(sides[index].hand_frame, f'{name}.hand_frame', m, (3, 3),
                               f'the {name} wrist')
                # The hand's long axis in the forearm's own axes: the trunk cancels out.
                hand[:, index] = np.matmul(frame[:, None, :, 2],
                                           frames['forearm_frame', index])[:, 0]
        hand *= _MIRROR
    return stacked, hand, has


def _limbs(geometry: BodyGeometry, trunk: np.ndarray, options: AnatomyOptions,
           out: np.ndarray, determined: np.ndarray):
    """Shoulder, elbow, forearm, wrist and knee angles of both sides, radians, into ``out``."""
    m = trunk.shape[0]
    vectors, hand, has = _side_vectors(geometry, trunk)
    limbs = out[:, _LIMB_START:].reshape(m, 2, len(SIDE_JOINTS))
    flags = determined[_LIMB_START:].reshape(2, len(SIDE_JOINTS))
    fore = vectors[:, :, 1]
    # Elbow and knee: included angles between unit long axes.
    bend = np.arccos(np.maximum(np.minimum(
        np.vecdot(vectors[:, :, 0:4:2], vectors[:, :, 1:4:2]), 1.0), -1.0))
    elbow = bend[:, :, 0]
    limbs[:, :, _LIMB['elbow_flexion']] = elbow
    limbs[:, :, _LIMB['knee_flexion']] = bend[:, :, 1]
    # Shoulder: intrinsic Z-X-Y (ISB) of the humerus vs the trunk, whose ISB y axis points
    # proximally; limb signs as in the MVNX mapping (abduction is -x).
    flexion, x_angle, reference = rotations.zxy_swing(-vectors[:, :, 0])
    limbs[:, :, _LIMB['shoulder_flexion']] = flexion
    limbs[:, :, _LIMB['shoulder_abduction']] = -x_angle
    flags[:, _ALWAYS] = True
    # Humeral rotation c: the forearm's direction across the humerus (the arm's plane) and the
    # upper-arm frame's anterior axis, each read against the reference as the unit vector
    # (d.x0, d.z0) = (cos c, -sin c), blended on the circle by the elbow's smoothstep weight.
    has_sensor = any(has['upper_arm_frame'])
    across = np.matmul(vectors[:, :, _ACROSS[has_sensor]], reference.swapaxes(2, 3))
    across /= np.maximum(np.hypot(across[..., 0], across[..., 1]), _TINY)[..., None]
    if has_sensor:
        sensor = across[:, :, 1]
        for index, present in enumerate(has['upper_arm_frame']):
            if not present:
                sensor[:, index] = (1.0, 0.0)
    else:
        sensor = _NO_TWIST
    none_rad = math.radians(options.hinge_none_deg)
    span_inv = 1.0 / math.radians(options.hinge_full_deg - options.hinge_none_deg)
    t = np.maximum(np.minimum((elbow - none_rad) * span_inv, 1.0), 0.0)
    weight = t * t * (3.0 - 2.0 * t)
    blend = sensor + weight[:, :, None] * (across[:, :, 0] - sensor)
    limbs[:, :, _LIMB['shoulder_rotation']] = np.arctan2(-blend[..., 1], blend[..., 0])
    if any(has['forearm_frame']):
        # The hinge axis (the humerus' ISB z after its rotation c: sin(c) x0 + cos(c) z0),
        # then the forearm frame the hinge predicts with zero pronation: y along -forearm,
        # z the hinge axis made perpendicular to it, x = y cross z = hinge cross forearm.
        blend /= np.maximum(np.hypot(blend[..., 0], blend[..., 1]), _TINY)[..., None]
        hinge = np.matmul(blend[:, :, None, ::-1] * _HINGE_SIGNS, reference)[:, :, 0]
        z_pred = hinge - np.vecdot(hinge, fore)[:, :, None] * fore
        anterior = vectors[:, :, 4 + has_sensor]
        limbs[:, :, _LIMB['forearm_pronation']] = np.arctan2(
            -np.vecdot(anterior, z_pred), np.vecdot(anterior, _cross(hinge, fore)))
        flags[:, _LIMB['forearm_pronation']] = has['forearm_frame']
    if hand is not None:
        # Hand vs forearm: flexion about the forearm's x, then deviation about its new y.
        limbs[:, :, _LIMB['wrist_flexion']] = np.arctan2(-hand[..., 1], hand[..., 2])
        limbs[:, :, _LIMB['wrist_deviation']] = np.arctan2(
            hand[..., 0], np.hypot(hand[..., 1], hand[..., 2]))
        flags[:, _LIMB['wrist_flexion']] = flags[:, _LIMB['wrist_deviation']] = \
            has['hand_frame']


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products over the last axis, shape (..., 3) (np.cross costs more a call)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
