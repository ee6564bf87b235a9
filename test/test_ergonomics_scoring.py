"""RULA and REBA: worked examples, vectorized against a scalar loop, band edges, validation."""
import json
import pathlib

import numpy as np
import pytest
import scalar_reference

from dula_deba_ros.ergonomics import (
    CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG, ErgonomicInputs, JOINT_INDEX, mirror,
    reba, reba_side, rula, rula_side, TaskParameters, Thresholds)
from dula_deba_ros.ergonomics import tables
from dula_deba_ros.exceptions import ConfigError, TaskParameterError

SPEC = pathlib.Path(__file__).resolve().parents[1].parent / 'shared' / 'spec'
EXAMPLES = json.loads((SPEC / 'worked_examples.json').read_text())


@pytest.mark.parametrize('case', EXAMPLES['rula'], ids=lambda c: c['id'])
def test_rula_worked_example(case):
    scores = rula_side(ErgonomicInputs(**case['inputs']),
                       TaskParameters.from_mapping(case['task'])).as_dict()
    got = {name: int(scores[name]) for name in case['expected']}
    assert got == case['expected']


@pytest.mark.parametrize('case', EXAMPLES['reba'], ids=lambda c: c['id'])
def test_reba_worked_example(case):
    scores = reba_side(ErgonomicInputs(**case['inputs']),
                       TaskParameters.from_mapping(case['task'])).as_dict()
    got = {name: int(scores[name]) for name in case['expected']}
    assert got == case['expected']


def test_tables_equal_spec_json():
    spec_tables = json.loads((SPEC / 'tables.json').read_text())
    for name in ('RULA_TABLE_A', 'RULA_TABLE_B', 'RULA_TABLE_C', 'REBA_TABLE_A',
                 'REBA_TABLE_B', 'REBA_TABLE_C'):
        np.testing.assert_array_equal(getattr(tables, name), np.array(spec_tables[name]))
        assert not getattr(tables, name).flags.writeable


def random_postures(rng, n):
    """Postures in the ranges of motion: uniform, a quarter near neutral, half whole degrees.

    Whole degrees land exactly on band edges; near-neutral postures reach the low scores.
    """
    low = np.array([DEFAULT_RANGE_OF_MOTION_DEG[j][0] for j in CANONICAL_JOINTS])
    high = np.array([DEFAULT_RANGE_OF_MOTION_DEG[j][1] for j in CANONICAL_JOINTS])
    angles = rng.uniform(low, high, size=(n, len(CANONICAL_JOINTS)))
    near = slice(n // 4, n // 2)
    angles[near] = np.clip(0.15 * angles[near], low, high)
    for side in ('right', 'left'):
        angles[near, JOINT_INDEX[f'{side}_elbow_flexion']] += 70
    angles[: n // 2] = np.round(angles[: n // 2])
    return angles


def random_tasks(rng, n):
    """Per-posture task parameters over their full ranges."""
    return dict(
        shoulder_raised=rng.random(n) < 0.3, arm_supported=rng.random(n) < 0.3,
        load_kg=rng.choice([0.0, 1.9, 2.0, 4.9, 5.0, 7.5, 10.0, 10.5, 25.0], n),
        shock=rng.random(n) < 0.2, legs_supported=rng.random(n) < 0.7,
        trunk_supported=rng.random(n) < 0.2, muscle_use=rng.random(n) < 0.4,
        load_mode=rng.choice(['intermittent', 'static', 'repeated'], n),
        force_rule=rng.choice(['worksheet', 'paper'], n),
        legs=rng.choice(['bilateral', 'walking', 'sitting', 'unilateral'], n),
        coupling=rng.integers(0, 4, n), activity_static=rng.random(n) < 0.3,
        activity_repeated=rng.random(n) < 0.3, activity_rapid=rng.random(n) < 0.3)


def test_vectorized_equals_scalar_loop_on_10000_random_postures():
    rng = np.random.default_rng(20221)
    n = 10_000
    angles = random_postures(rng, n)
    task_values = random_tasks(rng, n)
    thresholds = Thresholds()
    rula_result = rula(angles, TaskParameters(**task_values), thresholds)
    reba_result = reba(angles, TaskParameters(**task_values), thresholds)
    th = thresholds.as_dict()
    for i in range(n):
        posture = dict(zip(CANONICAL_JOINTS, angles[i]))
        task = {k: (v[i].item() if hasattr(v[i], 'item') else v[i])
                for k, v in task_values.items()}
        expected = scalar_reference.score_posture(posture, task, th)
        got = (rula_result.right.score[i], rula_result.left.score[i],
               reba_result.right.score[i], reba_result.left.score[i])
        assert tuple(int(g) for g in got) == expected, (i, posture, task)
    assert np.array_equal(rula_result.score,
                          np.maximum(rula_result.right.score, rula_result.left.score))
    # Every grand score and every REBA score level is reached on this sample.
    assert set(np.unique(rula_result.score)) == set(range(1, 8))
    assert set(np.unique(reba_result.score)) >= set(range(1, 14))


def test_batch_shape_and_single_posture_agree():
    rng = np.random.default_rng(3)
    angles = random_postures(rng, 24).reshape(2, 3, 4, 22)
    batched = rula(angles)
    assert batched.score.shape == (2, 3, 4)
    for index in np.ndindex(2, 3, 4):
        single = rula(angles[index])
        assert single.score.shape == ()
        assert single.score == batched.score[index]
        assert reba(angles[index]).score == reba(angles).score[index]


def test_mirroring_swaps_sides():
    rng = np.random.default_rng(4)
    angles = random_postures(rng, 500)
    direct, mirrored = rula(angles), rula(mirror(angles))
    np.testing.assert_array_equal(direct.right.score, mirrored.left.score)
    np.testing.assert_array_equal(direct.left.score, mirrored.right.score)
    np.testing.assert_array_equal(reba(angles).right.score, reba(mirror(angles)).left.score)


def posture(**degrees):
    """Return a neutral posture, elbows at 80 deg, with the given joints set (degrees)."""
    angles = np.zeros(22)
    angles[JOINT_INDEX['right_elbow_flexion']] = 80
    angles[JOINT_INDEX['left_elbow_flexion']] = 80
    for name, value in degrees.items():
        angles[JOINT_INDEX[name]] = value
    return angles


# (joint, edge value, RULA part, part score at the edge, part score one step past it).
RULA_EDGES = [
    ('right_shoulder_flexion', 20, 'upper_arm', 1, 2),
    ('right_shoulder_flexion', 45, 'upper_arm', 2, 3),
    ('right_shoulder_flexion', 90, 'upper_arm', 3, 4),
    ('right_shoulder_flexion', -20, 'upper_arm', 1, 2),
    ('right_elbow_flexion', 100, 'lower_arm', 1, 2),
    ('right_wrist_flexion', 5, 'wrist', 1, 2),
    ('right_wrist_flexion', 15, 'wrist', 2, 3),
    ('right_wrist_flexion', -15, 'wrist', 2, 3),
    ('neck_flexion', 10, 'neck', 1, 2),
    ('neck_flexion', 20, 'neck', 2, 3),
    ('trunk_flexion', 5, 'trunk', 1, 2),
    ('trunk_flexion', 20, 'trunk', 2, 3),
    ('trunk_flexion', 60, 'trunk', 3, 4),
]
REBA_EDGES = [
    ('neck_flexion', 20, 'neck', 1, 2),
    ('trunk_flexion', 5, 'trunk', 1, 2),
    ('trunk_flexion', 20, 'trunk', 2, 3),
    ('trunk_flexion', 60, 'trunk', 3, 4),
    ('right_knee_flexion', 60, 'legs', 2, 3),
    ('right_elbow_flexion', 100, 'lower_arm', 1, 2),
    ('right_wrist_flexion', 15, 'wrist', 1, 2),
    ('right_shoulder_flexion', 45, 'upper_arm', 2, 3),
]
# Flags: (joint, threshold); at the threshold the flag is off, one step past it is on.
FLAG_EDGES = [
    ('right_shoulder_abduction', 30, 'upper_arm'),
    ('right_shoulder_rotation', 45, 'lower_arm'),
    ('right_shoulder_rotation', -45, 'lower_arm'),
    ('right_wrist_deviation', 10, 'wrist'),
    ('right_wrist_deviation', -10, 'wrist'),
    ('right_forearm_pronation', 45, 'wrist_twist'),
    ('neck_rotation', 10, 'neck'),
    ('neck_lateral_bend', -10, 'neck'),
    ('trunk_rotation', -10, 'trunk'),
    ('trunk_lateral_bend', 10, 'trunk'),
]


@pytest.mark.parametrize('joint, edge, part, at_edge, past_edge', RULA_EDGES)
def test_rula_band_edge_and_the_step_past_it(joint, edge, part, at_edge, past_edge):
    step = 0.01 if edge > 0 else -0.01
    assert getattr(rula(posture(**{joint: edge})).right, part) == at_edge
    assert getattr(rula(posture(**{joint: edge + step})).right, part) == past_edge


@pytest.mark.parametrize('joint, edge, part, at_edge, past_edge', REBA_EDGES)
def test_reba_band_edge_and_the_step_past_it(joint, edge, part, at_edge, past_edge):
    base = {'right_knee_flexion': 45} if part != 'legs' else {}
    assert getattr(reba(posture(**base, **{joint: edge})).right, part) == at_edge
    assert getattr(reba(posture(**base, **{joint: edge + 0.01})).right, part) == past_edge


def test_lower_edges_of_bands():
    assert rula(posture(right_shoulder_flexion=-20.01)).right.upper_arm == 2
    assert rula(posture(right_elbow_flexion=60)).right.lower_arm == 1
    assert rula(posture(right_elbow_flexion=59.99)).right.lower_arm == 2
    assert rula(posture(neck_flexion=-5)).right.neck == 1
    assert rula(posture(neck_flexion=-5.01)).right.neck == 4
    assert reba(posture(neck_flexion=-5.01)).right.neck == 2
    assert rula(posture(trunk_flexion=-5.01)).right.trunk == 2
    assert reba(posture(trunk_flexion=-20)).right.trunk == 2
    assert reba(posture(trunk_flexion=-20.01)).right.trunk == 3
    assert reba(posture(right_knee_flexion=29.99)).right.legs == 1
    assert reba(posture(right_knee_flexion=30)).right.legs == 2


@pytest.mark.parametrize('joint, threshold, part', FLAG_EDGES)
def test_flag_thresholds(joint, threshold, part):
    step = 0.01 if threshold > 0 else -0.01
    at = getattr(rula(posture(**{joint: threshold})).right, part)
    past = getattr(rula(posture(**{joint: threshold + step})).right, part)
    assert past == at + 1


def test_reba_knee_uses_larger_knee_and_sitting_drops_the_add_on():
    angles = posture(left_knee_flexion=70, right_knee_flexion=10)
    assert reba(angles).right.legs == 3
    assert reba(angles, TaskParameters(legs='sitting')).right.legs == 1
    assert reba(angles, TaskParameters(legs='unilateral')).right.legs == 4


def test_thresholds_are_configurable_and_recorded():
    angles = posture(right_shoulder_abduction=25)
    assert rula(angles).right.upper_arm == 1
    strict = Thresholds(abduction_deg=20)
    result = rula(angles, thresholds=strict)
    assert result.right.upper_arm == 2
    assert result.thresholds.as_dict()['abduction_deg'] == 20
    upright_0 = Thresholds(trunk_upright_deg=0)
    assert rula(posture(trunk_flexion=3), thresholds=upright_0).right.trunk == 2


def test_group_b_muscle_and_force_values():
    angles = posture()
    same = rula(angles, TaskParameters(load_kg=12.0))
    assert same.right.force == 3 and same.right.force_b == 3
    split = rula(angles, TaskParameters(load_kg=12.0, load_kg_b=0.0, muscle_use_b=True))
    assert split.right.force == 3 and split.right.force_b == 0 and split.right.muscle_b == 1
    assert split.right.score_d == split.right.table_b + 1


def test_per_posture_task_arrays_broadcast():
    angles = np.stack([posture()] * 3)
    result = reba(angles, TaskParameters(coupling=np.array([0, 1, 3])))
    np.testing.assert_array_equal(result.right.coupling, [0, 1, 3])
    np.testing.assert_array_equal(result.right.score_b, result.right.table_b + [0, 1, 3])


@pytest.mark.parametrize('bad', [
    dict(load_kg=-1.0), dict(load_kg=float('nan')), dict(load_mode='sometimes'),
    dict(force_rule='strict'), dict(legs='kneeling'), dict(coupling=4), dict(coupling=1.5),
    dict(shock='yes'), dict(load_kg=True),
    dict(coupling=np.array([0, 1]), load_kg=np.array([1.0, 2.0, 3.0])),
])
def test_bad_task_parameters_are_rejected_by_name(bad):
    with pytest.raises(TaskParameterError) as error:
        TaskParameters(**bad)
    assert any(name in str(error.value) for name in bad) or 'broadcast' in str(error.value)


def test_unknown_task_parameter_and_threshold_names():
    with pytest.raises(TaskParameterError, match='lod_kg'):
        TaskParameters.from_mapping({'lod_kg': 3})
    with pytest.raises(ConfigError, match='abduction'):
        Thresholds.from_mapping({'abduction': 3})
    with pytest.raises(ConfigError, match='wrist_neutral_deg'):
        Thresholds(wrist_neutral_deg=-1)


def test_action_and_risk_levels():
    scores = rula(np.stack([posture(), posture(right_shoulder_flexion=120, trunk_flexion=70,
                                               neck_flexion=30)]))
    np.testing.assert_array_equal(scores.action_level, (scores.score + 1) // 2)
    result = reba(posture(), TaskParameters(activity_static=True))
    assert result.score == result.right.table_c + 1
    assert result.risk_level == (0 if result.score == 1 else 1 if result.score <= 3 else 2)


def test_task_rows_index_per_posture_arrays_and_keep_scalars():
    task = TaskParameters(load_kg=np.array([1.0, 6.0, 12.0]), legs='sitting',
                          coupling=np.array([0, 2, 3]))
    picked = task.rows(np.array([False, True, True]), 3)
    np.testing.assert_array_equal(picked.load_kg, [6.0, 12.0])
    np.testing.assert_array_equal(picked.coupling, [2, 3])
    assert picked.legs == 'sitting'
    assert task.rows(slice(0, 1), 3).load_kg.tolist() == [1.0]
    # An array that is not per posture (another length) is kept whole.
    assert task.rows(slice(0, 1), 5).load_kg.shape == (3,)


def _parts_of(result):
    """Every intermediate score of both sides, and the worse side's, as one dict of arrays."""
    parts = {f'{side}.{name}': value for side in ('right', 'left')
             for name, value in getattr(result, side).as_dict().items()}
    return {**parts, 'score': result.score, 'worse_side': result.worse_side}


def test_small_batches_score_exactly_as_the_vectorized_path():
    # Batches of up to SMALL_BATCH postures are scored posture by posture on Python numbers;
    # every part of every posture must equal the vectorized (chunked) path's and the
    # independent scalar reference's.
    from dula_deba_ros.ergonomics.inputs import SMALL_BATCH
    rng = np.random.default_rng(77)
    n = 600
    angles = random_postures(rng, n)
    task_values = random_tasks(rng, n)
    task = TaskParameters(**task_values)
    th = Thresholds()
    whole = {'rula': _parts_of(rula(angles, task, th)), 'reba': _parts_of(reba(angles, task, th))}
    start = 0
    for size in list(range(1, SMALL_BATCH + 1)) * (n // (SMALL_BATCH * 4)):
        rows = slice(start, start + size)
        small_task = task.rows(rows, n)
        for method, scorer in (('rula', rula), ('reba', reba)):
            got = _parts_of(scorer(angles[rows], small_task, th))
            for name, value in got.items():
                assert value.dtype == np.int8 and value.shape == (size,), (method, name)
                np.testing.assert_array_equal(value, whole[method][name][rows],
                                              err_msg=f'{method} {name} rows {rows}')
        start += size
    assert start > n // 2
    for i in range(0, n, 7):
        task_i = {k: (v[i].item() if hasattr(v[i], 'item') else v[i])
                  for k, v in task_values.items()}
        single_task = TaskParameters(**task_i)
        expected = scalar_reference.score_posture(dict(zip(CANONICAL_JOINTS, angles[i])),
                                                  task_i, th.as_dict())
        r, b = rula(angles[i], single_task, th), reba(angles[i], single_task, th)
        assert (int(r.right.score), int(r.left.score), int(b.right.score),
                int(b.left.score)) == expected


def test_small_batch_with_a_non_finite_angle_raises_like_a_large_one():
    bad = posture(right_shoulder_flexion=float('nan'))
    with pytest.raises(Exception) as single:
        rula(bad)
    with pytest.raises(Exception) as large:
        rula(np.stack([bad] * 50))
    assert single.type is large.type
    assert str(single.value) == str(large.value)
    assert 'upper_arm' in str(single.value)
    # A non-finite flag joint is read as "flag off" by both paths.
    flag = posture(neck_rotation=float('nan'))
    assert rula(flag).right.neck == rula(np.stack([flag] * 50)).right.neck[0]
