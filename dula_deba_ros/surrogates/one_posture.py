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
import numpy as np

from dula_deba_ros.ergonomics.joints import NUM_JOINTS, SIDES
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.encoding import activity, clip_to_domain, task_features

GRADIENTS = ('both', 'worse', 'right', 'left', 'none')


class OnePosture:
    """Value and gradient of one posture through a trained surrogate's numpy network.

    Args:
        surrogate: A :class:`~dula_deba_ros.surrogates.model.Surrogate` of a trained network
            (one without a numpy copy, such as the smooth relaxation, is refused).

    Raises:
        ConfigError: The surrogate has no numpy network.
    """

    def __init__(self, surrogate):
        """Keep the surrogate's encoder, network and steering relaxation."""
        if surrogate.network is None:
            raise ConfigError(f'{surrogate.name}: one-posture scoring needs a trained network')
        self.surrogate = surrogate
        self.kind = surrogate.kind
        self.encoder = surrogate.encoder

    def applies(self, angles_rad: np.ndarray, task: TaskParameters) -> bool:
        """Whether :meth:`__call__` serves this input: one posture (1, 22) and a scalar task."""
        return (np.shape(angles_rad) in ((NUM_JOINTS,), (1, NUM_JOINTS))
                and not task.array_fields)

    def _task_row(self, task: TaskParameters):
        """(task features (n_task,) float32, activity float32), cached per task."""
        return task.memo(('one_posture_task', self.kind), lambda: (
            task_features(self.kind, task, ()), activity(self.kind, task)))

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
        from dula_deba_ros.surrogates.model import sides_result
        if gradient not in GRADIENTS:
            raise ConfigError(f'gradient must be one of {GRADIENTS}, got {gradient!r}')
        angles_deg = np.rad2deg(clip_to_domain(angles_rad).astype(np.float32).reshape(
            1, NUM_JOINTS))
        features, added = self._task_row(task)
        x = self.encoder.encode_both(angles_deg, features)
        values, grads_x = self.surrogate.values_and_feature_gradients(
            x, gradient != 'none', np.reshape(added, 1) if gradient == 'worse' else None,
            gradient if gradient in SIDES else None)
        right, left = values[:1] + added, values[1:] + added
        worse = 'left' if left[0] > right[0] else 'right'
        sides = {'both': SIDES, 'worse': (worse,), 'none': ()}.get(gradient, (gradient,))
        grads = {side: self.encoder.to_joints(grads_x[i][None], angles_deg, side)
                 if side in sides else None for i, side in enumerate(SIDES)}
        return sides_result(self.kind, right, left, grads['right'], grads['left'],
                            None if gradient == 'none' else grads[worse])
