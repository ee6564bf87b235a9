"""Exact, vectorized RULA and REBA scoring (numpy only).

Public API at two levels: joint angles (:func:`rula`, :func:`reba` on postures of shape
``(..., 22)`` in degrees) and ergonomic inputs (:func:`rula_side`, :func:`reba_side` on
:class:`ErgonomicInputs`, as in the worksheets).
"""
from dula_deba_ros.ergonomics.bands import (
    reba_risk_level, REBA_RISK_LEVELS, rula_action_level, RULA_ACTION_LEVELS)
from dula_deba_ros.ergonomics.inputs import ErgonomicInputs
from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG, JOINT_INDEX, mirror, NUM_JOINTS,
    posture_from_mapping, RangeOfMotion, SIDES)
from dula_deba_ros.ergonomics.reba import reba, REBA_PARTS, reba_side, RebaResult, RebaSideScores
from dula_deba_ros.ergonomics.rula import rula, RULA_PARTS, rula_side, RulaResult, RulaSideScores
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds

__all__ = [
    'CANONICAL_JOINTS', 'DEFAULT_RANGE_OF_MOTION_DEG', 'ErgonomicInputs', 'JOINT_INDEX',
    'NUM_JOINTS', 'REBA_PARTS', 'REBA_RISK_LEVELS', 'RULA_ACTION_LEVELS', 'RULA_PARTS',
    'RangeOfMotion', 'RebaResult', 'RebaSideScores', 'RulaResult', 'RulaSideScores', 'SIDES',
    'TaskParameters', 'Thresholds', 'mirror', 'posture_from_mapping', 'reba',
    'reba_risk_level', 'reba_side', 'rula', 'rula_action_level', 'rula_side',
]
