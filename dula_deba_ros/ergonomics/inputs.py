"""Ergonomic inputs: the worksheet's angles and flags (spec section 2), one side or a batch.

:class:`ErgonomicInputs` holds one side's inputs. :class:`PostureBatch` derives both sides'
inputs of a batch of postures chunk by chunk, and :func:`score_postures` scores them, for the
batch scorers :func:`rula` and :func:`reba`.
"""
from dataclasses import dataclass, fields
import math

import numpy as np

from dula_deba_ros.ergonomics.bands import as_int8, maximum
from dula_deba_ros.ergonomics.joints import as_postures, JOINT_INDEX, NUM_JOINTS, SIDES
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import JointError

_ANGLE_FIELDS = ('upper_arm', 'lower_arm', 'wrist', 'neck', 'trunk', 'knee')
_FLAG_FIELDS = ('abducted', 'upper_arm_rotated', 'midline_or_side', 'wrist_deviated',
                'wrist_twist_end', 'neck_twisted', 'neck_side_bent', 'trunk_twisted',
                'trunk_side_bent')
# Postures per chunk: a transposed chunk (22 x 8192 float64, 1.4 MiB) and the temporaries
# of its scores stay in the L2 cache.
CHUNK_POSTURES = 8192
# Batches of at most this many postures are scored posture by posture with Python numbers:
# the same rules, without numpy's per-call overhead (one posture: ~0.05 ms instead of ~0.5).
SMALL_BATCH = 4


def _axial_fields(columns, t: Thresholds) -> dict:
    """Return the side-independent inputs; ``columns[j]`` is joint ``j``, degrees."""
    def joint(name):
        return columns[JOINT_INDEX[name]]

    return dict(
        neck=joint('neck_flexion'),
        trunk=joint('trunk_flexion'),
        knee=maximum(joint('right_knee_flexion'), joint('left_knee_flexion')),
        neck_twisted=abs(joint('neck_rotation')) > t.neck_twist_deg,
        neck_side_bent=abs(joint('neck_lateral_bend')) > t.neck_side_bend_deg,
        trunk_twisted=abs(joint('trunk_rotation')) > t.trunk_twist_deg,
        trunk_side_bent=abs(joint('trunk_lateral_bend')) > t.trunk_side_bend_deg,
    )


def _arm_fields(columns, side: str, t: Thresholds) -> dict:
    """Return the inputs of ``side``'s arm; ``columns[j]`` is joint ``j``, degrees."""
    def joint(name):
        return columns[JOINT_INDEX[f'{side}_{name}']]

    rotation = abs(joint('shoulder_rotation')) > t.arm_rotation_deg
    return dict(
        upper_arm=joint('shoulder_flexion'),
        lower_arm=joint('elbow_flexion'),
        wrist=joint('wrist_flexion'),
        abducted=joint('shoulder_abduction') > t.abduction_deg,
        upper_arm_rotated=rotation,
        midline_or_side=rotation,
        wrist_deviated=abs(joint('wrist_deviation')) > t.wrist_deviation_deg,
        wrist_twist_end=abs(joint('forearm_pronation')) > t.wrist_twist_deg,
    )


@dataclass(frozen=True)
class ErgonomicInputs:
    """The worksheet inputs of one side, each an array over the batch shape.

    Angles are degrees (flexion positive); flags are booleans. Fields broadcast together.

    Attributes:
        upper_arm: Upper arm (shoulder) flexion, deg.
        lower_arm: Elbow flexion, deg (0 = straight arm).
        wrist: Wrist flexion, deg (+ flexion, - extension).
        neck: Neck flexion, deg.
        trunk: Trunk flexion, deg.
        knee: REBA knee angle, deg: the larger knee flexion of both legs.
        abducted: Upper arm abducted.
        upper_arm_rotated: REBA upper arm rotated.
        midline_or_side: RULA lower arm working across the midline or out to the side.
        wrist_deviated: Wrist deviated (radial or ulnar).
        wrist_twist_end: Wrist twisted near the end of its range.
        neck_twisted: Neck twisted.
        neck_side_bent: Neck side bent.
        trunk_twisted: Trunk twisted.
        trunk_side_bent: Trunk side bent.
    """

    upper_arm: object = 0.0
    lower_arm: object = 80.0
    wrist: object = 0.0
    neck: object = 0.0
    trunk: object = 0.0
    knee: object = 0.0
    abducted: object = False
    upper_arm_rotated: object = False
    midline_or_side: object = False
    wrist_deviated: object = False
    wrist_twist_end: object = False
    neck_twisted: object = False
    neck_side_bent: object = False
    trunk_twisted: object = False
    trunk_side_bent: object = False

    def __post_init__(self):
        """Store every field as an array: angles as finite floats, flags as booleans."""
        for name in _ANGLE_FIELDS:
            array = np.asarray(getattr(self, name), dtype=float)
            if not np.isfinite(array).all():
                raise JointError(f'ergonomic input {name} is not finite')
            object.__setattr__(self, name, array)
        for name in _FLAG_FIELDS:
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=bool))

    @classmethod
    def _unchecked(cls, values: dict) -> 'ErgonomicInputs':
        """Wrap fields that already are finite float and boolean arrays: no copy, no check."""
        inputs = object.__new__(cls)
        # The frozen dataclass's fields live in its __dict__: set them all at once.
        inputs.__dict__.update(values)
        return inputs

    @property
    def shape(self) -> tuple:
        """The batch shape all fields broadcast to."""
        return np.broadcast_shapes(*(np.shape(getattr(self, f.name)) for f in fields(self)))

    @classmethod
    def from_angles(cls, angles_deg: np.ndarray, side: str,
                    thresholds: Thresholds = Thresholds()) -> 'ErgonomicInputs':
        """Derive one side's inputs from canonical joint angles (spec section 2).

        Args:
            angles_deg: Postures, shape (..., 22), degrees, canonical order.
            side: ``'right'`` or ``'left'``.
            thresholds: The flag thresholds.

        Returns:
            The inputs of ``side``, each field of shape (...).
        """
        if side not in SIDES:
            raise JointError(f'unknown side {side!r}; expected one of {SIDES}')
        columns = np.moveaxis(as_postures(angles_deg), -1, 0)
        return cls(**_axial_fields(columns, thresholds), **_arm_fields(columns, side, thresholds))


class PostureBatch:
    """Postures (..., 22) read chunk by chunk, with values that vary per posture.

    The postures are flattened to (n, 22). Each chunk is copied once, transposed, so that
    every joint is a contiguous row (a column of the (n, 22) array strides through memory),
    and checked finite once. The side-independent inputs are derived once for both sides.
    Values that broadcast against the postures (task parameters, task-only scores) are
    flattened and sliced along; scalars stay scalars.

    Attributes:
        shape: The batch shape: the postures' (...) broadcast with the values' shapes.
        size: The number of postures, ``prod(shape)``.
        thresholds: The thresholds the inputs are derived with.
    """

    def __init__(self, angles_deg: np.ndarray, values: dict,
                 thresholds: Thresholds = Thresholds()):
        """Flatten ``angles_deg`` (..., 22), degrees, and ``values`` to the batch shape."""
        self._angles = as_postures(angles_deg)
        self.thresholds = thresholds
        self.shape = np.broadcast_shapes(self._angles.shape[:-1],
                                         *(np.shape(value) for value in values.values()))
        self.size = math.prod(self.shape)
        self._flat = np.broadcast_to(self._angles, self.shape + (NUM_JOINTS,)).reshape(
            self.size, NUM_JOINTS)
        self._values = {name: np.asarray(value) if np.ndim(value) == 0
                        else np.broadcast_to(value, self.shape).reshape(self.size)
                        for name, value in values.items()}

    def _check_finite(self, columns):
        """Raise the error of :class:`ErgonomicInputs` if an angle input is not finite.

        Non-finite flag joints pass (a NaN flag is False), and so does one infinite knee
        below the other. The error is that of the whole batch, as if it was not chunked.
        """
        try:
            for side in SIDES:
                ErgonomicInputs.from_angles(columns.T, side, self.thresholds)
        except JointError:
            for side in SIDES:
                ErgonomicInputs.from_angles(self._angles, side, self.thresholds)
            raise

    def score(self, shared_scores, side_scores) -> dict:
        """Score each chunk of ``CHUNK_POSTURES``; return each side's parts over the batch shape.

        Args:
            shared_scores: ``f(inputs, values, thresholds) -> {part: array}``, the
                side-independent parts of a chunk, called once per chunk with the right
                side's inputs.
            side_scores: ``f(inputs, values, thresholds, shared) -> {part: array}``, one side's
                parts of a chunk, ``shared`` being that chunk's side-independent parts.

        Returns:
            ``{side: {part: array}}``, read-only int8 arrays of shape :attr:`shape`; both
            sides hold the same arrays of the side-independent parts.
        """
        if 0 < self.size <= SMALL_BATCH:
            small = self._score_small(shared_scores, side_scores)
            if small is not None:
                return small
        t = self.thresholds
        shared, sided = {}, {side: {} for side in SIDES}
        for start in range(0, max(self.size, 1), CHUNK_POSTURES):  # An empty batch: one chunk.
            index = slice(start, min(start + CHUNK_POSTURES, self.size))
            columns = np.ascontiguousarray(self._flat[index].T)
            # One sum checks the whole chunk (inf - inf, or an overflow, are not finite
            # either); the exact check only runs where it fails.
            with np.errstate(over='ignore', invalid='ignore'):
                total = columns.sum()
            if not math.isfinite(total):
                self._check_finite(columns)
            values = {name: value if value.ndim == 0 else value[index]
                      for name, value in self._values.items()}
            axial = _axial_fields(columns, t)
            inputs = {side: ErgonomicInputs._unchecked({**axial, **_arm_fields(columns, side, t)})
                      for side in SIDES}
            parts = shared_scores(inputs['right'], values, t)
            self._store(shared, index, parts)
            for side in SIDES:
                self._store(sided[side], index, side_scores(inputs[side], values, t, parts))
        shared = self._finish(shared)
        return {side: {**shared, **self._finish(sided[side])} for side in SIDES}

    def _score_small(self, shared_scores, side_scores):
        """:meth:`score` posture by posture on Python numbers; None if an angle is not finite.

        Non-finite postures go through the vectorized path, which raises the batch's error.
        """
        rows = self._flat.tolist()
        if not all(math.isfinite(sum(row)) for row in rows):
            return None
        t = self.thresholds
        scalars = {name: value.item() for name, value in self._values.items()
                   if value.ndim == 0}
        per_posture = {name: value for name, value in self._values.items() if value.ndim}
        shared, sided = [], {side: [] for side in SIDES}
        for i, row in enumerate(rows):
            values = {**scalars, **{name: value[i].item() for name, value in per_posture.items()}}
            axial = _axial_fields(row, t)
            inputs = {side: ErgonomicInputs._unchecked({**axial, **_arm_fields(row, side, t)})
                      for side in SIDES}
            parts = shared_scores(inputs['right'], values, t)
            shared.append(parts)
            for side in SIDES:
                sided[side].append(side_scores(inputs[side], values, t, parts))
        shared = self._stack(shared)
        return {side: {**shared, **self._stack(sided[side])} for side in SIDES}

    def _stack(self, rows) -> dict:
        """Per-posture part dicts to read-only int8 arrays of shape :attr:`shape`."""
        names = list(rows[0])
        # (parts, n): one array, each part a contiguous row of it.
        table = np.fromiter((parts[name] for name in names for parts in rows), dtype=np.int8,
                            count=len(names) * len(rows)).reshape(len(names), len(rows))
        table.flags.writeable = False
        return {name: table[i].reshape(self.shape) for i, name in enumerate(names)}

    def _store(self, arrays, index, parts):
        """Write a chunk's ``parts`` into the flat int8 ``arrays``, allocated on first use."""
        for name, value in parts.items():
            if name not in arrays:
                arrays[name] = np.empty(self.size, dtype=np.int8)
            arrays[name][index] = value

    def _finish(self, arrays):
        """Return the flat ``arrays`` made read-only, in the batch shape."""
        for array in arrays.values():
            array.flags.writeable = False
        return {name: array.reshape(self.shape) for name, array in arrays.items()}


class SideScores:
    """Base of a side's frozen scores (``RulaSideScores``, ``RebaSideScores``)."""

    def as_dict(self) -> dict:
        """Return part name to array, in worksheet order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class BothSides:
    """Base of a method's result over both sides (``RulaResult``, ``RebaResult``)."""

    def side(self, side: str):
        """Return the scores of ``'right'`` or ``'left'``."""
        return getattr(self, SIDES[SIDES.index(side)])


@dataclass(frozen=True)
class Rules:
    """One method's worksheet as the functions that score it (``rula.RULES``, ``reba.RULES``).

    Attributes:
        side_class: The frozen scores of one side, a :class:`SideScores`.
        task_scores: ``f(task.encoded) -> {part: array}``, the scores of the task alone,
            computed once per task (the function is their key in ``task.memo``).
        posture_task: Names of the encoded task values the chunk scorers read.
        shared_scores, side_scores: As in :meth:`PostureBatch.score`.
    """

    side_class: type
    task_scores: object
    posture_task: tuple
    shared_scores: object
    side_scores: object


def score_side(rules: Rules, inputs: ErgonomicInputs, task, thresholds: Thresholds):
    """One side's scores from its ergonomic inputs (the body of ``rula_side``, ``reba_side``).

    Returns:
        A ``rules.side_class``, int8 arrays over the broadcast batch shape.
    """
    fixed = task.memo(rules.task_scores, lambda: rules.task_scores(task.encoded))
    values = {**task.encoded, **fixed}
    shared = rules.shared_scores(inputs, values, thresholds)
    parts = {**fixed, **shared, **rules.side_scores(inputs, values, thresholds, shared)}
    shape = np.broadcast_shapes(inputs.shape, np.shape(parts['score']))
    return rules.side_class(**{name: np.broadcast_to(np.asarray(value, dtype=np.int8), shape)
                               for name, value in parts.items()})


def score_postures(angles_deg, task, thresholds: Thresholds, rules: Rules) -> tuple:
    """Score a batch of postures with one method's rules (the body of ``rula`` and ``reba``).

    Args:
        angles_deg: Postures, shape (..., 22), degrees, canonical order.
        task: :class:`~dula_deba_ros.ergonomics.task.TaskParameters`.
        thresholds: Thresholds of spec section 2.
        rules: The method's :class:`Rules`.

    Returns:
        ``(right, left, score, worse_side)``: both sides' ``rules.side_class`` of the batch
        shape (the task-only parts broadcast to it), the worse side's score and which side
        that is (0 right, also on ties; 1 left), int8.
    """
    fixed = task.memo(rules.task_scores, lambda: rules.task_scores(task.encoded))
    batch = PostureBatch(angles_deg, {**fixed, **{name: task.encoded[name]
                                                  for name in rules.posture_task}}, thresholds)
    sides = batch.score(rules.shared_scores, rules.side_scores)
    broadcast = task.memo((rules.task_scores, batch.shape), lambda: {
        name: np.broadcast_to(value, batch.shape) for name, value in fixed.items()})
    right, left = (rules.side_class(**{**broadcast, **sides[side]}) for side in SIDES)
    return (right, left, np.maximum(right.score, left.score),
            as_int8(left.score > right.score))
