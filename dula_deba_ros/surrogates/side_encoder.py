"""The one map between canonical postures and a surrogate's joint features, both ways.

DULA and DEBA score one side; the left side is the posture mirrored onto the right, so one
network serves both (spec section 6). :class:`SideEncoder` holds, per side, which canonical
joint each joint feature reads and with which sign (the mirror negates side bends and twists),
DEBA's knee rule (the feature is the larger knee flexion of both legs), and the chain back:
a gradient over the joint features, per degree, to the 22 canonical joints, per radian. Every
surrogate path (torch, numpy, one posture, the optimizers' objective) encodes through it.
"""
from functools import lru_cache

import numpy as np

from dula_deba_ros.ergonomics.joints import (
    JOINT_INDEX, MIRROR_ORDER, MIRROR_SIGN, NUM_JOINTS, SIDES)
from dula_deba_ros.surrogates.encoding import (
    check_kind, check_side, joint_columns, JOINT_FEATURES, TASK_FEATURES)

PER_RADIAN = 180.0 / np.pi
_RIGHT_KNEE = JOINT_INDEX['right_knee_flexion']
_LEFT_KNEE = JOINT_INDEX['left_knee_flexion']


class SideEncoder:
    """Joint features of either side of a posture, and the way back to the joints.

    Args:
        kind: ``'dula'`` or ``'deba'``.

    Attributes:
        kind: The surrogate kind.
        n_joints: Number of joint features (13 DULA, 14 DEBA); the task features follow them.
        n_features: Joint and task features.
        knee: Position of DEBA's knee feature, None for DULA.
        source: (2, n_joints) canonical joint each feature reads, right then left side.
        sign: (2, n_joints) sign of that read: -1 where the mirror negates the joint.
    """

    def __init__(self, kind: str):
        """Build the index and sign tables of both sides."""
        self.kind = check_kind(kind)
        names = JOINT_FEATURES[kind]
        self.n_joints = len(names)
        self.n_features = self.n_joints + len(TASK_FEATURES[kind])
        self.knee = names.index('knee_flexion') if 'knee_flexion' in names else None
        # The knee feature reads the right knee of the side's view: for the left side, the
        # mirror's right knee is the left knee.
        right = joint_columns(kind)
        self.source = np.stack([right, MIRROR_ORDER[right]])
        self.sign = np.stack([np.ones(self.n_joints), MIRROR_SIGN[right]])
        for array in (self.source, self.sign):
            array.flags.writeable = False
        # For the gradient: the other knee of each side's view.
        self._other_knee = (_LEFT_KNEE, _RIGHT_KNEE)

    def joints(self, angles_deg: np.ndarray, side: str) -> np.ndarray:
        """Joint features of one side, (..., 22) degrees -> (..., n_joints), same dtype."""
        angles_deg = np.asarray(angles_deg)
        s = SIDES.index(check_side(side))
        out = angles_deg[..., self.source[s]] * self.sign[s].astype(angles_deg.dtype)
        if self.knee is not None:
            # REBA's knee angle is the larger knee flexion of both legs.
            out[..., self.knee] = np.maximum(angles_deg[..., _RIGHT_KNEE],
                                             angles_deg[..., _LEFT_KNEE])
        return out

    def encode(self, angles_deg: np.ndarray, side: str, tasks: np.ndarray) -> np.ndarray:
        """Encoded rows of one side, float32, filled in place.

        Args:
            angles_deg: Postures, (..., 22), degrees.
            side: The side to encode; the left side is mirrored onto the right.
            tasks: Task features, broadcasting to (..., n_task).

        Returns:
            Inputs, (..., n_features), float32.
        """
        joints = self.joints(angles_deg, side)
        shape = np.broadcast_shapes(joints.shape[:-1], np.shape(tasks)[:-1])
        x = np.empty(shape + (self.n_features,), dtype=np.float32)
        x[..., :self.n_joints] = joints
        x[..., self.n_joints:] = tasks
        return x

    def encode_both(self, angles_deg: np.ndarray, tasks: np.ndarray) -> np.ndarray:
        """Encoded rows of both sides, float32: right rows first, then left.

        Args:
            angles_deg: Postures, (N, 22), degrees.
            tasks: Task features, (N, n_task) or (n_task,).

        Returns:
            Inputs, (2 N, n_features), float32.
        """
        n = len(angles_deg)
        x = np.empty((2, n, self.n_features), dtype=np.float32)
        # One gather for both sides; the mirror's signs are +-1, exact in any precision.
        both = angles_deg[:, self.source.reshape(-1)].reshape(n, 2, self.n_joints)
        x[:, :, :self.n_joints] = both.transpose(1, 0, 2) * self.sign[:, None, :]
        if self.knee is not None:
            x[:, :, self.knee] = np.maximum(angles_deg[:, _RIGHT_KNEE],
                                            angles_deg[:, _LEFT_KNEE])
        x[:, :, self.n_joints:] = tasks
        return x.reshape(2 * n, self.n_features)

    def to_joints(self, grad_deg: np.ndarray, angles_deg: np.ndarray, side: str) -> np.ndarray:
        """Chain a feature gradient of one side back to the canonical joints.

        Args:
            grad_deg: d(score)/d(joint features), (..., >= n_joints), score per degree.
            angles_deg: The postures, (..., 22), degrees (they pick DEBA's larger knee).
            side: The side the features were encoded for.

        Returns:
            d(score)/d(joint angles), (..., 22), score per radian, ``grad_deg``'s dtype.
        """
        s = SIDES.index(check_side(side))
        grad_deg = np.asarray(grad_deg)[..., :self.n_joints]
        out = np.zeros(grad_deg.shape[:-1] + (NUM_JOINTS,), dtype=grad_deg.dtype)
        per_radian = (self.sign[s] * PER_RADIAN).astype(grad_deg.dtype)
        # Each feature reads a distinct joint: one scatter.
        out[..., self.source[s]] = grad_deg * per_radian
        if self.knee is not None:
            # The knee feature is the larger knee of the side's view (its own knee on a tie):
            # its gradient belongs to that knee only.
            own, other = self.source[s, self.knee], self._other_knee[s]
            knee = out[..., own].copy()
            other_larger = angles_deg[..., other] > angles_deg[..., own]
            out[..., own] = np.where(other_larger, 0, knee)
            out[..., other] = np.where(other_larger, knee, 0)
        return out

    def chain(self, angles_deg: np.ndarray, side: str) -> np.ndarray:
        """d(joint features)/d(joint angles) at one posture (22,), (n_joints, 22), deg per rad.

        For one posture at a time: an optimizer's gradient is ``feature_grad @ chain``. Read
        only; one matrix per side and knee choice, built once.
        """
        s = SIDES.index(check_side(side))
        other_larger = self.knee is not None and bool(
            angles_deg[self._other_knee[s]] > angles_deg[self.source[s, self.knee]])
        return self._chain(s, other_larger)

    @lru_cache(maxsize=None)
    def _chain(self, s: int, other_larger: bool) -> np.ndarray:
        angles = np.zeros((self.n_joints, NUM_JOINTS))
        if other_larger:
            angles[:, self._other_knee[s]] = 1.0
        matrix = self.to_joints(np.eye(self.n_joints), angles, SIDES[s])
        matrix.flags.writeable = False
        return matrix


@lru_cache(maxsize=None)
def side_encoder(kind: str) -> SideEncoder:
    """The shared (read-only) encoder of ``kind``."""
    return SideEncoder(kind)
