"""The human as a stick figure coloured by risk; no ROS.

Frame convention (one for every marker of the package): the human model's world frame of
:mod:`dula_deba_ros.kinematics.human`, x forward, y left, z up (REP 103), the floor at z = 0
under the pelvis; the KUKA bases are placed in the same frame by the teleoperation cell.

Segments join two frames of the human model (:data:`SEGMENTS`); each belongs to one body part
scored by RULA and REBA (trunk, neck, legs, and per side upper arm, lower arm, wrist). A part's
colour comes from its part score's *share*: how far the score is from the part's lowest score
toward its highest, ``(score - low) / (high - low)`` in 0..1 (:data:`PART_RANGES`, the worksheet
steps' ranges), binned into :data:`RISK_COLORS`: green below 1/4, yellow below 1/2, orange below
3/4, red from 3/4 (e.g. a RULA upper arm of 5 or 6 is red, 3 yellow, 4 orange).
"""
from dataclasses import dataclass

import numpy as np

from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel

# (segment, body part, side or '' for an axial part, start frame, end frame).
_AXIAL_SEGMENTS = (
    ('lower_trunk', 'trunk', '', 'middle_pelvis', 'middle_thorax'),
    ('upper_trunk', 'trunk', '', 'middle_thorax', 'middle_head'),
    ('head', 'neck', '', 'middle_head', 'head_center'),
)
_SIDE_SEGMENTS = (
    ('clavicle', 'trunk', 'middle_head', 'upperarm'),
    ('upper_arm', 'upper_arm', 'upperarm', 'lowerarm'),
    ('lower_arm', 'lower_arm', 'lowerarm', 'hand'),
    ('hand', 'wrist', 'hand', 'palm'),
    ('hip', 'legs', 'middle_pelvis', 'upperleg'),
    ('thigh', 'legs', 'upperleg', 'lowerleg'),
    ('shank', 'legs', 'lowerleg', 'foot'),
)
SEGMENTS = _AXIAL_SEGMENTS + tuple(
    (f'{side}_{name}', part, side, start if start.startswith('middle') else f'{side}_{start}',
     f'{side}_{end}')
    for side in SIDES for name, part, start, end in _SIDE_SEGMENTS)
SEGMENT_NAMES = tuple(segment[0] for segment in SEGMENTS)
PARTS = ('trunk', 'neck', 'legs', 'upper_arm', 'lower_arm', 'wrist')

# (lowest, highest) part score: RULA steps 1-3, 9-11; REBA steps 1-3, 7-9 (spec sections 3-4).
PART_RANGES = {
    'rula': {'upper_arm': (1, 6), 'lower_arm': (1, 3), 'wrist': (1, 4), 'neck': (1, 6),
             'trunk': (1, 6), 'legs': (1, 2)},
    'reba': {'upper_arm': (1, 6), 'lower_arm': (1, 2), 'wrist': (1, 3), 'neck': (1, 3),
             'trunk': (1, 5), 'legs': (1, 4)},
}
# Risk colours, RGBA in 0..1: green, yellow, orange, red; share edges between them.
RISK_COLORS = ((0.18, 0.70, 0.25, 1.0), (0.95, 0.85, 0.10, 1.0), (1.0, 0.55, 0.0, 1.0),
               (0.85, 0.10, 0.10, 1.0))
RISK_NAMES = ('green', 'yellow', 'orange', 'red')
SHARE_EDGES = (0.25, 0.5, 0.75)


def part_share(method: str, part: str, score) -> np.ndarray:
    """Share of a part score between its lowest and its highest, 0..1.

    Args:
        method: ``'rula'`` or ``'reba'``.
        part: One of :data:`PARTS`.
        score: Part scores, any shape; out-of-range values are clipped.

    Raises:
        ConfigError: Unknown method or part.
    """
    if method not in PART_RANGES or part not in PART_RANGES[method]:
        raise ConfigError(f'no part range for method {method!r}, part {part!r}; methods '
                          f'{tuple(PART_RANGES)}, parts {PARTS}')
    low, high = PART_RANGES[method][part]
    return np.clip((np.asarray(score, dtype=float) - low) / (high - low), 0.0, 1.0)


def risk_index(share) -> np.ndarray:
    """Index into :data:`RISK_COLORS` of shares (0..1), same shape, int."""
    return np.searchsorted(SHARE_EDGES, np.asarray(share, dtype=float), side='right')


def segment_parts(part_scores: dict, method: str) -> tuple:
    """Risk index of every segment from the part scores of both sides.

    Args:
        part_scores: ``'<side>.<part>'`` (e.g. ``'right.upper_arm'``) to a part score; the
            keys of the monitor's assessment statuses. Axial parts are read from the right
            side's keys (RULA group B and REBA group A do not depend on the side).
        method: ``'rula'`` or ``'reba'``.

    Returns:
        ``(risk, share)``: per segment of :data:`SEGMENTS`, the risk index (0..3) and the share
        (0..1); -1 and NaN where the part score is missing.

    Raises:
        ConfigError: Unknown method.
    """
    keys = [(f'{side or SIDES[0]}.{part}', part) for _, part, side, _, _ in SEGMENTS]
    share = tuple(float(part_share(method, part, float(part_scores[key])))
                  if key in part_scores else float('nan') for key, part in keys)
    return tuple(-1 if np.isnan(value) else int(risk_index(value)) for value in share), share


@dataclass(frozen=True)
class Figure:
    """A stick figure of one posture.

    Attributes:
        start_m: Segment start points, shape (s, 3), world frame, m (:data:`SEGMENTS` order).
        end_m: Segment end points, shape (s, 3), m.
        head_top_m: A point just above the head, shape (3,), m (where the text goes).
    """

    start_m: np.ndarray
    end_m: np.ndarray
    head_top_m: np.ndarray


class SkeletonModel:
    """Forward kinematics of the segments' frames; reuse one per node (not thread safe).

    Args:
        human: The human model (its height sets the figure's size).
    """

    def __init__(self, human: HumanModel):
        """Keep the frames of every segment (the model checks them at each call)."""
        self.human = human
        self._frames = sorted({f for seg in SEGMENTS for f in seg[3:]})

    def figure(self, angles_rad: np.ndarray) -> Figure:
        """Return the stick figure of one canonical posture, shape (22,), radians."""
        placements = self.human.forward_kinematics(angles_rad, self._frames)
        where = {name: placement[:3, 3] for name, placement in placements.items()}
        head_top = where['head_center'] + np.array([0.0, 0.0, 0.25 * self.human.scale])
        return Figure(start_m=np.array([where[seg[3]] for seg in SEGMENTS]),
                      end_m=np.array([where[seg[4]] for seg in SEGMENTS]), head_top_m=head_top)
