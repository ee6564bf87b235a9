"""The example-robot-data ``human`` model (Pinocchio), driven by the 22 canonical joint angles.

World frame: x forward, y left, z up (the ROS convention, REP 103), origin on the floor under
the pelvis: the free-flyer root sits at the pelvis height, so the soles are at z = 0. The
model loader already turns the pelvis frame (x forward, y up, z right) into this world frame.
Body frames keep the pelvis convention: at the canonical neutral every body frame is x
forward, y up, z right, except the forearm and hand frames, which carry the neutral forearm
rotation (:mod:`dula_deba_ros.kinematics.joint_names`): a hand frame's x axis is its palm
normal and its -y axis points to the fingertips.

Scaling: :meth:`HumanModel.from_height` multiplies every joint and frame translation (and the
centres of mass) by ``height_m / NOMINAL_HEIGHT_M``; masses are kept. ``NOMINAL_HEIGHT_M`` is
the model's stature from sole to vertex at ``q = neutral``: the ankle-to-neck joint distance
from the URDF plus the foot mesh's depth below the ankle (0.0765 m) and the head mesh's top
above the neck (0.2585 m), both at their URDF mesh scales. It comes to 1.787 m
(example-robot-data states 1.80 m for the same model).

Not thread safe: each instance reuses one ``pinocchio.Data``.
"""
import math
from typing import Iterable, Optional

import example_robot_data
import numpy as np
import pinocchio as pin

from dula_deba_ros.ergonomics.joints import NUM_JOINTS, RangeOfMotion
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.joint_names import (
    HUMAN_FROM_CANONICAL_MATRIX, HUMAN_MODEL_JOINTS, HUMAN_OFFSETS_RAD)

RIGHT_HAND_FRAME = 'right_palm'
LEFT_HAND_FRAME = 'left_palm'
HEAD_FRAME = 'head_center'
RIGHT_ELBOW_FRAME = 'right_lowerarm'
LEFT_ELBOW_FRAME = 'left_lowerarm'
RIGHT_SHOULDER_FRAME = 'right_upperarm'
LEFT_SHOULDER_FRAME = 'left_upperarm'
RIGHT_FOOT_FRAME = 'right_foot'
LEFT_FOOT_FRAME = 'left_foot'
THORAX_FRAME = 'middle_thorax'
PELVIS_FRAME = 'middle_pelvis'

FK_FRAMES = (RIGHT_HAND_FRAME, LEFT_HAND_FRAME, HEAD_FRAME, RIGHT_ELBOW_FRAME,
             LEFT_ELBOW_FRAME, RIGHT_SHOULDER_FRAME, LEFT_SHOULDER_FRAME, THORAX_FRAME,
             PELVIS_FRAME, RIGHT_FOOT_FRAME, LEFT_FOOT_FRAME)

# Frames added to the model: (name, parent body frame, translation in it at the nominal size,
# m). The palm is halfway down the 0.168 m hand mesh; the head centre is near the head's centre
# of mass (0.131 m above the neck joint in the URDF).
_ADDED_FRAMES = (
    (RIGHT_HAND_FRAME, 'right_hand', (0.0, -0.08, 0.0)),
    (LEFT_HAND_FRAME, 'left_hand', (0.0, -0.08, 0.0)),
    (HEAD_FRAME, 'middle_head', (0.0, 0.13, 0.0)),
)
_SOLE_BELOW_ANKLE_M = 0.0765  # foot_mesh.STL lowest vertex at its URDF scale 0.0067
_VERTEX_ABOVE_NECK_M = 0.2585  # head_mesh.STL highest vertex at its URDF scale 0.0056
# Sole to vertex at q = neutral (module docstring): 0.0765 + 0.979 (ankle to pelvis) + 0.473
# (pelvis to neck) + 0.2585; test_kinematics_human measures it again with stature_m.
NOMINAL_HEIGHT_M = 1.787


def _load_model() -> pin.Model:
    """Load the unscaled ``human`` model and add the operational frames."""
    model = example_robot_data.load('human').model
    for name, parent, translation in _ADDED_FRAMES:
        body = model.frames[model.getFrameId(parent)]
        placement = body.placement * pin.SE3(np.eye(3), np.array(translation))
        model.addFrame(pin.Frame(name, body.parentJoint, model.getFrameId(parent), placement,
                                 pin.FrameType.OP_FRAME))
    return model


def stature_m(model: pin.Model, scale: float = 1.0) -> tuple[float, float]:
    """Measure a human model at ``q = neutral`` with its root at the origin.

    Args:
        model: A ``human`` model, possibly scaled.
        scale: Its scale, applied to the mesh offsets of the sole and the vertex.

    Returns:
        ``(stature, pelvis height)``: sole to vertex, and sole to root, metres.
    """
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    ankle_z = data.oMf[model.getFrameId('right_foot')].translation[2]
    neck_z = data.oMf[model.getFrameId('middle_head')].translation[2]
    sole_z = ankle_z - _SOLE_BELOW_ANKLE_M * scale
    return neck_z + _VERTEX_ABOVE_NECK_M * scale - sole_z, -sole_z


class HumanModel:
    """The human model scaled to a body height, with canonical joint angles as coordinates.

    Attributes:
        model: The Pinocchio model (free-flyer root and 36 revolute joints).
        data: Its Pinocchio data, reused by every call.
        height_m: Body height (sole to vertex), m.
        scale: ``height_m / NOMINAL_HEIGHT_M``.
        pelvis_height_m: Height of the root (pelvis) above the soles, m.
        range_of_motion: Ranges of the canonical joints.
    """

    def __init__(self, height_m: Optional[float] = None, *,
                 range_of_motion: Optional[RangeOfMotion] = None):
        """Load the model, scaled to ``height_m`` (None: the nominal height)."""
        height_m = NOMINAL_HEIGHT_M if height_m is None else height_m
        try:
            height = float(height_m)
        except (TypeError, ValueError):
            height = math.nan
        if not (math.isfinite(height) and 0.5 <= height <= 2.5):
            raise ConfigError(f'height_m must be a body height in 0.5..2.5 m, got {height_m!r}')
        self.height_m = height
        self.scale = self.height_m / NOMINAL_HEIGHT_M
        self.range_of_motion = range_of_motion or RangeOfMotion.default()
        model = _load_model()
        for i in range(1, model.njoints):
            placement = model.jointPlacements[i]
            placement.translation = placement.translation * self.scale
            model.jointPlacements[i] = placement
            inertia = model.inertias[i]
            inertia.lever = inertia.lever * self.scale
            model.inertias[i] = inertia
        for i, frame in enumerate(model.frames):
            placement = frame.placement
            placement.translation = placement.translation * self.scale
            frame.placement = placement
            model.frames[i] = frame
        self.model = model
        self.data = model.createData()
        self.pelvis_height_m = stature_m(model, self.scale)[1]
        joint_ids = [model.getJointId(name) for name in HUMAN_MODEL_JOINTS]
        self._q_index = np.array([model.joints[j].idx_q for j in joint_ids])
        self._v_index = np.array([model.joints[j].idx_v for j in joint_ids])
        # q = q_neutral + angles @ Q_FROM_ANGLES.T: the precomputed affine map (nq, 22).
        self._q_neutral = pin.neutral(model)
        # The root joint's placement turns the pelvis frame into the world frame; its
        # translation coordinates are in the rotated frame.
        root = model.jointPlacements[model.getJointId('root_joint')]
        self._q_neutral[:3] = root.rotation.T @ (np.array([0.0, 0.0, self.pelvis_height_m])
                                                 - root.translation)
        self._q_neutral[self._q_index] = HUMAN_OFFSETS_RAD
        self._q_from_angles = np.zeros((model.nq, NUM_JOINTS))
        self._q_from_angles[self._q_index] = HUMAN_FROM_CANONICAL_MATRIX
        self._frame_ids = {}

    @classmethod
    def from_height(cls, height_m: float = 1.75, **kwargs) -> 'HumanModel':
        """Return the model scaled to a body height ``height_m`` (sole to vertex), m."""
        return cls(height_m, **kwargs)

    @property
    def lower_rad(self) -> np.ndarray:
        """Lower limits of the canonical joints, shape (22,), radians."""
        return np.deg2rad(self.range_of_motion.lower_deg)

    @property
    def upper_rad(self) -> np.ndarray:
        """Upper limits of the canonical joints, shape (22,), radians."""
        return np.deg2rad(self.range_of_motion.upper_deg)

    def frame_id(self, frame: str) -> int:
        """Return the Pinocchio id of ``frame``; raise ConfigError if the model lacks it."""
        if frame not in self._frame_ids:
            if not self.model.existFrame(frame):
                raise ConfigError(f'human model has no frame {frame!r}; e.g. {FK_FRAMES}')
            self._frame_ids[frame] = self.model.getFrameId(frame)
        return self._frame_ids[frame]

    def q_from_canonical(self, angles_rad: np.ndarray) -> np.ndarray:
        """Map canonical angles to model configurations.

        Args:
            angles_rad: Canonical postures, shape (..., 22), radians.

        Returns:
            Configurations, shape (..., nq): root at the pelvis height, unmapped joints at 0.
        """
        angles_rad = np.asarray(angles_rad, dtype=float)
        if angles_rad.shape[-1:] != (NUM_JOINTS,):
            raise ConfigError(f'angles_rad must have shape (..., {NUM_JOINTS}), '
                              f'got {angles_rad.shape}')
        return self._q_neutral + angles_rad @ self._q_from_angles.T

    def _update(self, angles_rad: np.ndarray, jacobians: bool) -> None:
        """Run forward kinematics (and joint Jacobians) at one posture (22,)."""
        q = self.q_from_canonical(angles_rad)
        if q.ndim != 1:
            raise ConfigError(f'expected one posture of shape (22,), got {q.shape[:-1]} of them')
        if jacobians:
            pin.computeJointJacobians(self.model, self.data, q)
        else:
            pin.forwardKinematics(self.model, self.data, q)

    def forward_kinematics(self, angles_rad: np.ndarray, frames: Iterable[str] = FK_FRAMES
                           ) -> dict[str, np.ndarray]:
        """Return the world placements of ``frames`` at one posture.

        Args:
            angles_rad: Canonical posture, shape (22,), radians.
            frames: Frame names; default :data:`FK_FRAMES`.

        Returns:
            Frame name to homogeneous transform world <- frame, shape (4, 4), metres.
        """
        ids = {name: self.frame_id(name) for name in frames}
        self._update(angles_rad, jacobians=False)
        return {name: pin.updateFramePlacement(self.model, self.data, fid).homogeneous
                for name, fid in ids.items()}

    def placement_and_jacobian(self, angles_rad: np.ndarray, frame: str,
                               reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED
                               ) -> tuple[np.ndarray, np.ndarray]:
        """Return a frame's placement and its Jacobian in the canonical joints, in one pass.

        Args:
            angles_rad: Canonical posture, shape (22,), radians.
            frame: Frame name, e.g. :data:`RIGHT_HAND_FRAME`.
            reference: Pinocchio reference frame of the Jacobian: ``LOCAL_WORLD_ALIGNED``
                (frame origin, world axes), ``WORLD`` or ``LOCAL``.

        Returns:
            ``(placement, jacobian)``: world <- frame, shape (4, 4); and d(twist)/d(angles),
            shape (6, 22), rows linear (m/rad) then angular (rad/rad), by the chain rule
            through the linear map of :mod:`~dula_deba_ros.kinematics.joint_names`.
        """
        return self.placements_and_jacobians(angles_rad, (frame,), reference)[frame]

    def placements_and_jacobians(self, angles_rad: np.ndarray, frames: Iterable[str],
                                 reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED
                                 ) -> dict:
        """:meth:`placement_and_jacobian` of several frames, the joint Jacobians computed once.

        Returns:
            Frame name to ``(placement (4, 4), jacobian (6, 22))``.
        """
        ids = {name: self.frame_id(name) for name in frames}
        self._update(angles_rad, jacobians=True)
        out = {}
        for name, fid in ids.items():
            placement = pin.updateFramePlacement(self.model, self.data, fid).homogeneous
            jacobian = pin.getFrameJacobian(self.model, self.data, fid, reference)
            out[name] = placement, jacobian[:, self._v_index] @ HUMAN_FROM_CANONICAL_MATRIX
        return out

    def frame_jacobian(self, angles_rad: np.ndarray, frame: str,
                       reference: pin.ReferenceFrame = pin.LOCAL_WORLD_ALIGNED) -> np.ndarray:
        """Return a frame's Jacobian in the canonical joints, shape (6, 22).

        See :meth:`placement_and_jacobian` for ``reference`` and the row layout.
        """
        return self.placement_and_jacobian(angles_rad, frame, reference)[1]
