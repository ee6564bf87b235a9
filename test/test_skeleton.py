"""The stick figure's geometry and risk colours, and the marker messages built from them."""
import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX, NUM_JOINTS, SIDES
from dula_deba_ros.ergonomics.reba import reba
from dula_deba_ros.ergonomics.rula import rula
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.kinematics.kuka import KukaModel
from dula_deba_ros.kinematics.skeleton import (
    part_share, PARTS, risk_index, RISK_NAMES, SEGMENT_NAMES, segment_parts,
    SEGMENTS, SkeletonModel)


@pytest.fixture(scope='module')
def human():
    return HumanModel(1.75)


def _posture(**degrees) -> np.ndarray:
    angles = np.zeros(NUM_JOINTS)
    for name, value in degrees.items():
        angles[JOINT_INDEX[name]] = np.deg2rad(value)
    return angles


def _part_scores(result) -> dict:
    return {f'{side}.{part}': int(getattr(result.side(side), part))
            for side in SIDES for part in PARTS}


def _colour_of(scores: dict, method: str) -> dict:
    risk, _ = segment_parts(scores, method)
    return {name: RISK_NAMES[r] for name, r in zip(SEGMENT_NAMES, risk)}


def test_segment_end_points_equal_the_forward_kinematics(human):
    """Every segment joins the world positions of its two frames, at random postures."""
    model = SkeletonModel(human)
    rng = np.random.default_rng(3)
    for _ in range(5):
        angles = rng.uniform(human.lower_rad, human.upper_rad)
        figure = model.figure(angles)
        frames = human.forward_kinematics(angles, sorted({f for s in SEGMENTS for f in s[3:]}))
        for index, (_, _, _, start, end) in enumerate(SEGMENTS):
            np.testing.assert_allclose(figure.start_m[index], frames[start][:3, 3], atol=1e-12)
            np.testing.assert_allclose(figure.end_m[index], frames[end][:3, 3], atol=1e-12)
        assert figure.head_top_m[2] > figure.end_m[SEGMENT_NAMES.index('head')][2]


def test_figure_moves_with_the_posture(human):
    """Flexing the right shoulder 90 deg puts the right elbow in front of the shoulder."""
    model = SkeletonModel(human)
    figure = model.figure(_posture(right_shoulder_flexion=90))
    arm = SEGMENT_NAMES.index('right_upper_arm')
    shoulder, elbow = figure.start_m[arm], figure.end_m[arm]
    assert elbow[0] - shoulder[0] > 0.2
    assert abs(elbow[2] - shoulder[2]) < 0.05
    left = SEGMENT_NAMES.index('left_upper_arm')
    assert figure.end_m[left][2] < figure.start_m[left][2] - 0.2


def test_high_upper_arm_score_colours_that_arm_red():
    """RULA right upper arm 5 (flexed 120 deg, abducted 60 deg): red; the left arm green."""
    angles_deg = np.rad2deg(_posture(right_shoulder_flexion=120, right_shoulder_abduction=60,
                                     right_elbow_flexion=80, left_elbow_flexion=80))
    result = rula(angles_deg)
    scores = _part_scores(result)
    assert scores['right.upper_arm'] == 5 and scores['left.upper_arm'] == 1
    colours = _colour_of(scores, 'rula')
    assert colours['right_upper_arm'] == 'red'
    assert colours['left_upper_arm'] == 'green'
    assert colours['right_lower_arm'] == colours['left_lower_arm'] == 'green'
    assert colours['lower_trunk'] == colours['upper_trunk'] == 'green'
    reba_colours = _colour_of(_part_scores(reba(angles_deg)), 'reba')
    assert reba_colours['right_upper_arm'] == 'red'
    assert reba_colours['left_upper_arm'] == 'green'


def test_trunk_flexion_colours_the_trunk_not_the_arms():
    """A trunk flexed 70 deg (RULA trunk 4 of 6: orange) colours both trunk segments."""
    scores = _part_scores(rula(np.rad2deg(_posture(trunk_flexion=70, right_elbow_flexion=80,
                                                   left_elbow_flexion=80))))
    assert scores['right.trunk'] == 4
    colours = _colour_of(scores, 'rula')
    assert colours['lower_trunk'] == colours['upper_trunk'] == 'orange'
    assert colours['right_clavicle'] == 'orange'
    assert colours['right_upper_arm'] == 'green'


def test_share_bins_over_each_part_range():
    """Share = (score - low) / (high - low); bins green < 1/4 <= yellow < 1/2 <= orange..."""
    shares = part_share('rula', 'upper_arm', np.arange(1, 7))
    np.testing.assert_allclose(shares, [0, 0.2, 0.4, 0.6, 0.8, 1.0])
    assert [RISK_NAMES[i] for i in risk_index(shares)] == [
        'green', 'green', 'yellow', 'orange', 'red', 'red']
    assert [RISK_NAMES[i] for i in risk_index(part_share('reba', 'lower_arm', [1, 2]))] == [
        'green', 'red']
    with pytest.raises(ConfigError, match='elbow'):
        part_share('rula', 'elbow', 1)


def test_missing_part_scores_give_no_colour():
    """Without part scores a segment has risk -1 (drawn grey), never a guessed colour."""
    risk, share = segment_parts({'right.upper_arm': 6}, 'rula')
    assert risk[SEGMENT_NAMES.index('right_upper_arm')] == 3
    assert risk[SEGMENT_NAMES.index('left_upper_arm')] == -1
    assert np.isnan(share[SEGMENT_NAMES.index('head')])


def test_kuka_chain_ends_at_the_flange():
    """The arm polyline starts at the base and ends at forward_kinematics' tool position."""
    base = np.eye(4)
    base[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    base[:3, 3] = [0.5, -0.2, 0.8]
    kuka = KukaModel.load(base=base)
    q = np.array([0.3, -0.5, 0.2, 1.1, -0.4, 0.6, 0.1])
    points = kuka.chain_m(q)
    assert points.shape == (9, 3)
    np.testing.assert_allclose(points[0], base[:3, 3])
    np.testing.assert_allclose(points[-1], kuka.forward_kinematics(q)[:3, 3], atol=1e-12)
    with pytest.raises(ConfigError, match='shape'):
        kuka.chain_m(np.zeros(6))
