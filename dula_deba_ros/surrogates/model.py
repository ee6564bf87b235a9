"""Batched value and gradient of DULA, DEBA or the smooth relaxation, in the canonical joints.

The left side is scored by mirroring the posture onto the right (one network serves both). The
gradient is d(score)/d(joint angle) in score per radian over all 22 canonical joints. DEBA's
value is the network's REBA Score C plus the activity score, comparable with REBA.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch

from dula_deba_ros.ergonomics.joints import (
    JOINT_INDEX, MIRROR_ORDER, MIRROR_SIGN, NUM_JOINTS, SIDES)
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.resources import share_file
from dula_deba_ros.surrogates.checkpoint import load_checkpoint
from dula_deba_ros.surrogates.encoding import (
    check_kind, FEATURES, joint_columns, JOINT_FEATURES, SCORE_RANGE, task_features)
from dula_deba_ros.surrogates.smooth import SmoothErgonomics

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


class Surrogate:
    """A differentiable RULA/REBA surrogate over canonical joint angles.

    Args:
        kind: ``'dula'`` or ``'deba'``.
        module: A torch module mapping encoded inputs (..., n_features) to scores (...).
        name: Label for reports (``'dula'``, ``'soft'``, ...).
        thresholds: The thresholds the module was made for.
    """

    def __init__(self, kind: str, module: torch.nn.Module, name: str = '',
                 thresholds: Thresholds = Thresholds()):
        """Wrap ``module``; it is put in eval mode."""
        self.kind = check_kind(kind)
        self.module = module.eval()
        self.name = name or kind
        self.thresholds = thresholds
        for p in self.module.parameters():
            p.requires_grad_(False)
        self._columns = torch.as_tensor(joint_columns(kind))
        self._knee = (JOINT_FEATURES['deba'].index('knee_flexion') if kind == 'deba' else None)

    @classmethod
    def load(cls, path) -> 'Surrogate':
        """Load a trained DULA/DEBA checkpoint (see ``checkpoint.load_checkpoint``)."""
        model, thresholds, payload = load_checkpoint(path)
        return cls(model.config.kind, model, payload['config']['kind'], thresholds)

    @classmethod
    def shipped(cls, kind: str) -> 'Surrogate':
        """Load the shipped ``models/dula.pt`` or ``models/deba.pt``."""
        return cls.load(share_file('models', f'{check_kind(kind)}.pt'))

    @classmethod
    def smooth(cls, kind: str, temperature_deg: float = 2.0,
               thresholds: Thresholds = Thresholds()) -> 'Surrogate':
        """The analytic smooth relaxation at ``temperature_deg``."""
        return cls(kind, SmoothErgonomics(kind, temperature_deg, thresholds),
                   f'soft-{kind}', thresholds)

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
            gradient: Also compute gradients (one backward pass per side).

        Returns:
            The scores and gradients; DEBA's include the activity score.
        """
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
        values, grads = {}, {}
        for side in SIDES:
            x = angles.clone().requires_grad_(gradient)
            with torch.set_grad_enabled(gradient):
                out = self.module(self._side_inputs(x, side, tasks))
                if gradient:
                    (g,) = torch.autograd.grad(out.sum(), x)
                    # d/d(rad) = d/d(deg) * (180 / pi).
                    grads[side] = g.numpy() * np.float32(180.0 / np.pi)
            values[side] = np.broadcast_to(out.detach().numpy() + activity, shape)
        worse_left = values['left'] > values['right']
        value = np.where(worse_left, values['left'], values['right'])
        low, high = SCORE_RANGE[self.kind]
        if self.kind == 'deba':
            high = 15
        grad = None
        if gradient:
            grad = np.where(worse_left[..., None], grads['left'], grads['right'])
        return SurrogateResult(
            right=values['right'], left=values['left'], value=value,
            gradient_right=grads.get('right'), gradient_left=grads.get('left'),
            gradient=grad, rounded=np.clip(np.rint(value), low, high).astype(int))

    @property
    def n_features(self) -> int:
        """Number of encoded inputs."""
        return len(FEATURES[self.kind])
