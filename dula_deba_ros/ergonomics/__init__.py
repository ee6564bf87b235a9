"""Exact, vectorized RULA and REBA scoring (numpy only).

Public API at two levels: joint angles (:func:`rula`, :func:`reba` on postures of shape
``(..., 22)`` in degrees) and ergonomic inputs (:func:`rula_side`, :func:`reba_side` on
:class:`ErgonomicInputs`, as in the worksheets).
"""
import importlib

# Each public name's module. They are imported on first use (PEP 562), so that a process
# needing only the joint table (an MVNX reader, say) does not load the scorers.
_MODULES = {
    'bands': ('reba_risk_level', 'REBA_RISK_LEVELS', 'rula_action_level', 'RULA_ACTION_LEVELS'),
    'inputs': ('ErgonomicInputs',),
    'joints': ('CANONICAL_JOINTS', 'DEFAULT_RANGE_OF_MOTION_DEG', 'JOINT_INDEX', 'mirror',
               'NUM_JOINTS', 'posture_from_mapping', 'RangeOfMotion', 'SIDES'),
    'reba': ('reba', 'REBA_PARTS', 'reba_side', 'RebaResult', 'RebaSideScores'),
    'rula': ('rula', 'RULA_PARTS', 'rula_side', 'RulaResult', 'RulaSideScores'),
    'task': ('TaskParameters',),
    'thresholds': ('Thresholds',),
}
_MODULE_OF = {name: module for module, names in _MODULES.items() for name in names}


def __getattr__(name: str):
    """Import a public name's module on first use."""
    if name not in _MODULE_OF:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(f'{__name__}.{_MODULE_OF[name]}'), name)
    globals()[name] = value
    return value


def __dir__():
    """The public names, with the module's own."""
    return sorted(set(globals()) | set(_MODULE_OF))


__all__ = [
    'CANONICAL_JOINTS', 'DEFAULT_RANGE_OF_MOTION_DEG', 'ErgonomicInputs', 'JOINT_INDEX',
    'NUM_JOINTS', 'REBA_PARTS', 'REBA_RISK_LEVELS', 'RULA_ACTION_LEVELS', 'RULA_PARTS',
    'RangeOfMotion', 'RebaResult', 'RebaSideScores', 'RulaResult', 'RulaSideScores', 'SIDES',
    'TaskParameters', 'Thresholds', 'mirror', 'posture_from_mapping', 'reba',
    'reba_risk_level', 'reba_side', 'rula', 'rula_action_level', 'rula_side',
]
