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

Computation. :func:`angles_rad` is the one implementation: coordinate-major
(:mod:`~dula_deba_ros.inputs.vectors`: every vector a tuple of x, y and z, each a row of m
frames or one float), so the same lines serve a batch (numpy rows, one pass over m values an
operation) and one frame (plain floats, no numpy call overhead). :func:`joint_angles` takes a
:class:`BodyGeometry` of arrays to rows; the keypoint input builds :class:`BodyVectors`
directly.
"""
from dataclasses import dataclass
import math
import numbers
from typing import NamedTuple, Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import (AXIAL_JOINTS, JOINT_INDEX, NUM_JOINTS,
                                             SIDE_JOINTS, SIDES)
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.inputs import rotations
from dula_deba_ros.inputs.vectors import (
    Backend, cross, dot, FLOATS, hypot, in_axes, neg, ROWS, rows_of_frames, rows_of_vectors,
    scale, sub)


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
# Offset of each side joint within its side's block: canonical order is the axial joints, then
# the right side's SIDE_JOINTS, then the left's.
_LIMB = {name: index for index, name in enumerate(SIDE_JOINTS)}
_SIDE_START = {'right': len(AXIAL_JOINTS), 'left': len(AXIAL_JOINTS) + len(SIDE_JOINTS)}
_SIDE_FIELDS = ('upper_arm_axis', 'forearm_axis', 'thigh_axis', 'shank_axis')
_FRAME_FIELDS = ('upper_arm_frame', 'forearm_frame', 'hand_frame')
# Where the forearm plane is this short (|sin| of the elbow angle), it gives no direction.
_TINY = 1e-12
# (d.x0, d.z0) of a direction with no twist: the reference's own x axis.
_NO_TWIST = (1.0, 0.0)


class SideVectors(NamedTuple):
    """:class:`SideGeometry` coordinate-major: vectors ``(x, y, z)`` and frames (columns).

    Each component is a row of shape (m,) or, for one frame, a float
    (:mod:`~dula_deba_ros.inputs.vectors`); the fields mean what :class:`SideGeometry`'s do,
    and the long axes must be unit (:func:`joint_angles` makes a geometry's so). A named
    tuple: immutable, and built in a fraction of a frozen dataclass' time (one frame costs
    about 50 us in all).
    """

    upper_arm_axis: tuple
    forearm_axis: tuple
    thigh_axis: tuple
    shank_axis: tuple
    upper_arm_frame: Optional[tuple] = None
    forearm_frame: Optional[tuple] = None
    hand_frame: Optional[tuple] = None


class BodyVectors(NamedTuple):
    """:class:`BodyGeometry` coordinate-major (see :class:`SideVectors`)."""

    trunk_frame: tuple
    right: SideVectors
    left: SideVectors
    pelvis_frame: Optional[tuple] = None
    head_frame: Optional[tuple] = None
    head_axis: Optional[tuple] = None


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

    Vectorized over the m frames (:func:`angles_rad` on rows; one frame on floats, the same
    numbers without numpy's per-call cost); the left side is mirrored into the right side's
    axes, so both sides share one formula.

    Args:
        geometry: The segments, m frames.
        options: Trunk reference and humeral-rotation blend.

    Returns:
        The angles and which joints are determined. Degenerate input (a zero-length axis, NaN)
        gives NaN for the joints it feeds, in those frames only; it never raises.

    Raises:
        JointError: A field has the wrong shape; the message names it and the joints it feeds.
    """
    with np.errstate(invalid='ignore', divide='ignore'):
        xp, body, m = _vectors_of(geometry)
        values = angles_rad(xp, body, options)
    angles = angles_deg_array(values, m)
    determined = np.array([value is not None for value in values])
    return JointAngles(angles_deg=angles, determined=determined)


def angles_deg_array(values: list, m: Optional[int],
                     out: Optional[np.ndarray] = None) -> np.ndarray:
    """The angles of :func:`angles_rad` evaluated: one ``numpy.arctan2`` call per row of joints.

    Args:
        values: 22 angles as arctangent pairs ``(y, x)`` (rows of shape (m,), or floats where
            ``m`` is None), None for a joint not determined.
        m: The number of frames, or None for one frame of floats.
        out: Where to write the (m, 22) angles (rows only), or None for a new array.

    Returns:
        Angles, shape (m, 22) (one frame: (1, 22)), degrees, 0 where undetermined.
    """
    if m is None:
        # One call for the 22 arctangents (an undetermined joint is atan2(0, 1) = 0).
        ys, xs = [0.0] * NUM_JOINTS, [1.0] * NUM_JOINTS
        for index, value in enumerate(values):
            if value is not None:
                ys[index], xs[index] = value
        out = np.arctan2(ys, xs).reshape(1, NUM_JOINTS)
    else:
        out = np.empty((m, NUM_JOINTS)) if out is None else out
        for index, value in enumerate(values):
            if value is None:
                out[:, index] = 0.0
            else:
                np.arctan2(value[0], value[1], out=out[:, index])
    return np.rad2deg(out, out=out)


def _array(value, name: str, m: Optional[int], shape: tuple, feeds: str) -> np.ndarray:
    """``value`` as a float array of shape (m,) + shape, or JointError naming the field."""
    array = np.asarray(value, dtype=float)
    if array.ndim != len(shape) + 1 or array.shape[1:] != shape or (
            m is not None and array.shape[0] != m):
        want = ', '.join(str(n) for n in ((m if m is not None else 'm'),) + shape)
        raise JointError(f'BodyGeometry.{name} (for {feeds}) has shape {array.shape}, '
                         f'expected ({want})')
    return array


def _vectors_of(geometry: BodyGeometry):
    """The geometry's fields checked (JointError naming a wrong shape), coordinate-major.

    Returns:
        ``(xp, body, m)``: :data:`ROWS`, the fields as rows and m; or, for one frame,
        :data:`FLOATS`, the fields as floats and None.
    """
    trunk = _array(geometry.trunk_frame, 'trunk_frame', None, (3, 3), 'every joint')
    m = trunk.shape[0]
    if m == 1:
        xp, vectors, frames = FLOATS, _floats_of_vector, _floats_of_frame
    else:
        xp, vectors, frames = ROWS, rows_of_vectors, rows_of_frames

    def frame(value, name: str, feeds: str):
        return None if value is None else frames(_array(value, name, m, (3, 3), feeds))

    sides = {}
    for name in SIDES:
        side = getattr(geometry, name)
        axes = [_unit(xp, vectors(_array(getattr(side, field), f'{name}.{field}', m, (3,),
                                         f'the {name} limbs'))) for field in _SIDE_FIELDS]
        limb_frames = [frame(getattr(side, field), f'{name}.{field}', f'the {name} {feeds}')
                       for field, feeds in zip(_FRAME_FIELDS, ('arm', 'arm', 'wrist'))]
        sides[name] = SideVectors(*axes, *limb_frames)
    head_axis = geometry.head_axis
    if head_axis is not None:
        head_axis = vectors(_array(head_axis, 'head_axis', m, (3,), 'the neck'))
    body = BodyVectors(frames(trunk), sides['right'], sides['left'],
                       pelvis_frame=frame(geometry.pelvis_frame, 'pelvis_frame', 'the trunk'),
                       head_frame=frame(geometry.head_frame, 'head_frame', 'the neck'),
                       head_axis=head_axis)
    return xp, body, (None if xp is FLOATS else m)


def _floats_of_vector(array: np.ndarray) -> list:
    return array[0].tolist()


def _floats_of_frame(array: np.ndarray) -> list:
    return array[0].T.tolist()


def angles_rad(xp: Backend, body: BodyVectors, options: AnatomyOptions) -> list:
    """The 22 canonical joint angles of coordinate-major segments (the one implementation).

    Args:
        xp: :data:`~dula_deba_ros.inputs.vectors.ROWS` (components are rows of m frames) or
            :data:`~dula_deba_ros.inputs.vectors.FLOATS` (one frame of floats).
        body: The segments.
        options: Trunk reference and humeral-rotation blend.

    Returns:
        22 angles in canonical order, each as the arctangent pair ``(y, x)`` of the angle
        ``atan2(y, x)`` (rows or floats as the input; :func:`angles_deg_array` evaluates them in
        one call), None for the joints the body's fields cannot determine (a frame it lacks).
        Degenerate input gives NaN in either backend; it never raises.
    """
    values = [None] * NUM_JOINTS
    _axial(xp, body, options, values)
    trunk = body.trunk_frame
    # The left side's vectors are reflected through the trunk's sagittal plane (its y axis
    # negated), so the right side's formulas give the left's angles with the same signs.
    mirrored = (trunk[0], neg(trunk[1]), trunk[2])
    _limb(xp, body.right, trunk, options, values, _SIDE_START['right'], False)
    _limb(xp, body.left, mirrored, options, values, _SIDE_START['left'], True)
    return values


def _axial(xp: Backend, body: BodyVectors, options: AnatomyOptions, values: list):
    """Trunk and neck angles, radians, into ``values``."""
    trunk = body.trunk_frame
    vertical = options.trunk_reference == 'vertical'
    pelvis = body.pelvis_frame
    if pelvis is not None:
        # The trunk in the pelvis' axes (R = P^T T, R[i, j] = P_i . T_j); spine signs as in the
        # MVNX mapping: flexion is -z.
        z, x, y = rotations.zxy_of_entries(
            xp, dot(pelvis[0], trunk[2]), dot(pelvis[1], trunk[2]), dot(pelvis[2], trunk[2]),
            dot(pelvis[1], trunk[0]), dot(pelvis[1], trunk[1]))
        values[_AXIAL['trunk_rotation']] = y
        if not vertical:
            values[_AXIAL['trunk_flexion']] = _negative(z)
            values[_AXIAL['trunk_lateral_bend']] = x
    if vertical:
        # R[i, j] is component i of column j.
        pitch, roll = rotations.tilt_of_entries(xp, trunk[0][0], trunk[0][1], trunk[0][2],
                                                trunk[1][2], trunk[2][2])
        values[_AXIAL['trunk_flexion']] = pitch
        values[_AXIAL['trunk_lateral_bend']] = roll
    head = body.head_frame
    if head is not None:
        z, x, y = rotations.zxy_of_entries(
            xp, dot(trunk[0], head[2]), dot(trunk[1], head[2]), dot(trunk[2], head[2]),
            dot(trunk[1], head[0]), dot(trunk[1], head[1]))
        values[_AXIAL['neck_rotation']] = y
    elif body.head_axis is not None:
        axis = in_axes(trunk, body.head_axis)
        # The angles only need the direction; scaling by the inverse squared length turns a
        # zero axis into NaN.
        axis = scale(axis, xp.inv(dot(axis, axis)))
        z = (-axis[0], axis[2])
        x = (-axis[1], hypot(xp, axis[0], axis[2]))
    else:
        return
    values[_AXIAL['neck_flexion']] = _negative(z)
    values[_AXIAL['neck_lateral_bend']] = x


def _negative(pair: tuple) -> tuple:
    """The arctangent pair of the negated angle (``atan2`` is odd in y)."""
    return -pair[0], pair[1]


def _unit(xp: Backend, vector) -> tuple:
    """``vector`` over its length (NaN for a zero vector: the joints it feeds are NaN)."""
    norm = xp.sqrt(dot(vector, vector))
    return (xp.div(vector[0], norm), xp.div(vector[1], norm), xp.div(vector[2], norm))


def _included(xp: Backend, a, b) -> tuple:
    """The angle between unit vectors, in [0, pi], as its arctangent pair.

    ``atan2(|a x b|, a . b)`` rather than ``acos(a . b)``: near 0 and pi the arccosine turns a
    rounding error of 1e-16 in the dot product into 1e-8 rad.
    """
    normal = cross(a, b)
    return xp.sqrt(dot(normal, normal)), dot(a, b)


def _on_circle(xp: Backend, c, s) -> tuple:
    """``(c, s)`` over its length (unchanged where shorter than :data:`_TINY`)."""
    k = xp.inv(xp.at_least(hypot(xp, c, s), _TINY))
    return c * k, s * k


def _limb(xp: Backend, side: SideVectors, axes: tuple, options: AnatomyOptions,
          values: list, start: int, mirrored: bool):
    """One side's shoulder, elbow, forearm, wrist and knee angles, radians, into ``values``.

    ``axes`` is the trunk frame, its y axis negated for the left side (``mirrored``).
    """
    upper = in_axes(axes, side.upper_arm_axis)
    fore = in_axes(axes, side.forearm_axis)
    # Elbow and knee: included angles between the long axes (in the trunk's axes, too, so that
    # a bad trunk frame makes every joint it is the reference of NaN).
    elbow = _included(xp, upper, fore)
    values[start + _LIMB['elbow_flexion']] = elbow
    values[start + _LIMB['knee_flexion']] = _included(
        xp, in_axes(axes, side.thigh_axis), in_axes(axes, side.shank_axis))
    # Shoulder: intrinsic Z-X-Y (ISB) of the humerus vs the trunk, whose ISB y axis points
    # proximally; limb signs as in the MVNX mapping (abduction is -x).
    flexion, x_angle, x0, z0 = rotations.zxy_swing(xp, neg(upper))
    values[start + _LIMB['shoulder_flexion']] = flexion
    values[start + _LIMB['shoulder_abduction']] = _negative(x_angle)
    # Humeral rotation c: the forearm's direction across the humerus (the arm's plane) and the
    # upper-arm frame's anterior axis, each read against the reference as the unit vector
    # (d.x0, d.z0) = (cos c, -sin c), blended on the circle by the elbow's smoothstep weight.
    across = _on_circle(xp, dot(fore, x0), dot(fore, z0))
    sensor = _NO_TWIST
    if side.upper_arm_frame is not None:
        anterior = in_axes(axes, side.upper_arm_frame[0])
        sensor = _on_circle(xp, dot(anterior, x0), dot(anterior, z0))
    none_rad = math.radians(options.hinge_none_deg)
    span_inv = 1.0 / math.radians(options.hinge_full_deg - options.hinge_none_deg)
    t = xp.clip01((xp.atan2(*elbow) - none_rad) * span_inv)
    weight = t * t * (3.0 - 2.0 * t)
    cos_c = sensor[0] + weight * (across[0] - sensor[0])
    minus_sin_c = sensor[1] + weight * (across[1] - sensor[1])
    values[start + _LIMB['shoulder_rotation']] = (-minus_sin_c, cos_c)
    forearm = side.forearm_frame
    if forearm is None:
        return
    # The hinge axis (the humerus' ISB z after its rotation c: sin(c) x0 + cos(c) z0), then
    # the forearm frame the hinge predicts with zero pronation: y along -forearm, z the hinge
    # axis made perpendicular to it, x = y cross z = hinge cross forearm.
    cos_c, minus_sin_c = _on_circle(xp, cos_c, minus_sin_c)
    hinge = (x0[0] * -minus_sin_c + z0[0] * cos_c, x0[1] * -minus_sin_c + z0[1] * cos_c,
             x0[2] * -minus_sin_c + z0[2] * cos_c)
    z_pred = sub(hinge, scale(fore, dot(hinge, fore)))
    anterior = in_axes(axes, forearm[0])
    values[start + _LIMB['forearm_pronation']] = (-dot(anterior, z_pred),
                                                  dot(anterior, cross(hinge, fore)))
    if side.hand_frame is None:
        return
    # Hand vs forearm: its long axis in the forearm's own axes (the trunk cancels out), then
    # flexion about the forearm's x and deviation about its new y.
    hand_x, hand_y, hand_z = in_axes(forearm, side.hand_frame[2])
    if mirrored:
        hand_y = -hand_y
    values[start + _LIMB['wrist_flexion']] = (-hand_y, hand_z)
    values[start + _LIMB['wrist_deviation']] = (hand_x, hypot(xp, hand_y, hand_z))
