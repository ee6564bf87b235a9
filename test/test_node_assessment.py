"""The monitor's core without ROS: statuses against the scorers, parameters, JointState parsing."""
import math

import numpy as np
import pytest

from dula_deba_ros.ergonomics import (
    CANONICAL_JOINTS, JOINT_INDEX, reba, REBA_PARTS, rula, TaskParameters)
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.inputs.joint_state import canonical_posture
from dula_deba_ros.kinematics.joint_names import canonical_to_human
from dula_deba_ros.nodes.assessment import (
    Assessor, config_from_parameters, ERROR, error_statuses, MonitorConfig, OK, WARN)
from dula_deba_ros.nodes.ergonomics_monitor import check_options, parameter_specs


@pytest.fixture(scope='module')
def assessor():
    """The monitor's scorer with the shipped models."""
    return Assessor(MonitorConfig())


def test_statuses_carry_the_exact_scores_and_every_part(assessor):
    postures = np.deg2rad(np.random.default_rng(4).uniform(-40, 90, (6, 22)))
    postures[:, JOINT_INDEX['right_elbow_flexion']] = np.deg2rad(80.0)
    result = assessor.assess(postures)
    exact = reba(np.rad2deg(postures))
    for i in range(len(postures)):
        status = {s.name: s for s in result.statuses(i)}['ergonomics: reba']
        values = dict(status.values)
        assert int(values['score']) == exact.score[i]
        for side in ('right', 'left'):
            for part in REBA_PARTS:
                assert int(values[f'{side}.{part}']) == getattr(exact.side(side), part)[i]
        level = {0: OK, 1: OK, 2: WARN, 3: WARN, 4: ERROR}[int(exact.risk_level[i])]
        assert status.level == level


def test_reported_side_follows_the_configuration(assessor):
    posture = np.zeros((1, 22))
    posture[0, JOINT_INDEX['left_shoulder_flexion']] = np.deg2rad(100.0)
    exact = rula(np.rad2deg(posture))
    for side, expected in (('worse', exact.score), ('right', exact.right.score),
                           ('left', exact.left.score)):
        scorer = Assessor(MonitorConfig(side=side), assessor.surrogates)
        assert scorer.assess(posture).score('rula')[0] == expected[0]
    assert exact.left.score[0] > exact.right.score[0]


def test_error_statuses_name_the_problem_and_hold_no_score():
    statuses = error_statuses(('rula', 'dula'), 'missing joints: [neck_rotation]')
    assert [s.level for s in statuses] == [ERROR, ERROR]
    assert all('neck_rotation' in s.message and 'score' not in dict(s.values) for s in statuses)


@pytest.mark.parametrize('change, problem', [
    ({'thresholds.abduction_deg': -5.0}, 'abduction_deg'),
    ({'side': 'middle'}, 'side'),
    ({'task.legs': 'kneeling'}, 'legs'),
    ({'methods': ['rula', 'owas']}, 'methods'),
    ({'arrow_scale_m': 0.0}, 'arrow_scale_m'),
])
def test_bad_parameter_values_are_named(change, problem):
    values = {spec.name: spec.default for spec in parameter_specs()}
    values.update(change)
    with pytest.raises(ConfigError, match=problem):
        check_options(values)
        config_from_parameters(values)


def test_parameters_build_the_task_and_thresholds():
    values = {spec.name: spec.default for spec in parameter_specs()}
    values.update({'task.load_kg': 12.0, 'thresholds.abduction_deg': 40.0,
                   'gradient_temperature_deg': 0.0})
    config = config_from_parameters(values)
    assert float(config.task.load_kg) == 12.0 and config.thresholds.abduction_deg == 40.0
    assert config.gradient_temperature_deg is None
    assert rula(np.zeros(22), config.task).score == rula(
        np.zeros(22), TaskParameters(load_kg=12.0)).score


def test_joint_state_parsing_canonical_human_and_bad_messages():
    posture = np.random.default_rng(1).uniform(-0.5, 0.5, 22)
    angles, names = canonical_posture(CANONICAL_JOINTS, posture)
    assert names == 'canonical'
    np.testing.assert_array_equal(angles, posture)
    model = canonical_to_human(dict(zip(CANONICAL_JOINTS, posture)))
    angles, names = canonical_posture(list(model), list(model.values()))
    assert names == 'human'
    np.testing.assert_allclose(angles, posture, atol=1e-12)
    shuffled = list(reversed(CANONICAL_JOINTS))
    np.testing.assert_array_equal(canonical_posture(shuffled, posture[::-1])[0], posture)
    partial = [n for n in CANONICAL_JOINTS if n != 'neck_rotation']
    angles, _ = canonical_posture(partial, np.ones(21), neutral=['neck_rotation'])
    assert angles[JOINT_INDEX['neck_rotation']] == 0.0
    for names, values, problem in (
            ([], [], 'empty'),
            (CANONICAL_JOINTS, [0.0] * 21, 'unequal length'),
            (CANONICAL_JOINTS, [math.inf] + [0.0] * 21, 'not finite'),
            (partial, [0.0] * 21, 'missing joints'),
            (list(CANONICAL_JOINTS) + ['neck_flexion'], [0.0] * 23, 'repeated'),
            (['middle_lumbar_Z', 'neck_flexion'], [0.0, 0.0], 'mix'),
            (['wing_flap'], [0.0], 'unknown joints')):
        with pytest.raises(JointError, match=problem):
            canonical_posture(names, values)
