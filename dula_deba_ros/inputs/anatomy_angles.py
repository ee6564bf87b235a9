"""The canonical joint angles of coordinate-major body segments: the one implementation.

:func:`angles_rad` computes the definitions of :mod:`~dula_deba_ros.inputs.anatomy` (and
``docs/anatomy.md``) on :class:`BodyVectors`: every vector a tuple of x, y and z, each a row of
m frames or one float (:mod:`~dula_deba_ros.inputs.vectors`), so the same lines serve a batch
(numpy rows, one pass over m values an operation) and one frame (plain floats, no numpy call
overhead), with the same bits. The left side is mirrored into the right's axes so that both
share one formula. Each angle comes out as an arctangent pair ``(y, x)``;
:func:`angles_deg_array` evaluates the 22 in one ``numpy.arctan2`` call.
"""
import math
from typing import NamedTuple, Optional, TYPE_CHECKING

import numpy as np

from dula_deba_ros.ergonomics.joints import AXIAL_JOINTS, JOINT_INDEX, NUM_JOINTS, SIDE_JOINTS
from dula_deba_ros.inputs import rotations
from dula_deba_ros.inputs.vectors import Backend, cross, dot, hypot, in_axes, neg, scale, sub

if TYPE_CHECKING:
    from dula_deba_ros.inputs.anatomy import AnatomyOptions

_AXIAL = {name: JOINT_INDEX[name] for name in AXIAL_JOINTS}
# Offset of each side joint within its side's block: canonical order is the axial joints, then
# the right side's SIDE_JOINTS, then the left's.
_LIMB = {name: index for index, name in enumerate(SIDE_JOINTS)}
_SIDE_START = {'right': len(AXIAL_JOINTS), 'left': len(AXIAL_JOINTS) + len(SIDE_JOINTS)}
# Where the forearm plane is this short (|sin| of the elbow angle), it gives no direction.
_TINY = 1e-12
# (d.x0, d.z0) of a direction with no twist: the reference's own x axis.
_NO_TWIST = (1.0, 0.0)


class SideVectors(NamedTuple):
    """:class:`~dula_deba_ros.inputs.anatomy.SideGeometry` coordinate-major.

    Vectors ``(x, y, z)`` and frames (the tuple of their columns); each component is a row of
    shape (m,) or, for one frame, a float (:mod:`~dula_deba_ros.inputs.vectors`). The fields
    mean what ``SideGeometry``'s do, and the long axes must be unit
    (:func:`~dula_deba_ros.inputs.anatomy.joint_angles` makes a geometry's so). A named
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
    """:class:`~dula_deba_ros.inputs.anatomy.BodyGeometry` coordinate-major (as SideVectors)."""

    trunk_frame: tuple
    right: SideVectors
    left: SideVectors
    pelvis_frame: Optional[tuple] = None
    head_frame: Optional[tuple] = None
    head_axis: Optional[tuple] = None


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


def angles_rad(xp: Backend, body: BodyVectors, options: 'AnatomyOptions') -> list:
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


def _axial(xp: Backend, body: BodyVectors, options: 'AnatomyOptions', values: list):
    """Trunk and neck angles, radians, into ``values``."""
    trunk = body.trunk_frame
    vertical = options.trunk_reference == 'vertical'
    pelvis = body.pelvis_frame
    if pelvis is not None:
        # The trunk in the pelvis' axes; spine signs as in the MVNX mapping: flexion is -z.
        z, x, y = rotations.zxy_relative(xp, pelvis, trunk)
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
        z, x, y = rotations.zxy_relative(xp, trunk, head)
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


def unit(xp: Backend, vector) -> tuple:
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


def _limb(xp: Backend, side: SideVectors, axes: tuple, options: 'AnatomyOptions',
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
