"""The monitor's core without ROS: statuses against the scorers, parameters, JointState parsing."""
import math

import numpy as np
import pytest

from dula_deba_ros.ergonomics import (
    CANONICAL_JOINTS, JOINT_INDEX, reba, REBA_PARTS, rula, RULA_PARTS, TaskParameters)
from dula_deba_ros.ergonomics.bands import (
    reba_risk_level, REBA_RISK_LEVELS, rula_action_level, RULA_ACTION_LEVELS)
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
        # Twice: the names' checks are cached per layout, a failed one is checked again.
        for _ in range(2):
            with pytest.raises(JointError, match=problem):
                canonical_posture(names, values)


RULA_LEVEL = {1: OK, 2: WARN, 3: WARN, 4: ERROR}
REBA_LEVEL = {0: OK, 1: OK, 2: WARN, 3: WARN, 4: ERROR}


def expected_exact(method, result, i, side):
    """Key-values, level and message of an exact RULA/REBA status, from the scorer alone."""
    worse = 'left' if result.worse_side[i] else 'right'
    shown = worse if side == 'worse' else side
    score = int(result.side(shown).score[i])
    parts = RULA_PARTS if method == 'rula' else REBA_PARTS
    values = {'score': str(score), 'side': shown, 'worse_side': worse}
    values.update({f'{s}.{p}': str(int(getattr(result.side(s), p)[i]))
                   for s in ('right', 'left') for p in parts})
    if method == 'rula':
        band = int(rula_action_level(score))
        values.update(action_level=str(band), action=RULA_ACTION_LEVELS[band])
        level, text = RULA_LEVEL[band], RULA_ACTION_LEVELS[band]
    else:
        band = int(reba_risk_level(score))
        values.update(risk_level=str(band), risk=REBA_RISK_LEVELS[band])
        level, text = REBA_LEVEL[band], REBA_RISK_LEVELS[band]
    return values, level, f'{method.upper()} {score} ({shown} side): {text}'


@pytest.mark.parametrize('side', ['worse', 'right', 'left'])
@pytest.mark.parametrize('count', [1, 7])
def test_every_key_value_matches_the_exact_scorer_and_the_surrogate(assessor, side, count):
    """Every status of every method, key by key (one posture and batch paths, each side)."""
    rng = np.random.default_rng(10 + count)
    postures = np.deg2rad(rng.uniform(-30, 100, (count, 22)))
    # Left and right differ, so that 'worse' picks each side somewhere.
    postures[:, JOINT_INDEX['left_shoulder_flexion']] = np.deg2rad(rng.uniform(0, 150, count))
    scorer = Assessor(MonitorConfig(side=side), assessor.surrogates)
    assessment = scorer.assess(postures)
    degrees = np.rad2deg(postures)
    exact = {'rula': rula(degrees), 'reba': reba(degrees)}
    # The surrogates' batch path with both sides' gradients (the statuses may come from the
    # one-posture path, with the reported side's gradient only).
    reference = {m: assessor.surrogates[m].evaluate(postures) for m in ('dula', 'deba')}
    top = {'dula': 7, 'deba': 15}
    for i in range(count):
        got = {s.name: s for s in assessment.statuses(i)}
        assert list(got) == [f'ergonomics: {m}' for m in ('rula', 'reba', 'dula', 'deba')]
        for method in ('rula', 'reba'):
            values, level, message = expected_exact(method, exact[method], i, side)
            status = got[f'ergonomics: {method}']
            assert dict(status.values) == values, method
            assert (status.level, status.message) == (level, message)
        for method in ('dula', 'deba'):
            ref = reference[method]
            right, left = float(ref.right[i]), float(ref.left[i])
            worse = 'left' if left > right else 'right'
            shown = worse if side == 'worse' else side
            score = left if shown == 'left' else right
            gradient = (ref.gradient_left if shown == 'left' else ref.gradient_right)[i]
            rounded = int(np.clip(np.rint(score), 1, top[method]))
            if method == 'dula':
                band = int(rula_action_level(rounded))
                band_keys, text, level = ('action_level', 'action'), RULA_ACTION_LEVELS[band], \
                    RULA_LEVEL[band]
            else:
                band = int(reba_risk_level(rounded))
                band_keys, text, level = ('risk_level', 'risk'), REBA_RISK_LEVELS[band], \
                    REBA_LEVEL[band]
            status = got[f'ergonomics: {method}']
            values = dict(status.values)
            assert set(values) == {'score', 'side', 'worse_side', *band_keys, 'right', 'left',
                                   'rounded', 'gradient_norm'}, method
            assert (values['side'], values['worse_side']) == (shown, worse)
            assert float(values['score']) == pytest.approx(score, abs=0.0051)
            assert float(values['right']) == pytest.approx(right, abs=0.00051)
            assert float(values['left']) == pytest.approx(left, abs=0.00051)
            assert int(values['rounded']) == rounded
            assert (values[band_keys[0]], values[band_keys[1]]) == (str(band), text)
            assert float(values['gradient_norm']) == pytest.approx(
                np.linalg.norm(gradient), rel=1e-3, abs=0.0011)
            assert status.level == level
            assert status.message == f'{method.upper()} {values["score"]} ({shown} side): {text}'
        # The Float64 topics' values and the gradient topics' efforts.
        for method in ('rula', 'reba'):
            assert assessment.score(method)[i] == float(values_of(got, method)['score'])
        for method in ('dula', 'deba'):
            ref = reference[method]
            shown = dict(got[f'ergonomics: {method}'].values)['side']
            expected = ref.left[i] if shown == 'left' else ref.right[i]
            assert assessment.score(method)[i] == pytest.approx(float(expected), abs=1e-4)
            np.testing.assert_allclose(
                assessment.gradient(method)[i],
                (ref.gradient_left if shown == 'left' else ref.gradient_right)[i],
                rtol=1e-3, atol=1e-3)


def values_of(statuses, method):
    """Key-values of one method's status."""
    return dict(statuses[f'ergonomics: {method}'].values)
