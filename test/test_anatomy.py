"""Anatomical joint angles from segment geometry: synthetic bodies with known answers.

Each body is built in code from scipy rotations in body axes (x anterior, y left, z up; every
segment frame is the trunk's in the neutral posture): a right arm is
``upper = YXZ(-flexion, -abduction, internal rotation)``, ``forearm = upper Y(-elbow)
Z(pronation)``, ``hand = forearm X(wrist flexion) Y(ulnar deviation)``; the left side is its
reflection ``S R S`` through the sagittal plane (``S = diag(1, -1, 1)``).
"""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, SIDE_JOINTS
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.inputs import rotations
from dula_deba_ros.inputs.anatomy import (AnatomyOptions, BodyGeometry, joint_angles,
                                          SideGeometry)
from dula_deba_ros.inputs.vectors import ROWS

S = np.diag([1.0, -1.0, 1.0])
DOWN = np.array([0.0, 0.0, -1.0])
EYE = np.eye(3)


def rot(seq, *angles_deg):
    """Intrinsic rotation matrix of scipy sequence ``seq`` (upper case), degrees."""
    return Rotation.from_euler(seq, angles_deg, degrees=True).as_matrix()


def arm(flexion=0.0, abduction=0.0, rotation=0.0, elbow=0.0, pronation=0.0, wrist=0.0,
        deviation=0.0, sensor_twist=0.0):
    """Right upper-arm, forearm and hand frames relative to the trunk (module docstring).

    ``sensor_twist`` turns the upper-arm frame (only) about its long axis: a sensor that
    reads a humeral rotation the arm's plane contradicts.
    """
    upper = rot('YXZ', -flexion, -abduction, rotation)
    forearm = upper @ rot('YZ', -elbow, pronation)
    hand = forearm @ rot('XY', wrist, deviation)
    return upper @ rot('Z', sensor_twist), upper @ DOWN, forearm, hand


def side(pose=None, knee=0.0, mirror=False, frames=True):
    """One side's geometry (one frame) from ``arm(**pose)`` and a knee angle."""
    sensor, upper_axis, forearm, hand = arm(**(pose or {}))
    thigh = rot('YX', -20.0, 5.0)
    shank = thigh @ rot('Y', knee)
    mats = dict(sensor=sensor, forearm=forearm, hand=hand, thigh=thigh, shank=shank)
    if mirror:
        mats = {k: S @ v @ S for k, v in mats.items()}
        upper_axis = S @ upper_axis
    return dict(upper_arm_axis=upper_axis, forearm_axis=mats['forearm'] @ DOWN,
                thigh_axis=mats['thigh'] @ DOWN, shank_axis=mats['shank'] @ DOWN,
                **(dict(upper_arm_frame=mats['sensor'], forearm_frame=mats['forearm'],
                        hand_frame=mats['hand']) if frames else {}))


def body(right=None, left=None, *, trunk=EYE, pelvis=EYE, head=EYE, head_axis=None,
         heading_deg=0.0, frames=True, right_knee=0.0, left_knee=0.0):
    """A one-frame BodyGeometry: segments relative to the trunk, turned by a heading."""
    head_rel = head
    yaw = rot('Z', heading_deg)
    world = yaw @ trunk

    def place(fields):
        out = {}
        for key, value in fields.items():
            value = world @ value
            out[key] = value[None]
        return out

    return BodyGeometry(
        trunk_frame=world[None],
        right=SideGeometry(**place(side(right, right_knee, frames=frames))),
        left=SideGeometry(**place(side(left, left_knee, mirror=True, frames=frames))),
        pelvis_frame=None if pelvis is None else (yaw @ pelvis)[None],
        head_frame=None if head_rel is None else (world @ head_rel)[None],
        head_axis=None if head_axis is None else (world @ head_axis)[None])


def angles(geometry, **options):
    """Angles of the first frame as a dict, degrees."""
    result = joint_angles(geometry, AnatomyOptions(**options))
    return dict(zip(CANONICAL_JOINTS, result.angles_deg[0]))


def limb(values, prefix):
    """The side joints of ``values`` for one side prefix, as a dict without the prefix."""
    return {j: values[f'{prefix}_{j}'] for j in SIDE_JOINTS}


def assert_side(values, expected, sides=('right', 'left')):
    """Every side joint as expected (0 where not named), on each of ``sides``."""
    for prefix in sides:
        got = limb(values, prefix)
        want = {j: expected.get(j, 0.0) for j in SIDE_JOINTS}
        np.testing.assert_allclose([got[j] for j in SIDE_JOINTS],
                                   [want[j] for j in SIDE_JOINTS], atol=1e-7,
                                   err_msg=f'{prefix}: {got}')


def test_neutral_posture_is_all_zeros_and_everything_determined():
    result = joint_angles(body())
    np.testing.assert_allclose(result.angles_deg, 0.0, atol=1e-9)
    assert result.determined.all()
    assert result.angles_deg.shape == (1, 22)


@pytest.mark.parametrize('heading', [0.0, 73.0, -150.0])
@pytest.mark.parametrize('pose, expected', [
    (dict(flexion=90.0), dict(shoulder_flexion=90.0)),
    (dict(flexion=-40.0), dict(shoulder_flexion=-40.0)),
    (dict(abduction=90.0), dict(shoulder_abduction=90.0)),
    (dict(flexion=50.0, abduction=30.0), dict(shoulder_flexion=50.0, shoulder_abduction=30.0)),
    (dict(rotation=40.0, elbow=90.0), dict(shoulder_rotation=40.0, elbow_flexion=90.0)),
    (dict(rotation=-60.0, elbow=100.0), dict(shoulder_rotation=-60.0, elbow_flexion=100.0)),
    (dict(rotation=40.0), dict(shoulder_rotation=40.0)),
    (dict(elbow=120.0), dict(elbow_flexion=120.0)),
    (dict(flexion=30.0, abduction=20.0, rotation=-30.0, elbow=70.0, pronation=20.0,
          wrist=-20.0, deviation=-10.0),
     dict(shoulder_flexion=30.0, shoulder_abduction=20.0, shoulder_rotation=-30.0,
          elbow_flexion=70.0, forearm_pronation=20.0, wrist_flexion=-20.0,
          wrist_deviation=-10.0)),
])
def test_arm_postures_on_both_sides_at_any_heading(pose, expected, heading):
    values = angles(body(pose, pose, heading_deg=heading))
    assert_side(values, expected)
    np.testing.assert_allclose([values[j] for j in CANONICAL_JOINTS[:6]], 0.0, atol=1e-7)


def test_flexing_the_right_shoulder_moves_the_hand_forward_and_abduction_moves_it_out():
    # The builder's own signs, checked on the geometry: flexion sends the elbow anterior (+x),
    # abduction sends it lateral (-y on the right, +y on the left).
    assert arm(flexion=90.0)[1] == pytest.approx([1.0, 0.0, 0.0])
    assert arm(abduction=90.0)[1] == pytest.approx([0.0, -1.0, 0.0])
    assert (S @ arm(abduction=90.0)[1]) == pytest.approx([0.0, 1.0, 0.0])
    # Internal rotation with the elbow at 90 swings the forearm medially (towards the body).
    forearm = arm(rotation=40.0, elbow=90.0)[2] @ DOWN
    assert forearm[1] > 0.6
    assert (S @ forearm)[1] < -0.6


def test_internal_rotation_with_a_flexed_elbow_follows_the_plane_not_the_sensor():
    pose = dict(rotation=40.0, elbow=90.0, sensor_twist=25.0)
    assert_side(angles(body(pose, pose)), dict(shoulder_rotation=40.0, elbow_flexion=90.0))


def test_internal_rotation_with_a_straight_elbow_comes_from_the_sensor():
    pose = dict(rotation=40.0)
    assert_side(angles(body(pose, pose)), dict(shoulder_rotation=40.0))
    # A sensor turned 30 deg further than the forearm: a straight arm cannot tell humeral
    # rotation from pronation, so the sensor sets the rotation and the forearm reads -30.
    pose = dict(rotation=10.0, sensor_twist=30.0)
    assert_side(angles(body(pose, pose)), dict(shoulder_rotation=40.0, forearm_pronation=-30.0))
    # Without an upper-arm frame, a straight arm's rotation is 0 (nothing shows it).
    no_frames = body(pose, pose, frames=False)
    values = angles(no_frames)
    assert values['right_shoulder_rotation'] == pytest.approx(0.0, abs=1e-9)
    assert values['left_shoulder_rotation'] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('elbow', [0.0, 20.0, 45.0, 90.0, 135.0])
@pytest.mark.parametrize('pronation', [60.0, -40.0])
def test_pronation_and_supination_at_several_elbow_angles(elbow, pronation):
    pose = dict(flexion=20.0, rotation=15.0, elbow=elbow, pronation=pronation)
    assert_side(angles(body(pose, pose)),
                dict(shoulder_flexion=20.0, shoulder_rotation=15.0, elbow_flexion=elbow,
                     forearm_pronation=pronation))


@pytest.mark.parametrize('pronation', [-70.0, 0.0, 45.0, 80.0])
@pytest.mark.parametrize('wrist, deviation', [(40.0, 0.0), (-50.0, 0.0), (0.0, 25.0),
                                              (0.0, -15.0), (35.0, 20.0), (-30.0, -10.0)])
def test_wrist_angles_are_independent_of_pronation(wrist, deviation, pronation):
    pose = dict(elbow=80.0, pronation=pronation, wrist=wrist, deviation=deviation)
    assert_side(angles(body(pose, pose)),
                dict(elbow_flexion=80.0, forearm_pronation=pronation, wrist_flexion=wrist,
                     wrist_deviation=deviation))


def test_palmar_flexion_moves_the_fingers_towards_the_palm():
    # Neutral right palm faces the thigh (+y, medial); palmar flexion moves the fingertips
    # there, ulnar deviation moves them towards the little finger (posterior, -x).
    fingers = arm(wrist=30.0)[3] @ DOWN
    assert fingers[1] > 0.4
    assert (arm(deviation=20.0)[3] @ DOWN)[0] < -0.3


def test_knees():
    values = angles(body(right_knee=90.0, left_knee=35.0))
    assert values['right_knee_flexion'] == pytest.approx(90.0)
    assert values['left_knee_flexion'] == pytest.approx(35.0)


def test_trunk_vs_pelvis_and_vs_vertical():
    pelvis = rot('YX', 12.0, -4.0)
    trunk = pelvis @ rot('YXZ', 30.0, 10.0, 20.0)
    geometry = body(trunk=trunk, pelvis=pelvis, heading_deg=40.0)
    vs_pelvis = angles(geometry, trunk_reference='pelvis')
    assert [vs_pelvis['trunk_flexion'], vs_pelvis['trunk_lateral_bend'],
            vs_pelvis['trunk_rotation']] == pytest.approx([30.0, 10.0, 20.0])
    # vs vertical: the Z-Y-X pitch and roll of the trunk; the twist is still the pelvis' one.
    upright_pelvis = body(trunk=rot('YX', 30.0, 10.0), pelvis=rot('Z', -20.0), heading_deg=-65)
    vertical = angles(upright_pelvis)
    twist = Rotation.from_matrix(rot('Z', 20.0) @ rot('YX', 30.0, 10.0)).as_euler('YXZ', True)
    assert [vertical['trunk_flexion'], vertical['trunk_lateral_bend'],
            vertical['trunk_rotation']] == pytest.approx([30.0, 10.0, twist[2]])
    assert angles(upright_pelvis, trunk_reference='pelvis')['trunk_rotation'] == pytest.approx(
        twist[2])
    # vs vertical the pelvis' tilt does not count; the twist still is vs the pelvis.
    tilted = angles(body(trunk=rot('YX', 30.0, 10.0), pelvis=rot('Y', 25.0)))
    assert [tilted['trunk_flexion'], tilted['trunk_lateral_bend']] == pytest.approx([30, 10])
    # Bending to the right is + (the trunk's up axis tilts to -y).
    assert (rot('YX', 30.0, 10.0) @ [0, 0, 1])[1] < 0


def test_neck_from_the_head_frame_and_from_the_head_axis():
    trunk = rot('YX', 25.0, -5.0)
    head = rot('YXZ', 20.0, -15.0, 35.0)
    values = angles(body(trunk=trunk, head=head, heading_deg=100.0))
    assert [values['neck_flexion'], values['neck_lateral_bend'],
            values['neck_rotation']] == pytest.approx([20.0, -15.0, 35.0])
    geometry = body(trunk=trunk, head=None, head_axis=head @ [0.0, 0.0, 2.0])
    result = joint_angles(geometry)
    axis_values = dict(zip(CANONICAL_JOINTS, result.angles_deg[0]))
    assert [axis_values['neck_flexion'], axis_values['neck_lateral_bend']] == pytest.approx(
        [20.0, -15.0])
    assert not result.determined[JOINT_INDEX['neck_rotation']]
    assert axis_values['neck_rotation'] == 0.0


def test_whole_body_heading_changes_nothing():
    rng = np.random.default_rng(3)
    pose = dict(zip(('flexion', 'abduction', 'rotation', 'elbow', 'pronation', 'wrist',
                     'deviation', 'sensor_twist'), rng.uniform(-40, 80, 8)))
    kwargs = dict(trunk=rot('YXZ', 15, 8, -12), pelvis=rot('X', 3), head=rot('YXZ', 5, 9, 30),
                  right_knee=40.0)
    reference = joint_angles(body(pose, pose, **kwargs)).angles_deg
    for heading in (17.0, 95.0, -170.0):
        turned = joint_angles(body(pose, pose, heading_deg=heading, **kwargs)).angles_deg
        np.testing.assert_allclose(turned, reference, atol=1e-9)


def test_blend_region_is_continuous_and_ends_at_plane_and_sensor():
    options = AnatomyOptions(hinge_none_deg=10.0, hinge_full_deg=30.0)
    # The plane says 40 deg, the sensor 40 + 60 = 100 deg; the blend walks between them.
    elbows = np.linspace(0.0, 45.0, 451)
    values = []
    for elbow in elbows:
        pose = dict(rotation=40.0, elbow=elbow, sensor_twist=60.0)
        values.append(joint_angles(body(pose, pose), options).angles_deg[0])
    values = np.array(values)
    right = values[:, JOINT_INDEX['right_shoulder_rotation']]
    np.testing.assert_allclose(right, values[:, JOINT_INDEX['left_shoulder_rotation']])
    np.testing.assert_allclose(right[elbows <= 10.0], 100.0, atol=1e-7)
    np.testing.assert_allclose(right[elbows >= 30.0], 40.0, atol=1e-7)
    middle = right[(elbows > 10.0) & (elbows < 30.0)]
    assert (middle < 100.0).all() and (middle > 40.0).all()
    assert np.abs(np.diff(right)).max() < 1.0
    # The pronation is read against the blended hinge frame: with the forearm frame carried
    # through the arm's own hinge (zero pronation vs the sensor-twisted humerus at a straight
    # elbow, vs the plane at a flexed one), it moves continuously as well.
    pronation = values[:, JOINT_INDEX['right_forearm_pronation']]
    assert np.abs(np.diff(pronation)).max() < 1.0


def test_blend_wraps_on_the_circle():
    # Plane at 170 deg, sensor at -170 deg: halfway is 180, never 0.
    pose = dict(rotation=170.0, elbow=20.0, sensor_twist=20.0)
    values = angles(body(pose, pose), hinge_none_deg=10.0, hinge_full_deg=30.0)
    assert abs(values['right_shoulder_rotation']) == pytest.approx(180.0, abs=1e-6)


def test_undetermined_joints_are_flagged_and_zero():
    geometry = body(dict(elbow=50.0, pronation=30.0, wrist=20.0), None, frames=False,
                    pelvis=None, head=None)
    result = joint_angles(geometry)
    undetermined = {CANONICAL_JOINTS[i] for i in np.flatnonzero(~result.determined)}
    wanted = {'trunk_rotation', 'neck_flexion', 'neck_lateral_bend', 'neck_rotation'} | {
        f'{s}_{j}' for s in ('right', 'left')
        for j in ('forearm_pronation', 'wrist_flexion', 'wrist_deviation')}
    assert undetermined == wanted
    assert (result.angles_deg[0, ~result.determined] == 0.0).all()
    assert result.angles_deg[0, JOINT_INDEX['right_elbow_flexion']] == pytest.approx(50.0)
    pelvis_ref = joint_angles(geometry, AnatomyOptions(trunk_reference='pelvis'))
    assert not pelvis_ref.determined[JOINT_INDEX['trunk_flexion']]


def test_one_side_with_frames_and_one_without():
    pose = dict(elbow=60.0, pronation=30.0, wrist=20.0, rotation=25.0)
    full = body(pose, pose)
    bare = SideGeometry(full.left.upper_arm_axis, full.left.forearm_axis,
                        full.left.thigh_axis, full.left.shank_axis)
    geometry = BodyGeometry(full.trunk_frame, full.right, bare, full.pelvis_frame,
                            full.head_frame)
    result = joint_angles(geometry)
    values = dict(zip(CANONICAL_JOINTS, result.angles_deg[0]))
    assert_side(values, dict(elbow_flexion=60.0, forearm_pronation=30.0, wrist_flexion=20.0,
                             shoulder_rotation=25.0), sides=('right',))
    assert values['left_shoulder_rotation'] == pytest.approx(25.0)
    assert result.determined[JOINT_INDEX['right_wrist_flexion']]
    assert not result.determined[JOINT_INDEX['left_wrist_flexion']]
    assert not result.determined[JOINT_INDEX['left_forearm_pronation']]


def random_geometry(m, rng, *, frames=True):
    """Random unit axes and rotations, m frames."""
    def mats():
        return Rotation.random(m, random_state=rng).as_matrix()

    def axis():
        v = rng.normal(size=(m, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def one_side():
        return SideGeometry(axis(), axis(), axis(), axis(),
                            *((mats(), mats(), mats()) if frames else ()))

    return BodyGeometry(mats(), one_side(), one_side(), pelvis_frame=mats(),
                        head_frame=mats() if frames else None,
                        head_axis=None if frames else axis())


def frame_of(geometry, i):
    """Frame i of a BodyGeometry, as a one-frame BodyGeometry."""
    def cut(value):
        return None if value is None else value[i:i + 1]

    def cut_side(s):
        return SideGeometry(*(cut(getattr(s, f)) for f in SideGeometry.__dataclass_fields__))

    return BodyGeometry(cut(geometry.trunk_frame), cut_side(geometry.right),
                        cut_side(geometry.left), cut(geometry.pelvis_frame),
                        cut(geometry.head_frame), cut(geometry.head_axis))


@pytest.mark.parametrize('frames', [True, False])
@pytest.mark.parametrize('reference', ['vertical', 'pelvis'])
def test_vectorized_equals_one_frame_at_a_time(frames, reference):
    rng = np.random.default_rng(11)
    geometry = random_geometry(40, rng, frames=frames)
    options = AnatomyOptions(trunk_reference=reference)
    batch = joint_angles(geometry, options)
    for i in range(40):
        one = joint_angles(frame_of(geometry, i), options)
        np.testing.assert_allclose(one.angles_deg[0], batch.angles_deg[i], atol=1e-12)
        assert (one.determined == batch.determined).all()


def xsens_matrices(xyz_deg, signs):
    """Xsens joint angles (x, y, z) to rotation matrices in body axes (the MVNX convention)."""
    isb = Rotation.from_euler('ZXY', (xyz_deg * signs)[:, [2, 0, 1]], degrees=True).as_matrix()
    # body -> ISB axis change: ISB (x, y, z) = body (x, z, -y).
    change = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    return change.T @ isb @ change


def test_agrees_with_the_mvnx_mapping_decompositions():
    # Shoulder (limb signs) with a straight elbow, and trunk vs pelvis and neck (spine signs):
    # Xsens-style angles composed into matrices read back the same through the geometry.
    rng = np.random.default_rng(5)
    m = 200
    shoulder = rng.uniform([-60, -60, -30], [60, 60, 120], size=(m, 3))
    spine = rng.uniform(-35, 35, size=(m, 3))
    neck = rng.uniform(-40, 40, size=(m, 3))
    arm_right = xsens_matrices(shoulder, np.array([-1.0, 1.0, 1.0]))
    arm_left = S @ arm_right @ S
    trunk = rot('Z', 30.0) @ xsens_matrices(spine, np.array([1.0, 1.0, -1.0]))
    pelvis = np.broadcast_to(rot('Z', 30.0), (m, 3, 3))
    head = trunk @ xsens_matrices(neck, np.array([1.0, 1.0, -1.0]))

    def limb_side(frame):
        upper = trunk @ frame
        return SideGeometry(upper @ DOWN, upper @ DOWN, trunk @ DOWN, trunk @ DOWN,
                            upper_arm_frame=upper)

    geometry = BodyGeometry(trunk, limb_side(arm_right), limb_side(arm_left),
                            pelvis_frame=pelvis, head_frame=head)
    got = joint_angles(geometry, AnatomyOptions(trunk_reference='pelvis')).angles_deg
    for side_name in ('right', 'left'):
        for name, column in (('shoulder_flexion', 2), ('shoulder_abduction', 0),
                             ('shoulder_rotation', 1)):
            np.testing.assert_allclose(got[:, JOINT_INDEX[f'{side_name}_{name}']],
                                       shoulder[:, column], atol=1e-7)
    for prefix, values in (('trunk', spine), ('neck', neck)):
        for name, column in (('flexion', 2), ('lateral_bend', 0), ('rotation', 1)):
            np.testing.assert_allclose(got[:, JOINT_INDEX[f'{prefix}_{name}']], values[:, column],
                                       atol=1e-7)


def test_vertical_tilt_matches_the_mvnx_quaternion_tilt():
    rng = np.random.default_rng(8)
    quat = Rotation.random(50, random_state=rng)
    _, pitch, roll = quat.as_euler('ZYX').T
    m = quat.as_matrix()
    got = rotations.tilt_of_entries(ROWS, m[:, 0, 0], m[:, 1, 0], m[:, 2, 0], m[:, 2, 1],
                                    m[:, 2, 2])
    np.testing.assert_allclose([np.arctan2(*got[0]), np.arctan2(*got[1])], [pitch, roll],
                               atol=1e-12)


def test_non_unit_axes_give_the_same_angles_and_zero_axes_give_nan_where_they_feed():
    pose = dict(flexion=35.0, elbow=70.0, rotation=20.0, pronation=10.0)
    reference = joint_angles(body(pose, pose)).angles_deg[0]
    geometry = body(pose, pose)
    scaled = BodyGeometry(
        geometry.trunk_frame,
        SideGeometry(geometry.right.upper_arm_axis * 0.3, geometry.right.forearm_axis * 4.0,
                     geometry.right.thigh_axis * 2.0, geometry.right.shank_axis,
                     geometry.right.upper_arm_frame, geometry.right.forearm_frame,
                     geometry.right.hand_frame),
        geometry.left, geometry.pelvis_frame, geometry.head_frame)
    np.testing.assert_allclose(joint_angles(scaled).angles_deg[0], reference, atol=1e-9)
    two = BodyGeometry(*(np.concatenate([f, f]) for f in (geometry.trunk_frame,)),
                       SideGeometry(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
                                    *(np.concatenate([getattr(geometry.right, f)] * 2)
                                      for f in ('forearm_axis', 'thigh_axis', 'shank_axis',
                                                'upper_arm_frame', 'forearm_frame',
                                                'hand_frame'))),
                       SideGeometry(*(np.concatenate([getattr(geometry.left, f)] * 2)
                                      for f in SideGeometry.__dataclass_fields__)),
                       np.concatenate([geometry.pelvis_frame] * 2),
                       np.concatenate([geometry.head_frame] * 2))
    result = joint_angles(two).angles_deg
    nan_joints = {CANONICAL_JOINTS[i] for i in np.flatnonzero(np.isnan(result[0]))}
    assert nan_joints == {'right_shoulder_flexion', 'right_shoulder_abduction',
                          'right_shoulder_rotation', 'right_elbow_flexion',
                          'right_forearm_pronation'}
    assert not np.isnan(result[1]).any()
    np.testing.assert_allclose(result[0, 6 + 8:], reference[6 + 8:], atol=1e-9)


def test_nan_input_does_not_raise():
    geometry = random_geometry(3, np.random.default_rng(2))
    trunk = geometry.trunk_frame.copy()
    trunk[1] = np.nan
    bad = BodyGeometry(trunk, geometry.right, geometry.left, geometry.pelvis_frame,
                       geometry.head_frame)
    result = joint_angles(bad).angles_deg
    # The wrists are the hand in the forearm's frame: the trunk does not enter them.
    wrists = [JOINT_INDEX[f'{s}_wrist_{j}'] for s in ('right', 'left')
              for j in ('flexion', 'deviation')]
    others = np.setdiff1d(np.arange(22), wrists)
    assert np.isnan(result[1, others]).all()
    assert not np.isnan(result[1, wrists]).any()
    assert not np.isnan(result[[0, 2]]).any()


def test_bad_shapes_raise_joint_error_naming_the_field():
    geometry = random_geometry(4, np.random.default_rng(1))
    bad = BodyGeometry(geometry.trunk_frame, SideGeometry(
        geometry.right.upper_arm_axis[:3], geometry.right.forearm_axis,
        geometry.right.thigh_axis, geometry.right.shank_axis), geometry.left)
    with pytest.raises(JointError, match=r'right\.upper_arm_axis.*\(3, 3\).*\(4, 3\)'):
        joint_angles(bad)
    with pytest.raises(JointError, match='trunk_frame'):
        joint_angles(BodyGeometry(np.eye(3), geometry.right, geometry.left))


@pytest.mark.parametrize('kwargs, field', [
    (dict(trunk_reference='gravity'), 'trunk_reference'),
    (dict(hinge_full_deg=float('nan')), 'hinge_full_deg'),
    (dict(hinge_none_deg='10'), 'hinge_none_deg'),
    (dict(hinge_none_deg=40.0, hinge_full_deg=30.0), 'hinge_none_deg'),
    (dict(hinge_none_deg=-1.0), 'hinge_none_deg'),
    (dict(hinge_full_deg=120.0), 'hinge_full_deg'),
])
def test_options_are_validated(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        AnatomyOptions(**kwargs)
