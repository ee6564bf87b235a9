"""Task parameters (spec section 5): what joint angles cannot show, scalars or per posture."""
from dataclasses import dataclass, fields, replace
from functools import cached_property, partial
from typing import Mapping, Optional

import numpy as np

from dula_deba_ros.exceptions import ConfigError, InputFileError, TaskParameterError

LOAD_MODES = ('intermittent', 'static', 'repeated')
FORCE_RULES = ('worksheet', 'paper')
REBA_LEGS = ('bilateral', 'walking', 'sitting', 'unilateral')
COUPLINGS = (0, 1, 2, 3)

_CHOICES = {'load_mode': LOAD_MODES, 'force_rule': FORCE_RULES, 'legs': REBA_LEGS}
# Optional group-B (neck, trunk, legs) values of RULA; None means "same as group A".
_GROUP_B = {'muscle_use_b': 'muscle_use', 'load_kg_b': 'load_kg', 'load_mode_b': 'load_mode',
            'shock_b': 'shock'}


def _as_bool(name, value):
    array = np.asarray(value)
    if array.dtype == bool:
        return array
    if array.dtype.kind in 'iu' and np.isin(array, (0, 1)).all():
        return array.astype(bool)
    raise TaskParameterError(f'task parameter {name} must be true/false, got {value!r}')


def _as_load(name, value):
    try:
        array = None if np.asarray(value).dtype == bool else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = None
    if array is None:
        raise TaskParameterError(f'task parameter {name} must be a number of kg, got {value!r}')
    if not np.isfinite(array).all() or (array < 0).any():
        raise TaskParameterError(f'task parameter {name} must be finite and >= 0 kg, '
                                 f'got {value!r}')
    return array


def _as_choice(name, value, choices):
    array = np.asarray(value)
    if array.dtype.kind not in 'UO':
        raise TaskParameterError(f'task parameter {name} must be one of {choices}, '
                                 f'got {value!r}')
    array = array.astype(str)
    bad = sorted(set(np.unique(array)) - set(choices))
    if bad:
        raise TaskParameterError(f'task parameter {name} must be one of {choices}, got {bad}')
    return array


def _as_coupling(name, value):
    array = np.asarray(value)
    if array.dtype.kind not in 'iu' or not np.isin(array, COUPLINGS).all():
        raise TaskParameterError(f'task parameter {name} must be an integer 0..3, got {value!r}')
    return array.astype(np.int8)


# The check of each field that is not a boolean; a group-B field has its group-A field's.
_CHECKS = {'load_kg': _as_load, 'coupling': _as_coupling,
           **{name: partial(_as_choice, choices=choices) for name, choices in _CHOICES.items()}}


def _codes(array, choices):
    """Return the index of each value of ``array`` in ``choices``, as int8."""
    codes = np.zeros(array.shape, dtype=np.int8)
    for code, choice in enumerate(choices):
        codes[array == choice] = code
    return codes


@dataclass(frozen=True)
class TaskParameters:
    """Task parameters of RULA and REBA with the defaults of spec section 5.

    Every field is a scalar or an array that broadcasts against the batch shape of the
    postures it is scored with. Values are validated and stored as numpy arrays.

    Attributes:
        shoulder_raised: Shoulder raised (RULA and REBA upper arm +1).
        arm_supported: Arm supported or person leaning (REBA: or gravity assisted); -1.
        load_kg: Load or force, kg.
        shock: Shock or rapid build-up of force.
        legs_supported: RULA: legs and feet supported and weight even.
        trunk_supported: RULA: seated with the trunk well supported (trunk base score 1).
        muscle_use: RULA: mainly static (held > 1 min) or repeated >= 4 times/min.
        load_mode: RULA: ``'intermittent'``, ``'static'`` or ``'repeated'`` load.
        force_rule: RULA force/load rule, ``'worksheet'`` (default) or ``'paper'`` (1993).
        legs: REBA: ``'bilateral'``, ``'walking'``, ``'sitting'`` or ``'unilateral'``.
        coupling: REBA: 0 good, 1 fair, 2 poor, 3 unacceptable.
        activity_static: REBA: one or more body parts static > 1 min.
        activity_repeated: REBA: repeated small-range actions > 4/min.
        activity_rapid: REBA: rapid large changes in posture or unstable base.
        muscle_use_b: RULA group B (neck, trunk, legs) muscle use; None: as ``muscle_use``.
        load_kg_b: RULA group B load, kg; None: as ``load_kg``.
        load_mode_b: RULA group B load mode; None: as ``load_mode``.
        shock_b: RULA group B shock; None: as ``shock``.
    """

    shoulder_raised: object = False
    arm_supported: object = False
    load_kg: object = 0.0
    shock: object = False
    legs_supported: object = True
    trunk_supported: object = False
    muscle_use: object = False
    load_mode: object = 'intermittent'
    force_rule: object = 'worksheet'
    legs: object = 'bilateral'
    coupling: object = 0
    activity_static: object = False
    activity_repeated: object = False
    activity_rapid: object = False
    muscle_use_b: Optional[object] = None
    load_kg_b: Optional[object] = None
    load_mode_b: Optional[object] = None
    shock_b: Optional[object] = None

    def __post_init__(self):
        """Validate every field and store it as a numpy array."""
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None or f.name not in _GROUP_B:
                check = _CHECKS.get(_GROUP_B.get(f.name, f.name), _as_bool)
                object.__setattr__(self, f.name, check(f.name, value))
        shapes = {f.name: np.shape(getattr(self, f.name)) for f in fields(self)}  # None: ()
        try:
            np.broadcast_shapes(*shapes.values())
        except ValueError:
            shapes = {name: shape for name, shape in shapes.items() if shape}
            raise TaskParameterError(
                f'task parameter arrays do not broadcast together: {shapes}') from None

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> 'TaskParameters':
        """Build task parameters from a mapping (e.g. JSON), rejecting unknown names."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise TaskParameterError(f'unknown task parameters {unknown}; known: {sorted(known)}')
        return cls(**values)

    @classmethod
    def from_file(cls, values: Mapping[str, object], columns: Mapping[str, object],
                  source: str) -> 'TaskParameters':
        """:meth:`from_mapping` of ``values`` with per-row ``columns`` (they override) over them.

        Raises:
            InputFileError: A parameter is unknown or bad; the error names ``source``.
        """
        try:
            return cls.from_mapping({**values, **columns})
        except ConfigError as error:
            raise InputFileError(source, str(error)) from None

    @cached_property
    def array_fields(self) -> tuple:
        """Names of the parameters given per posture (arrays); () where all are scalars."""
        return tuple(f.name for f in fields(self) if np.ndim(getattr(self, f.name)) > 0)

    @cached_property
    def encoded(self) -> Mapping[str, np.ndarray]:
        """The parameters as the scorers read them, computed once and cached; do not modify.

        Booleans, ``load_kg`` and ``coupling`` as stored; the group-B values resolved
        (``muscle_use_b``, ``load_kg_b``, ``shock_b``); the choices as read-only codes:
        ``load_mode_code``, ``load_mode_code_b`` and ``legs_code`` (int8) and
        ``paper_force_rule`` (bool).
        """
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update({name: values[group_a] for name, group_a in _GROUP_B.items()
                       if values[name] is None})
        values.update(load_mode_code=_codes(values.pop('load_mode'), LOAD_MODES),
                      load_mode_code_b=_codes(values.pop('load_mode_b'), LOAD_MODES),
                      legs_code=_codes(values.pop('legs'), REBA_LEGS),
                      paper_force_rule=np.asarray(values.pop('force_rule') == 'paper'))
        for name in ('load_mode_code', 'load_mode_code_b', 'legs_code', 'paper_force_rule'):
            values[name].flags.writeable = False
        return values

    def memo(self, key, compute):
        """Return ``compute()``, computed once per key for these parameters and cached.

        For values derived from the parameters alone (a method's task-only scores), which a
        scorer called once per posture would otherwise recompute on every call. The cached
        values must be treated as read-only.
        """
        cache = self.__dict__.setdefault('_memo', {})
        if key not in cache:
            cache[key] = compute()
        return cache[key]

    def rows(self, index, n: int) -> 'TaskParameters':
        """Return the parameters of some postures of a batch of ``n``.

        Args:
            index: A slice, boolean mask or integer index over the ``n`` postures.
            n: The batch size; per-posture arrays (leading length ``n``) are indexed,
                scalars and other shapes kept.

        Returns:
            New, validated task parameters; these ones where none is per posture.
        """
        rows = {name: getattr(self, name)[index] for name in self.array_fields
                if np.shape(getattr(self, name))[0] == n}
        return replace(self, **rows) if rows else self

    def as_dict(self) -> dict:
        """Return the parameters as plain Python values (lists for arrays), for reports."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out


FIELD_NAMES = tuple(f.name for f in fields(TaskParameters))
