"""The worst moments of a recording: the highest-scoring frame of each time window, streamed.

The recording is cut into windows of ``window_s`` seconds; each window's worst frame (highest
exact score, ties broken by the continuous surrogate, then by the earlier frame) is one
"moment", so a long bad posture is reported once, not as many neighbouring frames. Only the
``count`` worst windows seen so far, plus the open one, are kept.
"""
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from dula_deba_ros.ergonomics.joints import SIDES
from dula_deba_ros.exceptions import ConfigError


@dataclass(frozen=True)
class Moment:
    """One worst frame of a window.

    Attributes:
        frame: 0-based frame number.
        time_s: Seconds from the first frame.
        score: The exact score (RULA grand score or REBA score) of the worse side.
        side: ``'right'`` or ``'left'``, the worse side.
        level: RULA action level or REBA risk level of ``score``.
        surrogate: The continuous surrogate (DULA or DEBA) of the worse side.
        surrogate_rounded: The rounded surrogate.
        parts: Part name to the worse side's part score (worksheet order).
        angles_deg: The posture, shape (22,), degrees.
    """

    frame: int
    time_s: float
    score: int
    side: str
    level: int
    surrogate: float
    surrogate_rounded: int
    parts: Mapping[str, int]
    angles_deg: np.ndarray

    def key(self) -> tuple:
        """Sort key, larger is worse: score, surrogate, earlier frame."""
        return (self.score, self.surrogate, -self.frame)


class WorstMoments:
    """Keeps the worst frame of each window and the ``count`` worst windows.

    Args:
        parts: The method's part names (``RULA_PARTS`` or ``REBA_PARTS``).
        level_of: Function from scores to levels (vectorized).
        count: Moments kept.
        window_s: Window length, seconds.
    """

    def __init__(self, parts: Sequence[str], level_of, count: int = 5, window_s: float = 1.0):
        """Start empty."""
        if int(count) < 1 or not window_s > 0:
            raise ConfigError(f'need count >= 1 and window_s > 0, got {count}, {window_s}')
        self.parts, self.level_of = tuple(parts), level_of
        self.count, self.window_s = int(count), float(window_s)
        self._best = {}

    def add(self, start: int, time_s: np.ndarray, exact, surrogate, angles_deg: np.ndarray):
        """Add consecutive frames.

        Args:
            start: 0-based frame number of the first row.
            time_s: Seconds from the first frame, shape (m,).
            exact: The RulaResult or RebaResult of the frames (arrays of shape (m,)).
            surrogate: The SurrogateResult of the frames.
            angles_deg: Postures, shape (m, 22), degrees.
        """
        score = np.asarray(exact.score)
        windows = np.floor(np.asarray(time_s) / self.window_s).astype(np.int64)
        # Rows sorted by window, then score, then surrogate, then earlier frame last.
        order = np.lexsort((-np.arange(len(score)), surrogate.value, score, windows))
        rows = order[np.r_[np.diff(windows[order]) != 0, True]]
        if len(rows) > self.count:
            # A window not among this chunk's ``count`` worst has ``count`` worse ones.
            rank = np.lexsort((-rows, surrogate.value[rows], score[rows]))[::-1]
            rows = rows[rank[:self.count]]
        for row in rows:
            window = int(windows[row])
            side = SIDES[int(exact.worse_side[row])]
            scores = exact.side(side)
            moment = Moment(
                frame=start + int(row), time_s=float(time_s[row]), score=int(score[row]),
                side=side, level=int(self.level_of(score[row])),
                surrogate=float(surrogate.value[row]),
                surrogate_rounded=int(surrogate.rounded[row]),
                parts={part: int(getattr(scores, part)[row]) for part in self.parts},
                angles_deg=np.array(angles_deg[row], dtype=float))
            old = self._best.get(window)
            if old is None or moment.key() > old.key():
                self._best[window] = moment
        if len(self._best) > 4 * self.count:
            # Keep the ``count`` worst windows and the open one (the chunk's last).
            ranked = sorted(self._best, key=lambda w: self._best[w].key(), reverse=True)
            keep = set(ranked[:self.count]) | {int(windows[-1])}
            self._best = {w: m for w, m in self._best.items() if w in keep}

    def worst(self) -> tuple[Moment, ...]:
        """Return the ``count`` worst moments, worst first."""
        return tuple(sorted(self._best.values(), key=Moment.key, reverse=True)[:self.count])
