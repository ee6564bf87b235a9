"""DULA/DEBA of a few postures without torch's per-operator cost; the monitor's fast path.

:meth:`Surrogate.evaluate` scores any batch with torch: a forward pass, and for the steering
gradient a second forward and a backward, several milliseconds for one posture however small
the batch. The optimizers' one-posture path (:class:`~dula_deba_ros.optimization.objective.
SurrogateObjective`, the network copied into numpy) gives the same value and gradient of one
side in about a tenth of a millisecond. :class:`FastSurrogate` runs it per side and posture for
small batches (a live stream scores one message at a time) and falls back to the batched torch
pass for larger ones; both return a :class:`~dula_deba_ros.surrogates.model.SurrogateResult`.
No ROS.
"""
from typing import Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.model import Surrogate, SurrogateResult

# Batches up to this size go the one-posture way (about 1 ms per posture for both sides and
# a steering gradient); larger ones take one torch pass.
DEFAULT_MAX_FAST_BATCH = 4


class FastSurrogate:
    """A surrogate with a fast path for small batches.

    Args:
        surrogate: The surrogate (its ``gradient_temperature_deg`` sets the steering gradient).
        task: Task parameters (scalars).
        max_fast_batch: Largest batch scored posture by posture.
    """

    def __init__(self, surrogate: Surrogate, task: TaskParameters = TaskParameters(),
                 max_fast_batch: int = DEFAULT_MAX_FAST_BATCH):
        """Build the per-side objectives (value, and gradient at the steering temperature)."""
        from dula_deba_ros.optimization.objective import SurrogateObjective
        self.surrogate = surrogate
        self.kind = surrogate.kind
        self.task = task
        self.max_fast_batch = int(max_fast_batch)
        self._value = {side: SurrogateObjective(surrogate, task, side) for side in SIDES}
        self._gradient = self._value
        steer = surrogate.gradient_temperature_deg
        if steer is not None:
            try:
                self._gradient = {
                    side: SurrogateObjective(surrogate, task, side, temperature_deg=steer)
                    for side in SIDES}
            except ConfigError:
                # No smooth layer to soften: Surrogate.evaluate then uses the own gradient.
                self._gradient = self._value

    def evaluate(self, angles_rad: np.ndarray) -> SurrogateResult:
        """Score postures (n, 22), radians, both sides, with gradients in score per radian."""
        angles_rad = np.asarray(angles_rad, dtype=float)
        if len(angles_rad) > self.max_fast_batch:
            return self.surrogate.evaluate(angles_rad, self.task)
        values = {side: np.empty(len(angles_rad)) for side in SIDES}
        grads = {side: np.empty(angles_rad.shape) for side in SIDES}
        for i, posture in enumerate(angles_rad):
            for side in SIDES:
                value, grad = self._value[side].value_and_gradient(posture)
                if self._gradient is not self._value:
                    grad = self._gradient[side].value_and_gradient(posture)[1]
                values[side][i], grads[side][i] = value, grad
        return _result(self.kind, values, grads)


def _result(kind: str, values: dict, grads: dict) -> SurrogateResult:
    """Assemble a SurrogateResult as ``Surrogate.evaluate`` does (worse side, rounding)."""
    worse_left = values['left'] > values['right']
    value = np.where(worse_left, values['left'], values['right'])
    high = 7 if kind == 'dula' else 15
    return SurrogateResult(
        right=values['right'], left=values['left'], value=value,
        gradient_right=grads['right'], gradient_left=grads['left'],
        gradient=np.where(worse_left[:, None], grads['left'], grads['right']),
        rounded=np.clip(np.rint(value), 1, high).astype(int))


def fast_surrogates(surrogates: dict, task: TaskParameters,
                    max_fast_batch: Optional[int] = None) -> dict:
    """Wrap every surrogate of ``surrogates`` (method name to Surrogate) in a FastSurrogate."""
    size = DEFAULT_MAX_FAST_BATCH if max_fast_batch is None else max_fast_batch
    return {kind: FastSurrogate(s, task, size) for kind, s in surrogates.items()}
