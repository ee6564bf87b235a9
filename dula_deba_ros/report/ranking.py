"""Which joints the surrogate's gradient says to change first, over a recording's worst frames.

Each joint's gradient (score per radian, the steering gradient of
:class:`~dula_deba_ros.surrogates.model.Surrogate`, of the worse side) is scaled by its
typical range, the width of the spec's range of motion in radians, so a wrist and a trunk
compare fairly: ``|gradient| * range`` is the score change a move across the whole range would
give, to first order; the report shows it per 10 % of the range. Joints are ranked by its mean
over the frames with high exact scores; the direction that lowers the score is the opposite
of the mean gradient's sign, and ``agreement`` is the share of frames whose gradient agrees.

"High" means the two highest exact scores of the recording. Streaming, the gradient is only
computed for frames within one point of the highest score seen so far: the running maximum
only grows, so every frame at the final two highest scores is among them, and frames far
below the worst are never differentiated. Of those, at most ``max_rows`` evenly spaced frames
per chunk are differentiated (neighbouring frames of a 60-240 Hz recording are nearly the
same posture), which bounds the cost to a fraction of the forward passes.
"""
from dataclasses import dataclass

import numpy as np

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG, NUM_JOINTS)
from dula_deba_ros.ergonomics.task import TaskParameters

TYPICAL_RANGE_RAD = np.deg2rad(np.array(
    [DEFAULT_RANGE_OF_MOTION_DEG[n][1] - DEFAULT_RANGE_OF_MOTION_DEG[n][0]
     for n in CANONICAL_JOINTS]))
# Exact scores counted as high: the highest and the ones below it within this margin.
HIGH_MARGIN = 1
MAX_SCORE = 16
# Most frames of one chunk differentiated (see the module docstring).
MAX_ROWS = 128


@dataclass(frozen=True)
class JointAdvice:
    """One joint's place in the ranking.

    Attributes:
        joint: Canonical joint name.
        per_tenth_range: Mean ``|gradient| * range / 10``: score change per 10 % of the range.
        direction: ``'decrease'`` or ``'increase'`` the angle to lower the score.
        agreement: Share of the frames whose gradient points the same way, 0..1.
        mean_angle_deg: The joint's mean angle over those frames, degrees.
        typical_range_deg: The range the gradient was scaled by, degrees.
    """

    joint: str
    per_tenth_range: float
    direction: str
    agreement: float
    mean_angle_deg: float
    typical_range_deg: float


class GradientRanking:
    """Accumulates scaled gradients of one surrogate over the high-scoring frames.

    Args:
        surrogate: A :class:`~dula_deba_ros.surrogates.model.Surrogate`.
        max_rows: Most frames differentiated per :meth:`add` call (evenly spaced among the
            high ones).
    """

    def __init__(self, surrogate, max_rows: int = MAX_ROWS):
        """Start with no frames."""
        self.surrogate = surrogate
        self.max_rows = int(max_rows)
        self.high_frames = 0
        self.highest = 0
        shape = (MAX_SCORE, NUM_JOINTS)
        self.count = np.zeros(MAX_SCORE, dtype=np.int64)
        self.abs_sum = np.zeros(shape)
        self.signed_sum = np.zeros(shape)
        self.positive = np.zeros(shape, dtype=np.int64)
        self.negative = np.zeros(shape, dtype=np.int64)
        self.angle_sum = np.zeros(shape)
        self.evaluated = 0

    def add(self, angles_deg: np.ndarray, task: TaskParameters, exact_score: np.ndarray):
        """Differentiate the frames near the highest exact score so far and accumulate.

        Args:
            angles_deg: Postures, shape (m, 22), degrees.
            task: Task parameters of the frames (scalars or arrays of shape (m,)).
            exact_score: RULA or REBA score of each frame, shape (m,), int.
        """
        exact_score = np.asarray(exact_score, dtype=np.int64)
        if len(exact_score) == 0:
            return
        self.highest = max(self.highest, int(exact_score.max()))
        rows = np.flatnonzero(exact_score >= self.highest - HIGH_MARGIN)
        self.high_frames += len(rows)
        if len(rows) > self.max_rows:
            # Evenly spaced: neighbouring frames of a recording have nearly equal gradients.
            rows = rows[np.linspace(0, len(rows) - 1, self.max_rows).round().astype(int)]
        result = self.surrogate.evaluate(np.deg2rad(angles_deg[rows]),
                                         task.rows(rows, len(exact_score)))
        scaled = result.gradient * TYPICAL_RANGE_RAD
        score = np.minimum(exact_score[rows], MAX_SCORE - 1)
        np.add.at(self.count, score, 1)
        np.add.at(self.abs_sum, score, np.abs(scaled))
        np.add.at(self.signed_sum, score, scaled)
        np.add.at(self.positive, score, scaled > 0)
        np.add.at(self.negative, score, scaled < 0)
        np.add.at(self.angle_sum, score, angles_deg[rows])
        self.evaluated += len(rows)

    def high_scores(self) -> tuple[int, ...]:
        """The exact scores the ranking averages over (the two highest present)."""
        present = [s for s in range(MAX_SCORE) if self.count[s] and s >= self.highest
                   - HIGH_MARGIN]
        return tuple(present)

    def frames(self) -> int:
        """Number of frames the ranking averages over."""
        return int(self.count[list(self.high_scores())].sum()) if self.high_scores() else 0

    def ranking(self) -> tuple[JointAdvice, ...]:
        """Return every joint, the one to change first first."""
        scores = list(self.high_scores())
        n = self.frames()
        if n == 0:
            return ()
        abs_mean = self.abs_sum[scores].sum(axis=0) / n
        signed = self.signed_sum[scores].sum(axis=0)
        positive = self.positive[scores].sum(axis=0) / n
        negative = self.negative[scores].sum(axis=0) / n
        angle = self.angle_sum[scores].sum(axis=0) / n
        advice = [JointAdvice(
            joint=name, per_tenth_range=float(abs_mean[j] / 10),
            direction='decrease' if signed[j] > 0 else 'increase',
            agreement=float(positive[j] if signed[j] > 0 else negative[j]),
            mean_angle_deg=float(angle[j]),
            typical_range_deg=float(np.rad2deg(TYPICAL_RANGE_RAD[j])))
            for j, name in enumerate(CANONICAL_JOINTS)]
        return tuple(sorted(advice, key=lambda a: -a.per_tenth_range))
