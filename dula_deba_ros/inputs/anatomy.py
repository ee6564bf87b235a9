"""Anatomical joint angles from body-segment geometry: the one definition of each canonical joint.

Every source that sees the body's segments (an Xsens MVNX file, the live MVN stream, 3D
keypoints) describes them as a :class:`BodyGeometry` and gets its 22 canonical angles here, so
each joint has one definition whatever the sensor (spec section 1).

Frames. Every vector and frame is in one global frame with z up (any heading). A segment frame
is a rotation matrix whose columns are the segment's anatomical axes (x anterior, y left, z up)
expressed in the global frame, *as they are in the neutral posture* (standing, arms hanging,
palms facing the thighs): in that posture every segment frame equals the trunk's. Long axes
point from the proximal joint to the distal one (shoulder to elbow, elbow to wrist, hip to knee,
knee to ankle), unit length.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np


@dataclass(frozen=True)
class SideGeometry:
    """One side's limb segments, m frames.

    Attributes:
        upper_arm_axis: Shoulder to elbow, shape (m, 3), unit.
        forearm_axis: Elbow to wrist, shape (m, 3), unit.
        thigh_axis: Hip to knee, shape (m, 3), unit.
        shank_axis: Knee to ankle, shape (m, 3), unit.
        upper_arm_frame: The upper-arm segment's frame as its sensor reports it, shape (m, 3, 3),
            or None: its twist about the long axis sets the humeral rotation where the elbow
            is straight (where the elbow is flexed, the arm's plane sets it).
        forearm_frame: The forearm's frame, shape (m, 3, 3), or None: its twist about the
            forearm's long axis sets the pronation; wrist angles are the hand in this frame.
        hand_frame: The hand's frame, shape (m, 3, 3), or None (no wrist angles).
    """

    upper_arm_axis: np.ndarray
    forearm_axis: np.ndarray
    thigh_axis: np.ndarray
    shank_axis: np.ndarray
    upper_arm_frame: Optional[np.ndarray] = None
    forearm_frame: Optional[np.ndarray] = None
    hand_frame: Optional[np.ndarray] = None


@dataclass(frozen=True)
class BodyGeometry:
    """The segments of a body, m frames, in one global frame with z up (module docstring).

    Attributes:
        trunk_frame: The thorax (Xsens T8, or from shoulders and hips), shape (m, 3, 3).
        right: The right side's limbs.
        left: The left side's limbs.
        pelvis_frame: The pelvis, shape (m, 3, 3), or None: trunk rotation is the trunk's twist
            relative to it (undetermined without it).
        head_frame: The head, shape (m, 3, 3), or None.
        head_axis: Where ``head_frame`` is None: neck base to head, shape (m, 3), unit, or None
            (neck flexion and lateral bend from it; neck rotation undetermined).
    """

    trunk_frame: np.ndarray
    right: SideGeometry
    left: SideGeometry
    pelvis_frame: Optional[np.ndarray] = None
    head_frame: Optional[np.ndarray] = None
    head_axis: Optional[np.ndarray] = None
