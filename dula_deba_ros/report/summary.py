"""The report's summaries as plain JSON-able values (``summary.json``, and the HTML's tables)."""
from dataclasses import asdict

import numpy as np

from dula_deba_ros.ergonomics.bands import REBA_RISK_LEVELS, RULA_ACTION_LEVELS
from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.report.series import DEVIATION_OFFSET

LEVEL_NAMES = {'rula': RULA_ACTION_LEVELS, 'reba': REBA_RISK_LEVELS,
               'dula': RULA_ACTION_LEVELS, 'deba': REBA_RISK_LEVELS}


def _levels(counts: np.ndarray, names: dict, frames: int, period_s: float) -> list:
    return [{'level': level, 'name': name, 'frames': int(counts[level]),
             'seconds': float(counts[level] * period_s),
             'share': float(counts[level] / frames) if frames else 0.0}
            for level, name in names.items()]


def _deviation(counts: np.ndarray, offset: int) -> dict:
    total = int(counts.sum())
    values = np.arange(len(counts)) - offset
    return {
        'counts': {int(v): int(c) for v, c in zip(values, counts) if c},
        'exact_share': float(counts[offset] / total) if total else 0.0,
        'within_one_share': float(counts[offset - 1:offset + 2].sum() / total) if total else 0.0,
        'mean': float((values * counts).sum() / total) if total else 0.0,
    }


def moment_dict(moment) -> dict:
    """A :class:`~dula_deba_ros.report.moments.Moment` as JSON-able values."""
    values = asdict(moment)
    values['angles_deg'] = dict(zip(CANONICAL_JOINTS, np.round(moment.angles_deg, 2).tolist()))
    return values


def summary_dict(acc, *, path: str, kind: str, neutral, options) -> dict:
    """Return the summaries of a finished :class:`~dula_deba_ros.report.build.Accumulators`.

    Args:
        acc: The accumulators after the last chunk.
        path: The recording.
        kind: Its kind.
        neutral: The joints read at 0.
        options: The ReportOptions.
    """
    frames = acc.frames
    duration_s = (acc.last_time_s or 0.0) if frames else 0.0
    period_s = duration_s / (frames - 1) if frames > 1 else 0.0
    counts = acc.tally.counts
    methods = {}
    for name in ('rula', 'reba', 'dula', 'deba'):
        scores = counts[f'{name}_score']
        present = np.flatnonzero(scores)
        entry = {
            'mean': acc.sums[name] / frames if frames else 0.0,
            'max': int(present.max()) if len(present) else 0,
            'score_counts': {int(s): int(scores[s]) for s in present},
            'levels': _levels(counts[f'{name}_level'], LEVEL_NAMES[name], frames, period_s),
        }
        if name in ('dula', 'deba'):
            entry['deviation'] = {side.lstrip('_') or 'worse': _deviation(
                counts[f'{name}_deviation{side}'], DEVIATION_OFFSET)
                for side in ('', '_right', '_left')}
        methods[name] = entry
    rankings = {}
    for name, ranking in acc.ranking.items():
        rankings[name] = {
            'high_scores': list(ranking.high_scores()), 'frames': ranking.frames(),
            'frames_differentiated': ranking.evaluated,
            'joints': [asdict(a) for a in ranking.ranking()]}
    surrogate_thresholds = {name: r.surrogate.thresholds.as_dict()
                            for name, r in acc.ranking.items()}
    return {
        'source': path, 'kind': kind, 'title': options.title,
        'frames': frames, 'duration_s': duration_s, 'frame_period_s': period_s,
        'start_time_s': acc.start_time_s,
        'task': TaskParameters.from_mapping(dict(options.task)).as_dict(),
        'task_columns': sorted(acc.task_columns),
        'thresholds': options.thresholds.as_dict(),
        'surrogates_share_thresholds': all(
            t == options.thresholds.as_dict() for t in surrogate_thresholds.values()),
        'neutral': list(neutral),
        'methods': methods,
        'worst_moments': {name: [moment_dict(m) for m in worst.worst()]
                          for name, worst in acc.moments.items()},
        'joints_to_change': rankings,
        'range_of_motion': {
            'frames_outside': acc.outside_frames,
            'joints': {n: int(c) for n, c in zip(CANONICAL_JOINTS, acc.outside) if c}},
        'plot': {'points': len(acc.envelope), 'frames_per_point': acc.envelope.width,
                 'max_points': options.max_points},
    }
