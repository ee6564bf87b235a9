"""REBA (Hignett & McAtamney 2000), vectorized over any batch shape (spec section 4)."""
from dataclasses import dataclass, fields

import numpy as np

from dula_deba_ros.ergonomics.bands import (
    as_int8, lower_arm_band, maximum, reba_risk_level, table_lookup, upper_arm_band)
from dula_deba_ros.ergonomics.inputs import (
    BothSides, ErgonomicInputs, Rules, score_postures, score_side, SideScores)
from dula_deba_ros.ergonomics.tables import REBA_TABLE_A, REBA_TABLE_B, REBA_TABLE_C
from dula_deba_ros.ergonomics.task import REBA_LEGS, TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds

_SITTING = REBA_LEGS.index('sitting')
_UNILATERAL = REBA_LEGS.index('unilateral')
# The task parameters the chunk scorers read; the others enter through the task-only scores.
_POSTURE_TASK = ('legs_code', 'shoulder_raised', 'arm_supported')


@dataclass(frozen=True)
class RebaSideScores(SideScores):
    """Every intermediate REBA score of one side, int8 arrays over the batch shape.

    Group A (neck, trunk, legs) is the same for both sides; group B uses this side's arm.

    Attributes:
        neck: Step 1, 1..3.
        trunk: Step 2, 1..5.
        legs: Step 3, 1..4.
        table_a: Step 4, Table A, 1..9.
        load: Step 5, load/force score, 0..3.
        score_a: Step 6, Score A = Table A + load, 1..12.
        upper_arm: Step 7, 1..6.
        lower_arm: Step 8, 1..2.
        wrist: Step 9, 1..3.
        table_b: Step 10, Table B, 1..9.
        coupling: Step 11, coupling score, 0..3.
        score_b: Step 12, Score B = Table B + coupling, 1..12.
        table_c: Step 13, Score C = Table C[A][B], 1..12.
        activity: Activity score, 0..3.
        score: REBA score = Score C + activity, 1..15.
    """

    neck: np.ndarray
    trunk: np.ndarray
    legs: np.ndarray
    table_a: np.ndarray
    load: np.ndarray
    score_a: np.ndarray
    upper_arm: np.ndarray
    lower_arm: np.ndarray
    wrist: np.ndarray
    table_b: np.ndarray
    coupling: np.ndarray
    score_b: np.ndarray
    table_c: np.ndarray
    activity: np.ndarray
    score: np.ndarray


REBA_PARTS = tuple(f.name for f in fields(RebaSideScores))


@dataclass(frozen=True)
class RebaResult(BothSides):
    """REBA of both sides and the worse one.

    Attributes:
        right: Intermediate scores with the right arm.
        left: Intermediate scores with the left arm.
        score: REBA score of the worse side, 1..15, int8.
        worse_side: 0 where the right side is worse or equal, 1 where the left is, int8.
        risk_level: 0..4 of ``score``: negligible, low, medium, high, very high.
        thresholds: The thresholds the angles were scored with.
        task: The task parameters.
    """

    right: RebaSideScores
    left: RebaSideScores
    score: np.ndarray
    worse_side: np.ndarray
    risk_level: np.ndarray
    thresholds: Thresholds
    task: TaskParameters


def _task_scores(values) -> dict:
    """The scores of the task alone: load (step 5), coupling (step 11) and activity."""
    load_kg = values['load_kg']
    return dict(
        # Step 5: < 5 kg -> 0, 5..10 kg -> 1, > 10 kg -> 2; shock +1.
        load=as_int8(load_kg >= 5) + as_int8(load_kg > 10) + as_int8(values['shock']),
        coupling=as_int8(values['coupling']),
        activity=(as_int8(values['activity_static']) + as_int8(values['activity_repeated'])
                  + as_int8(values['activity_rapid'])),
    )


def _neck_trunk_legs(inputs, values, t) -> dict:
    """Group A, steps 1-6, from the side-independent inputs and the task-only load score."""
    n = inputs.neck
    # Step 1: 0..20 -> 1, > 20 or in extension -> 2; twisted or side bent +1: 1..3.
    neck = (1 + as_int8((n > 20) | (n < -t.neck_extension_deg))
            + as_int8(inputs.neck_twisted | inputs.neck_side_bent))
    tr = inputs.trunk
    # Step 2: upright 1, flexion or extension 0..20 -> 2, flexion 20..60 or extension beyond
    # 20 -> 3, flexion > 60 -> 4; twisted or side bent +1: 1..5.
    trunk = (1 + as_int8(abs(tr) > t.trunk_upright_deg) + as_int8((tr > 20) | (tr < -20))
             + as_int8(tr > 60) + as_int8(inputs.trunk_twisted | inputs.trunk_side_bent))
    # Step 3: bilateral, walking or sitting 1, unilateral 2; knees 30..60 deg +1, > 60 +2,
    # except sitting: 1..4.
    k = inputs.knee
    legs_code = values['legs_code']
    legs = (1 + as_int8(legs_code == _UNILATERAL)
            + (as_int8(k >= 30) + as_int8(k > 60)) * as_int8(legs_code != _SITTING))
    table_a = table_lookup(REBA_TABLE_A, trunk, neck, legs)
    return dict(neck=neck, trunk=trunk, legs=legs, table_a=table_a,
                score_a=table_a + values['load'])


def _arm_and_wrist(inputs, values, t, group_a) -> dict:
    """Group B of one side, steps 7-12, Table C with group A's Score A, and the REBA score."""
    # Step 7: abducted or rotated +1, raised +1, supported or gravity assisted -1, at
    # least 1: 1..6.
    upper_arm = maximum(
        upper_arm_band(inputs.upper_arm) + as_int8(inputs.abducted | inputs.upper_arm_rotated)
        + as_int8(values['shoulder_raised']) - as_int8(values['arm_supported']), 1)
    lower_arm = lower_arm_band(inputs.lower_arm)  # Step 8.
    # Step 9: up to 15 deg 1, beyond 2; deviated or twisted +1: 1..3.
    wrist = (1 + as_int8(abs(inputs.wrist) > 15)
             + as_int8(inputs.wrist_deviated | inputs.wrist_twist_end))
    table_b = table_lookup(REBA_TABLE_B, upper_arm, lower_arm, wrist)
    score_b = table_b + values['coupling']
    table_c = table_lookup(REBA_TABLE_C, group_a['score_a'], score_b)
    return dict(upper_arm=upper_arm, lower_arm=lower_arm, wrist=wrist, table_b=table_b,
                score_b=score_b, table_c=table_c, score=table_c + values['activity'])


RULES = Rules(RebaSideScores, _task_scores, _POSTURE_TASK, _neck_trunk_legs,
              _arm_and_wrist)


def reba_side(inputs: ErgonomicInputs, task: TaskParameters = TaskParameters(),
              thresholds: Thresholds = Thresholds()) -> RebaSideScores:
    """Score one side with REBA from its ergonomic inputs.

    Args:
        inputs: The worksheet inputs of one side (degrees, flags); ``knee`` is the larger knee
            flexion of both legs.
        task: Task parameters; arrays broadcast against the inputs.
        thresholds: Neutral tolerances (trunk upright, neck extension).

    Returns:
        Every intermediate score, int8 arrays over the broadcast batch shape.
    """
    return score_side(RULES, inputs, task, thresholds)


def reba(angles_deg: np.ndarray, task: TaskParameters = TaskParameters(),
         thresholds: Thresholds = Thresholds()) -> RebaResult:
    """Score postures with REBA, both sides and the worse one.

    Postures are scored in chunks (:class:`PostureBatch`); group A (neck, trunk, legs) is
    side-independent and scored once for both sides, and the task-only scores once in all.

    Args:
        angles_deg: Postures, shape (..., 22), degrees, canonical joint order.
        task: Task parameters; scalars or arrays broadcasting against shape (...).
        thresholds: Thresholds of spec section 2.

    Returns:
        The result, arrays of shape (...).
    """
    right, left, score, worse_side = score_postures(angles_deg, task, thresholds, RULES)
    return RebaResult(right=right, left=left, score=score, worse_side=worse_side,
                      risk_level=reba_risk_level(score), thresholds=thresholds, task=task)
