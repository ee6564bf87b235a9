"""Batched value and gradient of DULA, DEBA or the smooth relaxation, in the canonical joints.

The left side is scored by mirroring the posture onto the right (one network serves both). The
gradient is d(score)/d(joint angle) in score per radian over all 22 canonical joints. DEBA's
value is the network's REBA Score C plus the activity score, comparable with REBA.

Steering gradient: the exact scores are flat inside each band, and so is any surrogate that
matches them to 99.9 %; its gradient is nearly zero inside bands and spikes at band edges. A
:class:`Surrogate` therefore reports, by default, the gradient of the smooth relaxation of the
same worksheet at ``gradient_temperature_deg`` (2 deg, :mod:`.smooth`), which points toward
lower bands from inside a band, beside the network's value. ``gradient_temperature_deg=None``
gives the model's own gradient, the derivative of the reported value.
"""
from dataclasses import dataclass
from functools import cached_property
from typing import Optional

import numpy as np
import torch

from dula_deba_ros.ergonomics.joints import (
    JOINT_INDEX, MIRROR_ORDER, MIRROR_SIGN, NUM_JOINTS)
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.resources import share_file
from dula_deba_ros.surrogates.checkpoint import load_checkpoint
from dula_deba_ros.surrogates.encoding import (
    check_kind, FEATURES, joint_columns, JOINT_FEATURES, SCORE_RANGE, task_features)
from dula_deba_ros.surrogates.fast import ACTIVATIONS as NUMPY_ACTIVATIONS, NumpyNet
from dula_deba_ros.surrogates.network import SurrogateNet
from dula_deba_ros.surrogates.smooth import SmoothErgonomics
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

# Up to this many encoded rows, the steering gradient is computed in plain floats.
SCALAR_STEERING_ROWS = 16

_RIGHT_KNEE = JOINT_INDEX['right_knee_flexion']
_LEFT_KNEE = JOINT_INDEX['left_knee_flexion']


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


def _squeeze(result: SurrogateResult) -> SurrogateResult:
    """A result over a batch of one, (1,), as the result of a single posture, shape ()."""
    def one(array):
        return None if array is None else array[0]
    return SurrogateResult(
        right=result.right.reshape(()), left=result.left.reshape(()),
        value=result.value.reshape(()), gradient_right=one(result.gradient_right),
        gradient_left=one(result.gradient_left), gradient=one(result.gradient),
        rounded=result.rounded.reshape(()))


class Surrogate:
    """A differentiable RULA/REBA surrogate over canonical joint angles.

    Args:
        kind: ``'dula'`` or ``'deba'``.
        module: A torch module mapping encoded inputs (..., n_features) to scores (...).
        name: Label for reports (``'dula'``, ``'soft'``, ...).
        thresholds: The thresholds the module was made for.
    """

    def __init__(self, kind: str, module: torch.nn.Module, name: str = '',
                 thresholds: Thresholds = Thresholds(),
                 gradient_temperature_deg: Optional[float] = 2.0):
        """Wrap ``module``; it is put in eval mode."""
        self.kind = check_kind(kind)
        if gradient_temperature_deg is not None and not gradient_temperature_deg > 0:
            raise ConfigError('gradient_temperature_deg must be > 0 or None, '
                              f'got {gradient_temperature_deg}')
        self.gradient_temperature_deg = gradient_temperature_deg
        self.module = module.eval()
        self.name = name or kind
        self.thresholds = thresholds
        for p in self.module.parameters():
            p.requires_grad_(False)
        self._columns = torch.as_tensor(joint_columns(kind))
        self._knee = (JOINT_FEATURES['deba'].index('knee_flexion') if kind == 'deba' else None)
        # Trained networks run in numpy (fast for one posture); the smooth relaxation in torch.
        self._numpy = (NumpyNet(module) if isinstance(module, SurrogateNet)
                       and module.prior is None and module.config.activation in NUMPY_ACTIVATIONS
                       else None)
        # The steering gradient's relaxation: torch for batches, plain floats for a few rows.
        self._steer = self._steer_scalar = None
        if gradient_temperature_deg is not None:
            self._steer = SmoothErgonomics(kind, gradient_temperature_deg, thresholds)
            self._steer_scalar = ScalarSmooth(kind, gradient_temperature_deg, thresholds)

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
               thresholds: Thresholds = Thresholds(),
               gradient_temperature_deg: Optional[float] = None) -> 'Surrogate':
        """The analytic smooth relaxation at ``temperature_deg`` (its own gradient by default)."""
        return cls(kind, SmoothErgonomics(kind, temperature_deg, thresholds),
                   f'soft-{kind}', thresholds, gradient_temperature_deg)

    def _side_inputs(self, angles_deg: torch.Tensor, side: str, tasks: torch.Tensor):
        if side == 'left':
            angles_deg = (angles_deg[..., MIRROR_ORDER]
                          * torch.as_tensor(MIRROR_SIGN, dtype=angles_deg.dtype))
        joints = angles_deg[..., self._columns]
        if self._knee is not None:
            knee = torch.maximum(angles_deg[..., _RIGHT_KNEE], angles_deg[..., _LEFT_KNEE])
            joints = torch.cat([joints[..., :self._knee], knee[..., None],
                                joints[..., self._knee + 1:]], dim=-1)
        return torch.cat([joints, tasks], dim=-1)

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
        if gradient == 'worse':
            return self._evaluate_batch(angles_rad, task, gradient)
        one = self.one_posture
        if one is not None and one.applies(angles_rad, task):
            # One posture, scalar task: the same arithmetic without the batch machinery.
            result = one(angles_rad, task, gradient='both' if gradient else 'none')
            return result if np.ndim(angles_rad) == 2 else _squeeze(result)
        return self._evaluate_batch(angles_rad, task, gradient)

    @cached_property
    def one_posture(self):
        """The :class:`~.one_posture.OnePosture` path of a trained network (None for others)."""
        from dula_deba_ros.surrogates.one_posture import one_posture
        return one_posture(self)

    def _evaluate_batch(self, angles_rad, task: TaskParameters, gradient: bool
                        ) -> SurrogateResult:
        """:meth:`evaluate` for any batch shape and per-posture task parameters."""
        angles_rad = np.asarray(angles_rad, dtype=np.float32)
        if angles_rad.shape[-1:] != (NUM_JOINTS,):
            raise ConfigError(f'postures must have shape (..., {NUM_JOINTS}), '
                              f'got {angles_rad.shape}')
        shape = np.broadcast_shapes(angles_rad.shape[:-1], np.shape(task.load_kg),
                                    np.shape(task.coupling), np.shape(task.shock))
        angles = torch.from_numpy(np.array(
            np.broadcast_to(np.rad2deg(angles_rad), shape + (NUM_JOINTS,))))
        tasks = torch.from_numpy(task_features(self.kind, task, shape))
        activity = 0.0
        if self.kind == 'deba':
            activity = (np.asarray(task.activity_static, dtype=np.float32)
                        + np.asarray(task.activity_repeated) + np.asarray(task.activity_rapid))
        worse_only = gradient == 'worse' and self._steer is not None
        own_gradient = bool(gradient) and self._steer is None
        if self._numpy is not None:
            values, grads = self._evaluate_numpy(angles.numpy(), tasks.numpy(), own_gradient)
        else:
            values, grads = self._evaluate_torch(angles, tasks, own_gradient)
        values = {side: value + activity for side, value in values.items()}
        worse_left = values['left'] > values['right']
        if gradient and self._steer is not None:
            grads = self._steering_gradient(angles.numpy(), tasks.numpy(),
                                            worse_left if worse_only else None)
        value = np.where(worse_left, values['left'], values['right'])
        low, high = SCORE_RANGE[self.kind]
        if self.kind == 'deba':
            high = 15
        grad = None
        if gradient:
            grad = np.where(worse_left[..., None], grads['left'], grads['right'])
        if gradient == 'worse':
            grads = {}
        return SurrogateResult(
            right=values['right'], left=values['left'], value=value,
            gradient_right=grads.get('right'), gradient_left=grads.get('left'),
            gradient=grad, rounded=np.clip(np.rint(value), low, high).astype(int))

    def _evaluate_torch(self, angles, tasks, gradient):
        """Both sides in one batch (2, ...): one forward and one backward pass."""
        x = angles.expand((2,) + angles.shape).clone().requires_grad_(gradient)
        inputs = torch.stack([self._side_inputs(x[0], 'right', tasks),
                              self._side_inputs(x[1], 'left', tasks)])
        with torch.set_grad_enabled(gradient):
            out = self.module(inputs)
        grads = {}
        if gradient:
            (grad,) = torch.autograd.grad(out.sum(), x)
            # d/d(rad) = d/d(deg) * (180 / pi).
            grad = grad.numpy() * np.float32(180.0 / np.pi)
            grads = {'right': grad[0], 'left': grad[1]}
        out = out.detach().numpy()
        return {'right': out[0], 'left': out[1]}, grads

    def _encode_both(self, angles_deg, tasks):
        """Encoded inputs of both sides, (2 N, n_features), and the two side views (N, 22)."""
        flat = angles_deg.reshape(-1, NUM_JOINTS)
        flat_tasks = tasks.reshape(-1, tasks.shape[-1])
        n = len(flat)
        # The mirror's signs are +-1: in the angles' own precision the products are exact.
        views = {'right': flat,
                 'left': flat[:, MIRROR_ORDER] * MIRROR_SIGN.astype(flat.dtype, copy=False)}
        columns = self._columns.numpy()
        n_joints = len(columns)
        # Written straight into one float32 array (each value rounded once, as astype would).
        x = np.empty((2 * n, n_joints + flat_tasks.shape[1]), dtype=np.float32)
        for i, side in enumerate(('right', 'left')):
            rows = x[i * n:(i + 1) * n]
            rows[:, :n_joints] = views[side][:, columns]
            if self._knee is not None:
                rows[:, self._knee] = np.maximum(views[side][:, _RIGHT_KNEE],
                                                 views[side][:, _LEFT_KNEE])
            rows[:, n_joints:] = flat_tasks
        return x, views

    def _joint_gradients(self, grad_x, views, shape):
        """Map input gradients (2 N, >= n_joint_features), per degree, to the 22 joints."""
        columns = self._columns.numpy()
        n = len(views['right'])
        grads = {}
        for i, side in enumerate(('right', 'left')):
            g_view = np.zeros((n, NUM_JOINTS), dtype=np.float32)
            g_joint = grad_x[i * n:(i + 1) * n, :len(columns)]
            np.add.at(g_view.T, columns, g_joint.T)
            if self._knee is not None:
                # The knee input is the larger knee: its gradient goes to that knee only.
                g_knee = g_view[:, _RIGHT_KNEE].copy()
                left_larger = views[side][:, _LEFT_KNEE] > views[side][:, _RIGHT_KNEE]
                g_view[:, _RIGHT_KNEE] = np.where(left_larger, 0, g_knee)
                g_view[:, _LEFT_KNEE] = np.where(left_larger, g_knee, 0)
            if side == 'left':
                g_back = np.zeros_like(g_view)
                g_back[:, MIRROR_ORDER] = g_view * MIRROR_SIGN
                g_view = g_back
            # d/d(rad) = d/d(deg) * (180 / pi).
            grads[side] = (g_view * np.float32(180.0 / np.pi)).reshape(shape + (NUM_JOINTS,))
        return grads

    def _evaluate_numpy(self, angles_deg, tasks, gradient):
        """Both sides through :class:`fast.NumpyNet`, gradients mapped back to the joints."""
        shape = angles_deg.shape[:-1]
        x, views = self._encode_both(angles_deg, tasks)
        if not gradient and len(x) > SCALAR_STEERING_ROWS:
            value, grad_x = self._numpy.values(x), None  # large batches: forward pass only
        else:
            value, grad_x = self._numpy.value_and_gradient(x, gradient)
        n = len(views['right'])
        values = {'right': value[:n].reshape(shape), 'left': value[n:].reshape(shape)}
        return values, (self._joint_gradients(grad_x, views, shape) if gradient else {})

    def _steering_gradient(self, angles_deg, tasks, worse_left=None):
        """Gradient of the smooth relaxation at the steering temperature, both sides.

        ``worse_left`` (shape of the postures): differentiate each posture on its worse side
        only (the other side's gradient is left 0); the same values where computed.
        """
        shape = angles_deg.shape[:-1]
        x, views = self._encode_both(angles_deg, tasks)
        n_joints = len(self._columns)
        # The path (plain floats or torch) is chosen by the rows of both sides either way.
        scalar = len(x) <= SCALAR_STEERING_ROWS
        rows = np.arange(len(x))
        if worse_left is not None:
            n = len(x) // 2
            rows = np.where(np.reshape(worse_left, -1), n + np.arange(n), np.arange(n))
        grad_x = np.zeros((len(x), n_joints), dtype=np.float32)
        if scalar:
            for row, inputs in zip(rows.tolist(), x[rows].tolist()):
                _, partial = self._steer_scalar.value_and_gradient(inputs, n_joints)
                for index, value in partial.items():
                    grad_x[row, index] = value
        else:
            xt = torch.from_numpy(x[rows]).requires_grad_(True)
            (grad,) = torch.autograd.grad(self._steer(xt).sum(), xt)
            grad_x[rows] = grad.numpy()[:, :n_joints]
        return self._joint_gradients(grad_x, views, shape)

    @property
    def n_features(self) -> int:
        """Number of encoded inputs."""
        return len(FEATURES[self.kind])
