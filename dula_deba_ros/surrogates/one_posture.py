"""DULA or DEBA of one posture at a time, for a live monitor: the batch arithmetic, less overhead.

:meth:`Surrogate.evaluate <dula_deba_ros.surrogates.model.Surrogate.evaluate>` serves any batch
shape and per-posture task parameters; for one posture its broadcasting, encoding and result
assembly cost more than the network. :class:`OnePosture` does the same float32 arithmetic for
one posture with scalar task parameters (task features cached per task), and can skip the
gradient of the side that is not reported: the ``ergonomics_monitor`` publishes the worse side's
gradient, and the steering gradient is most of the cost. Values and gradients equal those of
the batch path (``test_surrogates_one_posture`` checks it); ``Surrogate.evaluate`` itself takes
this path for one posture.
"""
from typing import Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import (
    JOINT_INDEX, MIRROR_ORDER, MIRROR_SIGN, NUM_JOINTS)
from dula_deba_ros.ergonomics.task import FIELD_NAMES, TaskParameters
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.encoding import SCORE_RANGE, task_features

GRADIENTS = ('both', 'worse', 'right', 'left', 'none')
_RIGHT_KNEE = JOINT_INDEX['right_knee_flexion']
_LEFT_KNEE = JOINT_INDEX['left_knee_flexion']
_PER_RADIAN = np.float32(180.0 / np.pi)


class OnePosture:
    """Value and gradient of one posture through a trained surrogate's numpy network.

    Args:
        surrogate: A :class:`~dula_deba_ros.surrogates.model.Surrogate` of a trained network
            (one without a numpy copy, such as the smooth relaxation, is refused).

    Raises:
        ConfigError: The surrogate has no numpy network.
    """

    def __init__(self, surrogate):
        """Precompute the encoding of both sides as index arrays."""
        if surrogate._numpy is None:
            raise ConfigError(f'{surrogate.name}: one-posture scoring needs a trained network '
                              'without a prior')
        self.surrogate = surrogate
        self.kind = surrogate.kind
        self._net = surrogate._numpy
        self._steer = surrogate._steer_scalar
        self._columns = surrogate._columns.numpy()
        self._knee = surrogate._knee
        self._n_joints = len(self._columns)
        # The left side is the posture mirrored: view[j] = angles[MIRROR_ORDER[j]] * sign[j].
        self._view_index = {'right': np.arange(NUM_JOINTS), 'left': np.asarray(MIRROR_ORDER)}
        self._view_sign = {'right': np.ones(NUM_JOINTS, dtype=np.float32),
                           'left': np.asarray(MIRROR_SIGN, dtype=np.float32)}
        low, high = SCORE_RANGE[self.kind]
        self._range = (low, 15 if self.kind == 'deba' else high)

    def applies(self, angles_rad: np.ndarray, task: TaskParameters) -> bool:
        """Whether :meth:`__call__` serves this input: one posture (1, 22) and a scalar task."""
        return (np.shape(angles_rad) in ((NUM_JOINTS,), (1, NUM_JOINTS))
                and task.memo('scalar_task', lambda: all(
                    np.ndim(getattr(task, name)) == 0 for name in FIELD_NAMES
                    if getattr(task, name) is not None)))

    def _task_row(self, task: TaskParameters):
        """(task features (n_task,) float32, activity float32), cached per task."""
        def compute():
            activity = np.float32(0.0)
            if self.kind == 'deba':
                activity = (np.asarray(task.activity_static, dtype=np.float32)
                            + np.asarray(task.activity_repeated)
                            + np.asarray(task.activity_rapid))
            return task_features(self.kind, task, ()), activity
        return task.memo(('one_posture_task', self.kind), compute)

    def _encode(self, angles_deg: np.ndarray, task: TaskParameters):
        """Encoded rows of the right and left side, (2, n_features) float32, and the views."""
        features, _ = self._task_row(task)
        views = {side: angles_deg[self._view_index[side]] * self._view_sign[side]
                 for side in ('right', 'left')}
        rows = np.empty((2, self._n_joints + len(features)), dtype=np.float32)
        for row, side in enumerate(('right', 'left')):
            rows[row, :self._n_joints] = views[side][self._columns]
            if self._knee is not None:
                rows[row, self._knee] = max(views[side][_RIGHT_KNEE], views[side][_LEFT_KNEE])
            rows[row, self._n_joints:] = features
        return rows, views

    def _joint_gradient(self, partial, view: np.ndarray, side: str) -> np.ndarray:
        """Feature gradient (per degree) of one side to the 22 joints, per radian, float32."""
        g = np.zeros(NUM_JOINTS, dtype=np.float32)
        for feature, value in partial:
            g[self._columns[feature]] += value
        if self._knee is not None and view[_LEFT_KNEE] > view[_RIGHT_KNEE]:
            # The knee input is the larger knee: its gradient belongs to that knee.
            g[_LEFT_KNEE], g[_RIGHT_KNEE] = g[_RIGHT_KNEE], 0.0
        if side == 'left':
            back = np.empty_like(g)
            back[self._view_index['left']] = g * self._view_sign['left']
            g = back
        return g * _PER_RADIAN

    def __call__(self, angles_rad: np.ndarray, task: TaskParameters = TaskParameters(),
                 gradient: str = 'both'):
        """Score one posture on both sides.

        Args:
            angles_rad: One posture, (22,) or (1, 22), radians, canonical order.
            task: Scalar task parameters (see :meth:`applies`).
            gradient: ``'both'`` sides' gradients; only the ``'worse'`` side's, the
                ``'right'`` or the ``'left'`` side's (the other side's is None); or ``'none'``.

        Returns:
            A :class:`~dula_deba_ros.surrogates.model.SurrogateResult` over a batch of one,
            shape (1,), as ``Surrogate.evaluate`` of a (1, 22) array gives.
        """
        from dula_deba_ros.surrogates.model import SurrogateResult
        if gradient not in GRADIENTS:
            raise ConfigError(f'gradient must be one of {GRADIENTS}, got {gradient!r}')
        angles_deg = np.rad2deg(np.asarray(angles_rad, dtype=np.float32).reshape(NUM_JOINTS))
        rows, views = self._encode(angles_deg, task)
        own = gradient != 'none' and self._steer is None
        values, grads_x = self._net.value_and_gradient(rows, own)
        _, activity = self._task_row(task)
        right, left = values[0] + activity, values[1] + activity
        worse = 'left' if left > right else 'right'
        sides = {'both': ('right', 'left'), 'worse': (worse,), 'right': ('right',),
                 'left': ('left',), 'none': ()}[gradient]
        grads: dict = {'right': None, 'left': None}
        for side in sides:
            row = 0 if side == 'right' else 1
            if own:
                partial = enumerate(grads_x[row, :self._n_joints].tolist())
            else:
                _, found = self._steer.value_and_gradient(rows[row].tolist(), self._n_joints)
                partial = found.items()
            grads[side] = self._joint_gradient(partial, views[side], side)[None]
        value = max(right, left)
        low, high = self._range
        return SurrogateResult(
            right=np.array([right]), left=np.array([left]), value=np.array([value]),
            gradient_right=grads['right'], gradient_left=grads['left'],
            gradient=None if gradient == 'none' else grads[worse],
            rounded=np.clip(np.rint(np.array([value])), low, high).astype(int))


def one_posture(surrogate) -> Optional[OnePosture]:
    """Return an :class:`OnePosture` of ``surrogate``, or None where it has no numpy network."""
    return None if surrogate._numpy is None else OnePosture(surrogate)
