"""Gradient arrows on the body, as in the paper's Fig. 9: where each body part should move.

No ROS: :func:`gradient_arrows` returns plain arrays, which the monitor turns into
``visualization_msgs/Marker`` arrows. Each arrow belongs to one group of canonical joints (the
trunk, the neck, and per side the shoulder, the elbow and forearm, the wrist, the knee) and
sits on the point that group moves (the base of the neck, the head, the elbow, the wrist, the
palm, the ankle). Its direction is the point's velocity in the world frame (x forward, y left,
z up; :mod:`dula_deba_ros.kinematics.human`) when that group's joints move down the score
gradient, ``-J_point[:, group] @ gradient[group]``; its length grows with the gradient's norm
over the group (score per radian), ``scale_m * norm``, at most ``max_length_m``.
"""
from dataclasses import dataclass

import numpy as np

from dula_deba_ros.ergonomics.joints import AXIAL_JOINTS, JOINT_INDEX, SIDES
from dula_deba_ros.kinematics.human import HumanModel

# (group name, frame the group moves, canonical joints of the group).
_AXIAL_GROUPS = (
    ('trunk', 'middle_head', AXIAL_JOINTS[:3]),
    ('neck', 'head_center', AXIAL_JOINTS[3:]),
)
_SIDE_GROUPS = (
    ('shoulder', 'lowerarm', ('shoulder_flexion', 'shoulder_abduction', 'shoulder_rotation')),
    ('elbow', 'hand', ('elbow_flexion', 'forearm_pronation')),
    ('wrist', 'palm', ('wrist_flexion', 'wrist_deviation')),
    ('knee', 'foot', ('knee_flexion',)),
)
GROUPS = _AXIAL_GROUPS + tuple(
    (f'{side}_{name}', f'{side}_{frame}', tuple(f'{side}_{j}' for j in joints))
    for side in SIDES for name, frame, joints in _SIDE_GROUPS)
GROUP_NAMES = tuple(group[0] for group in GROUPS)
# Groups with a smaller gradient norm (score per radian) get no arrow.
MIN_NORM = 1e-3


@dataclass(frozen=True)
class Arrows:
    """One arrow per joint group (:data:`GROUP_NAMES`).

    Attributes:
        start_m: Arrow tails, the moving points, shape (g, 3), world frame, m.
        end_m: Arrow heads, shape (g, 3), m; equal to the tail where ``visible`` is False.
        norm: Gradient norm over each group's joints, shape (g,), score per radian.
        visible: Whether the arrow has a direction (the group's gradient moves its point).
    """

    start_m: np.ndarray
    end_m: np.ndarray
    norm: np.ndarray
    visible: np.ndarray


class ArrowModel:
    """The kinematic model and the frame ids the arrows need; reuse one per node.

    Args:
        human: The human model (its height sets the body's size).
    """

    def __init__(self, human: HumanModel):
        """Keep each group's frame (the model checks it at each call) and joint indices."""
        self.human = human
        self._frames = [frame for _, frame, _ in GROUPS]
        self._columns = [np.array([JOINT_INDEX[j] for j in joints]) for _, _, joints in GROUPS]

    def arrows_of(self, angles_rad: np.ndarray, gradients: dict, *, scale_m: float = 0.05,
                  max_length_m: float = 0.3) -> dict:
        """The arrows of several gradients of one posture (kinematics computed once).

        Args:
            angles_rad: Canonical posture, shape (22,), radians.
            gradients: Name (e.g. ``'dula'``) to d(score)/d(angles), (22,), score per radian.
            scale_m: Arrow length per unit of gradient norm, m per (score/rad).
            max_length_m: Longest arrow, m.

        Returns:
            Name to its :class:`Arrows`.
        """
        found = self.human.placements_and_jacobians(np.asarray(angles_rad, dtype=float),
                                                    self._frames)
        # Each point, and d(point)/d(the group's canonical angles).
        start_m = np.array([found[frame][0][:3, 3] for frame in self._frames])
        jacobians = [found[frame][1][:3, columns]
                     for frame, columns in zip(self._frames, self._columns)]
        out = {}
        for name, gradient in gradients.items():
            gradient = np.asarray(gradient, dtype=float)
            end_m, norms = start_m.copy(), []
            for g, (jacobian, columns) in enumerate(zip(jacobians, self._columns)):
                velocity = -jacobian @ gradient[columns]
                norm = float(np.linalg.norm(gradient[columns]))
                speed = float(np.linalg.norm(velocity))
                if norm >= MIN_NORM and speed > 1e-9:
                    end_m[g] += velocity / speed * min(max_length_m, scale_m * norm)
                norms.append(norm)
            out[name] = Arrows(start_m=start_m, end_m=end_m, norm=np.array(norms),
                               visible=np.linalg.norm(end_m - start_m, axis=1) > 0)
        return out
