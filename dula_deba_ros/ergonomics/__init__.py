"""Exact, vectorized RULA and REBA scoring (numpy only).

Public API at two levels: joint angles (:func:`rula`, :func:`reba` on postures of shape
``(..., 22)`` in degrees) and ergonomic inputs (:func:`rula_side`, :func:`reba_side` on
:class:`ErgonomicInputs`, as in the worksheets).
"""
from dula_deba_ros.ergonomics.bands import (
    REBA_RISK_LEVELS, RULA_ACTION_LEVELS, reba_risk_level, rula_action_level)
from dula_deba_ros.ergonomics.inputs import ErgonomicInputs
from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG, JOINT_INDEX, NUM_JOINTS, RangeOfMotion,
    SIDES, mirror, posture_from_mapping)
from dula_deba_ros.ergonomics.reba import REBA_PARTS, RebaResult, RebaSideScores, reba, reba_side
from dula_deba_ros.ergonomics.rula import RULA_PARTS, RulaResult, RulaSideScores, rula, rula_side
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds

__all__ = [
    'CANONICAL_JOINTS', 'DEFAULT_RANGE_OF_MOTION_DEG', 'ErgonomicInputs', 'JOINT_INDEX',
    'NUM_JOINTS', 'REBA_PARTS', 'REBA_RISK_LEVELS', 'RULA_ACTION_LEVELS', 'RULA_PARTS',
    'RangeOfMotion', 'RebaResult', 'RebaSideScores', 'RulaResult', 'RulaSideScores', 'SIDES',
    'TaskParameters', 'Thresholds', 'mirror', 'posture_from_mapping', 'reba',
    'reba_risk_level', 'reba_side', 'rula', 'rula_action_level', 'rula_side',
]
