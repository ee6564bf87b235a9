"""ROS 2 bags through rosbags: JointState round trips, any message type, damaged bags."""
import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.inputs.bags.files import (
    read_joint_states, read_messages, TYPESTORE, write_joint_states, write_messages)

TYPES = TYPESTORE.types


def trajectory(n, seed=0):
    """Times (s) at an irregular 100 Hz and random canonical postures (rad), shape (n, 22)."""
    rng = np.random.default_rng(seed)
    time_s = 1.0 + np.cumsum(rng.uniform(0.005, 0.015, n))
    return time_s, rng.uniform(-1.5, 1.5, (n, len(CANONICAL_JOINTS)))


def joint_state(stamp_s, names, positions):
    """A rosbags JointState message."""
    sec = int(stamp_s)
    stamp = TYPES['builtin_interfaces/msg/Time'](sec=sec, nanosec=round((stamp_s - sec) * 1e9))
    return TYPES['sensor_msgs/msg/JointState'](
        header=TYPES['std_msgs/msg/Header'](stamp=stamp, frame_id=''), name=list(names),
        position=np.asarray(positions, float), velocity=np.zeros(0), effort=np.zeros(0))


@pytest.mark.parametrize('storage, suffix', [('mcap', '.mcap'), ('sqlite3', '.db3')])
def test_joint_states_round_trip(tmp_path, storage, suffix):
    """What is written is read back: times, names, positions; ros2-style bag layout."""
    time_s, positions = trajectory(250)
    bag = write_joint_states(tmp_path / 'bag', time_s, CANONICAL_JOINTS, positions,
                             frame_id='pelvis', storage=storage)
    assert sorted(p.name for p in bag.iterdir()) == sorted(['metadata.yaml', 'bag' + suffix])
    with Reader(bag) as reader:
        assert [(c.topic, c.msgtype, c.msgcount) for c in reader.connections] == [
            ('/human/joint_states', 'sensor_msgs/msg/JointState', 250)]
        stamps = [t for _, t, _ in reader.messages()]
    np.testing.assert_array_equal(stamps, np.round(time_s * 1e9).astype(np.int64))
    read_time_s, names, read_positions = read_joint_states(bag)
    assert names == CANONICAL_JOINTS
    np.testing.assert_allclose(read_time_s, time_s, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(read_positions, positions)
    frame_ids = {msg.header.frame_id for *_, msg in read_messages(bag)}
    assert frame_ids == {'pelvis'}


def test_storage_follows_the_suffix(tmp_path):
    """Without a storage option, ``.db3`` gives sqlite3 and anything else mcap."""
    time_s, positions = trajectory(3)
    assert (write_joint_states(tmp_path / 'a.db3', time_s, CANONICAL_JOINTS, positions)
            / 'a.db3.db3').is_file()
    assert (write_joint_states(tmp_path / 'b', time_s, CANONICAL_JOINTS, positions)
            / 'b.mcap').is_file()


def test_any_message_types_in_time_order(tmp_path):
    """Several common_interfaces types on several topics come back in time order, filtered."""
    pose = TYPES['geometry_msgs/msg/PoseStamped'](
        header=TYPES['std_msgs/msg/Header'](stamp=TYPES['builtin_interfaces/msg/Time'](
            sec=2, nanosec=0), frame_id='world'),
        pose=TYPES['geometry_msgs/msg/Pose'](
            position=TYPES['geometry_msgs/msg/Point'](x=1.0, y=2.0, z=3.0),
            orientation=TYPES['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))
    text = TYPES['std_msgs/msg/String'](data='RULA 3')
    bag = write_messages(tmp_path / 'mixed', [
        ('/robot/pose', 2_000_000_000, 'geometry_msgs/msg/PoseStamped', pose),
        ('ergonomics/score', 1_000_000_000, 'std_msgs/msg/String', text),
        ('/human/joint_states', 3_000_000_000, 'sensor_msgs/msg/JointState',
         joint_state(3.0, ['a'], [0.5])),
    ])
    got = list(read_messages(bag))
    assert [(topic, t) for topic, t, _, _ in got] == [
        ('/ergonomics/score', 1_000_000_000), ('/robot/pose', 2_000_000_000),
        ('/human/joint_states', 3_000_000_000)]
    assert got[0][3].data == 'RULA 3'
    assert got[1][2] == 'geometry_msgs/msg/PoseStamped' and got[1][3].pose.position.z == 3.0
    only = list(read_messages(bag, topics=['robot/pose']))
    assert [m[0] for m in only] == ['/robot/pose']


def test_missing_topic_and_mismatched_names(tmp_path):
    """A missing topic names what the bag has; names are reordered, or an error if they differ."""
    bag = write_messages(tmp_path / 'names', [
        ('/js', 1, 'sensor_msgs/msg/JointState', joint_state(0.1, ['a', 'b'], [1.0, 2.0])),
        ('/js', 2, 'sensor_msgs/msg/JointState', joint_state(0.2, ['b', 'a'], [4.0, 3.0])),
    ])
    with pytest.raises(InputFileError, match=r"no topic \['/human/joint_states'\].*\['/js'\]"):
        read_joint_states(bag)
    time_s, names, positions = read_joint_states(bag, topic='/js')
    assert names == ('a', 'b')
    np.testing.assert_array_equal(positions, [[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_allclose(time_s, [0.1, 0.2])
    other = write_messages(tmp_path / 'other', [
        ('/js', 1, 'sensor_msgs/msg/JointState', joint_state(0.1, ['a', 'b'], [1.0, 2.0])),
        ('/js', 2, 'sensor_msgs/msg/JointState', joint_state(0.2, ['a', 'c'], [1.0, 2.0])),
    ])
    with pytest.raises(InputFileError, match=r"message 1 on /js: joint names \['a', 'c'\]"):
        read_joint_states(other, topic='js')


def test_truncated_mcap_yields_the_complete_chunks_then_raises(tmp_path):
    """A cut MCAP file (a recorder that died): the whole chunks are read, then an error."""
    time_s, positions = trajectory(3500)
    bag = write_joint_states(tmp_path / 'cut', time_s, CANONICAL_JOINTS, positions)
    mcap = bag / 'cut.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * 0.7)])
    (bag / 'metadata.yaml').unlink()
    read = []
    with pytest.raises(InputFileError, match=r'cut: truncated bag: (\d+) messages read') as err:
        for message in read_messages(bag):
            read.append(message)
    assert 0 < len(read) < 3500
    assert f'{len(read)} messages read' in str(err.value)
    np.testing.assert_array_equal(np.stack([m[3].position for m in read]),
                                  positions[:len(read)])


def test_whole_mcap_without_metadata_reads_fully(tmp_path):
    """Only metadata.yaml lost: the scan reads every message and raises nothing."""
    time_s, positions = trajectory(40)
    bag = write_joint_states(tmp_path / 'nometa', time_s, CANONICAL_JOINTS, positions)
    (bag / 'metadata.yaml').unlink()
    _, _, read_positions = read_joint_states(bag)
    np.testing.assert_array_equal(read_positions, positions)


def test_truncated_sqlite_bag_names_the_bag(tmp_path):
    """A cut sqlite3 bag cannot be opened: the error names it and says nothing was read."""
    time_s, positions = trajectory(500)
    bag = write_joint_states(tmp_path / 'cut_db', time_s, CANONICAL_JOINTS, positions,
                             storage='sqlite3')
    db3 = bag / 'cut_db.db3'
    data = db3.read_bytes()
    db3.write_bytes(data[:len(data) // 2])
    with pytest.raises(InputFileError, match=r'cut_db: unreadable bag \(0 messages read\)'):
        list(read_messages(bag))
    with pytest.raises(InputFileError, match='no such bag'):
        list(read_messages(tmp_path / 'absent'))


def test_write_rejects_bad_input(tmp_path):
    """Shapes, repeated names, unknown types, negative times, storage and existing paths."""
    time_s, positions = trajectory(5)
    with pytest.raises(ConfigError, match=r'expected \(5, 22\)'):
        write_joint_states(tmp_path / 'a', time_s, CANONICAL_JOINTS, positions[:, :21])
    with pytest.raises(ConfigError, match='repeat'):
        write_joint_states(tmp_path / 'b', time_s[:1], ['x', 'x'], [[0.0, 0.0]])
    with pytest.raises(ConfigError, match='storage'):
        write_joint_states(tmp_path / 'c', time_s, CANONICAL_JOINTS, positions, storage='bag')
    with pytest.raises(ConfigError, match="message 0 on /x: unknown message type 'no/msg/T'"):
        write_messages(tmp_path / 'd', [('x', 0, 'no/msg/T', None)])
    with pytest.raises(ConfigError, match='negative timestamp'):
        write_messages(tmp_path / 'e', [('x', -1, 'std_msgs/msg/String',
                                         TYPES['std_msgs/msg/String'](data=''))])
    write_joint_states(tmp_path / 'f', time_s, CANONICAL_JOINTS, positions)
    with pytest.raises(FileExistsError):
        write_joint_states(tmp_path / 'f', time_s, CANONICAL_JOINTS, positions)


def test_damaged_chunk_yields_the_messages_before_it(tmp_path):
    """A bad record inside the second MCAP chunk: the first chunk's messages, then an error."""
    time_s, positions = trajectory(3500)
    bag = write_joint_states(tmp_path / 'bad', time_s, CANONICAL_JOINTS, positions)
    mcap = bag / 'bad.mcap'
    data = bytearray(mcap.read_bytes())
    chunks, pos = [], 8  # after the magic: records of opcode (1 byte), length (8), content
    while pos + 9 <= len(data):
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        if data[pos] == 0x06:
            chunks.append(pos)
        pos += 9 + length
    assert len(chunks) >= 2
    # The chunk's first inner record (after 9 + 40 header bytes) claims a huge length.
    first_record = chunks[1] + 9 + 40
    data[first_record:first_record + 9] = b'\x05' + (10 ** 12).to_bytes(8, 'little')
    mcap.write_bytes(bytes(data))
    read = []
    with pytest.raises(InputFileError, match=r'bad: unreadable after (\d+) messages') as err:
        for message in read_messages(bag):
            read.append(message)
    assert 0 < len(read) < 3500 and f'after {len(read)} messages' in str(err.value)
    np.testing.assert_array_equal(np.stack([m[3].position for m in read]),
                                  positions[:len(read)])


def varied_joint_states(n, seed=5):
    """Messages of JointState whose layout changes: frame ids, names, velocities, efforts."""
    rng = np.random.default_rng(seed)
    layouts = [('', list(CANONICAL_JOINTS), 0, 0), ('base', ['a', 'bb', 'ccc'], 3, 0),
               ('x' * 7, ['joint_1'], 1, 1), ('', [], 0, 0), ('é', ['ü', 'ab'], 0, 2)]
    messages = []
    for i in range(n):
        frame_id, names, velocities, efforts = layouts[(i // 7) % len(layouts)]
        if i % 11 == 10 and names:  # the same length, another name
            names = names[:-1] + [names[-1][:-1] + 'Z']
        stamp = TYPES['builtin_interfaces/msg/Time'](sec=int(rng.integers(0, 2**31)),
                                                     nanosec=int(rng.integers(0, 10**9)))
        messages.append(('/js', 1000 + i, 'sensor_msgs/msg/JointState',
                         TYPES['sensor_msgs/msg/JointState'](
                             header=TYPES['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id),
                             name=names, position=rng.normal(0, 1, len(names)),
                             velocity=rng.normal(0, 1, velocities),
                             effort=rng.normal(0, 1, efforts))))
    return messages


def test_joint_state_decoder_decodes_as_rosbags(tmp_path):
    """Repeated layouts are sliced, the rest decoded by rosbags: the same messages either way."""
    from rosbags.highlevel import AnyReader

    from dula_deba_ros.inputs.bags.files import JointStateDecoder
    bag = write_messages(tmp_path / 'varied', varied_joint_states(300))
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        decode = JointStateDecoder(reader.deserialize)
        count = 0
        for connection, _, raw in reader.messages():
            fast, slow = decode(raw), reader.deserialize(raw, connection.msgtype)
            assert type(fast) is type(slow) and fast.header == slow.header
            assert fast.name == slow.name
            for field in ('position', 'velocity', 'effort'):
                a, b = getattr(fast, field), getattr(slow, field)
                assert a.dtype == b.dtype and a.tobytes() == b.tobytes()
            count += 1
    assert count == 300 and decode.sliced > 150 and len(decode.layouts) >= 4
    # read_messages decodes with it: the same messages as written.
    written = varied_joint_states(300)
    for (topic, _, _, msg), (_, _, _, expected) in zip(read_messages(bag), written):
        assert msg.name == expected.name and np.array_equal(msg.position, expected.position)
        assert msg.header.stamp.sec == expected.header.stamp.sec
