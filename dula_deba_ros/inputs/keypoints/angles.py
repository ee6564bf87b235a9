"""Canonical joint angles from 3D keypoints: one configuration, validated once, for every frame.

:class:`KeypointOptions` names the layout, the input's up axis and the joints to score as
neutral; :func:`keypoint_angles_deg` builds the segments
(:func:`~dula_deba_ros.inputs.keypoints.geometry.geometry_from_keypoints`) and their angles
(:func:`~dula_deba_ros.inputs.anatomy.joint_angles`, the one definition of each joint). A joint
the layout cannot determine (the wrists without hand landmarks, the neck's rotation without
ears or nose) is 0 only where ``neutral`` names it; otherwise the conversion is an error naming
the joints, never a silent 0 (spec section 1).
"""
from dataclasses import dataclass

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX
from dula_deba_ros.exceptions import JointError
from dula_deba_ros.inputs.anatomy import AnatomyOptions, joint_angles
from dula_deba_ros.inputs.keypoints.geometry import (
    check_up_axis, geometry_from_keypoints, plan_for)
from dula_deba_ros.inputs.keypoints.layouts import layout as layout_named


@dataclass(frozen=True)
class KeypointOptions:
    """How keypoints become canonical joints.

    Attributes:
        layout: The layout name (``mediapipe33``, ``coco17``, ``h36m17``, ``kinect32``,
            ``xsens23``).
        neutral: Joints (canonical or human model names) published as 0; they need not be
            determined by the layout.
        up_axis: The input's up direction: ``+z`` (keypoint files, Xsens), ``-y`` (MediaPipe
            world landmarks, the Azure Kinect camera), or any of ``+-x``, ``+-y``, ``+-z``.
        anatomy: Trunk reference and humeral-rotation blend of the joint definitions.
    """

    layout: str
    neutral: tuple = ()
    up_axis: str = '+z'
    anatomy: AnatomyOptions = AnatomyOptions()

    def __post_init__(self):
        """Validate the layout, the up axis and the neutral joints (canonical names kept)."""
        layout_named(self.layout)
        object.__setattr__(self, 'up_axis', check_up_axis(self.up_axis))
        plan = plan_for(self.layout, self.neutral)
        object.__setattr__(self, 'neutral', tuple(
            n for n in CANONICAL_JOINTS if n in set(_canonical(self.neutral))))
        object.__setattr__(self, '_plan', plan)
        neutral_index = [JOINT_INDEX[n] for n in self.neutral]
        object.__setattr__(self, '_neutral_index', np.array(neutral_index, dtype=int))

    @property
    def undetermined(self) -> tuple:
        """The joints this layout cannot determine and ``neutral`` does not name."""
        determined = self._plan.determined
        return tuple(n for n in CANONICAL_JOINTS
                     if not determined[JOINT_INDEX[n]] and n not in self.neutral)

    def check_determined(self) -> None:
        """Raise JointError naming the undetermined joints that are not neutral, if any."""
        missing = self.undetermined
        if missing:
            raise JointError(f'layout {self.layout} cannot determine {list(missing)}; name '
                             'them neutral to publish them as 0')


def _canonical(neutral) -> tuple:
    from dula_deba_ros.inputs.joint_columns import check_neutral
    return check_neutral(tuple(neutral))


def keypoint_angles_deg(points_m, options: KeypointOptions) -> np.ndarray:
    """Canonical joint angles of m frames of keypoints.

    Args:
        points_m: Landmark positions, shape (m, K, 3) or (K, 3), in the layout's order,
            metres, up along ``options.up_axis``, any heading.
        options: Layout, up axis, neutral joints.

    Returns:
        Angles, shape (m, 22), degrees, canonical order; neutral joints 0.

    Raises:
        JointError: The layout cannot determine a joint that is not neutral.
        KeypointError: Wrong landmark count, NaN, coincident landmarks, an undefined frame;
            the message names the frame and the landmarks.
    """
    options.check_determined()
    geometry, _ = geometry_from_keypoints(points_m, options.layout, up_axis=options.up_axis,
                                          neutral=options.neutral)
    angles = joint_angles(geometry, options.anatomy).angles_deg
    angles[:, options._neutral_index] = 0.0
    return angles
