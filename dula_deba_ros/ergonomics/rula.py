"""RULA (McAtamney & Corlett 1993), vectorized over any batch shape (spec section 3)."""
from dataclasses import dataclass, fields

import numpy as np

from dula_deba_ros.ergonomics.bands import lower_arm_band, rula_action_level, upper_arm_band
from dula_deba_ros.ergonomics.inputs import ErgonomicInputs
from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.ergonomics.tables import RULA_TABLE_A, RULA_TABLE_B, RULA_TABLE_C
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds


def _i8(mask):
    return np.asarray(mask, dtype=np.int8)


@dataclass(frozen=True)
class RulaSideScores:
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

    def as_dict(self) -> dict:
        """Return part name to array, in worksheet order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


RULA_PARTS = tuple(f.name for f in fields(RulaSideScores))


@dataclass(frozen=True)
class RulaResult:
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

    def side(self, side: str) -> RulaSideScores:
        """Return the scores of ``'right'`` or ``'left'``."""
        return getattr(self, SIDES[SIDES.index(side)])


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
    sustained = _i8(np.asarray(load_mode_code) != 0)
    heavy = 3 - _i8(np.asarray(paper_rule) & (sustained == 0))
    force = np.where(load_kg < 2, np.int8(0),
                     np.where(load_kg <= 10, (1 + sustained).astype(np.int8), heavy))
    return np.where(shock, np.int8(3), force).astype(np.int8)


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
    t = thresholds
    # Group A, steps 1-8.
    upper_arm = np.clip(upper_arm_band(inputs.upper_arm) + _i8(task.shoulder_raised)
                        + _i8(inputs.abducted) - _i8(task.arm_supported), 1, 6)
    lower_arm = np.clip(lower_arm_band(inputs.lower_arm) + _i8(inputs.midline_or_side), 1, 3)
    wrist_abs = np.abs(inputs.wrist)
    wrist = np.clip(1 + _i8(wrist_abs > t.wrist_neutral_deg) + _i8(wrist_abs > 15)
                    + _i8(inputs.wrist_deviated), 1, 4)
    wrist_twist = 1 + _i8(inputs.wrist_twist_end)
    table_a = RULA_TABLE_A[upper_arm - 1, lower_arm - 1, wrist - 1, wrist_twist - 1]
    muscle = _i8(task.muscle_use)
    force = rula_force_score(task.load_kg, task.load_mode_code, task.shock,
                             task.paper_force_rule)
    score_c = table_a + muscle + force
    # Group B, steps 9-15.
    n = inputs.neck
    neck_base = np.where(n < -t.neck_extension_deg, np.int8(4),
                         1 + _i8(n > 10) + _i8(n > 20))
    neck = np.clip(neck_base + _i8(inputs.neck_twisted) + _i8(inputs.neck_side_bent), 1, 6)
    tr = inputs.trunk
    trunk_band = 1 + _i8(np.abs(tr) > t.trunk_upright_deg) + _i8(tr > 20) + _i8(tr > 60)
    trunk_base = np.where(task.trunk_supported, np.int8(1), trunk_band)
    trunk = np.clip(trunk_base + _i8(inputs.trunk_twisted) + _i8(inputs.trunk_side_bent), 1, 6)
    legs = 2 - _i8(task.legs_supported)
    table_b = RULA_TABLE_B[neck - 1, trunk - 1, legs - 1]
    muscle_b = _i8(task.group_b('muscle_use'))
    force_b = rula_force_score(task.group_b('load_kg'), task.load_mode_code_b,
                               task.group_b('shock'), task.paper_force_rule)
    score_d = table_b + muscle_b + force_b
    score = RULA_TABLE_C[np.minimum(score_c, 8) - 1, np.minimum(score_d, 7) - 1]
    shape = np.broadcast_shapes(inputs.shape, score.shape)
    parts = dict(upper_arm=upper_arm, lower_arm=lower_arm, wrist=wrist,
                 wrist_twist=wrist_twist, table_a=table_a, muscle=muscle, force=force,
                 score_c=score_c, neck=neck, trunk=trunk, legs=legs, table_b=table_b,
                 muscle_b=muscle_b, force_b=force_b, score_d=score_d, score=score)
    return RulaSideScores(**{name: np.broadcast_to(np.asarray(value, dtype=np.int8), shape)
                             for name, value in parts.items()})


def rula(angles_deg: np.ndarray, task: TaskParameters = TaskParameters(),
         thresholds: Thresholds = Thresholds()) -> RulaResult:
    """Score postures with RULA, both sides and the worse one.

    Args:
        angles_deg: Postures, shape (..., 22), degrees, canonical joint order.
        task: Task parameters; scalars or arrays broadcasting against shape (...).
        thresholds: Thresholds of spec section 2.

    Returns:
        The result, arrays of shape (...).
    """
    right = rula_side(ErgonomicInputs.from_angles(angles_deg, 'right', thresholds), task,
                      thresholds)
    left = rula_side(ErgonomicInputs.from_angles(angles_deg, 'left', thresholds), task,
                     thresholds)
    worse_side = _i8(left.score > right.score)
    score = np.maximum(right.score, left.score)
    return RulaResult(right=right, left=left, score=score, worse_side=worse_side,
                      action_level=rula_action_level(score), thresholds=thresholds, task=task)
