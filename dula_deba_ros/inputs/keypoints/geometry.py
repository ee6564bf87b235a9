"""Body-segment geometry from 3D keypoints: the trunk, pelvis, head, arm, leg and hand segments.

:func:`segment_vectors` turns m frames of one layout's K landmarks into the body's segments
(:class:`~dula_deba_ros.inputs.anatomy_angles.BodyVectors`) from which
:func:`~dula_deba_ros.inputs.anatomy_angles.angles_rad` computes the canonical angles (one
definition of each joint whatever the sensor). Frames are rotation matrices whose columns are
the anatomical axes (x anterior, y left, z up as in the neutral posture), in the input's global
frame, z up:

* trunk: z from the hips' centre to the shoulders' centre (or along the thorax where the layout
  has thoracic landmarks: Xsens T8 to Neck, the MVNX path's thorax); y from the right shoulder
  to the left one, made orthogonal to z; x = y x z.
* pelvis: y from the right hip to the left one; z the vertical made orthogonal to y (keypoints do
  not show the pelvis' tilt; trunk rotation is the trunk's twist relative to the hips' heading).
* head: ``head_axis`` from the neck base (the layout's neck landmark, or the shoulders' centre)
  to the head point; the head frame's z is that axis, its heading from the ears (y) or the nose
  (x), where the layout has them.
* upper arm, forearm, thigh, shank: unit vectors shoulder to elbow, elbow to wrist, hip to knee,
  knee to ankle.
* hand (where the layout sees it): z from the hand's distal point to the wrist, x the radial axis
  (ulnar to radial landmark) made orthogonal to z, y = z x x. The forearm's frame: z from wrist
  to elbow, y the hand's y made orthogonal to it, x = y x z. The wrist does not twist: it flexes
  about the forearm's x, then deviates about the hand's own y (the decomposition of
  :func:`~dula_deba_ros.inputs.anatomy.joint_angles`), which leaves the hand's y in the
  forearm's y-z plane; so the hand's y carries the forearm's pronation.

The segments are built coordinate-major (:mod:`~dula_deba_ros.inputs.vectors`), once for both
a batch (numpy rows) and one frame (floats).

Bad input raises :class:`~dula_deba_ros.exceptions.KeypointError` naming the frame and the
landmarks: a wrong landmark count, NaN or infinite coordinates of a landmark in use, coincident
landmarks (a segment of zero length), or landmarks that leave a frame undefined (the shoulder
line along the trunk).
"""
from dataclasses import dataclass
import functools
from typing import Optional, Union

import numpy as np

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, NUM_JOINTS, SIDES
from dula_deba_ros.exceptions import ConfigError, KeypointError
from dula_deba_ros.inputs.anatomy_angles import BodyVectors, SideVectors
from dula_deba_ros.inputs.joint_columns import check_neutral
from dula_deba_ros.inputs.keypoints.layouts import Layout, layout as layout_named
from dula_deba_ros.inputs.vectors import Backend, cross, FLOATS, neg, ROWS, scale, sub

# Segments shorter than this (input units: metres, or millimetres for the Kinect) are zero.
MIN_SEGMENT = 1e-6
# A vector made orthogonal to an axis keeps at least this share of its length, else the two
# are parallel and the frame is undefined.
MIN_ORTHOGONAL = 1e-6

HAND_JOINTS = ('forearm_pronation', 'wrist_flexion', 'wrist_deviation')

# Proper rotations taking each native up axis to +z (rows: the new x, y, z in native axes).
UP_AXES = {
    '+z': np.eye(3),
    '-z': np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]),
    '+y': np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    '-y': np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    '+x': np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
    '-x': np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]]),
}


def check_up_axis(up_axis: str) -> str:
    """Return ``up_axis`` (``+z``, ``-y``, ...; ``z`` reads as ``+z``) in its ``+z`` form.

    Raises:
        ConfigError: It is not one of the six axes.
    """
    text = str(up_axis).strip()
    text = text if text[:1] in '+-' else '+' + text
    if text not in UP_AXES:
        raise ConfigError(f'unknown up_axis {up_axis!r}; expected one of {sorted(UP_AXES)}')
    return text


# Each rotation of UP_AXES is a signed permutation: (p @ R.T)[..., i] = sign_i p[..., column_i].
_PERMUTATIONS = {axis: tuple((int(np.argmax(np.abs(row))), float(row[np.argmax(np.abs(row))]))
                             for row in rotation) for axis, rotation in UP_AXES.items()}


@dataclass(frozen=True)
class _Plan:
    """Landmark indices of one layout, for the joints that are not set neutral."""

    layout: Layout
    limbs: dict
    head: tuple
    neck_base: Optional[int]
    shoulders: tuple
    head_sides: Optional[tuple]
    head_front: Optional[int]
    thorax: Optional[tuple]
    hands: dict
    used: np.ndarray
    determined: np.ndarray


def _plan_of(layout: Layout, neutral: tuple) -> _Plan:
    """The indices and determined joints of ``layout`` where ``neutral`` joints are 0."""
    index = layout.index
    limbs = {side: {role: index(name) for role, name in roles.items()}
             for side, roles in layout.limbs.items()}
    shoulders = (limbs['right']['shoulder'], limbs['left']['shoulder'])
    # Parts whose every joint is neutral are not built, so their landmarks may be missing.
    head_heading = 'neck_rotation' not in neutral
    head_sides = (tuple(index(n) for n in layout.head_sides)
                  if head_heading and layout.head_sides else None)
    head_front = (index(layout.head_front)
                  if head_heading and layout.head_front and head_sides is None else None)
    hands = {}
    for side, roles in layout.hands.items():
        if any(f'{side}_{joint}' not in neutral for joint in HAND_JOINTS):
            hands[side] = tuple(tuple(index(n) for n in names)
                                for names in (roles.distal, roles.radial, roles.ulnar))
    used = {i for roles in limbs.values() for i in roles.values()}
    used |= {index(n) for n in layout.head}
    used |= {index(layout.neck_base)} if layout.neck_base else set()
    thorax = tuple(index(n) for n in layout.thorax) if layout.thorax else None
    used |= set(thorax or ())
    used |= set(head_sides or ()) | ({head_front} if head_front is not None else set())
    used |= {i for parts in hands.values() for names in parts for i in names}
    determined = np.ones(NUM_JOINTS, dtype=bool)
    if head_sides is None and head_front is None:
        determined[JOINT_INDEX['neck_rotation']] = False
    for side in SIDES:
        if side not in hands:
            determined[[JOINT_INDEX[f'{side}_{joint}'] for joint in HAND_JOINTS]] = False
    return _Plan(layout, limbs, tuple(index(n) for n in layout.head),
                 index(layout.neck_base) if layout.neck_base else None, shoulders,
                 head_sides, head_front, thorax, hands, np.array(sorted(used)), determined)


@functools.lru_cache(maxsize=64)
def _cached_plan(name: str, neutral: tuple) -> _Plan:
    return _plan_of(layout_named(name), neutral)


def plan_for(layout: Union[str, Layout], neutral=()) -> _Plan:
    """The (cached) plan of a layout, by name or object, with ``neutral`` joints."""
    neutral = check_neutral(tuple(neutral))
    if isinstance(layout, str):
        return _cached_plan(layout, tuple(sorted(neutral)))
    if not isinstance(layout, Layout):
        raise ConfigError(f'layout must be a layout name or a Layout, not {type(layout)}')
    return _plan_of(layout, neutral)


def _names(plan: _Plan, indices) -> str:
    return ' and '.join(repr(plan.layout.landmarks[i]) for i in indices)


def check_points(points_m, plan: _Plan) -> np.ndarray:
    """The points as a float array (m, K, 3) (one frame (K, 3) gets a leading 1).

    Raises:
        KeypointError: The array is not (m, K, 3) or (K, 3) for the plan's K landmarks.
    """
    points = np.asarray(points_m, dtype=float)
    size = plan.layout.size
    if points.ndim == 2:
        points = points[None]
    if points.ndim != 3 or points.shape[1:] != (size, 3):
        raise KeypointError('count', f'layout {plan.layout.name} has {size} landmarks of 3 '
                            f'coordinates, got an array of shape {points.shape[-2:]}')
    return points


def _check_finite(points: np.ndarray, plan: _Plan) -> None:
    """Raise KeypointError naming the first frame and landmark in use that is not finite."""
    if np.isfinite(points).all():
        return
    finite = np.isfinite(points[:, plan.used]).all(axis=2)
    if not finite.all():
        frame, column = np.argwhere(~finite)[0]
        name = plan.layout.landmarks[plan.used[column]]
        raise KeypointError('nan', f'landmark {name!r} is NaN or infinite', frame=int(frame))


def segment_vectors(points_m, plan: _Plan, up_axis: str = '+z', *,
                    one_frame: Optional[bool] = None) -> tuple[Backend, BodyVectors]:
    """The body's segments of m frames of keypoints, coordinate-major (module docstring).

    Args:
        points_m: Landmark positions, shape (m, K, 3) or (K, 3), in the plan's layout order.
        plan: The layout's plan (:func:`plan_for`).
        up_axis: The input's up direction, in its checked ``+z`` form (:func:`check_up_axis`).
        one_frame: Build one frame as floats (:data:`~dula_deba_ros.inputs.vectors.FLOATS`);
            None: where the input has one frame.

    Returns:
        ``(xp, body)``: the backend (floats, or rows of shape (m,)) and the segments.

    Raises:
        KeypointError: Wrong landmark count, a NaN landmark, coincident landmarks or a frame
            left undefined; the message names the frame and the landmarks.
    """
    points = check_points(points_m, plan)
    _check_finite(points, plan)
    one_frame = len(points) == 1 if one_frame is None else one_frame
    if one_frame:
        xp = FLOATS
        coordinates = points[0, plan.used].tolist()
    else:
        xp = ROWS
        # One strided pass a landmark, then contiguous rows (landmarks are read several times).
        coordinates = [np.ascontiguousarray(points[:, index].T) for index in plan.used]
    if up_axis == '+z':
        rows = coordinates
    else:
        rows = [tuple(c[column] * sign for column, sign in _PERMUTATIONS[up_axis])
                for c in coordinates]
    return xp, _segments(xp, _Means(zip(plan.used.tolist(), rows)), plan)


class _Means(dict):
    """Landmark index tuple to the mean of those landmarks, computed on first use."""

    def __init__(self, rows):
        super().__init__(((index,), row) for index, row in rows)

    def __missing__(self, indices: tuple):
        total = self[indices[:1]]
        for index in indices[1:]:
            other = self[(index,)]
            total = (total[0] + other[0], total[1] + other[1], total[2] + other[2])
        self[indices] = mean = scale(total, 1.0 / len(indices))
        return mean


def _direction(xp: Backend, means, plan: _Plan, start: tuple, end: tuple, segment: str):
    """The unit vector from the landmarks ``start`` to ``end`` (averaged where several)."""
    head, tail = means[end], means[start]
    # Written out (no helper calls): for one frame of floats, calls cost more than the maths.
    x, y, z = head[0] - tail[0], head[1] - tail[1], head[2] - tail[2]
    norm = xp.sqrt(x * x + y * y + z * z)
    frame = xp.first_false(norm >= MIN_SEGMENT)
    if frame is not None:
        raise KeypointError('coincident', f'{segment}: landmarks {_names(plan, start)} and '
                            f'{_names(plan, end)} coincide (zero length)', frame=frame)
    return (x / norm, y / norm, z / norm)


def _orthogonal(xp: Backend, vector, axis, reason):
    """The unit part of ``vector`` orthogonal to the unit ``axis``; ``reason()`` if none."""
    vx, vy, vz = vector
    ax, ay, az = axis
    length = xp.sqrt(vx * vx + vy * vy + vz * vz)
    along = vx * ax + vy * ay + vz * az
    x, y, z = vx - along * ax, vy - along * ay, vz - along * az
    norm = xp.sqrt(x * x + y * y + z * z)
    frame = xp.first_false((norm >= MIN_ORTHOGONAL * length) & (length >= MIN_SEGMENT))
    if frame is not None:
        raise KeypointError('degenerate', reason(), frame=frame)
    return (x / norm, y / norm, z / norm)


def _segments(xp: Backend, means, plan: _Plan) -> BodyVectors:
    """Every segment of the body from the landmark means ``means[indices]``."""
    limbs = plan.limbs
    hips = (limbs['right']['hip'],), (limbs['left']['hip'],)
    shoulders = plan.shoulders
    if plan.thorax is not None:
        trunk_z = _direction(xp, means, plan, plan.thorax[:1], plan.thorax[1:], 'thorax')
    else:
        trunk_z = _direction(xp, means, plan, hips[0] + hips[1], shoulders, 'trunk')
    trunk_y = _orthogonal(xp, sub(means[shoulders[1:]], means[shoulders[:1]]), trunk_z, lambda: (
        f'trunk frame: the shoulders {_names(plan, shoulders)} lie on the trunk axis or '
        'coincide'))
    pelvis_y = _direction(xp, means, plan, hips[0], hips[1], 'pelvis')
    pelvis_z = _orthogonal(xp, (0.0, 0.0, 1.0), pelvis_y, lambda: (
        f'pelvis frame: the hips {_names(plan, hips[0] + hips[1])} are above one another'))
    base = (plan.neck_base,) if plan.neck_base is not None else shoulders
    head_axis = _direction(xp, means, plan, base, plan.head, 'neck')
    head_frame = None
    if plan.head_sides is not None:
        head_y = _orthogonal(
            xp, sub(means[plan.head_sides[1:]], means[plan.head_sides[:1]]), head_axis, lambda: (
                f'head frame: landmarks {_names(plan, plan.head_sides)} lie on the neck axis '
                'or coincide'))
        head_frame = (cross(head_y, head_axis), head_y, head_axis)
    elif plan.head_front is not None:
        head_x = _orthogonal(xp, sub(means[(plan.head_front,)], means[base]), head_axis, lambda: (
            f'head frame: landmark {_names(plan, (plan.head_front,))} lies on the neck axis'))
        head_frame = (head_x, cross(head_axis, head_x), head_axis)
    sides = {}
    for side in SIDES:
        roles = {role: (i,) for role, i in limbs[side].items()}
        forearm = _direction(xp, means, plan, roles['elbow'], roles['wrist'], f'{side} forearm')
        forearm_frame = hand_frame = None
        if side in plan.hands:
            forearm_frame, hand_frame = _hand_frames(xp, means, plan, side, roles['wrist'],
                                                     forearm)
        sides[side] = SideVectors(
            upper_arm_axis=_direction(xp, means, plan, roles['shoulder'], roles['elbow'],
                                      f'{side} upper arm'),
            forearm_axis=forearm,
            thigh_axis=_direction(xp, means, plan, roles['hip'], roles['knee'], f'{side} thigh'),
            shank_axis=_direction(xp, means, plan, roles['knee'], roles['ankle'],
                                  f'{side} shank'),
            forearm_frame=forearm_frame, hand_frame=hand_frame)
    return BodyVectors(trunk_frame=(cross(trunk_y, trunk_z), trunk_y, trunk_z),
                       right=sides['right'], left=sides['left'],
                       pelvis_frame=(cross(pelvis_y, pelvis_z), pelvis_y, pelvis_z),
                       head_frame=head_frame,
                       head_axis=None if head_frame is not None else head_axis)


def _hand_frames(xp: Backend, means, plan: _Plan, side: str, wrist: tuple, forearm):
    """The forearm's and the hand's frames of one side."""
    distal, radial, ulnar = plan.hands[side]
    hand_z = neg(_direction(xp, means, plan, wrist, distal, f'{side} hand'))
    hand_x = _orthogonal(xp, sub(means[radial], means[ulnar]), hand_z, lambda: (
        f'{side} hand frame: landmarks {_names(plan, ulnar + radial)} lie on the '
        "hand's long axis or coincide"))
    hand_y = cross(hand_z, hand_x)
    forearm_z = neg(forearm)
    forearm_y = _orthogonal(xp, hand_y, forearm_z, lambda: (
        f"{side} forearm frame: the hand's palmar axis lies along the forearm"))
    return (cross(forearm_y, forearm_z), forearm_y, forearm_z), (hand_x, hand_y, hand_z)
