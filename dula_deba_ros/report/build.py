"""The report pipeline: stream a recording, score every frame four ways, keep bounded summaries.

For each chunk of frames (:mod:`~dula_deba_ros.inputs.sources`): exact RULA and REBA, DULA and
DEBA (values only, both sides), one ``frames.csv`` row per frame, then the summaries the HTML
report is drawn from: min/max envelopes of the score series, level and deviation tallies, the
worst moments, the gradient ranking over the worst frames and the range-of-motion counts. None
of them grows with the recording's length, so neither does memory.
"""
import csv
from dataclasses import dataclass, field
import json
import logging
import pathlib
import time
from typing import Iterable, Mapping, Optional

import numpy as np

from dula_deba_ros.ergonomics.bands import reba_risk_level, rula_action_level
from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, RangeOfMotion
from dula_deba_ros.ergonomics.reba import reba, REBA_PARTS
from dula_deba_ros.ergonomics.rula import rula, RULA_PARTS
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.sources import iter_recording, recording_kind, SourceOptions
from dula_deba_ros.report.frames_csv import FRAME_COLUMNS, frame_columns
from dula_deba_ros.report.moments import WorstMoments
from dula_deba_ros.report.ranking import GradientRanking
from dula_deba_ros.report.score_table import atomic_open, PART_COLUMNS
from dula_deba_ros.report.series import DEVIATION_OFFSET, Envelope, Tally
from dula_deba_ros.surrogates.encoding import VALUE_RANGE

_LOG = logging.getLogger(__name__)

# Series kept for the plots (Fig. 7 and 8 of the paper), in Envelope column order.
SERIES = ('rula', 'dula_rounded', 'dula', 'reba', 'deba_rounded', 'deba',
          'dula_deviation', 'deba_deviation')
EXACT_OF = {'dula': 'rula', 'deba': 'reba'}


@dataclass(frozen=True)
class ReportOptions:
    """What the report computes.

    Attributes:
        task: Task parameters for every frame (JSON-like mapping); CSV task columns override.
        task_source: Where ``task`` came from, for errors.
        thresholds: Thresholds of the exact scores (the surrogates keep theirs).
        parts: Write every part score column to ``frames.csv``.
        max_points: Most points per plotted series.
        moments: Worst moments listed per method.
        moment_window_s: One worst moment per window of this many seconds.
        html: Write ``report.html``.
        figures_dir: Also write the report's figures as PNG files there.
        title: Report title; default from the recording's name.
    """

    task: Mapping = field(default_factory=dict)
    task_source: str = 'task parameters'
    thresholds: Thresholds = Thresholds()
    parts: bool = False
    max_points: int = 5000
    moments: int = 5
    moment_window_s: float = 1.0
    html: bool = True
    figures_dir: Optional[str] = None
    title: str = ''


@dataclass(frozen=True)
class ReportResult:
    """What :func:`build_report` wrote.

    Attributes:
        frames: Frames scored.
        frames_csv: The per-frame CSV file.
        html: The HTML report, or None.
        summary_json: ``summary.json``: the summaries as JSON.
        figures: PNG files written to ``figures_dir``.
        wall_s: Wall time, seconds (without loading the surrogates).
        stage_s: Wall time per stage, seconds: ``read`` (parsing the recording), ``exact``
            (RULA, REBA), ``surrogates`` (DULA, DEBA values), ``frames_csv``, ``summaries``,
            ``gradients`` (the ranking's frames), ``html`` (summary, figures, page).
    """

    frames: int
    frames_csv: pathlib.Path
    html: Optional[pathlib.Path]
    summary_json: pathlib.Path
    figures: tuple
    wall_s: float
    stage_s: Mapping = field(default_factory=dict)

    @property
    def streaming_s(self) -> float:
        """Seconds spent streaming the frames (every stage but ``html``)."""
        return sum(s for stage, s in self.stage_s.items() if stage != 'html')


class Accumulators:
    """Everything the report keeps while streaming; memory bounded by its options."""

    def __init__(self, options: ReportOptions, surrogates: Mapping):
        """Start empty; ``surrogates`` maps ``'dula'``/``'deba'`` to a Surrogate."""
        self.envelope = Envelope(SERIES, options.max_points)
        # Per method its levels (0..4) and scores (rounded for the surrogates, 0..15).
        sizes = {f'{name}_{tally}': size for name in ('rula', 'reba', 'dula', 'deba')
                 for tally, size in (('level', 5), ('score', 16))}
        sizes.update({f'{kind}_deviation{side}': 2 * DEVIATION_OFFSET + 1
                      for kind in VALUE_RANGE for side in ('', '_right', '_left')})
        self.tally = Tally(sizes)
        self.moments = {
            'rula': WorstMoments(RULA_PARTS, rula_action_level, options.moments,
                                 options.moment_window_s),
            'reba': WorstMoments(REBA_PARTS, reba_risk_level, options.moments,
                                 options.moment_window_s)}
        self.ranking = {kind: GradientRanking(s) for kind, s in surrogates.items()}
        self.rom = RangeOfMotion.default()
        self.outside = np.zeros(len(CANONICAL_JOINTS), dtype=np.int64)
        self.outside_frames = 0
        self.sums = {name: 0.0 for name in ('rula', 'reba', 'dula', 'deba')}
        self.frames = 0
        self.start_time_s = None
        self.task_columns = set()
        self.last_time_s = None

    def add(self, start, time_s, angles_deg, results: Mapping):
        """Add a scored chunk; ``results`` maps rula, reba, dula, deba to their results."""
        r, b, d, e = (results[k] for k in ('rula', 'reba', 'dula', 'deba'))
        deviation = {'dula': d.rounded - r.score, 'deba': e.rounded - b.score}
        self.envelope.add(start, time_s, np.stack(
            [r.score, d.rounded, d.value, b.score, e.rounded, e.value, deviation['dula'],
             deviation['deba']], axis=-1))
        tally = self.tally
        for name, score, level in (
                ('rula', r.score, r.action_level), ('reba', b.score, b.risk_level),
                ('dula', d.rounded, rula_action_level(d.rounded)),
                ('deba', e.rounded, reba_risk_level(e.rounded))):
            tally.add(f'{name}_score', score)
            tally.add(f'{name}_level', level)
        for kind, result in (('dula', d), ('deba', e)):
            exact = results[EXACT_OF[kind]]
            low, high = VALUE_RANGE[kind]
            tally.add(f'{kind}_deviation', deviation[kind] + DEVIATION_OFFSET)
            for side in ('right', 'left'):
                rounded = np.clip(np.rint(getattr(result, side)), low, high).astype(int)
                tally.add(f'{kind}_deviation_{side}',
                          rounded - exact.side(side).score + DEVIATION_OFFSET)
        self.moments['rula'].add(start, time_s, r, d, angles_deg)
        self.moments['reba'].add(start, time_s, b, e, angles_deg)
        outside = self.rom.violations(angles_deg)
        self.outside += outside.sum(axis=0)
        self.outside_frames += int(outside.any(axis=1).sum())
        for name, values in (('rula', r.score), ('reba', b.score), ('dula', d.value),
                             ('deba', e.value)):
            # In float64: exact for these values, so the mean does not depend on the chunks.
            self.sums[name] += float(np.sum(values, dtype=np.float64))
        self.frames += len(time_s)
        self.last_time_s = float(time_s[-1])


class StageClock:
    """Wall time per stage of the pipeline, seconds (``read``, ``exact``, ...)."""

    def __init__(self):
        """Start the first lap now."""
        self.seconds = {}
        self._last = time.perf_counter()

    def lap(self, stage: str):
        """Add the time since the last lap to ``stage``."""
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._last
        self._last = now


def build_report(path, out_dir, *, source: SourceOptions = SourceOptions(),
                 options: ReportOptions = ReportOptions(), surrogates: Optional[Mapping] = None,
                 kind: Optional[str] = None) -> ReportResult:
    """Score a recording frame by frame and write ``frames.csv``, ``summary.json``, the HTML.

    Args:
        path: An MVNX file, a bag, or a posture CSV file.
        out_dir: Folder for the outputs (created if missing).
        source: How to read the recording (chunk size, topic, neutral joints, progress, ...).
        options: What to compute and write.
        surrogates: ``'dula'`` and ``'deba'`` to a Surrogate; default the shipped models.
        kind: The recording kind; default from the path.

    Returns:
        The files written and the frame count.

    Raises:
        InputFileError: The recording or the task parameters are bad; no ``frames.csv`` is
            left behind.
    """
    kind = kind or recording_kind(path)
    chunks = iter_recording(path, source, kind=kind)
    try:
        return report_chunks(chunks, out_dir, name=str(path), kind=kind,
                             neutral=source.neutral, options=options, surrogates=surrogates)
    finally:
        chunks.close()


def report_chunks(chunks: Iterable, out_dir, *, name: str, kind: str, neutral=(),
                  options: ReportOptions = ReportOptions(),
                  surrogates: Optional[Mapping] = None) -> ReportResult:
    """Score a stream of :class:`~dula_deba_ros.inputs.sources.RecordingChunk` and write the report.

    Args:
        chunks: The recording's chunks, in order (e.g. from
            :func:`~dula_deba_ros.inputs.sources.iter_recording`).
        out_dir: Folder for the outputs (created if missing).
        name: The recording's name, for the report and errors.
        kind: Its kind, for the report.
        neutral: The joints it was read with at 0, for the report.
        options: What to compute and write.
        surrogates: ``'dula'`` and ``'deba'`` to a Surrogate; default the shipped models.

    Returns:
        The files written and the frame count.
    """
    if surrogates is None:
        from dula_deba_ros.surrogates.model import Surrogate
        surrogates = {k: Surrogate.shipped(k) for k in ('dula', 'deba')}
    started = time.perf_counter()
    # One object for the chunks without task columns: the scorers' task-only memo carries over.
    common_task = TaskParameters.from_file(options.task, {}, options.task_source)
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    columns = FRAME_COLUMNS + (PART_COLUMNS if options.parts else ())
    acc = Accumulators(options, surrogates)
    clock = StageClock()
    frames_csv = out_dir / 'frames.csv'
    with atomic_open(frames_csv) as stream:
        writer = csv.writer(stream, lineterminator='\n')
        writer.writerow(columns)
        for chunk in chunks:
            clock.lap('read')
            if acc.start_time_s is None:
                acc.start_time_s = float(chunk.time_s[0])
            time_s = chunk.time_s - acc.start_time_s
            task = (TaskParameters.from_file(options.task, chunk.task_columns, name)
                    if chunk.task_columns else common_task)
            acc.task_columns.update(chunk.task_columns)
            results = {'rula': rula(chunk.angles_deg, task, options.thresholds),
                       'reba': reba(chunk.angles_deg, task, options.thresholds)}
            clock.lap('exact')
            angles_rad = np.deg2rad(chunk.angles_deg)
            for method, surrogate in surrogates.items():
                results[method] = surrogate.evaluate(angles_rad, task, gradient=False)
            clock.lap('surrogates')
            table = frame_columns(chunk.start, time_s, results['rula'], results['reba'],
                                  results['dula'], results['deba'], parts=options.parts)
            # By csv.writer (ints as str, floats as repr), in this thread: the stage's cost.
            writer.writerows(zip(*(table[name].tolist() for name in columns)))
            clock.lap('frames_csv')
            acc.add(chunk.start, time_s, chunk.angles_deg, results)
            clock.lap('summaries')
            # The rankings choose which of the chunk's frames to differentiate.
            for method, ranking in acc.ranking.items():
                ranking.add(chunk.angles_deg, task, results[EXACT_OF[method]].score)
            clock.lap('gradients')
        if acc.frames == 0:
            raise InputFileError(name, 'no frames')
        for ranking in acc.ranking.values():  # the frames they still hold
            ranking.finish()
        clock.lap('gradients')
    clock.lap('frames_csv')  # the rename into place
    from dula_deba_ros.report.summary import summary_dict
    summary = summary_dict(acc, path=name, kind=kind, neutral=neutral, options=options)
    summary_json = out_dir / 'summary.json'
    summary_json.write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
    html, figures = None, ()
    if options.html or options.figures_dir:
        from dula_deba_ros.report.html import write_outputs
        html, figures = write_outputs(acc, summary, out_dir, options, surrogates)
    clock.lap('html')
    wall_s = time.perf_counter() - started
    _LOG.info('%s: %d frames in %.2f s', name, acc.frames, wall_s)
    return ReportResult(acc.frames, frames_csv, html, summary_json, figures, wall_s,
                        dict(clock.seconds))
