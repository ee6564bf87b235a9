"""REBA (Hignett & McAtamney 2000), vectorized over any batch shape (spec section 4)."""
from dataclasses import dataclass, fields

import numpy as np

from dula_deba_ros.ergonomics.bands import lower_arm_band, reba_risk_level, upper_arm_band
from dula_deba_ros.ergonomics.inputs import ErgonomicInputs
from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.ergonomics.tables import REBA_TABLE_A, REBA_TABLE_B, REBA_TABLE_C
from dula_deba_ros.ergonomics.task import REBA_LEGS, TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds

_SITTING = REBA_LEGS.index('sitting')
_UNILATERAL = REBA_LEGS.index('unilateral')


def _i8(mask):
    return np.asarray(mask, dtype=np.int8)


@dataclass(frozen=True)
class RebaSideScores:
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

    def as_dict(self) -> dict:
        """Return part name to array, in worksheet order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


REBA_PARTS = tuple(f.name for f in fields(RebaSideScores))


@dataclass(frozen=True)
class RebaResult:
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

    def side(self, side: str) -> RebaSideScores:
        """Return the scores of ``'right'`` or ``'left'``."""
        return getattr(self, SIDES[SIDES.index(side)])


def reba_load_score(load_kg, shock):
    """REBA load/force score (step 5): < 5 kg -> 0, 5..10 kg -> 1, > 10 kg -> 2; +1 shock."""
    load_kg = np.asarray(load_kg)
    return _i8(load_kg >= 5) + _i8(load_kg > 10) + _i8(shock)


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
    t = thresholds
    # Group A, steps 1-6: a twist or a side bend adds a single +1.
    n = inputs.neck
    neck = np.clip(1 + _i8((n > 20) | (n < -t.neck_extension_deg))
                   + _i8(inputs.neck_twisted | inputs.neck_side_bent), 1, 3)
    tr = inputs.trunk
    trunk = np.clip(1 + _i8(np.abs(tr) > t.trunk_upright_deg) + _i8((tr > 20) | (tr < -20))
                    + _i8(tr > 60) + _i8(inputs.trunk_twisted | inputs.trunk_side_bent), 1, 5)
    legs_code = task.legs_code
    k = inputs.knee
    knee_add = np.where(legs_code == _SITTING, np.int8(0),
                        _i8((k >= 30) & (k <= 60)) + 2 * _i8(k > 60))
    legs = np.clip(1 + _i8(legs_code == _UNILATERAL) + knee_add, 1, 4)
    table_a = REBA_TABLE_A[trunk - 1, neck - 1, legs - 1]
    load = reba_load_score(task.load_kg, task.shock)
    score_a = table_a + load
    # Group B, steps 7-12.
    upper_arm = np.clip(upper_arm_band(inputs.upper_arm)
                        + _i8(inputs.abducted | inputs.upper_arm_rotated)
                        + _i8(task.shoulder_raised) - _i8(task.arm_supported), 1, 6)
    lower_arm = lower_arm_band(inputs.lower_arm)
    wrist = np.clip(1 + _i8(np.abs(inputs.wrist) > 15)
                    + _i8(inputs.wrist_deviated | inputs.wrist_twist_end), 1, 3)
    table_b = REBA_TABLE_B[upper_arm - 1, lower_arm - 1, wrist - 1]
    coupling = task.coupling
    score_b = table_b + coupling
    table_c = REBA_TABLE_C[score_a - 1, score_b - 1]
    activity = (_i8(task.activity_static) + _i8(task.activity_repeated)
                + _i8(task.activity_rapid))
    score = table_c + activity
    shape = np.broadcast_shapes(inputs.shape, score.shape)
    parts = dict(neck=neck, trunk=trunk, legs=legs, table_a=table_a, load=load,
                 score_a=score_a, upper_arm=upper_arm, lower_arm=lower_arm, wrist=wrist,
                 table_b=table_b, coupling=coupling, score_b=score_b, table_c=table_c,
                 activity=activity, score=score)
    return RebaSideScores(**{name: np.broadcast_to(np.asarray(value, dtype=np.int8), shape)
                             for name, value in parts.items()})


def reba(angles_deg: np.ndarray, task: TaskParameters = TaskParameters(),
         thresholds: Thresholds = Thresholds()) -> RebaResult:
    """Score postures with REBA, both sides and the worse one.

    Args:
        angles_deg: Postures, shape (..., 22), degrees, canonical joint order.
        task: Task parameters; scalars or arrays broadcasting against shape (...).
        thresholds: Thresholds of spec section 2.

    Returns:
        The result, arrays of shape (...).
    """
    right = reba_side(ErgonomicInputs.from_angles(angles_deg, 'right', thresholds), task,
                      thresholds)
    left = reba_side(ErgonomicInputs.from_angles(angles_deg, 'left', thresholds), task,
                     thresholds)
    worse_side = _i8(left.score > right.score)
    score = np.maximum(right.score, left.score)
    return RebaResult(right=right, left=left, score=score, worse_side=worse_side,
                      risk_level=reba_risk_level(score), thresholds=thresholds, task=task)
