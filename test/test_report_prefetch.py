"""Reading a recording in a worker process: the same chunks, reports and errors as in process."""
import numpy as np
import pytest
from test_mvnx import KICKING

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.prefetch import prefetched, use_worker, WORKER_MIN_BYTES
from dula_deba_ros.inputs.sources import iter_recording, SourceOptions
from dula_deba_ros.report.build import build_report, ReportOptions


def read_all(chunks):
    """The chunks of an iterator and the message of the error that ended it (or None)."""
    out = []
    try:
        for chunk in chunks:
            out.append(chunk)
    except InputFileError as error:
        return out, str(error)
    return out, None


def assert_same_reading(path, kind, options):
    here = read_all(iter_recording(path, options, kind=kind))
    there = read_all(prefetched(path, options, kind, depth=2))
    assert here[1] == there[1]
    assert len(here[0]) == len(there[0])
    for a, b in zip(here[0], there[0]):
        assert a.start == b.start
        np.testing.assert_array_equal(a.time_s, b.time_s)
        np.testing.assert_array_equal(a.angles_deg, b.angles_deg)
        assert a.task_columns.keys() == b.task_columns.keys()
    return here


def test_worker_report_equals_the_in_process_report(tmp_path):
    outputs = {}
    for worker in (False, True):
        out = tmp_path / str(worker)
        build_report(KICKING, out, source=SourceOptions(chunk_size=100, worker=worker),
                     options=ReportOptions(html=False))
        names = ('frames.csv', 'summary.json')
        outputs[worker] = [(out / name).read_bytes() for name in names]
    assert outputs[True][0] == outputs[False][0]
    # summary.json names nothing of how it was read; it is the same byte for byte.
    assert outputs[True][1] == outputs[False][1]


@pytest.mark.parametrize('fraction', [0.3, 0.9])
def test_worker_raises_the_readers_error_after_the_frames_before_it(tmp_path, fraction):
    data = KICKING.read_bytes()
    path = tmp_path / 'cut.mvnx'
    path.write_bytes(data[:int(len(data) * fraction)])
    chunks, message = assert_same_reading(path, 'mvnx', SourceOptions(chunk_size=50))
    assert 'truncated XML' in message and chunks


def test_worker_raises_csv_row_errors_with_the_row(tmp_path):
    path = tmp_path / 'bad.csv'
    rest = ',0' * (len(CANONICAL_JOINTS) - 1)
    rows = [','.join(('time_s',) + CANONICAL_JOINTS)]
    rows += [f'{i / 10},{i}{rest}' for i in range(30)]
    rows[21] = f'2.0,abc{rest}'
    path.write_text('\n'.join(rows) + '\n')
    chunks, message = assert_same_reading(path, 'csv', SourceOptions(chunk_size=8))
    assert 'row 21' in message and len(chunks) == 2


def test_worker_stops_when_the_consumer_stops():
    chunks = prefetched(KICKING, SourceOptions(chunk_size=10), 'mvnx', depth=1)
    first = next(chunks)
    assert first.start == 0 and len(first.time_s) == 10
    chunks.close()
    assert not chunks.child.is_alive()


def test_worker_stops_when_never_read():
    chunks = prefetched(KICKING, SourceOptions(chunk_size=10), 'mvnx', depth=1)
    chunks.close()
    assert not chunks.child.is_alive()


def test_worker_is_the_default_for_large_recordings_only(tmp_path):
    assert not use_worker(KICKING, None, 'mvnx') and use_worker(KICKING, True, 'mvnx')
    big = tmp_path / 'big.mvnx'
    with open(big, 'wb') as stream:
        stream.truncate(WORKER_MIN_BYTES['mvnx'])
    assert use_worker(big, None, 'mvnx') and not use_worker(big, False, 'mvnx')
    bag = tmp_path / 'bag'
    bag.mkdir()
    assert not use_worker(bag, None, 'bag')
    with open(bag / 'bag_0.mcap', 'wb') as stream:
        stream.truncate(WORKER_MIN_BYTES['bag'])
    assert use_worker(bag, None, 'bag')
