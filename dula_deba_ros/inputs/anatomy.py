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

Computation. :func:`~dula_deba_ros.inputs.anatomy_angles.angles_rad` is the one
implementation, coordinate-major (one code for a batch of rows and for one frame of floats);
:func:`joint_angles` takes a :class:`BodyGeometry` of arrays to it (the keypoint input builds
its :class:`~dula_deba_ros.inputs.anatomy_angles.BodyVectors` directly).
"""
from dataclasses import dataclass
import math
import numbers
from typing import Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.inputs.anatomy_angles import (
    angles_deg_array, angles_rad, BodyVectors, SideVectors, unit)
from dula_deba_ros.inputs.vectors import FLOATS, ROWS, rows_of_frames, rows_of_vectors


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
# SideGeometry's long axes, in field order.
SIDE_AXES = ('upper_arm_axis', 'forearm_axis', 'thigh_axis', 'shank_axis')
_FRAME_FIELDS = ('upper_arm_frame', 'forearm_frame', 'hand_frame')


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
        axes = [unit(xp, vectors(_array(getattr(side, field), f'{name}.{field}', m, (3,),
                                        f'the {name} limbs'))) for field in SIDE_AXES]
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
