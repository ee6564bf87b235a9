"""What the postural optimizers minimize: the risk score of one side (paper eq. 1 and 5).

An objective scores canonical postures in radians: :meth:`PostureObjective.values` a batch
(a CEM population), :meth:`PostureObjective.value_and_gradient` one posture with its gradient
in score per radian (SLSQP). The side is the task side, the hand that holds the tool or the
leader device. Surrogate objectives (DULA, DEBA, the smooth relaxation) have gradients; the
exact RULA and REBA scores are piecewise constant and only serve gradient-free solvers.

Continuation: a surrogate's :meth:`PostureObjective.continuation` lists softer objectives
ending with the surrogate itself; SLSQP solves them in turn, each warm-started from the last.
The sharp surrogates are flat between band edges, and RULA's and REBA's Table C are flat where
one group is already at its worst (RULA 7 at any Score D from 7 up), so no temperature gives a
gradient there. The softer stages are the smooth relaxation of the same score at the
``continuation_deg`` temperatures, shaped: plus ``shaping`` times the sum of its two group
scores (Tables A and B), which fall wherever any body part improves.

One posture's value and gradient without torch (SLSQP asks a few hundred times a solve, and a
torch forward and backward of one posture costs milliseconds in operator dispatch): a trained
network through its numpy copy in float64 (:class:`~dula_deba_ros.surrogates.fast.NumpyNet`,
backward by hand), the smooth relaxation in plain floats
(:class:`~dula_deba_ros.surrogates.smooth_scalar.ScalarSmooth`), tens to hundreds of
microseconds; any other module through torch.
"""
from typing import Optional, Sequence

import numpy as np

from dula_deba_ros.ergonomics.inputs import ErgonomicInputs
from dula_deba_ros.ergonomics.joints import NUM_JOINTS
from dula_deba_ros.ergonomics.reba import reba_side
from dula_deba_ros.ergonomics.rula import rula_side
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.optimization.names import MODELS
from dula_deba_ros.surrogates.encoding import (
    activity, check_side, clip_to_domain, task_features)
from dula_deba_ros.surrogates.fast import NumpyNet
from dula_deba_ros.surrogates.model import Surrogate
from dula_deba_ros.surrogates.side_encoder import PER_RADIAN, side_encoder
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

EXACT_KINDS = ('rula', 'reba')
# Temperatures (deg) of the continuation stages before the surrogate itself, and the weight of
# their group scores.
DEFAULT_CONTINUATION_DEG = (20.0, 6.0)
DEFAULT_SHAPING = 0.25
# Above the largest sum of Tables A and B (RULA 9 + 9, REBA 9 + 12).
_GROUP_SUM_LIMIT = 32.0


def check_scalar_task(task: TaskParameters) -> TaskParameters:
    """Return ``task`` if every field is a scalar (one posture is optimized at a time)."""
    if task.array_fields:
        raise ConfigError('optimization needs scalar task parameters; arrays: '
                          f'{list(task.array_fields)}')
    return task


def exact_side_scores(kind: str, angles_rad: np.ndarray, side: str,
                      task: TaskParameters = TaskParameters(),
                      thresholds: Thresholds = Thresholds()) -> np.ndarray:
    """Exact RULA grand score or REBA score (with activity) of one side.

    Args:
        kind: ``'rula'`` or ``'reba'``.
        angles_rad: Postures, shape (..., 22), radians.
        side: ``'right'`` or ``'left'``.
        task: Task parameters.
        thresholds: Thresholds of spec section 2.

    Returns:
        Scores, shape (...), int.
    """
    if kind not in EXACT_KINDS:
        raise ConfigError(f'unknown exact score {kind!r}; expected one of {EXACT_KINDS}')
    inputs = ErgonomicInputs.from_angles(np.rad2deg(angles_rad), check_side(side), thresholds)
    scorer = rula_side if kind == 'rula' else reba_side
    return np.asarray(scorer(inputs, task, thresholds).score, dtype=int)


class PostureObjective:
    """Base class: a risk score of one side to minimize over canonical postures.

    Attributes:
        name: Label for reports, e.g. ``'dula'``, ``'soft-dula'``, ``'rula'``.
        exact_kind: The exact score it stands for, ``'rula'`` or ``'reba'``.
        side: The task side, ``'right'`` or ``'left'``.
        differentiable: Whether :meth:`value_and_gradient` is available.
        task: The task parameters the exact score is computed with.
        thresholds: The thresholds the exact score is computed with.
    """

    name = 'objective'
    exact_kind = 'rula'
    side = 'right'
    differentiable = False
    task = TaskParameters()
    thresholds = Thresholds()

    def values(self, angles_rad: np.ndarray) -> np.ndarray:
        """Score postures, shape (N, 22) radians -> (N,)."""
        raise NotImplementedError

    def value(self, angles_rad: np.ndarray) -> float:
        """Score one posture, shape (22,), radians."""
        return float(self.values(np.asarray(angles_rad, dtype=float)[None])[0])

    def values_and_ranking(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values, and values that order a population (CEM's elites), (N, 22) -> 2 x (N,).

        The ranking is the value itself unless a subclass breaks its ties.
        """
        values = self.values(angles_rad)
        return values, values

    def value_and_gradient(self, angles_rad: np.ndarray) -> tuple[float, np.ndarray]:
        """Value and gradient at one posture (22,), radians; gradient (22,) score per rad."""
        raise ConfigError(f'{self.name} is piecewise constant and has no useful gradient; '
                          'use a gradient-free solver (CEM) or a surrogate')

    def continuation(self) -> tuple['PostureObjective', ...]:
        """Softer objectives to solve first, ending with this one."""
        return (self,)


class ExactObjective(PostureObjective):
    """Exact RULA or REBA of one side (no gradient: for CEM).

    Args:
        kind: ``'rula'`` or ``'reba'``.
        task: Task parameters (scalars).
        side: The task side.
        thresholds: Thresholds of spec section 2.
    """

    def __init__(self, kind: str, task: TaskParameters = TaskParameters(), side: str = 'right',
                 thresholds: Thresholds = Thresholds()):
        """Check and store the settings."""
        if kind not in EXACT_KINDS:
            raise ConfigError(f'unknown exact score {kind!r}; expected one of {EXACT_KINDS}')
        self.name = self.exact_kind = kind
        self.task = check_scalar_task(task)
        self.side = check_side(side)
        self.thresholds = thresholds

    def values(self, angles_rad: np.ndarray) -> np.ndarray:
        """Exact side scores, shape (N, 22) radians -> (N,) float."""
        return exact_side_scores(self.exact_kind, angles_rad, self.side, self.task,
                                 self.thresholds).astype(float)

    def values_and_ranking(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact scores, and the same with ties broken by the sum of Tables A and B.

        Lexicographic: the group sum (at most 18 for RULA, 21 for REBA) is scaled below one
        score step, so a lower score always ranks first; among equal scores, the posture
        whose body parts score lower does (the plateaus of Table C otherwise give no order).
        """
        inputs = ErgonomicInputs.from_angles(np.rad2deg(angles_rad), self.side, self.thresholds)
        scorer = rula_side if self.exact_kind == 'rula' else reba_side
        parts = scorer(inputs, self.task, self.thresholds)
        scores = parts.score.astype(float)
        return scores, scores + (parts.table_a.astype(float) + parts.table_b) / _GROUP_SUM_LIMIT


class SurrogateObjective(PostureObjective):
    """DULA, DEBA or the smooth relaxation of one side, with its gradient.

    Args:
        surrogate: The surrogate (``Surrogate.shipped``, ``Surrogate.smooth``, ...).
        task: Task parameters (scalars); DEBA's value includes the activity score.
        side: The task side.
        continuation_deg: Temperatures of the softer stages of :meth:`continuation`; those
            not above the surrogate's own are dropped.
        shaping: Weight of the group scores in the softer stages.
        stage_shaping: This objective's own group-score weight (for the smooth relaxation
            only; 0 is the surrogate itself).
    """

    differentiable = True

    def __init__(self, surrogate: Surrogate, task: TaskParameters = TaskParameters(),
                 side: str = 'right', *,
                 continuation_deg: Sequence[float] = DEFAULT_CONTINUATION_DEG,
                 shaping: float = DEFAULT_SHAPING, stage_shaping: float = 0.0):
        """Encode the task once and copy the module to numpy where possible."""
        self.surrogate = surrogate
        self.thresholds = surrogate.thresholds
        self.task = check_scalar_task(task)
        self.side = check_side(side)
        self.exact_kind = 'rula' if surrogate.kind == 'dula' else 'reba'
        self.continuation_deg = tuple(float(t) for t in continuation_deg)
        self.shaping = float(shaping)
        self.stage_shaping = float(stage_shaping)
        relaxation = surrogate.relaxation
        if self.stage_shaping and relaxation is None:
            raise ConfigError('stage_shaping applies to the smooth relaxation only')
        self.name = surrogate.name + (
            f'@{relaxation.temperature_deg:g}deg+{self.stage_shaping:g}groups'
            if self.stage_shaping else '')
        kind = surrogate.kind
        # The surrogate with its own gradient (no steering): batches, and single postures of
        # a module with neither numpy copy, are scored through it.
        self._own = Surrogate(kind, surrogate.module, surrogate.name, surrogate.thresholds,
                              gradient_temperature_deg=None)
        self._scalar = None if relaxation is None else ScalarSmooth(
            kind, relaxation.temperature_deg, relaxation.thresholds)
        self._net = None if surrogate.network is None else NumpyNet(
            surrogate.module, dtype=np.float64)
        self._encoder = side_encoder(kind)
        self._n_joints = self._encoder.n_joints
        self._tasks32 = task_features(kind, task, ())
        self._tasks = self._tasks32.astype(float)
        self._activity = float(activity(kind, task))
        self._stages = None

    def value_and_gradient(self, angles_rad: np.ndarray) -> tuple[float, np.ndarray]:
        """Value and gradient (22,), score per radian, at one posture (22,), radians."""
        # Angles beyond the surrogates' domain (finite but absurd) are scored at its edge.
        angles_deg = clip_to_domain(angles_rad) * PER_RADIAN
        if angles_deg.shape != (NUM_JOINTS,):
            raise ConfigError(f'expected one posture of shape (22,), got {angles_deg.shape}')
        features = np.concatenate([self._encoder.joints(angles_deg, self.side), self._tasks])
        n = self._n_joints
        if self._scalar is not None:
            value, joint_grad = self._scalar.value_and_gradient(features.tolist(), n,
                                                                self.stage_shaping)
        elif self._net is not None:
            values, grads = self._net.value_and_gradient(features[None])
            value, joint_grad = float(values[0]), grads[0, :n]
        else:
            # One torch forward and backward.
            values, grads = self._own.values_and_feature_gradients(
                features[None].astype(np.float32), True)
            value, joint_grad = float(values[0]), grads[0].astype(float)
        chain = self._encoder.chain(angles_deg, self.side)
        return value + self._activity, np.asarray(joint_grad) @ chain

    def value(self, angles_rad: np.ndarray) -> float:
        """Score one posture (22,), radians, by the one-posture path (no batch forward)."""
        return self.value_and_gradient(angles_rad)[0]

    def values(self, angles_rad: np.ndarray) -> np.ndarray:
        """Surrogate values, shape (N, 22) radians -> (N,), one batched forward."""
        if self.stage_shaping:
            return np.array([self.value(x) for x in np.asarray(angles_rad, dtype=float)])
        angles_deg = np.rad2deg(clip_to_domain(angles_rad).astype(np.float32))
        # The task's features encoded once (``_tasks32``), not per call as ``encoding.encode``.
        x = self._encoder.encode(angles_deg, self.side, self._tasks32)
        return self._own.values_and_feature_gradients(x, False)[0].astype(float) + self._activity

    def continuation(self) -> tuple[PostureObjective, ...]:
        """Shaped smooth relaxations above the own temperature, then this objective."""
        if self._stages is None:
            relaxation = self.surrogate.relaxation
            own = 0.0 if relaxation is None else relaxation.temperature_deg
            kind, thresholds = self.surrogate.kind, self.surrogate.thresholds
            softer = tuple(
                SurrogateObjective(Surrogate.smooth(kind, t, thresholds), self.task, self.side,
                                   continuation_deg=(), stage_shaping=self.shaping)
                for t in self.continuation_deg if t > own)
            self._stages = softer + (self,)
        return self._stages


SOFT_KINDS = {'rula': 'dula', 'reba': 'deba'}


def make_objective(model: str, task: TaskParameters = TaskParameters(), side: str = 'right',
                   thresholds: Thresholds = Thresholds(), *, soft_kind: str = 'rula',
                   soft_temperature_deg: float = 2.0,
                   model_path: Optional[str] = None) -> PostureObjective:
    """Return the objective of a model name, as the optimize command and node take it.

    Args:
        model: One of :data:`MODELS`: the shipped ``dula``/``deba`` (or ``model_path``), the
            smooth relaxation ``soft`` of ``soft_kind``, or exact ``rula``/``reba``.
        task: Task parameters (scalars).
        side: The task side.
        thresholds: Thresholds of spec section 2.
        soft_kind: ``rula`` or ``reba``: what ``soft`` relaxes.
        soft_temperature_deg: Temperature of ``soft``, deg.
        model_path: A DULA/DEBA checkpoint to use instead of the shipped one.

    Raises:
        ConfigError: An unknown model or soft kind.
    """
    if model not in MODELS:
        raise ConfigError(f'model must be one of {MODELS}, got {model!r}')
    if model in EXACT_KINDS:
        return ExactObjective(model, task, side, thresholds)
    if model == 'soft':
        if soft_kind not in SOFT_KINDS:
            raise ConfigError(f'soft kind must be rula or reba, got {soft_kind!r}')
        surrogate = Surrogate.smooth(SOFT_KINDS[soft_kind], soft_temperature_deg, thresholds)
    elif model_path:
        surrogate = Surrogate.load(model_path)
    else:
        surrogate = Surrogate.shipped(model)
    return SurrogateObjective(surrogate, task, side)
