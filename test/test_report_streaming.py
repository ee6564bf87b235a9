"""The report streams: bounded summaries, and peak memory that does not grow with length."""
import json
import pathlib
import subprocess
import sys
import textwrap

import numpy as np

from dula_deba_ros.report.series import Envelope

# Run in a fresh interpreter: after a warm-up report (imports, first allocations), the peak
# resident size (rusage; on Linux VmHWM, reset before each run, so an earlier peak does not
# hide a later one) of a report of N frames, then of 10 N frames, both from a generator
# of random postures (no file parsing, so only the report's own memory is measured). DULA and
# DEBA are stood in for by a cheap linear score with the same interface: the networks' cost
# per chunk does not depend on the length, and the stand-in lets 10 N be large enough for a
# report that kept its frames to show.
MEMORY_SCRIPT = textwrap.dedent("""
    import json, resource, sys, tempfile
    import numpy as np
    from dula_deba_ros.ergonomics.joints import RangeOfMotion
    from dula_deba_ros.ergonomics.thresholds import Thresholds
    from dula_deba_ros.report.build import report_chunks, ReportOptions
    from dula_deba_ros.inputs.sources import RecordingChunk
    from dula_deba_ros.surrogates.model import SurrogateResult

    ROM = RangeOfMotion.default()

    class Linear:
        thresholds = Thresholds()

        def __init__(self, high):
            self.high = high

        def evaluate(self, angles_rad, task=None, *, gradient=True):
            right = 1 + np.abs(angles_rad[:, :11]).sum(axis=-1)
            left = 1 + np.abs(angles_rad[:, 11:]).sum(axis=-1)
            value = np.maximum(right, left)
            g = np.sign(angles_rad) if gradient else None
            return SurrogateResult(right, left, value, g, g, g,
                                   np.clip(np.rint(value), 1, self.high).astype(int))

    def chunks(n, size=1024):
        rng = np.random.default_rng(n)
        for start in range(0, n, size):
            m = min(size, n - start)
            yield RecordingChunk(start, (start + np.arange(m)) / 240.0,
                                 rng.uniform(ROM.lower_deg, ROM.upper_deg, (m, 22)))

    def peak_mb():
        # Linux: the peak resident size since the last reset (VmHWM); else the process's.
        try:
            with open('/proc/self/status') as status:
                return next(int(line.split()[1]) for line in status
                            if line.startswith('VmHWM')) / 1024
        except OSError:
            return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    def reset_peak():
        try:
            with open('/proc/self/clear_refs', 'w') as refs:
                refs.write('5')
        except OSError:
            pass

    def run(n):
        reset_peak()
        out = tempfile.mkdtemp()
        result = report_chunks(chunks(n), out, name='synthetic', kind='memory',
                               options=ReportOptions(html=False, max_points=300),
                               surrogates={'dula': Linear(7), 'deba': Linear(15)})
        assert result.frames == n
        summary = json.load(open(result.summary_json))
        return peak_mb(), summary['plot']['points']

    n = int(sys.argv[1])
    run(2048)
    warm = peak_mb()
    one, points_one = run(n)
    ten, points_ten = run(10 * n)
    print(json.dumps({'warm_mb': warm, 'one_mb': one, 'ten_mb': ten,
                      'points': [points_one, points_ten]}))
""")


def test_peak_memory_does_not_grow_with_length(ros_env):
    """10x the frames: the peak resident size grows by far less than 10x the data would need."""
    n = 6000
    done = subprocess.run([sys.executable, '-c', MEMORY_SCRIPT, str(n)], env=ros_env,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    peaks = json.loads(done.stdout.strip().splitlines()[-1])
    # Keeping the 10 n postures alone would take 10 n * 22 * 8 bytes = 10.6 MB, and their
    # scores several times that; a streaming report stays where the 1x run left it.
    growth_mb = peaks['ten_mb'] - peaks['one_mb']
    assert growth_mb < 4.0, peaks
    assert peaks['points'][0] <= 300 and peaks['points'][1] <= 300


def test_envelope_keeps_min_max_and_mean_of_buckets():
    """Buckets double as frames come; each keeps the exact min, max and mean of its frames."""
    rng = np.random.default_rng(3)
    values = rng.normal(size=(1000, 2))
    values[617, 0] = 50.0  # a one-frame spike must survive downsampling
    envelope = Envelope(('a', 'b'), max_points=100)
    for start in range(0, 1000, 37):
        part = slice(start, min(1000, start + 37))
        envelope.add(start, np.arange(1000)[part] / 10.0, values[part])
    width = envelope.width
    assert len(envelope) <= 100 and width == 16
    series = envelope.series()
    buckets = np.arange(1000) // width
    for k in (0, 617 // width, buckets[-1]):
        rows = buckets == k
        assert series['a_max'][k] == values[rows, 0].max()
        assert series['b_min'][k] == values[rows, 1].min()
        np.testing.assert_allclose(series['a_mean'][k], values[rows, 0].mean())
        np.testing.assert_allclose(series['time_s'][k], (np.arange(1000)[rows] / 10).mean())
    assert series['a_max'].max() == 50.0


class Recorder:
    """A surrogate stand-in that records the postures it is asked to differentiate."""

    def __init__(self):
        """Start with no calls."""
        self.rows = []

    def evaluate(self, angles_rad, task=None, *, gradient=True):
        """Record ``angles_rad``; a made-up value and gradient."""
        from dula_deba_ros.surrogates.model import SurrogateResult
        self.rows.append(np.array(angles_rad))
        value = np.abs(angles_rad).sum(axis=-1)
        g = np.cos(angles_rad)
        return SurrogateResult(value, value, value, g, g, g, np.rint(value).astype(int))


def ranked(scores, angles, chunk, **kwargs):
    from dula_deba_ros.ergonomics.task import TaskParameters
    from dula_deba_ros.report.ranking import GradientRanking
    surrogate = Recorder()
    ranking = GradientRanking(surrogate, **kwargs)
    for start in range(0, len(scores), chunk):
        ranking.add(angles[start:start + chunk], TaskParameters(), scores[start:start + chunk])
    ranking.finish()
    return ranking, surrogate


def test_gradient_ranking_does_not_depend_on_the_chunks():
    """Blocks of frame numbers, not chunks, decide which frames are differentiated."""
    rng = np.random.default_rng(3)
    n, block, max_rows = 1000, 64, 8
    scores = np.minimum(1 + np.arange(n) // 150 + rng.integers(0, 3, n), 15)
    angles = rng.uniform(-90, 90, (n, 22))
    reference, surrogate = ranked(scores, angles, n, block=block, max_rows=max_rows,
                                  batch_rows=40)
    # By hand: each block's frames within one point of the highest score up to its end,
    # evenly spaced down to max_rows.
    expected, highest = [], 0
    for start in range(0, n, block):
        part = scores[start:start + block]
        highest = max(highest, part.max())
        rows = np.flatnonzero(part >= highest - 1)
        if len(rows) > max_rows:
            rows = rows[np.linspace(0, len(rows) - 1, max_rows).round().astype(int)]
        expected.append(start + rows)
    expected = np.concatenate(expected)
    np.testing.assert_array_equal(np.concatenate(surrogate.rows), np.deg2rad(angles[expected]))
    assert reference.evaluated == len(expected)
    # Batches of at least batch_rows frames, each closed at a block's end.
    assert all(len(rows) >= 40 for rows in surrogate.rows[:-1])
    for chunk in (1, 7, 64, 100, 333):
        other, other_surrogate = ranked(scores, angles, chunk, block=block,
                                        max_rows=max_rows, batch_rows=40)
        assert [len(r) for r in other_surrogate.rows] == [len(r) for r in surrogate.rows]
        assert other.ranking() == reference.ranking() and other.frames() == reference.frames()
        np.testing.assert_array_equal(other.count, reference.count)


def test_report_does_not_depend_on_the_chunk_size(tmp_path):
    """Chunks of 540, 135 and 77 of the 540 frames: the same exact scores, levels and ranking.

    The continuous surrogates agree to float32 rounding only: BLAS takes other kernels for
    the last rows of a matrix product, so a row's value may move in its 7th digit.
    """
    import csv
    from dula_deba_ros.report.build import build_report, ReportOptions
    from dula_deba_ros.inputs.sources import SourceOptions
    kicking = (pathlib.Path(__file__).resolve().parents[1] / '..' / 'shared' / 'data' / 'xsens'
               / 'kicking-003.mvnx')
    outputs = []
    for size in (4096, 135, 77):
        out = tmp_path / str(size)
        build_report(kicking, out, source=SourceOptions(chunk_size=size),
                     options=ReportOptions(html=False))
        with open(out / 'frames.csv', newline='') as stream:
            rows = list(csv.reader(stream))
        outputs.append((rows, json.loads((out / 'summary.json').read_text())))
    (rows, summary) = outputs[0]
    assert len(rows) == 541
    exact = [i for i, name in enumerate(rows[0]) if not name.startswith(('dula', 'deba'))
             or name.endswith('rounded')]
    for other_rows, other in outputs[1:]:
        assert [[r[i] for i in exact] for r in other_rows] == [[r[i] for i in exact]
                                                               for r in rows]
        np.testing.assert_allclose(np.array(other_rows[1:], dtype=float),
                                   np.array(rows[1:], dtype=float), rtol=0, atol=1.5e-4)
        assert other['joints_to_change'] == summary['joints_to_change']
        for name in ('rula', 'reba', 'dula', 'deba'):
            mean = other['methods'][name].pop('mean')
            assert abs(mean - summary['methods'][name]['mean']) < 1e-6
            assert other['methods'][name] == {k: v for k, v in summary['methods'][name].items()
                                              if k != 'mean'}
