"""Canonical joint angles from 3D keypoints: one configuration, validated once, for every frame.

:class:`KeypointOptions` names the layout, the input's up axis and the joints to score as
neutral; :func:`keypoint_angles_deg` builds the segments
(:func:`~dula_deba_ros.inputs.keypoints.geometry.segment_vectors`) and their angles
(:func:`~dula_deba_ros.inputs.anatomy.angles_rad`, the one definition of each joint): on numpy
rows for a batch, on floats for one frame (the same code, without numpy's per-call cost). A joint
the layout cannot determine (the wrists without hand landmarks, the neck's rotation without
ears or nose) is 0 only where ``neutral`` names it; otherwise the conversion is an error naming
the joints, never a silent 0 (spec section 1).
"""
from dataclasses import dataclass

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, NUM_JOINTS
from dula_deba_ros.exceptions import JointError, KeypointError
from dula_deba_ros.inputs.anatomy import AnatomyOptions
from dula_deba_ros.inputs.anatomy_angles import angles_deg_array, angles_rad
from dula_deba_ros.inputs.joint_state import check_neutral
from dula_deba_ros.inputs.keypoints.geometry import (
    check_points, check_up_axis, plan_for, segment_vectors)
from dula_deba_ros.inputs.keypoints.layouts import layout as layout_named

# Frames a batch is computed in at a time: a chunk of landmarks and its rows stay in the cache
# (numpy's per-call cost over about 600 operations is spread over this many frames).
CHUNK_FRAMES = 8192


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
        neutral = set(check_neutral(self.neutral))
        plan = plan_for(self.layout, neutral)
        object.__setattr__(self, 'neutral', tuple(n for n in CANONICAL_JOINTS if n in neutral))
        object.__setattr__(self, '_plan', plan)
        object.__setattr__(self, '_neutral_index', tuple(JOINT_INDEX[n] for n in self.neutral))
        determined = plan.determined
        object.__setattr__(self, '_undetermined', tuple(
            n for n in CANONICAL_JOINTS if not determined[JOINT_INDEX[n]]
            and n not in self.neutral))

    @property
    def undetermined(self) -> tuple:
        """The joints this layout cannot determine and ``neutral`` does not name."""
        return self._undetermined

    def check_determined(self) -> None:
        """Raise JointError naming the undetermined joints that are not neutral, if any."""
        missing = self.undetermined
        if missing:
            raise JointError(f'layout {self.layout} cannot determine {list(missing)}; name '
                             'them neutral to publish them as 0')


def keypoint_angles_deg(points_m, options: KeypointOptions) -> np.ndarray:
    """Canonical joint angles of m frames of keypoints.

    One frame is computed on floats, a batch on numpy rows, :data:`CHUNK_FRAMES` frames at a
    time; both run the same code and give the same bits.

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
    points = check_points(points_m, options._plan)
    if len(points) == 1:
        return _angles_deg(points, options, None)
    out = np.empty((len(points), NUM_JOINTS))
    for start in range(0, len(points), CHUNK_FRAMES):
        chunk = points[start:start + CHUNK_FRAMES]
        try:
            _angles_deg(chunk, options, out[start:start + len(chunk)])
        except KeypointError as error:
            if error.frame is None:
                raise
            raise KeypointError(error.kind, error.reason, frame=start + error.frame) from None
    return out


def _angles_deg(points: np.ndarray, options: KeypointOptions, out) -> np.ndarray:
    """The angles of one frame (``out`` None) or of a chunk of frames into ``out``."""
    xp, body = segment_vectors(points, options._plan, options.up_axis, one_frame=out is None)
    if out is None:
        # Floats raise no warnings (and numpy's errstate costs more than the frame).
        values = angles_rad(xp, body, options.anatomy)
    else:
        with np.errstate(invalid='ignore', divide='ignore'):
            values = angles_rad(xp, body, options.anatomy)
    for index in options._neutral_index:
        values[index] = None
    return angles_deg_array(values, None if out is None else len(out), out)
