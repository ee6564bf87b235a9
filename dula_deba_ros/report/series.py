"""Bounded summaries of per-frame series for plots: min/max envelopes and level tallies.

A recording of any length is plotted from at most ``max_points`` buckets of consecutive frames
per series: each bucket keeps the minimum, maximum and mean of its frames, so a spike of one
frame still shows in the envelope. Buckets start one frame wide and double in width (pairs
merged) whenever there would be more than ``max_points``; memory is O(max_points).
"""
from typing import Mapping, Sequence

import numpy as np

from dula_deba_ros.exceptions import ConfigError

# Score deviations (rounded surrogate - exact) are tallied with this offset (REBA spans 1..15).
DEVIATION_OFFSET = 15


class Envelope:
    """Min, max and mean of several series over buckets of consecutive frames.

    Args:
        names: The series, in the column order of :meth:`add`'s ``values``.
        max_points: Most buckets kept (at least 2).
    """

    def __init__(self, names: Sequence[str], max_points: int = 5000):
        """Start with no frames and one-frame buckets."""
        if int(max_points) < 2:
            raise ConfigError(f'max_points must be at least 2, got {max_points}')
        self.names = tuple(names)
        self.max_points = int(max_points)
        self.width = 1
        width = len(self.names)
        self._ids = np.zeros(0, dtype=np.int64)
        self._count = np.zeros(0, dtype=np.int64)
        self._time_sum = np.zeros(0)
        self._min = np.zeros((0, width))
        self._max = np.zeros((0, width))
        self._sum = np.zeros((0, width))

    def add(self, start: int, time_s: np.ndarray, values: np.ndarray):
        """Add consecutive frames.

        Args:
            start: 0-based frame number of the first row; chunks come in order.
            time_s: Times, shape (m,), seconds.
            values: Shape (m, n_series), in the order of ``names``.
        """
        values = np.asarray(values, dtype=float)
        if len(time_s) == 0:
            return
        ids = (start + np.arange(len(time_s))) // self.width
        self._append(ids, np.ones(len(ids), dtype=np.int64), np.asarray(time_s, float),
                     values, values, values)
        while len(self._ids) > self.max_points:
            self.width *= 2
            self._ids //= 2
            # Merge neighbouring entries of one bucket id (ids are non-decreasing).
            merged = _merged(*(getattr(self, name) for name in self._FIELDS))
            for name, part in zip(self._FIELDS, merged):
                setattr(self, name, part)

    _FIELDS = ('_ids', '_count', '_time_sum', '_min', '_max', '_sum')

    def _append(self, ids, count, time_sum, low, high, total):
        """Add entries (ids non-decreasing, from the last kept bucket's on) and merge them.

        Only the last kept bucket can share an id with the new entries, so it and they are
        merged apart from the rest (the same sums, in the same order, as merging all).
        """
        kept = len(self._ids)
        keep = kept - 1 if kept and ids[0] == self._ids[-1] else kept
        merged = _merged(*(np.concatenate([getattr(self, name)[keep:], new])
                           for name, new in zip(self._FIELDS,
                                                (ids, count, time_sum, low, high, total))))
        for name, part in zip(self._FIELDS, merged):
            setattr(self, name, np.concatenate([getattr(self, name)[:keep], part]))

    def __len__(self) -> int:
        """Return the number of buckets."""
        return len(self._ids)

    def series(self) -> Mapping[str, np.ndarray]:
        """Return ``time_s`` (mean time of each bucket) and ``{name}_min/_max/_mean``."""
        out = {'time_s': self._time_sum / np.maximum(self._count, 1)}
        mean = self._sum / np.maximum(self._count, 1)[:, None]
        for j, name in enumerate(self.names):
            out[f'{name}_min'] = self._min[:, j]
            out[f'{name}_max'] = self._max[:, j]
            out[f'{name}_mean'] = mean[:, j]
        return out


def _merged(ids, count, time_sum, low, high, total) -> tuple:
    """Entries of one bucket id (ids non-decreasing) merged: counts and sums added in order."""
    if len(ids) < 2 or np.all(np.diff(ids) > 0):
        return ids, count, time_sum, low, high, total
    starts = np.flatnonzero(np.r_[True, np.diff(ids) != 0])
    return (ids[starts], np.add.reduceat(count, starts), np.add.reduceat(time_sum, starts),
            np.minimum.reduceat(low, starts, axis=0), np.maximum.reduceat(high, starts, axis=0),
            np.add.reduceat(total, starts, axis=0))


class Tally:
    """Counts of small non-negative integers (levels, score deviations), by name.

    Args:
        sizes: Name to the number of values counted (``0 .. size - 1``).
    """

    def __init__(self, sizes: Mapping[str, int]):
        """Start with zero counts."""
        self.counts = {name: np.zeros(int(size), dtype=np.int64) for name, size in sizes.items()}

    def add(self, name: str, values: np.ndarray):
        """Count ``values`` (ints in ``0 .. size - 1``) under ``name``."""
        size = len(self.counts[name])
        self.counts[name] += np.bincount(np.asarray(values, dtype=np.int64).ravel(),
                                         minlength=size)[:size]
