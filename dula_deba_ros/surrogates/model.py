"""Batched value and gradient of DULA, DEBA or the smooth relaxation, in the canonical joints.

The left side is scored by mirroring the posture onto the right (one network serves both). The
gradient is d(score)/d(joint angle) in score per radian over all 22 canonical joints. DEBA's
value is the network's REBA Score C plus the activity score, comparable with REBA.

Steering gradient: the exact scores are flat inside each band, and so is any surrogate that
matches them to 99.9 %; its gradient is nearly zero inside bands and spikes at band edges. A
:class:`Surrogate` therefore reports, by default, the gradient of the smooth relaxation of the
same worksheet at ``gradient_temperature_deg`` (2 deg, :mod:`.smooth_numpy`), which points toward
lower bands from inside a band, beside the network's value. ``gradient_temperature_deg=None``
gives the model's own gradient, the derivative of the reported value.

One posture (a live monitor): for one posture the batch path's broadcasting, encoding and result
assembly cost more than the network; :meth:`Surrogate.one_posture` does the same float32
arithmetic for one posture with scalar task parameters (task features cached per task), and
can skip the gradient of the side that is not reported (the ``ergonomics_monitor`` publishes
one side's gradient, and the steering gradient is most of the cost). Its values and gradients
equal the batch path's (``test_surrogates_one_posture``); :meth:`Surrogate.evaluate` takes it
for one posture.
"""
from dataclasses import dataclass, fields
from typing import Optional

import numpy as np
import torch

from dula_deba_ros.ergonomics.joints import NUM_JOINTS, SIDES
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.resources import share_file
from dula_deba_ros.surrogates.checkpoint import load_checkpoint
from dula_deba_ros.surrogates.encoding import (
    activity, check_kind, clip_to_domain, task_features, VALUE_RANGE)
from dula_deba_ros.surrogates.fast import ACTIVATIONS as NUMPY_ACTIVATIONS, NumpyNet
from dula_deba_ros.surrogates.metrics import rounded
from dula_deba_ros.surrogates.network import SurrogateNet
from dula_deba_ros.surrogates.side_encoder import side_encoder
from dula_deba_ros.surrogates.smooth_numpy import SmoothGradient
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

# Up to this many encoded rows, the steering gradient is computed in plain floats.
SCALAR_STEERING_ROWS = 16
# Postures per pass of the batch path: encoding, network, steering gradient and the chain
# back to the joints of a block stay in the CPU cache. Blocks are at least this large (see
# ``NumpyNet.values``), so a batch's values do not depend on where it is cut.
BLOCK_POSTURES = 2048
# Which gradients :meth:`Surrogate.one_posture` computes.
GRADIENTS = ('both', 'worse', 'right', 'left', 'none')


@dataclass(frozen=True)
class SurrogateResult:
    """Continuous scores and gradients of both sides.

    Attributes:
        right: Continuous score of the right side, (...).
        left: Continuous score of the left side, (...).
        value: The worse (larger) side, (...).
        gradient_right: d(right)/d(joints), (..., 22), score per radian; None if not asked.
        gradient_left: d(left)/d(joints), (..., 22), score per radian; None if not asked.
        gradient: Gradient of the worse side, (..., 22); None if not asked.
        rounded: ``value`` rounded and clipped to the score range, int.
    """

    right: np.ndarray
    left: np.ndarray
    value: np.ndarray
    gradient_right: Optional[np.ndarray]
    gradient_left: Optional[np.ndarray]
    gradient: Optional[np.ndarray]
    rounded: np.ndarray


def sides_result(kind: str, right, left, gradient_right, gradient_left,
                 gradient) -> SurrogateResult:
    """The result of both sides' scores and gradients: the worse value and its rounding."""
    value = np.where(left > right, left, right)
    return SurrogateResult(right=right, left=left, value=value, gradient_right=gradient_right,
                           gradient_left=gradient_left, gradient=gradient,
                           rounded=rounded(value, *VALUE_RANGE[kind]))


def _squeeze(result: SurrogateResult) -> SurrogateResult:
    """A result over a batch of one, (1,), as the result of a single posture, shape ()."""
    # ``[0, ...]`` keeps a 0-d value an array (``[0]`` would give a numpy scalar).
    return SurrogateResult(*(None if array is None else array[0, ...]
                             for array in (getattr(result, f.name) for f in fields(result))))


class Surrogate:
    """A differentiable RULA/REBA surrogate over canonical joint angles.

    Args:
        kind: ``'dula'`` or ``'deba'``.
        module: A torch module mapping encoded inputs (..., n_features) to scores (...), or
            the smooth relaxation (:class:`~.smooth_numpy.SmoothGradient`).
        name: Label for reports (``'dula'``, ``'soft'``, ...).
        thresholds: The thresholds the module was made for.
        gradient_temperature_deg: Temperature of the steering gradient's relaxation, deg;
            None: the module's own gradient.

    Attributes:
        encoder: The :class:`~.side_encoder.SideEncoder` of ``kind``.
        network: The module's numpy copy (:class:`~.fast.NumpyNet`), or None (the smooth
            relaxation, other modules: :attr:`relaxation` or torch score those).
        relaxation: The module if it is the smooth relaxation, else None.
        steering: The steering gradient's relaxation for batches (numpy), or None.
        steering_one: The same for a few rows (plain floats), or None.
    """

    def __init__(self, kind: str, module, name: str = '',
                 thresholds: Thresholds = Thresholds(),
                 gradient_temperature_deg: Optional[float] = 2.0):
        """Wrap ``module``; a torch module is put in eval mode."""
        self.kind = check_kind(kind)
        if gradient_temperature_deg is not None:
            check_positive('gradient_temperature_deg', gradient_temperature_deg)
        self.gradient_temperature_deg = gradient_temperature_deg
        self.relaxation = module if isinstance(module, SmoothGradient) else None
        if self.relaxation is None:
            module.eval().requires_grad_(False)
        self.module = module
        self.name = name or kind
        self.thresholds = thresholds
        self.encoder = side_encoder(kind)
        # Trained networks and the smooth relaxation run in numpy; anything else in torch.
        self.network = (NumpyNet(module) if isinstance(module, SurrogateNet)
                        and module.config.activation in NUMPY_ACTIVATIONS else None)
        self.steering = self.steering_one = None
        if gradient_temperature_deg is not None:
            self.steering = SmoothGradient(kind, gradient_temperature_deg, thresholds)
            self.steering_one = ScalarSmooth(kind, gradient_temperature_deg, thresholds)

    @classmethod
    def load(cls, path, gradient_temperature_deg: Optional[float] = 2.0) -> 'Surrogate':
        """Load a trained DULA/DEBA checkpoint (see ``checkpoint.load_checkpoint``)."""
        model, thresholds, payload = load_checkpoint(path)
        return cls(model.config.kind, model, payload['config']['kind'], thresholds,
                   gradient_temperature_deg)

    @classmethod
    def shipped(cls, kind: str, gradient_temperature_deg: Optional[float] = 2.0
                ) -> 'Surrogate':
        """Load the shipped ``models/dula.pt`` or ``models/deba.pt``."""
        return cls.load(share_file('models', f'{check_kind(kind)}.pt'),
                        gradient_temperature_deg)

    @classmethod
    def smooth(cls, kind: str, temperature_deg: float = 2.0,
               thresholds: Thresholds = Thresholds()) -> 'Surrogate':
        """The analytic smooth relaxation at ``temperature_deg``, with its own gradient."""
        return cls(kind, SmoothGradient(kind, temperature_deg, thresholds),
                   f'soft-{kind}', thresholds, None)

    def evaluate(self, angles_rad: np.ndarray, task: TaskParameters = TaskParameters(), *,
                 gradient: bool = True) -> SurrogateResult:
        """Score postures on both sides, with gradients in score per radian.

        Args:
            angles_rad: Postures, shape (..., 22), radians, canonical order.
            task: Task parameters, broadcasting against shape (...).
            gradient: Also compute gradients (one backward pass for both sides); ``'worse'``:
                only ``gradient``, the worse side's (the sides' own are None), each posture
                differentiated on that side only; the values are those of ``True``.

        Returns:
            The scores and gradients; DEBA's include the activity score.
        """
        if gradient != 'worse' and self.serves_one_posture(angles_rad, task):
            # One posture, scalar task: the same arithmetic without the batch machinery.
            result = self.one_posture(angles_rad, task, gradient='both' if gradient else 'none')
            return result if np.ndim(angles_rad) == 2 else _squeeze(result)
        return self._evaluate_batch(angles_rad, task, gradient)

    def serves_one_posture(self, angles_rad: np.ndarray, task: TaskParameters) -> bool:
        """Whether :meth:`one_posture` serves this input.

        It does for a trained network (with its numpy copy), one posture (22,) or (1, 22) and
        a scalar task.
        """
        return (self.network is not None
                and np.shape(angles_rad) in ((NUM_JOINTS,), (1, NUM_JOINTS))
                and not task.array_fields)

    def one_posture(self, angles_rad: np.ndarray, task: TaskParameters = TaskParameters(),
                    gradient: str = 'both') -> SurrogateResult:
        """Score one posture on both sides (see the module's docstring).

        Args:
            angles_rad: One posture, (22,) or (1, 22), radians, canonical order.
            task: Scalar task parameters (see :meth:`serves_one_posture`).
            gradient: ``'both'`` sides' gradients; only the ``'worse'`` side's, the
                ``'right'`` or the ``'left'`` side's (the other side's is None); or ``'none'``.

        Returns:
            The result over a batch of one, shape (1,), as :meth:`evaluate` of a (1, 22) array
            gives.

        Raises:
            ConfigError: The surrogate has no numpy network (the smooth relaxation), or an
                unknown ``gradient``.
        """
        if self.network is None:
            raise ConfigError(f'{self.name}: one-posture scoring needs a trained network')
        if gradient not in GRADIENTS:
            raise ConfigError(f'gradient must be one of {GRADIENTS}, got {gradient!r}')
        angles_deg = np.rad2deg(clip_to_domain(angles_rad).astype(np.float32).reshape(
            1, NUM_JOINTS))
        features, added = task.memo(('one_posture_task', self.kind), lambda: (
            task_features(self.kind, task, ()), activity(self.kind, task)))
        x = self.encoder.encode_both(angles_deg, features)
        values, grads_x = self.values_and_feature_gradients(
            x, gradient != 'none', np.reshape(added, 1) if gradient == 'worse' else None,
            gradient if gradient in SIDES else None)
        right, left = values[:1] + added, values[1:] + added
        worse = 'left' if left[0] > right[0] else 'right'
        sides = {'both': SIDES, 'worse': (worse,), 'none': ()}.get(gradient, (gradient,))
        grads = {side: self.encoder.to_joints(grads_x[i][None], angles_deg, side)
                 if side in sides else None for i, side in enumerate(SIDES)}
        return sides_result(self.kind, right, left, grads['right'], grads['left'],
                            None if gradient == 'none' else grads[worse])

    def values_and_feature_gradients(self, x: np.ndarray, gradient: bool,
                                     worse_of: Optional[np.ndarray] = None,
                                     side: Optional[str] = None) -> tuple:
        """Values of encoded rows and the gradients the surrogate reports, by joint feature.

        Args:
            x: Encoded rows of both sides, (2 N, n_features), float32: the right side's N
                rows, then the left's (:meth:`SideEncoder.encode_both`).
            gradient: Also return the gradient (steering or own, per ``gradient_temperature``).
            worse_of: The activity score of each posture, (N,): the steering gradient of each
                posture's worse side only (the other side's rows are 0). None: both sides.
            side: ``'right'`` or ``'left'``: the steering gradient of that side only.

        Returns:
            (values (2 N,) float32, gradients (2 N, n_joints) per degree, float32, or None);
            the values exclude DEBA's activity score.
        """
        own = gradient and self.steering is None
        if self.network is not None:
            if own or len(x) <= SCALAR_STEERING_ROWS:
                values, grad = self.network.value_and_gradient(x, own)
            else:
                values, grad = self.network.values(x), None
        elif self.relaxation is not None:
            values, grad = self.relaxation.value_and_gradient(x)
            grad = grad if own else None
        else:
            values, grad = self._torch(x, own)
        if not gradient or own:
            return values, (None if grad is None else grad[:, :self.encoder.n_joints])
        n = len(x) // 2
        rows = np.arange(len(x))
        if worse_of is not None:
            left = values[n:] + worse_of > values[:n] + worse_of
            rows = np.where(left, n + np.arange(n), np.arange(n))
        elif side is not None:
            rows = rows[n:] if side == 'left' else rows[:n]
        n_joints = self.encoder.n_joints
        grad = np.zeros((len(x), n_joints), dtype=np.float32)
        if len(x) <= SCALAR_STEERING_ROWS:
            for row, inputs in zip(rows.tolist(), x[rows].tolist()):
                grad[row] = self.steering_one.value_and_gradient(inputs, n_joints)[1]
        else:
            grad[rows] = self.steering.value_and_gradient(x[rows])[1]
        return values, grad

    def _torch(self, x: np.ndarray, gradient: bool) -> tuple:
        """Values (and input gradients) of rows through the torch module."""
        inputs = torch.from_numpy(x).requires_grad_(gradient)
        with torch.set_grad_enabled(gradient):
            out = self.module(inputs)
        grad = None
        if gradient:
            (grad,) = torch.autograd.grad(out.sum(), inputs)
            grad = grad.numpy()
        return out.detach().numpy(), grad

    def _evaluate_batch(self, angles_rad, task: TaskParameters, gradient) -> SurrogateResult:
        """:meth:`evaluate` for any batch shape and per-posture task parameters."""
        angles_rad = clip_to_domain(angles_rad).astype(np.float32)
        if angles_rad.shape[-1:] != (NUM_JOINTS,):
            raise ConfigError(f'postures must have shape (..., {NUM_JOINTS}), '
                              f'got {angles_rad.shape}')
        shape = np.broadcast_shapes(angles_rad.shape[:-1], np.shape(task.load_kg),
                                    np.shape(task.coupling), np.shape(task.shock))
        angles = np.broadcast_to(np.rad2deg(angles_rad), shape + (NUM_JOINTS,)).reshape(
            -1, NUM_JOINTS)
        tasks = task_features(self.kind, task, shape).reshape(
            len(angles), self.encoder.n_features - self.encoder.n_joints)
        added = np.broadcast_to(activity(self.kind, task), shape).reshape(-1)
        worse_only = gradient == 'worse'
        n = len(angles)
        values = np.empty((2, n), dtype=np.float32)
        grads = np.zeros((2, n, NUM_JOINTS), dtype=np.float32) if gradient else None
        bounds = np.linspace(0, n, max(1, n // BLOCK_POSTURES) + 1).astype(int)
        for start, stop in zip(bounds[:-1], bounds[1:]):
            if stop == start:
                continue  # no postures at all
            part = slice(start, stop)
            x = self.encoder.encode_both(angles[part], tasks[part])
            found, grad_x = self.values_and_feature_gradients(
                x, bool(gradient), added[part] if worse_only else None)
            values[:, part] = found.reshape(2, -1) + added[part]
            if gradient:
                grad_x = grad_x.reshape(2, stop - start, -1)
                for i, side in enumerate(SIDES):
                    grads[i, part] = self.encoder.to_joints(grad_x[i], angles[part], side)
        right, left = values[0].reshape(shape), values[1].reshape(shape)
        grad = gradient_right = gradient_left = None
        if gradient:
            gradient_right = grads[0].reshape(shape + (NUM_JOINTS,))
            gradient_left = grads[1].reshape(shape + (NUM_JOINTS,))
            grad = np.where((left > right)[..., None], gradient_left, gradient_right)
        if worse_only:
            gradient_right = gradient_left = None
        return sides_result(self.kind, right, left, gradient_right, gradient_left, grad)
