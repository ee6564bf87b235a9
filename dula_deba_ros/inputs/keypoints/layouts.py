"""Keypoint layouts: the landmarks of each skeleton tracker, in its order, and their roles.

A layout names the K landmarks of one tracker in the order the tracker gives them (a PoseArray's
poses, or a keypoint file's column triples) and says which landmark plays which anatomical role
(:mod:`dula_deba_ros.inputs.keypoints.geometry` builds the segments from the roles). Orders:

* ``mediapipe33``: MediaPipe Pose (BlazePose GHUM) landmarks, ``PoseLandmark`` 0..32.
* ``coco17``: the COCO keypoints, 3D-lifted.
* ``h36m17``: the 17 Human3.6M joints that 3D lifters use (VideoPose3D order); ``neck_nose``
  is the site on the nose, ``head`` the top of the head.
* ``kinect32``: Azure Kinect Body Tracking, ``k4abt_joint_id_t`` 0..31.
* ``xsens23``: the origins of the 23 Xsens MVN segments (MVNX labels, MVN order).
"""
from dataclasses import dataclass, field
from typing import Mapping, Optional

from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.inputs.mvn_body import SEGMENTS

MEDIAPIPE33 = (
    'nose', 'left_eye_inner', 'left_eye', 'left_eye_outer', 'right_eye_inner', 'right_eye',
    'right_eye_outer', 'left_ear', 'right_ear', 'mouth_left', 'mouth_right', 'left_shoulder',
    'right_shoulder', 'left_elbow', 'right_elbow', 'left_wrist', 'right_wrist', 'left_pinky',
    'right_pinky', 'left_index', 'right_index', 'left_thumb', 'right_thumb', 'left_hip',
    'right_hip', 'left_knee', 'right_knee', 'left_ankle', 'right_ankle', 'left_heel',
    'right_heel', 'left_foot_index', 'right_foot_index')

COCO17 = (
    'nose', 'left_eye', 'right_eye', 'left_ear', 'right_ear', 'left_shoulder', 'right_shoulder',
    'left_elbow', 'right_elbow', 'left_wrist', 'right_wrist', 'left_hip', 'right_hip',
    'left_knee', 'right_knee', 'left_ankle', 'right_ankle')

H36M17 = (
    'hip', 'right_hip', 'right_knee', 'right_ankle', 'left_hip', 'left_knee', 'left_ankle',
    'spine', 'thorax', 'neck_nose', 'head', 'left_shoulder', 'left_elbow', 'left_wrist',
    'right_shoulder', 'right_elbow', 'right_wrist')

KINECT32 = (
    'pelvis', 'spine_navel', 'spine_chest', 'neck', 'clavicle_left', 'shoulder_left',
    'elbow_left', 'wrist_left', 'hand_left', 'handtip_left', 'thumb_left', 'clavicle_right',
    'shoulder_right', 'elbow_right', 'wrist_right', 'hand_right', 'handtip_right',
    'thumb_right', 'hip_left', 'knee_left', 'ankle_left', 'foot_left', 'hip_right',
    'knee_right', 'ankle_right', 'foot_right', 'head', 'nose', 'eye_left', 'ear_left',
    'eye_right', 'ear_right')

# The MVN body model's segments (MVNX labels, MVN order).
XSENS23 = SEGMENTS

# The limb landmarks every layout has: role -> landmark, per side.
LIMB_ROLES = ('shoulder', 'elbow', 'wrist', 'hip', 'knee', 'ankle')


@dataclass(frozen=True)
class HandRoles:
    """The landmarks that fix one hand's frame.

    Attributes:
        distal: Averaged to the hand's distal point; wrist to it is the hand's long axis.
        radial: Averaged to the radial (thumb side) point of the hand.
        ulnar: Averaged to the ulnar point; ulnar to radial is the hand's radial axis
            (anterior in the neutral posture), made orthogonal to the long axis.
    """

    distal: tuple
    radial: tuple
    ulnar: tuple


@dataclass(frozen=True)
class Layout:
    """One tracker's landmarks and the anatomical role of each.

    Attributes:
        name: The layout's name (``mediapipe33``, ...).
        landmarks: The K landmark names, in the tracker's order.
        limbs: Side (``right``/``left``) to limb role (:data:`LIMB_ROLES`) to landmark.
        head: Landmarks averaged to the head point (the neck's distal end).
        neck_base: The landmark at the neck's base, or None for the shoulders' centre.
        head_sides: ``(right, left)`` landmarks (ears, or eyes) that fix the head's heading
            by its left axis, or None.
        head_front: A landmark in front of the neck axis (the nose) that fixes the head's
            heading by its anterior axis, where ``head_sides`` is None; or None.
        hands: Side to :class:`HandRoles`, for the sides whose hand the layout sees.
        thorax: ``(lower, upper)`` landmarks along the thorax, whose line is the trunk's up
            axis; None: the hips' centre to the shoulders' centre.
        axes: How the tracker's native coordinates are oriented (for the docs).
    """

    name: str
    landmarks: tuple
    limbs: Mapping[str, Mapping[str, str]]
    head: tuple
    neck_base: Optional[str] = None
    head_sides: Optional[tuple] = None
    head_front: Optional[str] = None
    hands: Mapping[str, HandRoles] = field(default_factory=dict)
    thorax: Optional[tuple] = None
    axes: str = ''

    def __post_init__(self):
        """Check that every role names a landmark of the layout, and the names are unique."""
        if len(set(self.landmarks)) != len(self.landmarks):
            raise ConfigError(f'layout {self.name}: duplicate landmark names')
        names = [n for side in self.limbs.values() for n in side.values()] + list(self.head)
        names += [n for n in (self.neck_base, self.head_front) if n is not None]
        names += list(self.head_sides or ()) + list(self.thorax or ())
        names += [n for hand in self.hands.values()
                  for n in hand.distal + hand.radial + hand.ulnar]
        unknown = sorted(set(names) - set(self.landmarks))
        if unknown:
            raise ConfigError(f'layout {self.name}: roles name unknown landmarks {unknown}')

    @property
    def size(self) -> int:
        """K, the number of landmarks."""
        return len(self.landmarks)

    def index(self, name: str) -> int:
        """The 0-based position of landmark ``name``."""
        return self.landmarks.index(name)


def _limbs(pattern: str) -> dict:
    """Limb landmarks named ``pattern.format(side=..., role=...)``."""
    return {side: {role: pattern.format(side=side, role=role) for role in LIMB_ROLES}
            for side in SIDES}


_MEDIAPIPE_HANDS = {side: HandRoles(distal=(f'{side}_index', f'{side}_pinky'),
                                    radial=(f'{side}_index',), ulnar=(f'{side}_pinky',))
                    for side in SIDES}
_KINECT_HANDS = {side: HandRoles(distal=(f'handtip_{side}',), radial=(f'thumb_{side}',),
                                 ulnar=(f'hand_{side}',))
                 for side in SIDES}
_XSENS_SEGMENTS = {'shoulder': 'UpperArm', 'elbow': 'ForeArm', 'wrist': 'Hand',
                   'hip': 'UpperLeg', 'knee': 'LowerLeg', 'ankle': 'Foot'}

LAYOUTS = {
    'mediapipe33': Layout(
        'mediapipe33', MEDIAPIPE33, _limbs('{side}_{role}'), head=('left_ear', 'right_ear'),
        head_sides=('right_ear', 'left_ear'), hands=_MEDIAPIPE_HANDS,
        axes='world landmarks: metres, origin at the hips, x right and y down as in the image, '
             'z away from the camera (up_axis -y)'),
    'coco17': Layout(
        'coco17', COCO17, _limbs('{side}_{role}'), head=('left_ear', 'right_ear'),
        head_sides=('right_ear', 'left_ear'),
        axes='as the 3D lifter gives them (often camera axes, y down: up_axis -y)'),
    'h36m17': Layout(
        'h36m17', H36M17, _limbs('{side}_{role}'), head=('head',), neck_base='thorax',
        head_front='neck_nose',
        axes='as the 3D lifter gives them (camera axes, y down: up_axis -y; Human3.6M world '
             'coordinates are z up)'),
    'kinect32': Layout(
        'kinect32', KINECT32, _limbs('{role}_{side}'), head=('head',), neck_base='neck',
        head_sides=('ear_right', 'ear_left'), hands=_KINECT_HANDS,
        axes='depth camera: millimetres, x right, y down, z forward (up_axis -y; the angles do '
             'not depend on the unit)'),
    'xsens23': Layout(
        'xsens23', XSENS23,
        {side: {role: f'{side.capitalize()}{segment}'
                for role, segment in _XSENS_SEGMENTS.items()} for side in SIDES},
        head=('Head',), neck_base='Neck', thorax=('T8', 'Neck'),
        axes='MVN global frame: metres, x and y horizontal, z up (up_axis +z)'),
}


def layout(name: str) -> Layout:
    """Return the layout called ``name``.

    Raises:
        ConfigError: No layout has that name.
    """
    try:
        return LAYOUTS[name]
    except KeyError:
        raise ConfigError(f'unknown keypoint layout {name!r}; expected one of '
                          f'{sorted(LAYOUTS)}') from None
