"""RULA (McAtamney & Corlett 1993), vectorized over any batch shape (spec section 3)."""
from dataclasses import dataclass, fields

import numpy as np

from dula_deba_ros.ergonomics.bands import (
    as_int8, lower_arm_band, maximum, rula_action_level, table_lookup, upper_arm_band)
from dula_deba_ros.ergonomics.inputs import (
    BothSides, ErgonomicInputs, Rules, score_postures, score_side, SideScores)
from dula_deba_ros.ergonomics.tables import RULA_TABLE_A, RULA_TABLE_B, RULA_TABLE_C
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds

# The task parameters the chunk scorers read; the others enter through the task-only scores.
_POSTURE_TASK = ('shoulder_raised', 'arm_supported', 'trunk_supported')


@dataclass(frozen=True)
class RulaSideScores(SideScores):
    """Every intermediate RULA score of one side, int8 arrays over the batch shape.

    Attributes:
        upper_arm: Step 1, 1..6.
        lower_arm: Step 2, 1..3.
        wrist: Step 3, 1..4.
        wrist_twist: Step 4, 1..2.
        table_a: Step 5, Table A, 1..9.
        muscle: Step 7, muscle use score of group A, 0..1.
        force: Step 8, force/load score of group A, 0..3.
        score_c: Step 9, Score C = Table A + muscle + force.
        neck: Step 9 of group B, 1..6.
        trunk: Step 10, 1..6.
        legs: Step 11, 1..2.
        table_b: Step 12, Table B, 1..9.
        muscle_b: Step 13, muscle use score of group B.
        force_b: Step 14, force/load score of group B.
        score_d: Step 15, Score D = Table B + muscle_b + force_b.
        score: Grand score, Table C, 1..7.
    """

    upper_arm: np.ndarray
    lower_arm: np.ndarray
    wrist: np.ndarray
    wrist_twist: np.ndarray
    table_a: np.ndarray
    muscle: np.ndarray
    force: np.ndarray
    score_c: np.ndarray
    neck: np.ndarray
    trunk: np.ndarray
    legs: np.ndarray
    table_b: np.ndarray
    muscle_b: np.ndarray
    force_b: np.ndarray
    score_d: np.ndarray
    score: np.ndarray


RULA_PARTS = tuple(f.name for f in fields(RulaSideScores))


@dataclass(frozen=True)
class RulaResult(BothSides):
    """RULA of both sides and the worse one.

    Attributes:
        right: Intermediate scores of the right side.
        left: Intermediate scores of the left side.
        score: Grand score of the worse side, 1..7, int8.
        worse_side: 0 where the right side is worse or equal, 1 where the left is, int8.
        action_level: 1..4 of ``score``: acceptable, investigate further, investigate and
            change soon, investigate and change now.
        thresholds: The thresholds the angles were scored with.
        task: The task parameters.
    """

    right: RulaSideScores
    left: RulaSideScores
    score: np.ndarray
    worse_side: np.ndarray
    action_level: np.ndarray
    thresholds: Thresholds
    task: TaskParameters


def rula_force_score(load_kg, load_mode_code, shock, paper_rule):
    """RULA force/load score 0..3 (worksheet step 8 / 14, spec section 3).

    Args:
        load_kg: Load, kg.
        load_mode_code: Index in ``('intermittent', 'static', 'repeated')``.
        shock: Shock or rapid build-up of force.
        paper_rule: True for the 1993 paper's rule, False for the worksheet's.

    Returns:
        int8 array: worksheet: < 2 kg -> 0; 2..10 kg intermittent -> 1, static or repeated
        -> 2; > 10 kg -> 3. Paper: > 10 kg intermittent -> 2, static or repeated -> 3.
        Shock -> 3 under both rules.
    """
    load_kg = np.asarray(load_kg)
    sustained = as_int8(np.asarray(load_mode_code) != 0)
    heavy = 3 - as_int8(np.asarray(paper_rule) & (sustained == 0))
    force = np.where(load_kg < 2, np.int8(0),
                     np.where(load_kg <= 10, (1 + sustained).astype(np.int8), heavy))
    return np.where(shock, np.int8(3), force).astype(np.int8)


def _task_scores(values) -> dict:
    """The scores of the task alone: steps 7-8 and 11 and 13-14 (muscle, force, legs)."""
    return dict(
        muscle=as_int8(values['muscle_use']),
        force=rula_force_score(values['load_kg'], values['load_mode_code'], values['shock'],
                               values['paper_force_rule']),
        legs=np.asarray(2 - as_int8(values['legs_supported'])),
        muscle_b=as_int8(values['muscle_use_b']),
        force_b=rula_force_score(values['load_kg_b'], values['load_mode_code_b'],
                                 values['shock_b'], values['paper_force_rule']),
    )


def _neck_trunk_legs(inputs, values, t) -> dict:
    """Group B, steps 9-15, from the side-independent inputs and the task-only scores."""
    n = inputs.neck
    # Step 9: 0..10 -> 1, 10..20 -> 2, > 20 -> 3, in extension -> 4 (where the flexion
    # terms are 0, as -neck_extension_deg <= 0); twisted +1, side bent +1: 1..6.
    neck = (1 + as_int8(n > 10) + as_int8(n > 20) + 3 * as_int8(n < -t.neck_extension_deg)
            + as_int8(inputs.neck_twisted) + as_int8(inputs.neck_side_bent))
    tr = inputs.trunk
    # Step 10: upright 1, 0..20 -> 2, 20..60 -> 3, > 60 -> 4, or 1 when seated with the trunk
    # well supported; twisted +1, side bent +1: 1..6.
    flexion = as_int8(abs(tr) > t.trunk_upright_deg) + as_int8(tr > 20) + as_int8(tr > 60)
    trunk = (1 + flexion * (1 - as_int8(values['trunk_supported']))
             + as_int8(inputs.trunk_twisted) + as_int8(inputs.trunk_side_bent))
    table_b = table_lookup(RULA_TABLE_B, neck, trunk, values['legs'])
    return dict(neck=neck, trunk=trunk, table_b=table_b,
                score_d=table_b + values['muscle_b'] + values['force_b'])


def _arm_and_wrist(inputs, values, t, group_b) -> dict:
    """Group A of one side, steps 1-9, and the grand score (Table C) with group B's Score D."""
    # Step 1: raised +1, abducted +1, supported or leaning -1, at least 1: 1..6.
    upper_arm = maximum(
        upper_arm_band(inputs.upper_arm) + as_int8(values['shoulder_raised'])
        + as_int8(inputs.abducted) - as_int8(values['arm_supported']), 1)
    # Step 2: across the midline or out to the side +1: 1..3.
    lower_arm = lower_arm_band(inputs.lower_arm) + as_int8(inputs.midline_or_side)
    # Step 3: neutral 1, up to 15 deg 2, beyond 3; deviated +1: 1..4.
    wrist_abs = abs(inputs.wrist)
    wrist = (1 + as_int8(wrist_abs > t.wrist_neutral_deg) + as_int8(wrist_abs > 15)
             + as_int8(inputs.wrist_deviated))
    # Step 4: twisted near the end of its range 2, else 1.
    wrist_twist = 1 + as_int8(inputs.wrist_twist_end)
    table_a = table_lookup(RULA_TABLE_A, upper_arm, lower_arm, wrist, wrist_twist)
    score_c = table_a + values['muscle'] + values['force']
    # Table C: Score C past 8 reads row 8, Score D past 7 reads column 7.
    score = table_lookup(RULA_TABLE_C, np.minimum(score_c, 8), np.minimum(group_b['score_d'], 7))
    return dict(upper_arm=upper_arm, lower_arm=lower_arm, wrist=wrist,
                wrist_twist=wrist_twist, table_a=table_a, score_c=score_c, score=score)


RULES = Rules(RulaSideScores, _task_scores, _POSTURE_TASK, _neck_trunk_legs,
              _arm_and_wrist)


def rula_side(inputs: ErgonomicInputs, task: TaskParameters = TaskParameters(),
              thresholds: Thresholds = Thresholds()) -> RulaSideScores:
    """Score one side with RULA from its ergonomic inputs.

    Args:
        inputs: The worksheet inputs of one side (degrees, flags).
        task: Task parameters; arrays broadcast against the inputs.
        thresholds: Neutral tolerances (trunk upright, wrist neutral, neck extension).

    Returns:
        Every intermediate score, int8 arrays over the broadcast batch shape.
    """
    return score_side(RULES, inputs, task, thresholds)


def rula(angles_deg: np.ndarray, task: TaskParameters = TaskParameters(),
         thresholds: Thresholds = Thresholds()) -> RulaResult:
    """Score postures with RULA, both sides and the worse one.

    Postures are scored in chunks (:class:`PostureBatch`); group B (neck, trunk, legs) is
    side-independent and scored once for both sides, and the task-only scores once in all.

    Args:
        angles_deg: Postures, shape (..., 22), degrees, canonical joint order.
        task: Task parameters; scalars or arrays broadcasting against shape (...).
        thresholds: Thresholds of spec section 2.

    Returns:
        The result, arrays of shape (...).
    """
    right, left, score, worse_side = score_postures(angles_deg, task, thresholds, RULES)
    return RulaResult(right=right, left=left, score=score, worse_side=worse_side,
                      action_level=rula_action_level(score), thresholds=thresholds, task=task)
