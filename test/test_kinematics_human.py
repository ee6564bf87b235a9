"""Human model: joint signs proven by forward kinematics, mapping, Jacobians, scaling."""
import numpy as np
import pinocchio as pin
import pytest

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG, JOINT_INDEX, mirror, NUM_JOINTS)
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.kinematics import human as hm
from dula_deba_ros.kinematics.joint_names import (
    CANONICAL_FROM_HUMAN, canonical_to_human, HUMAN_MODEL_JOINTS, human_to_canonical,
    UNMAPPED_HUMAN_JOINTS)

STEP_RAD = 0.3
# y direction away from the midline, per side (world y points left).
OUTWARD_Y = {'right': -1.0, 'left': 1.0}
HAND = {'right': hm.RIGHT_HAND_FRAME, 'left': hm.LEFT_HAND_FRAME}
FOOT = {'right': hm.RIGHT_FOOT_FRAME, 'left': hm.LEFT_FOOT_FRAME}
SHOULDER = {'right': hm.RIGHT_SHOULDER_FRAME, 'left': hm.LEFT_SHOULDER_FRAME}


@pytest.fixture(scope='module')
def human():
    """The nominal-height model, shared by the module."""
    return hm.HumanModel()


def posture(**angles_rad):
    """Return a canonical posture, shape (22,), radians: 0 but for the joints named."""
    angles = np.zeros(NUM_JOINTS)
    for name, value in angles_rad.items():
        angles[JOINT_INDEX[name]] = value
    return angles


def motion(human, joint, frame, start=None):
    """Placement of ``frame`` before and after turning ``joint`` by +STEP_RAD from ``start``."""
    start = posture() if start is None else start
    moved = start.copy()
    moved[JOINT_INDEX[joint]] += STEP_RAD
    before = human.forward_kinematics(start, [frame])[frame]
    after = human.forward_kinematics(moved, [frame])[frame]
    return before, after


def displacement(human, joint, frame, start=None):
    """Return how far ``frame`` moves (3,) when ``joint`` turns by +STEP_RAD."""
    before, after = motion(human, joint, frame, start)
    return after[:3, 3] - before[:3, 3]


def test_world_frame_is_x_forward_y_left_z_up(human):
    """World axes: left hand at +y, head above pelvis, toes forward; root at pelvis height."""
    fk = human.forward_kinematics(posture())
    assert fk[hm.LEFT_HAND_FRAME][1, 3] > 0.1 > -0.1 > fk[hm.RIGHT_HAND_FRAME][1, 3]
    assert fk[hm.HEAD_FRAME][2, 3] > fk[hm.THORAX_FRAME][2, 3] > fk[hm.PELVIS_FRAME][2, 3]
    # The toes point forward: the foot's centre of mass lies ahead of the ankle.
    foot_joint = human.model.frames[human.frame_id(hm.RIGHT_FOOT_FRAME)].parentJoint
    com = human.data.oMi[foot_joint].act(human.model.inertias[foot_joint].lever)
    assert com[0] > fk[hm.RIGHT_FOOT_FRAME][0, 3] + 0.03
    assert fk[hm.PELVIS_FRAME][2, 3] == pytest.approx(human.pelvis_height_m)


@pytest.mark.parametrize('side', ['right', 'left'])
def test_neutral_is_arms_hanging_palms_facing_thighs(human, side):
    """Canonical 0 is the spec neutral: hands below the shoulders, palms facing the thighs."""
    fk = human.forward_kinematics(posture())
    hand, shoulder = fk[HAND[side]], fk[SHOULDER[side]]
    np.testing.assert_allclose(hand[:2, 3], shoulder[:2, 3], atol=1e-9)
    assert shoulder[2, 3] - hand[2, 3] > 0.5
    # The palm normal (hand frame x axis) points to the midline, at the thigh.
    np.testing.assert_allclose(hand[:3, 0], [0.0, -OUTWARD_Y[side], 0.0], atol=1e-9)


@pytest.mark.parametrize('side', ['right', 'left'])
def test_arm_signs(human, side):
    """Each arm joint, turned +, moves the hand the way its anatomical name says."""
    out = OUTWARD_Y[side]
    hand = HAND[side]
    d = displacement(human, f'{side}_shoulder_flexion', hand)
    assert d[0] > 0.1 and d[2] > 0.01 and abs(d[1]) < 1e-9
    d = displacement(human, f'{side}_shoulder_abduction', hand)
    assert d[1] * out > 0.1 and d[2] > 0.01 and abs(d[0]) < 1e-9
    d = displacement(human, f'{side}_elbow_flexion', hand)
    assert d[0] > 0.05 and d[2] > 0.005
    # Internal rotation swings the forearm, flexed 90 deg, toward the midline.
    flexed = posture(**{f'{side}_elbow_flexion': np.pi / 2})
    d = displacement(human, f'{side}_shoulder_rotation', hand, flexed)
    assert d[1] * out < -0.05
    # Pronation turns the palm from the thigh toward the back.
    before, after = motion(human, f'{side}_forearm_pronation', hand)
    assert after[0, 0] < -0.25 and np.allclose(after[:3, 3], before[:3, 3])
    # Wrist flexion moves the palm toward the thigh (palm side); ulnar deviation backward,
    # away from the thumb, which points forward.
    d = displacement(human, f'{side}_wrist_flexion', hand)
    assert d[1] * out < -0.02 and abs(d[0]) < 1e-9
    d = displacement(human, f'{side}_wrist_deviation', hand)
    assert d[0] < -0.02 and abs(d[1]) < 1e-9


@pytest.mark.parametrize('side', ['right', 'left'])
def test_knee_flexion_moves_the_foot_backward_and_up(human, side):
    """Knee flexion swings its own foot back and up, and only that foot."""
    d = displacement(human, f'{side}_knee_flexion', FOOT[side])
    assert d[0] < -0.1 and d[2] > 0.01
    other = 'left' if side == 'right' else 'right'
    assert np.allclose(displacement(human, f'{side}_knee_flexion', FOOT[other]), 0.0)


def test_trunk_signs(human):
    """Trunk flexion, bend to the right and rotation to the right, seen at head and chest."""
    d = displacement(human, 'trunk_flexion', hm.HEAD_FRAME)
    assert d[0] > 0.1 and d[2] < -0.01
    d = displacement(human, 'trunk_lateral_bend', hm.HEAD_FRAME)
    assert d[1] < -0.1 and d[2] < -0.01
    # Rotation to the right: the chest faces right, the right shoulder goes back.
    _, chest = motion(human, 'trunk_rotation', hm.THORAX_FRAME)
    assert chest[1, 0] < -0.25
    assert displacement(human, 'trunk_rotation', hm.RIGHT_SHOULDER_FRAME)[0] < -0.05
    assert displacement(human, 'trunk_rotation', hm.LEFT_SHOULDER_FRAME)[0] > 0.05


def test_neck_signs(human):
    """Neck flexion tips the face down; bend and rotation + go to the right."""
    before, after = motion(human, 'neck_flexion', hm.HEAD_FRAME)
    assert after[2, 0] < -0.25  # the face's forward axis points down
    assert after[0, 3] - before[0, 3] > 0.02
    assert np.allclose(*motion(human, 'neck_flexion', hm.THORAX_FRAME))  # the trunk stays
    assert displacement(human, 'neck_lateral_bend', hm.HEAD_FRAME)[1] < -0.03
    _, after = motion(human, 'neck_rotation', hm.HEAD_FRAME)
    assert after[1, 0] < -0.25  # the face turns right


def test_mirrored_posture_gives_mirrored_placements(human):
    """The mirror of a posture (ergonomics.joints.mirror) reflects the body in y."""
    rng = np.random.default_rng(1)
    reflect = np.diag([1.0, -1.0, 1.0])
    swap = {hm.RIGHT_HAND_FRAME: hm.LEFT_HAND_FRAME, hm.LEFT_HAND_FRAME: hm.RIGHT_HAND_FRAME,
            hm.RIGHT_FOOT_FRAME: hm.LEFT_FOOT_FRAME, hm.HEAD_FRAME: hm.HEAD_FRAME}
    for _ in range(5):
        angles = rng.uniform(human.lower_rad, human.upper_rad)
        fk = human.forward_kinematics(angles, swap)
        fk_mirror = human.forward_kinematics(mirror(angles), swap.values())
        for frame, mirrored in swap.items():
            np.testing.assert_allclose(fk_mirror[mirrored][:3, 3], reflect @ fk[frame][:3, 3],
                                       atol=1e-12)


def test_every_canonical_joint_moves_a_frame(human):
    """No canonical joint that the model claims to provide is inert."""
    for joint in CANONICAL_FROM_HUMAN:
        start = posture(**{f'{s}_elbow_flexion': 1.0 for s in OUTWARD_Y})
        moved = [np.abs(displacement(human, joint, frame, start)).max()
                 + np.abs(np.subtract(*motion(human, joint, frame, start))[:3, :3]).max()
                 for frame in hm.FK_FRAMES]
        assert max(moved) > 0.01, joint


def test_mapping_matches_the_model(human):
    """The configuration of canonical angles agrees with joint_names, joint by joint."""
    rng = np.random.default_rng(2)
    angles = rng.uniform(human.lower_rad, human.upper_rad, size=(4, NUM_JOINTS))
    q = human.q_from_canonical(angles)
    assert q.shape == (4, human.model.nq)
    np.testing.assert_allclose(q[1], human.q_from_canonical(angles[1]))
    by_name = {n: q[:, human.model.joints[human.model.getJointId(n)].idx_q]
               for n in HUMAN_MODEL_JOINTS}
    canonical = human_to_canonical(by_name)
    for name in CANONICAL_JOINTS:
        np.testing.assert_allclose(canonical[name], angles[:, JOINT_INDEX[name]], atol=1e-12)
    back = canonical_to_human(canonical)
    for name in HUMAN_MODEL_JOINTS:
        np.testing.assert_allclose(back[name], by_name[name], atol=1e-12, err_msg=name)


def test_trunk_angles_are_sums_of_lumbar_and_thoracic_angles():
    """Spec section 1: trunk flexion (and bend) is the sum of lumbar and thoracic angles."""
    model = {name: 0.0 for name in HUMAN_MODEL_JOINTS}
    model.update(middle_lumbar_Z=0.5, middle_thoracic_Z=-0.2, middle_lumbar_X=0.1,
                 middle_thoracic_X=0.3)
    canonical = human_to_canonical(model)
    assert canonical['trunk_flexion'] == pytest.approx(0.3)
    assert canonical['trunk_lateral_bend'] == pytest.approx(0.4)
    # Back to the model, the split follows the table's weights, keeping the sums.
    back = canonical_to_human(canonical)
    assert back['middle_lumbar_Z'] + back['middle_thoracic_Z'] == pytest.approx(0.3)
    assert back['middle_lumbar_X'] + back['middle_thoracic_X'] == pytest.approx(0.4)


def test_mapping_errors_name_the_joints():
    """Unknown, unmapped and missing joints are named; neutral joints may be absent."""
    zeros = {name: 0.0 for name in HUMAN_MODEL_JOINTS}
    with pytest.raises(JointError, match='left_elbw_Z'):
        human_to_canonical({**zeros, 'left_elbw_Z': 0.0})
    with pytest.raises(JointError, match='right_hip_Z'):
        human_to_canonical({**zeros, 'right_hip_Z': 0.0})
    assert set(human_to_canonical({**zeros, 'right_hip_Z': 0.0}, strict=False)) == set(
        CANONICAL_JOINTS)
    partial = {k: v for k, v in zeros.items() if not k.startswith('middle_cervical')}
    with pytest.raises(JointError, match='middle_cervical_Y'):
        human_to_canonical(partial)
    neck = ('neck_flexion', 'neck_lateral_bend', 'neck_rotation')
    assert human_to_canonical(partial, neutral=neck)['neck_rotation'] == 0.0
    with pytest.raises(JointError, match='trunk_flexion'):
        canonical_to_human({n: 0.0 for n in CANONICAL_JOINTS if n != 'trunk_flexion'})
    assert set(UNMAPPED_HUMAN_JOINTS).isdisjoint(HUMAN_MODEL_JOINTS)


@pytest.mark.parametrize('reference', [pin.LOCAL_WORLD_ALIGNED, pin.LOCAL])
@pytest.mark.parametrize('frame', [hm.RIGHT_HAND_FRAME, hm.LEFT_HAND_FRAME, hm.HEAD_FRAME])
def test_jacobian_matches_central_differences(human, frame, reference):
    """Canonical Jacobian (chain rule through the map) against central differences of FK."""
    rng = np.random.default_rng(3)
    angles = rng.uniform(human.lower_rad, human.upper_rad)
    placement, jacobian = human.placement_and_jacobian(angles, frame, reference)
    np.testing.assert_allclose(human.frame_jacobian(angles, frame, reference), jacobian)
    step = 1e-6
    numeric = np.zeros((6, NUM_JOINTS))
    for j in range(NUM_JOINTS):
        delta = np.zeros(NUM_JOINTS)
        delta[j] = step
        plus = human.forward_kinematics(angles + delta, [frame])[frame]
        minus = human.forward_kinematics(angles - delta, [frame])[frame]
        linear = (plus[:3, 3] - minus[:3, 3]) / (2 * step)
        angular = pin.log3(plus[:3, :3] @ minus[:3, :3].T) / (2 * step)  # world axes
        if reference == pin.LOCAL:
            linear, angular = placement[:3, :3].T @ linear, placement[:3, :3].T @ angular
        numeric[:, j] = np.concatenate([linear, angular])
    np.testing.assert_allclose(jacobian, numeric, atol=1e-6)


@pytest.mark.parametrize('height_m', [1.5, 1.75, 1.95])
def test_scaling_by_height(human, height_m):
    """Stature equals the height asked for; heights scale linearly, orientations do not."""
    scaled = hm.HumanModel.from_height(height_m)
    ratio = height_m / hm.NOMINAL_HEIGHT_M
    assert hm.stature_m(scaled.model, scaled.scale)[0] == pytest.approx(height_m)
    for angles in (posture(), posture(right_shoulder_flexion=1.2, trunk_flexion=0.4)):
        for frame in (hm.RIGHT_HAND_FRAME, hm.HEAD_FRAME):
            expected = human.forward_kinematics(angles, [frame])[frame]
            got = scaled.forward_kinematics(angles, [frame])[frame]
            assert got[2, 3] == pytest.approx(ratio * expected[2, 3], rel=1e-12)
            np.testing.assert_allclose(got[:3, :3], expected[:3, :3], atol=1e-12)


def test_nominal_height_is_the_unscaled_model_stature(human):
    """NOMINAL_HEIGHT_M is the sole-to-vertex extent of the URDF model."""
    # Sole to vertex from the URDF: right-leg and trunk joint offsets plus the mesh extents.
    model = hm.HumanModel(hm.NOMINAL_HEIGHT_M).model
    urdf = [np.linalg.norm(model.jointPlacements[model.getJointId(n)].translation[1])
            for n in ('right_knee_Z', 'right_ankle_Z', 'middle_thoracic_Z',
                      'middle_cervical_Z')]
    hip = -model.jointPlacements[model.getJointId('right_hip_Z')].translation[1]
    assert hm.NOMINAL_HEIGHT_M == pytest.approx(sum(urdf) + hip + 0.0765 + 0.2585)
    assert hm.NOMINAL_HEIGHT_M == pytest.approx(1.80, rel=0.01)  # example-robot-data: 1.80 m


def test_bounds_are_the_default_ranges_in_radians(human):
    """Optimizer bounds are the spec ranges of motion, in radians."""
    for name, (lower, upper) in DEFAULT_RANGE_OF_MOTION_DEG.items():
        index = JOINT_INDEX[name]
        assert (human.lower_rad[index], human.upper_rad[index]) == pytest.approx(
            (np.deg2rad(lower), np.deg2rad(upper)))


def test_bad_input_is_rejected(human):
    """Bad height, frame and shapes raise ConfigError naming the problem."""
    with pytest.raises(ConfigError, match='height_m'):
        hm.HumanModel.from_height(17.5)
    with pytest.raises(ConfigError, match='nose'):
        human.forward_kinematics(posture(), ['nose'])
    with pytest.raises(ConfigError, match='shape'):
        human.q_from_canonical(np.zeros(21))
    with pytest.raises(ConfigError, match='one posture'):
        human.frame_jacobian(np.zeros((2, NUM_JOINTS)), hm.HEAD_FRAME)
