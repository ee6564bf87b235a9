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
below the worst are never differentiated. The recording is cut into blocks of ``block``
frames (frame numbers ``k * block`` up to the next), whatever chunks it arrives in; of a
block's frames within one point of the highest score seen up to the block's end, at most
``max_rows`` evenly spaced frames are differentiated (neighbouring frames of a 60-240 Hz
recording are nearly the same posture), which bounds the cost to a fraction of the forward
passes. The chosen frames wait until ``batch_rows`` of them are there (or the recording
ends) and are differentiated in one batch: one pass over many rows costs little more than
over a few. So the ranking does not depend on how the recording is chunked.
"""
from dataclasses import dataclass
from typing import Optional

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
# Frames per block, and most frames of one block differentiated (see the module docstring).
BLOCK = 4096
MAX_ROWS = 128
# Chosen frames differentiated together.
BATCH_ROWS = 2048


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


class _Rows:
    """Frames kept for later: postures, exact scores and task parameters, in frame order."""

    def __init__(self):
        self.angles, self.scores, self.tasks = [], [], []

    def __len__(self) -> int:
        return sum(len(s) for s in self.scores)

    def add(self, angles_deg, scores, task: TaskParameters):
        if len(scores):
            self.angles.append(angles_deg)
            self.scores.append(scores)
            self.tasks.append(task)

    def take(self, keep: Optional[np.ndarray] = None) -> '_Rows':
        """The rows (or the ``keep`` of them, indices in order) as one run per task; empty."""
        out = _Rows()
        offset = 0
        for angles, scores, task in zip(self.angles, self.scores, self.tasks):
            n = len(scores)
            if keep is None:
                out.add(angles, scores, task)
            else:
                rows = keep[(keep >= offset) & (keep < offset + n)] - offset
                out.add(angles[rows], scores[rows], task.rows(rows, n))
            offset += n
        self.angles, self.scores, self.tasks = [], [], []
        return out.merged()

    def merged(self) -> '_Rows':
        """Neighbouring runs with the same scalar task parameters joined."""
        out = _Rows()
        for angles, scores, task in zip(self.angles, self.scores, self.tasks):
            # Same parameters, none per frame (as_dict holds a list where one is).
            if (out.tasks and not task.array_fields
                    and out.tasks[-1].as_dict() == task.as_dict()):
                out.angles[-1] = np.concatenate([out.angles[-1], angles])
                out.scores[-1] = np.concatenate([out.scores[-1], scores])
            else:
                out.add(angles, scores, task)
        return out


class GradientRanking:
    """Accumulates scaled gradients of one surrogate over the high-scoring frames.

    Args:
        surrogate: A :class:`~dula_deba_ros.surrogates.model.Surrogate`.
        max_rows: Most frames differentiated per block (evenly spaced among the high ones).
        block: Frames per block.
        batch_rows: Chosen frames differentiated together.
    """

    def __init__(self, surrogate, max_rows: int = MAX_ROWS, block: int = BLOCK,
                 batch_rows: int = BATCH_ROWS):
        """Start with no frames."""
        self.surrogate = surrogate
        self.max_rows = int(max_rows)
        self.block = int(block)
        self.batch_rows = int(batch_rows)
        self.highest = 0
        shape = (MAX_SCORE, NUM_JOINTS)
        self.count = np.zeros(MAX_SCORE, dtype=np.int64)
        self.abs_sum = np.zeros(shape)
        self.signed_sum = np.zeros(shape)
        self.positive = np.zeros(shape, dtype=np.int64)
        self.negative = np.zeros(shape, dtype=np.int64)
        self.angle_sum = np.zeros(shape)
        self.evaluated = 0
        self._frames = 0  # frames added
        self._candidates = _Rows()  # the open block's frames near the highest score so far
        self._chosen = _Rows()  # closed blocks' chosen frames, not yet differentiated

    def add(self, angles_deg: np.ndarray, task: TaskParameters, exact_score: np.ndarray):
        """Add the next frames of the recording.

        Args:
            angles_deg: Postures, shape (m, 22), degrees.
            task: Task parameters of the frames (scalars or arrays of shape (m,)).
            exact_score: RULA or REBA score of each frame, shape (m,), int.
        """
        exact_score = np.asarray(exact_score, dtype=np.int64)
        m = len(exact_score)
        at = 0
        while at < m:
            # The rows up to the open block's end.
            stop = min(m, at + self.block - self._frames % self.block)
            scores = exact_score[at:stop]
            self.highest = max(self.highest, int(scores.max()))
            near = np.flatnonzero(scores >= self.highest - HIGH_MARGIN)
            rows = near + at
            self._candidates.add(angles_deg[rows], scores[near], task.rows(rows, m))
            self._frames += stop - at
            at = stop
            if self._frames % self.block == 0:
                self._close_block()

    def finish(self):
        """Close the open block and differentiate every chosen frame (no more frames come)."""
        self._close_block()
        self._differentiate()

    def _close_block(self):
        """Choose the open block's frames to differentiate."""
        candidates = self._candidates
        if not len(candidates):
            return
        scores = np.concatenate(candidates.scores)
        rows = np.flatnonzero(scores >= self.highest - HIGH_MARGIN)
        if len(rows) > self.max_rows:
            # Evenly spaced: neighbouring frames of a recording have nearly equal gradients.
            rows = rows[np.linspace(0, len(rows) - 1, self.max_rows).round().astype(int)]
        chosen = candidates.take(rows)
        for angles, scores, task in zip(chosen.angles, chosen.scores, chosen.tasks):
            self._chosen.add(angles, scores, task)
        if len(self._chosen) >= self.batch_rows:
            self._differentiate()

    def _differentiate(self):
        """Differentiate the chosen frames and accumulate their scaled gradients."""
        chosen = self._chosen.take()
        for angles_deg, exact_score, task in zip(chosen.angles, chosen.scores, chosen.tasks):
            result = self.surrogate.evaluate(np.deg2rad(angles_deg), task, gradient='worse')
            scaled = result.gradient * TYPICAL_RANGE_RAD
            score = np.minimum(exact_score, MAX_SCORE - 1)
            np.add.at(self.count, score, 1)
            np.add.at(self.abs_sum, score, np.abs(scaled))
            np.add.at(self.signed_sum, score, scaled)
            # As int64: numpy's fast path of add.at wants the operand in the target's type.
            np.add.at(self.positive, score, (scaled > 0).astype(np.int64))
            np.add.at(self.negative, score, (scaled < 0).astype(np.int64))
            np.add.at(self.angle_sum, score, angles_deg)
            self.evaluated += len(exact_score)

    def high_scores(self) -> tuple[int, ...]:
        """The exact scores the ranking averages over (the two highest present)."""
        self.finish()
        present = [s for s in range(MAX_SCORE) if self.count[s] and s >= self.highest
                   - HIGH_MARGIN]
        return tuple(present)

    def frames(self) -> int:
        """Number of frames the ranking averages over."""
        scores = list(self.high_scores())
        return int(self.count[scores].sum()) if scores else 0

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
