"""A stick-figure body with a known posture, placed as the landmarks of every keypoint layout.

The keypoint tests build their skeletons here by forward kinematics: each segment's frame is a
product of rotations by the posture's angles (conventions below), each landmark a point fixed
in its segment. The frames are returned too, so the tests compare the segments the keypoints
give with the ones they were built from. Body frame: x anterior, y left, z up; degrees.

Conventions (the canonical signs of spec section 1, per side ``s`` = +1 right, -1 left):
trunk ``Ry(flexion) Rz(rotation)``; head in the trunk ``Ry(neck_flexion) Rz(neck_rotation)``;
upper arm in the trunk ``Ry(-shoulder_flexion) Rx(-s abduction) Rz(s rotation)``; forearm in
the upper arm ``Ry(-elbow_flexion) Rz(s pronation)``; hand in the forearm
``Rx(s wrist_flexion) Ry(deviation)``; thigh ``Ry(-hip_flexion)``, shank in the thigh
``Ry(knee_flexion)``. The whole body is turned by ``heading_deg`` about z and moved.
"""
import numpy as np

from dula_deba_ros.inputs import anatomy
from dula_deba_ros.inputs.keypoints.geometry import check_up_axis, plan_for, segment_vectors
from dula_deba_ros.inputs.keypoints.layouts import LAYOUTS

SIGN = {'right': 1.0, 'left': -1.0}
DOWN = np.array([0.0, 0.0, -1.0])


def rot(axis: str, angle_deg: float) -> np.ndarray:
    """The rotation matrix about a body axis ``x``, ``y`` or ``z`` by ``angle_deg``."""
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    if axis == 'x':
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 'y':
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def body(posture: dict, heading_deg: float = 0.0, offset=(0.3, -0.2, 0.0)):
    """Landmarks (name -> position, metres, z up) and segment frames of one posture.

    Args:
        posture: Angle name to degrees: ``trunk_flexion``, ``trunk_rotation``,
            ``neck_flexion``, ``neck_rotation``, ``hip_flexion``, and per side
            ``{side}_shoulder_flexion``, ``_shoulder_abduction``, ``_shoulder_rotation``,
            ``_elbow_flexion``, ``_forearm_pronation``, ``_wrist_flexion``,
            ``_wrist_deviation``, ``_knee_flexion``; missing ones are 0.
        heading_deg: The body's heading about z.
        offset: Where the hips' centre is, above the floor point (x, y), metres.

    Returns:
        ``(points, frames)``: landmark name to (3,) position; segment name (``trunk``,
        ``pelvis``, ``head``, ``{side}_forearm``, ``{side}_hand``) to (3, 3) frame, and
        ``{side}_{upper_arm,forearm,thigh,shank}_axis`` to (3,) unit vectors.
    """
    a = {**posture}.get
    g = rot('z', heading_deg)
    hip_centre = np.array(offset, dtype=float) + [0.0, 0.0, 1.0]
    trunk = g @ rot('y', a('trunk_flexion', 0.0)) @ rot('z', a('trunk_rotation', 0.0))
    head = trunk @ rot('y', a('neck_flexion', 0.0)) @ rot('z', a('neck_rotation', 0.0))
    p = {'pelvis': hip_centre, 'spine': hip_centre + trunk @ [0, 0, 0.25]}
    p['thorax'] = hip_centre + trunk @ [0, 0, 0.5]
    # The neck's base is the shoulders' centre, so that every layout's neck axis is the head's z.
    p['neck'] = p['thorax']
    frames = {'trunk': trunk, 'pelvis': g, 'head': head}
    for side, s in SIGN.items():
        p[f'{side}_clavicle'] = hip_centre + trunk @ [0.02, 0.04 * s * -1, 0.5]
        shoulder = hip_centre + trunk @ [0, -0.18 * s, 0.5]
        upper = trunk @ (rot('y', -a(f'{side}_shoulder_flexion', 0.0))
                         @ rot('x', -s * a(f'{side}_shoulder_abduction', 0.0))
                         @ rot('z', s * a(f'{side}_shoulder_rotation', 0.0)))
        fore = upper @ rot('y', -a(f'{side}_elbow_flexion', 0.0)) @ rot(
            'z', s * a(f'{side}_forearm_pronation', 0.0))
        hand = fore @ rot('x', s * a(f'{side}_wrist_flexion', 0.0)) @ rot(
            'y', a(f'{side}_wrist_deviation', 0.0))
        elbow = shoulder + upper @ DOWN * 0.3
        wrist = elbow + fore @ DOWN * 0.25
        distal = wrist + hand @ DOWN * 0.08
        hip = hip_centre + g @ [0, -0.1 * s, 0]
        thigh = g @ rot('y', -a('hip_flexion', 0.0))
        shank = thigh @ rot('y', a(f'{side}_knee_flexion', 0.0))
        knee = hip + thigh @ DOWN * 0.45
        ankle = knee + shank @ DOWN * 0.45
        p.update({
            f'{side}_shoulder': shoulder, f'{side}_elbow': elbow, f'{side}_wrist': wrist,
            f'{side}_index': distal + hand @ [0.02, 0, 0],
            f'{side}_pinky': distal + hand @ [-0.02, 0, 0],
            f'{side}_thumb': wrist + hand @ [0.04, 0, -0.03],
            f'{side}_hand': wrist + hand @ [0, 0, -0.04],
            f'{side}_handtip': wrist + hand @ [0, 0, -0.11],
            f'{side}_hip': hip, f'{side}_knee': knee, f'{side}_ankle': ankle,
            f'{side}_heel': ankle + g @ [-0.05, 0, -0.06],
            f'{side}_foot': ankle + g @ [0.15, 0, -0.06],
            f'{side}_ear': p['neck'] + head @ [0, 0.08 * -s, 0.2],
            f'{side}_eye': p['neck'] + head @ [0.08, 0.03 * -s, 0.22],
        })
        frames.update({f'{side}_forearm': fore, f'{side}_hand': hand,
                       f'{side}_upper_arm_axis': upper @ DOWN,
                       f'{side}_forearm_axis': fore @ DOWN,
                       f'{side}_thigh_axis': thigh @ DOWN, f'{side}_shank_axis': shank @ DOWN})
    p['head'] = p['neck'] + head @ [0, 0, 0.2]
    p['nose'] = p['neck'] + head @ [0.1, 0, 0.17]
    return p, frames


def _mediapipe_name(name: str) -> str:
    for part in ('eye_inner', 'eye_outer'):
        if part in name:
            return name.replace(part, 'eye')
    if name.startswith('mouth_'):
        return 'nose'
    if name.endswith('foot_index'):
        return name.replace('foot_index', 'foot')
    return name


def _kinect_name(name: str) -> str:
    parts = name.split('_')
    if parts[-1] in SIGN:
        return f'{parts[-1]}_{parts[0]}'
    return {'spine_navel': 'spine', 'spine_chest': 'thorax'}.get(name, name)


_XSENS = {
    'Pelvis': 'pelvis', 'L5': 'pelvis', 'L3': 'spine', 'T12': 'spine', 'T8': 'spine',
    'Neck': 'neck', 'Head': 'head', 'RightShoulder': 'right_clavicle',
    'RightUpperArm': 'right_shoulder', 'RightForeArm': 'right_elbow',
    'RightHand': 'right_wrist', 'LeftShoulder': 'left_clavicle',
    'LeftUpperArm': 'left_shoulder', 'LeftForeArm': 'left_elbow', 'LeftHand': 'left_wrist',
    'RightUpperLeg': 'right_hip', 'RightLowerLeg': 'right_knee', 'RightFoot': 'right_ankle',
    'RightToe': 'right_foot', 'LeftUpperLeg': 'left_hip', 'LeftLowerLeg': 'left_knee',
    'LeftFoot': 'left_ankle', 'LeftToe': 'left_foot'}


def body_point_of(layout_name: str, landmark: str) -> str:
    """The :func:`body` point that a layout's landmark is placed at."""
    if layout_name == 'mediapipe33':
        return _mediapipe_name(landmark)
    if layout_name == 'kinect32':
        return _kinect_name(landmark)
    if layout_name == 'xsens23':
        return _XSENS[landmark]
    if layout_name == 'h36m17':
        return {'hip': 'pelvis', 'neck_nose': 'nose'}.get(landmark, landmark)
    return landmark


def keypoints(layout_name: str, posture: dict, heading_deg: float = 0.0):
    """The landmarks of ``layout_name`` in ``posture``: ``(points (K, 3), frames)``."""
    points, frames = body(posture, heading_deg)
    names = LAYOUTS[layout_name].landmarks
    return np.array([points[body_point_of(layout_name, n)] for n in names]), frames


def geometry_from_keypoints(points_m, layout, *, up_axis='+z', neutral=()):
    """The segments the keypoint input builds, as a BodyGeometry of arrays, and ``determined``.

    ``(geometry, determined)``: the segments of :func:`segment_vectors` (numpy rows) as the
    arrays :func:`~dula_deba_ros.inputs.anatomy.joint_angles` takes, and which of the 22
    canonical joints the layout determines.
    """
    plan = plan_for(layout, neutral)
    _, body = segment_vectors(points_m, plan, check_up_axis(up_axis), one_frame=False)

    def vector(value):
        return None if value is None else np.stack(value, axis=-1)

    def frame(value):
        # Columns are the axes: matrix[:, i, j] is axis j's coordinate i.
        return None if value is None else np.stack([vector(axis) for axis in value], axis=-1)

    def side(part):
        return anatomy.SideGeometry(
            *(vector(getattr(part, name)) for name in (
                'upper_arm_axis', 'forearm_axis', 'thigh_axis', 'shank_axis')),
            forearm_frame=frame(part.forearm_frame), hand_frame=frame(part.hand_frame))

    geometry = anatomy.BodyGeometry(
        trunk_frame=frame(body.trunk_frame), right=side(body.right), left=side(body.left),
        pelvis_frame=frame(body.pelvis_frame), head_frame=frame(body.head_frame),
        head_axis=vector(body.head_axis))
    return geometry, plan.determined.copy()
