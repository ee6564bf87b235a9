"""``dula-deba report`` on bad recordings: errors naming the file and place, no partial output."""
import csv
import pathlib

import numpy as np
import pytest

from dula_deba_ros.cli import main
from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.bags.files import TYPESTORE, write_joint_states, write_messages
from dula_deba_ros.inputs.sources import iter_recording, SourceOptions
from dula_deba_ros.report.build import build_report, ReportOptions

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
KICKING = REPO_ROOT / '..' / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'
FAST = ReportOptions(html=False)


def write_csv(path, rows, header=('time_s',) + CANONICAL_JOINTS):
    """A CSV file of ``rows`` (lists of cells) under ``header``."""
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def good_rows(n):
    """``n`` neutral postures at 50 Hz, as CSV cells."""
    return [[f'{i / 50:.3f}'] + ['0'] * len(CANONICAL_JOINTS) for i in range(n)]


def error_of(path, capsys, *extra) -> str:
    """Run the command, expect exit status 2, return stderr."""
    assert main(['report', str(path), '-o', str(pathlib.Path(path).parent / 'out'),
                 '--no-html', *extra]) == 2
    return capsys.readouterr().err


def test_truncated_mvnx_names_the_place_and_leaves_no_csv(tmp_path, capsys):
    """A recording cut mid-frame: the error says truncated, after how many frames."""
    data = KICKING.read_bytes()
    path = tmp_path / 'cut.mvnx'
    path.write_bytes(data[:len(data) // 2])
    err = error_of(path, capsys)
    assert 'cut.mvnx' in err and 'truncated XML' in err and 'data frames' in err
    assert not (tmp_path / 'out' / 'frames.csv').exists()
    assert not list((tmp_path / 'out').glob('.frames.csv*'))


def test_mvnx_bad_segment_pose_names_the_frame_after_the_frames_before_it(tmp_path, capsys):
    """A zero quaternion in frame 2: its chunk of good frames first, then the error, exit 2."""
    from test_mvnx import frame_xml, write_mvnx
    frames = [frame_xml(), frame_xml(), frame_xml({'RightHand': (0, 0, 0, 0)})]
    path = write_mvnx(tmp_path / 'zero.mvnx', frames)
    chunks = iter_recording(path, SourceOptions())
    assert len(next(chunks).time_s) == 2
    with pytest.raises(InputFileError, match='data frame 2: segment RightHand'):
        next(chunks)
    err = error_of(path, capsys)
    assert 'zero.mvnx: data frame 2: segment RightHand' in err and 'zero-norm' in err
    assert not (tmp_path / 'out' / 'frames.csv').exists()


def test_csv_bad_cell_names_the_file_row_across_chunks(tmp_path, capsys):
    """Row numbers are the file's, also in a later chunk; blank lines keep their numbers."""
    rows = good_rows(40)
    rows[25][3] = 'abc'
    path = write_csv(tmp_path / 'p.csv', rows[:10] + [[]] + rows[10:])
    err = error_of(path, capsys, '--chunk-size', '8')
    # 25th data posture, one blank line before it: file row 27 (the header is row 0).
    assert f"p.csv, row 27, column '{CANONICAL_JOINTS[2]}': not a number: 'abc'" in err


def test_csv_bad_time_and_short_row(tmp_path, capsys):
    """A time that is not a number and a row with a missing cell are named."""
    rows = good_rows(5)
    rows[3][0] = 'soon'
    err = error_of(write_csv(tmp_path / 't.csv', rows), capsys)
    assert "t.csv, row 4, column 'time_s'" in err
    rows = good_rows(5)
    rows[2] = rows[2][:-1]
    err = error_of(write_csv(tmp_path / 's.csv', rows), capsys)
    assert 's.csv, row 3: has 22 cells, the header has 23' in err


def test_csv_bad_header_and_empty_files(tmp_path, capsys):
    """Unknown or missing columns, an empty file and a header without postures."""
    header = ('time_s', 'elbow') + CANONICAL_JOINTS[1:]
    err = error_of(write_csv(tmp_path / 'h.csv', [], header=header), capsys)
    assert "column 'elbow': unknown joint" in err
    assert "column 'trunk_flexion': missing column" in err
    # The header of another kind of file: one error lists every missing joint.
    err = error_of(write_csv(tmp_path / 'o.csv', [], header=('a', 'b')), capsys)
    assert 'row 0: missing columns trunk_flexion, trunk_lateral_bend, ' in err
    assert '(22 of the 22 joints' in err and err.count('missing column') == 1
    assert "column 'a': unknown joint" in err
    (tmp_path / 'e.csv').write_text('')
    assert 'empty file' in error_of(tmp_path / 'e.csv', capsys)
    assert 'no postures' in error_of(write_csv(tmp_path / 'n.csv', []), capsys)


def test_bag_problems_name_the_topic_or_message(tmp_path, capsys):
    """A missing topic; a JointState with a non-finite position or an unknown joint."""
    time_s = np.arange(30) / 30
    positions = np.zeros((30, len(CANONICAL_JOINTS)))
    positions[17, 4] = np.nan
    types = TYPESTORE.types
    with pytest.raises(Exception):  # the bag writer itself refuses non-finite positions
        write_joint_states(tmp_path / 'nan', time_s, CANONICAL_JOINTS, positions)

    def message(i, names, values):
        stamp = types['builtin_interfaces/msg/Time'](sec=i, nanosec=0)
        return ('human/joint_states', i * 10**9, 'sensor_msgs/msg/JointState',
                types['sensor_msgs/msg/JointState'](
                    header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
                    name=list(names), position=np.asarray(values, float),
                    velocity=np.zeros(0), effort=np.zeros(0)))

    good = np.zeros(len(CANONICAL_JOINTS))
    bad = good.copy()
    bad[4] = np.inf
    write_messages(tmp_path / 'inf', [message(i, CANONICAL_JOINTS, bad if i == 7 else good)
                                      for i in range(10)])
    err = error_of(tmp_path / 'inf', capsys)
    assert f'message 7 on /human/joint_states: position of {CANONICAL_JOINTS[4]} is not ' \
           'finite (inf)' in err
    names = list(CANONICAL_JOINTS[:-1]) + ['left_ankle']
    write_messages(tmp_path / 'names', [message(i, names if i == 3 else CANONICAL_JOINTS, good)
                                        for i in range(5)])
    assert 'message 3 on /human/joint_states' in error_of(tmp_path / 'names', capsys)
    write_joint_states(tmp_path / 'other', time_s, CANONICAL_JOINTS, np.zeros((30, 22)),
                       topic='robot/joint_states')
    err = error_of(tmp_path / 'other', capsys)
    assert "no topic ['/human/joint_states']" in err and '/robot/joint_states' in err


def test_unknown_recordings_and_options(tmp_path, capsys):
    """Missing files, unknown suffixes, bad task files and bad options exit 2 with a reason."""
    assert 'no such file' in error_of(tmp_path / 'none.mvnx', capsys)
    (tmp_path / 'x.txt').write_text('1,2\n')
    assert "unknown recording type '.txt'" in error_of(tmp_path / 'x.txt', capsys)
    path = write_csv(tmp_path / 'p.csv', good_rows(3))
    (tmp_path / 'task.json').write_text('{"load": 3}')
    assert 'unknown task parameters' in error_of(path, capsys, '--task',
                                                 str(tmp_path / 'task.json'))
    assert 'unknown joints named neutral' in error_of(path, capsys, '--neutral', 'tail')
    assert 'max_points must be at least 2' in error_of(path, capsys, '--max-points', '1')
    with pytest.raises(InputFileError, match='directory without metadata.yaml'):
        build_report(tmp_path, tmp_path / 'o', options=FAST)


def test_streaming_yields_the_frames_before_a_bad_one(tmp_path):
    """The chunks before a bad row arrive before the error (what lets long files stream)."""
    rows = good_rows(30)
    rows[20][5] = ''
    chunks = iter_recording(write_csv(tmp_path / 'p.csv', rows), SourceOptions(chunk_size=8))
    assert [c.start for c in (next(chunks), next(chunks))] == [0, 8]
    with pytest.raises(InputFileError, match='row 21.*empty cell'):
        next(chunks)
