"""Body-segment geometry from 3D keypoints: the trunk, pelvis, head, arm, leg and hand segments.

:func:`geometry_from_keypoints` turns m frames of one layout's K landmarks into the
:class:`~dula_deba_ros.inputs.anatomy.BodyGeometry` from which
:func:`~dula_deba_ros.inputs.anatomy.joint_angles` computes the canonical angles (one definition
of each joint whatever the sensor). Frames are rotation matrices whose columns are the anatomical
axes (x anterior, y left, z up as in the neutral posture), in the input's global frame, z up:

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

Bad input raises :class:`~dula_deba_ros.exceptions.KeypointError` naming the frame and the
landmarks: a wrong landmark count, NaN or infinite coordinates of a landmark in use, coincident
landmarks (a segment of zero length), or landmarks that leave a frame undefined (the shoulder
line along the trunk).
"""
from dataclasses import dataclass
import functools
from typing import Optional, Union

import numpy as np

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, NUM_JOINTS
from dula_deba_ros.exceptions import ConfigError, KeypointError
from dula_deba_ros.inputs.anatomy import BodyGeometry, SideGeometry
from dula_deba_ros.inputs.joint_columns import check_neutral
from dula_deba_ros.inputs.keypoints.layouts import Layout, layout as layout_named, SIDES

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


def to_z_up(points: np.ndarray, up_axis: str) -> np.ndarray:
    """Rotate points whose up direction is ``up_axis`` so that up is +z (a proper rotation).

    Args:
        points: Positions, shape (..., 3), in the tracker's axes.
        up_axis: The tracker's up direction, e.g. ``'-y'`` for MediaPipe or the Kinect camera.

    Returns:
        The positions, shape (..., 3), z up (the same array where ``up_axis`` is ``+z``).
    """
    up_axis = check_up_axis(up_axis)
    if up_axis == '+z':
        return points
    return points @ UP_AXES[up_axis].T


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


def determined_joints(layout: Union[str, Layout], neutral=()) -> np.ndarray:
    """Which canonical joints ``layout`` determines, shape (22,) bool.

    Joints in ``neutral`` whose whole part (head heading, one hand) is neutral are not built,
    and read as undetermined.
    """
    return plan_for(layout, neutral).determined.copy()


def _names(plan: _Plan, indices) -> str:
    return ' and '.join(repr(plan.layout.landmarks[i]) for i in indices)


def _point(points: np.ndarray, indices: tuple) -> np.ndarray:
    """The mean of landmarks ``indices``, (m, 3) (a view for one landmark: no copy)."""
    if len(indices) == 1:
        return points[:, indices[0]]
    total = points[:, indices[0]] + points[:, indices[1]]
    for index in indices[2:]:
        total += points[:, index]
    return total * (1.0 / len(indices))


def _unit(vectors: np.ndarray, kind: str, reason: str, minimum: float) -> np.ndarray:
    """``vectors`` (m, 3) made unit; a KeypointError for the first shorter than ``minimum``."""
    norms = np.sqrt(np.einsum('ij,ij->i', vectors, vectors))
    short = ~(norms >= minimum)
    if short.any():
        raise KeypointError(kind, reason, frame=int(np.argmax(short)))
    return vectors / norms[:, None]


def _direction(points, plan, start: tuple, end: tuple, segment: str) -> np.ndarray:
    """Unit vectors from the landmarks ``start`` to ``end`` (averaged where several)."""
    return _unit(_point(points, end) - _point(points, start), 'coincident',
                 f'{segment}: landmarks {_names(plan, start)} and {_names(plan, end)} '
                 'coincide (zero length)', MIN_SEGMENT)


def _orthogonal(vectors: np.ndarray, axis: np.ndarray, reason: str) -> np.ndarray:
    """Unit part of ``vectors`` orthogonal to the unit ``axis`` (both (m, 3))."""
    scale = np.sqrt(np.einsum('ij,ij->i', vectors, vectors))
    rest = vectors - np.einsum('ij,ij->i', vectors, axis)[:, None] * axis
    norms = np.sqrt(np.einsum('ij,ij->i', rest, rest))
    parallel = ~(norms >= MIN_ORTHOGONAL * scale) | ~(scale >= MIN_SEGMENT)
    if parallel.any():
        raise KeypointError('degenerate', reason, frame=int(np.argmax(parallel)))
    return rest / norms[:, None]


def _frame(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Rotation matrices (m, 3, 3) with columns x, y, z."""
    return np.stack((x, y, z), axis=-1)


def _check_points(points_m, plan: _Plan) -> np.ndarray:
    points = np.asarray(points_m, dtype=float)
    size = plan.layout.size
    if points.ndim == 2:
        points = points[None]
    if points.ndim != 3 or points.shape[1:] != (size, 3):
        raise KeypointError('count', f'layout {plan.layout.name} has {size} landmarks of 3 '
                            f'coordinates, got an array of shape {points.shape[-2:]}')
    if np.isfinite(points).all():
        return points
    finite = np.isfinite(points[:, plan.used]).all(axis=2)
    if not finite.all():
        frame, column = np.argwhere(~finite)[0]
        name = plan.layout.landmarks[plan.used[column]]
        raise KeypointError('nan', f'landmark {name!r} is NaN or infinite', frame=int(frame))
    return points


def geometry_from_keypoints(points_m, layout: Union[str, Layout], *, up_axis: str = '+z',
                            neutral=()) -> tuple[BodyGeometry, np.ndarray]:
    """Build the body's segments from m frames of keypoints (see the module docstring).

    Args:
        points_m: Landmark positions, shape (m, K, 3) or (K, 3), in the layout's order; metres
            (the angles do not depend on the unit), any heading, up along ``up_axis``.
        layout: A layout name (``mediapipe33``, ``coco17``, ``h36m17``, ``kinect32``,
            ``xsens23``) or a :class:`~dula_deba_ros.inputs.keypoints.layouts.Layout`.
        up_axis: The input's up direction (``+z``; ``-y`` for MediaPipe world landmarks and
            the Kinect camera).
        neutral: Joints the caller scores at 0: a part all of whose joints are neutral (the
            head's heading, one hand) is not built, so its landmarks may be NaN.

    Returns:
        ``(geometry, determined)``: the :class:`BodyGeometry` of the m frames, and which of the
        22 canonical joints it determines, shape (22,) bool.

    Raises:
        KeypointError: Wrong landmark count, a NaN landmark, coincident landmarks or a frame
            left undefined; the message names the frame and the landmarks.
    """
    plan = plan_for(layout, neutral)
    points = to_z_up(_check_points(points_m, plan), up_axis)
    limbs = plan.limbs
    hips = (limbs['right']['hip'],), (limbs['left']['hip'],)
    if plan.thorax is not None:
        trunk_z = _direction(points, plan, plan.thorax[:1], plan.thorax[1:], 'thorax')
    else:
        trunk_z = _direction(points, plan, hips[0] + hips[1], plan.shoulders, 'trunk')
    trunk_y = _orthogonal(points[:, plan.shoulders[1]] - points[:, plan.shoulders[0]], trunk_z,
                          f'trunk frame: the shoulders {_names(plan, plan.shoulders)} lie on '
                          'the trunk axis or coincide')
    trunk = _frame(np.cross(trunk_y, trunk_z), trunk_y, trunk_z)
    pelvis_y = _direction(points, plan, hips[0], hips[1], 'pelvis')
    vertical = np.broadcast_to(np.array([0.0, 0.0, 1.0]), pelvis_y.shape)
    pelvis_z = _orthogonal(vertical, pelvis_y, f'pelvis frame: the hips '
                           f'{_names(plan, hips[0] + hips[1])} are above one another')
    pelvis = _frame(np.cross(pelvis_y, pelvis_z), pelvis_y, pelvis_z)
    base = (plan.neck_base,) if plan.neck_base is not None else plan.shoulders
    head_axis = _direction(points, plan, base, plan.head, 'neck')
    head_frame = None
    if plan.head_sides is not None:
        right, left = plan.head_sides
        head_y = _orthogonal(points[:, left] - points[:, right], head_axis,
                             f'head frame: landmarks {_names(plan, plan.head_sides)} lie on '
                             'the neck axis or coincide')
        head_frame = _frame(np.cross(head_y, head_axis), head_y, head_axis)
    elif plan.head_front is not None:
        head_x = _orthogonal(points[:, plan.head_front] - _point(points, base), head_axis,
                             f'head frame: landmark {_names(plan, (plan.head_front,))} lies on '
                             'the neck axis')
        head_frame = _frame(head_x, np.cross(head_axis, head_x), head_axis)
    sides = {}
    for side in SIDES:
        roles = {role: (i,) for role, i in limbs[side].items()}
        upper_arm = _direction(points, plan, roles['shoulder'], roles['elbow'],
                               f'{side} upper arm')
        forearm = _direction(points, plan, roles['elbow'], roles['wrist'], f'{side} forearm')
        forearm_frame = hand_frame = None
        if side in plan.hands:
            forearm_frame, hand_frame = _hand_frames(points, plan, side, roles['wrist'],
                                                     forearm)
        sides[side] = SideGeometry(
            upper_arm_axis=upper_arm, forearm_axis=forearm,
            thigh_axis=_direction(points, plan, roles['hip'], roles['knee'], f'{side} thigh'),
            shank_axis=_direction(points, plan, roles['knee'], roles['ankle'],
                                  f'{side} shank'),
            forearm_frame=forearm_frame, hand_frame=hand_frame)
    geometry = BodyGeometry(trunk_frame=trunk, right=sides['right'], left=sides['left'],
                            pelvis_frame=pelvis, head_frame=head_frame,
                            head_axis=None if head_frame is not None else head_axis)
    return geometry, plan.determined.copy()


def _hand_frames(points, plan: _Plan, side: str, wrist: tuple, forearm: np.ndarray):
    """The forearm's and the hand's frames of one side, each (m, 3, 3)."""
    distal, radial, ulnar = plan.hands[side]
    hand_z = -_direction(points, plan, wrist, distal, f'{side} hand')
    hand_x = _orthogonal(_point(points, radial) - _point(points, ulnar), hand_z,
                         f'{side} hand frame: landmarks {_names(plan, ulnar + radial)} lie on '
                         "the hand's long axis or coincide")
    hand_y = np.cross(hand_z, hand_x)
    forearm_z = -forearm
    forearm_y = _orthogonal(hand_y, forearm_z, f"{side} forearm frame: the hand's palmar axis "
                            'lies along the forearm')
    hand = _frame(hand_x, hand_y, hand_z)
    return _frame(np.cross(forearm_y, forearm_z), forearm_y, forearm_z), hand
