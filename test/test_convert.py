"""``dula-deba convert``: MVNX to a bag of human joint states, read back exactly."""
import pathlib
import re

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from dula_deba_ros.cli import main
from dula_deba_ros.commands.convert import convert_mvnx
from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.bags.files import read_joint_states, read_messages
from dula_deba_ros.inputs.mvnx.reader import read_mvnx

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
KICKING = REPO_ROOT / '..' / 'shared' / 'data' / 'xsens' / 'kicking-003.mvnx'


@pytest.fixture(scope='module')
def recording():
    """The real recording, read directly."""
    return read_mvnx(KICKING)


def first_frame_ms() -> int:
    """The ``ms`` attribute (Unix milliseconds in MVN 4.3) of the first data frame."""
    head = KICKING.read_bytes()[:200_000]
    return int(re.search(rb'<frame [^>]*ms="(\d+)" type="normal"', head).group(1))


def test_round_trip_equals_the_mvnx_angles_and_times(tmp_path, recording, capsys):
    """out.mcap: folder ``out`` with out.mcap; canonical names, radians, recording stamps."""
    assert main(['convert', str(KICKING), str(tmp_path / 'out.mcap')]) == 0
    bag = tmp_path / 'out'
    assert capsys.readouterr().out.strip() == str(bag)
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'out.mcap']
    time_s, names, positions = read_joint_states(bag)
    assert names == CANONICAL_JOINTS
    np.testing.assert_array_equal(positions, np.deg2rad(recording.angles_deg))
    start_s = first_frame_ms() / 1000
    assert time_s[0] == pytest.approx(start_s, abs=1e-6)
    np.testing.assert_allclose(time_s - time_s[0], recording.time_s, atol=1e-6)
    # Bag times equal the header stamps, in nanoseconds.
    with Reader(bag) as reader:
        [connection] = reader.connections
        assert (connection.topic, connection.msgtype, connection.msgcount) == (
            '/human/joint_states', 'sensor_msgs/msg/JointState', len(recording.time_s))
        bag_ns = np.array([t for _, t, _ in reader.messages()])
    stamps_ns = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                 for *_, m in read_messages(bag)]
    np.testing.assert_array_equal(bag_ns, stamps_ns)
    np.testing.assert_array_equal(bag_ns - bag_ns[0],
                                  np.round(recording.time_s * 1e9).astype(np.int64))


def test_sqlite_zero_stamps_and_options(tmp_path, recording):
    """.db3 selects sqlite3; --stamps zero starts at 0; topic and frame_id as given."""
    assert main(['convert', str(KICKING), str(tmp_path / 'k.db3'), '--stamps', 'zero',
                 '--topic', 'mocap/human', '--frame-id', 'pelvis']) == 0
    bag = tmp_path / 'k'
    assert (bag / 'k.db3').is_file()
    time_s, names, positions = read_joint_states(bag, topic='mocap/human')
    np.testing.assert_allclose(time_s, recording.time_s, atol=1e-9)
    assert {m.header.frame_id for *_, m in read_messages(bag)} == {'pelvis'}
    pelvis = convert_mvnx(KICKING, tmp_path / 'p', trunk_reference='pelvis')
    _, _, pelvis_positions = read_joint_states(pelvis.bag)
    np.testing.assert_array_equal(
        pelvis_positions, np.deg2rad(read_mvnx(KICKING, trunk_reference='pelvis').angles_deg))
    assert pelvis.storage == 'mcap' and pelvis.frames == len(time_s)


def test_existing_bag_is_not_overwritten(tmp_path, capsys):
    """A second conversion to the same bag fails (exit 1) and leaves the first intact."""
    (tmp_path / 'b').mkdir()
    (tmp_path / 'b' / 'keep.txt').write_text('mine')
    assert main(['convert', str(KICKING), str(tmp_path / 'b.mcap')]) == 1
    assert 'exists already' in capsys.readouterr().err
    assert (tmp_path / 'b' / 'keep.txt').read_text() == 'mine'


def test_bad_mvnx_leaves_no_bag(tmp_path, capsys):
    """Truncated or missing input: exit 2, the message names the place, no bag folder."""
    data = KICKING.read_bytes()
    cut = tmp_path / 'cut.mvnx'
    cut.write_bytes(data[:len(data) * 2 // 3])
    assert main(['convert', str(cut), str(tmp_path / 'cut_bag.mcap')]) == 2
    err = capsys.readouterr().err
    assert 'cut.mvnx' in err and 'truncated XML at line' in err
    assert not (tmp_path / 'cut_bag').exists()
    with pytest.raises(InputFileError, match='cannot open'):
        convert_mvnx(tmp_path / 'none.mvnx', tmp_path / 'none.mcap')
    assert not (tmp_path / 'none').exists()
