"""The MVN network streaming codec, decoder and replay: round trips, split and bad datagrams."""
import pathlib
import socket
import threading

import numpy as np
import pytest

from dula_deba_ros import cli
from dula_deba_ros.exceptions import DulaDebaError, StreamError
from dula_deba_ros.inputs.mvnx.reader import read_mvnx
from dula_deba_ros.inputs.xsens_stream import protocol
from dula_deba_ros.inputs.xsens_stream.decoder import MAX_GAP, REORDER_WINDOW, StreamDecoder
from dula_deba_ros.inputs.xsens_stream.replay import replay_mvnx


def _pose(seed=0, n=protocol.NUM_SEGMENTS):
    rng = np.random.default_rng(seed)
    quats = rng.normal(size=(n, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    return rng.uniform(-2.0, 2.0, (n, 3)), quats


def _datagram(sample=1, seed=0, **fields):
    positions, quats = _pose(seed)
    (datagram,) = protocol.encode_pose(sample, positions, quats, **fields)
    return datagram


def _set_record(datagram: bytes, index: int, segment_id=None, quat=None, position=None):
    records = np.frombuffer(datagram[protocol.HEADER_SIZE:], protocol.POSE_RECORD).copy()
    if segment_id is not None:
        records['segment_id'][index] = segment_id
    if quat is not None:
        records['quat'][index] = quat
    if position is not None:
        records['position'][index] = position
    return datagram[:protocol.HEADER_SIZE] + records.tobytes()


def test_header_round_trip():
    data = protocol.encode_header('02', 4_000_000_000, 3, True, 23, 736, time_code_ms=123456,
                                  character_id=2, props=1, finger_segments=40)
    assert len(data) == protocol.HEADER_SIZE == 24
    assert data[:6] == b'MXTP02'
    assert data[10] == 0x83
    header = protocol.parse_header(data + bytes(736))
    assert header == protocol.Header('02', 4_000_000_000, 3, True, 23, 123456, 2, 23, 1, 40,
                                     736)


def test_pose_round_trip_to_float32():
    positions, quats = _pose(1)
    datagrams = protocol.encode_pose(7, positions, quats, time_code_ms=99)
    assert len(datagrams) == 1 and len(datagrams[0]) == 24 + 23 * 32
    header = protocol.parse_header(datagrams[0])
    assert (header.sample_counter, header.datagram_index, header.last) == (7, 0, True)
    pose = protocol.decode_pose(datagrams[0][24:], header)
    np.testing.assert_array_equal(pose.positions_m, positions.astype(np.float32))
    np.testing.assert_array_equal(pose.quats_wxyz, quats.astype(np.float32))


def test_pose_in_any_segment_order_and_props_skipped():
    positions, quats = _pose(2, n=25)
    ids = np.r_[np.arange(23, 0, -1), 24, 25]
    (datagram,) = protocol.encode_pose(1, positions, quats, segment_ids=ids, props=2)
    pose = protocol.decode_pose(datagram[24:], protocol.parse_header(datagram))
    np.testing.assert_array_equal(pose.positions_m, positions[:23][::-1].astype(np.float32))


def test_split_datagrams_joined_in_any_order():
    positions, quats = _pose(3)
    parts = protocol.encode_pose(5, positions, quats, max_payload=200)
    assert len(parts) == 4
    assert [p[10] for p in parts] == [0, 1, 2, 0x83]
    for order in ([0, 1, 2, 3], [3, 1, 0, 2], [2, 3, 0, 1]):
        decoder = StreamDecoder()
        results = [decoder.feed(parts[i]) for i in order]
        assert all(r is None for r in results[:-1])
        np.testing.assert_array_equal(results[-1].pose.quats_wxyz, quats.astype(np.float32))
        assert results[-1].sample_counter == 5
        assert decoder.counts.samples == 1 and decoder.counts.lost == 0


def test_split_datagram_twice_is_a_duplicate():
    positions, quats = _pose(3)
    parts = protocol.encode_pose(5, positions, quats, max_payload=400)
    decoder = StreamDecoder()
    assert decoder.feed(parts[0]) is None
    assert decoder.feed(parts[0]) is None
    assert decoder.feed(parts[1]) is not None
    assert decoder.counts.duplicates == 1


@pytest.mark.parametrize('mangle, reason', [
    (lambda d: d[:20], 'short datagram: 20 bytes'),
    (lambda d: b'MXTQ' + d[4:], "wrong magic b'MXTQ'"),
    (lambda d: d[:4] + b'0x' + d[6:], 'is not two ASCII digits'),
    (lambda d: d[:-32], 'payload size 736 in the header, but 704 bytes follow it'),
    (lambda d: d[:11] + bytes([22]) + d[12:], 'disagrees with 22 items of 32 bytes'),
    (lambda d: _set_record(d, 4, segment_id=77), 'unknown segment id 77'),
    (lambda d: _set_record(d, 4, segment_id=0), 'unknown segment id 0'),
    (lambda d: _set_record(d, 4, segment_id=3), 'segment id 3 (L3) appears twice'),
    (lambda d: _set_record(d, 4, quat=[np.nan, 0, 0, 1]),
     'quaternion of segment 5 (T8) is not finite'),
    (lambda d: _set_record(d, 9, position=[0, np.inf, 0]),
     'position of segment 10 (RightForeArm) is not finite'),
    (lambda d: _set_record(d, 0, quat=[0.5, 0, 0, 0]),
     'quaternion of segment 1 (Pelvis) has norm 0.5, not 1'),
])
def test_malformed_pose_datagram_names_the_problem(mangle, reason):
    decoder = StreamDecoder()
    with pytest.raises(StreamError, match='datagram') as caught:
        decoder.feed(mangle(_datagram(sample=9)))
    assert reason in str(caught.value)
    assert isinstance(caught.value, DulaDebaError)
    assert decoder.counts.malformed == 1
    # The decoder keeps going: the next good sample is returned.
    assert decoder.feed(_datagram(sample=10)).sample_counter == 10
    assert decoder.counts.samples == 1


def test_missing_body_segments_named():
    positions, quats = _pose(4, n=20)
    (datagram,) = protocol.encode_pose(1, positions, quats)
    with pytest.raises(StreamError, match=r'body segments missing: ids \[21, 22, 23\]'):
        StreamDecoder().feed(datagram)


def test_sample_counter_gaps_reorders_and_duplicates():
    decoder = StreamDecoder()
    returned = []
    for sample in (10, 11, 14, 12, 12, 15, 15, 13):
        got = decoder.feed(_datagram(sample=sample))
        returned.append(None if got is None else got.sample_counter)
    # 14 skips 12 and 13; each arrives late (reordered, dropped); the second 12 and 15 are
    # duplicates.
    assert returned == [10, 11, 14, None, None, 15, None, None]
    counts = decoder.counts
    assert (counts.samples, counts.lost, counts.reordered, counts.duplicates) == (4, 0, 2, 2)
    assert decoder.feed(_datagram(sample=20)).sample_counter == 20
    assert (decoder.counts.lost, decoder.counts.restarts) == (4, 0)


def test_sample_counter_wraps_without_loss():
    decoder = StreamDecoder()
    got = [decoder.feed(_datagram(sample=s)).sample_counter for s in (2**32 - 2, 2**32 - 1, 0)]
    assert got == [2**32 - 2, 2**32 - 1, 0]
    assert (decoder.counts.lost, decoder.counts.restarts) == (0, 0)


def test_far_backwards_counter_is_a_restart():
    decoder = StreamDecoder()
    decoder.feed(_datagram(sample=5000))
    assert decoder.feed(_datagram(sample=5000 - REORDER_WINDOW - 1)) is not None
    assert decoder.counts.restarts == 1 and decoder.counts.reordered == 0


def test_other_types_and_characters_counted_and_ignored():
    decoder = StreamDecoder(character_id=1)
    euler = protocol.encode_header('01', 1, 0, True, 1, 28) + bytes(28)
    assert decoder.feed(euler) is None
    assert decoder.feed(protocol.encode_header('25', 1, 0, True, 1, 12) + b'00:00:01.000') is None
    assert decoder.feed(_datagram(sample=1, character_id=0)) is None
    assert decoder.feed(_datagram(sample=1, character_id=1)).character_id == 1
    assert decoder.counts.ignored_types == {'01': 1, '25': 1}
    assert decoder.counts.other_characters == 1
    assert dict(decoder.counts.as_pairs())['ignored_types'] == '2'


def test_joint_angles_matched_by_segment_pair():
    angles = {'jRightElbow': [1.0, 2.0, 95.5], 'jLeftKnee': [0.0, -3.0, 40.0]}
    datagrams = protocol.encode_joint_angles(3, angles, point_ids={'jRightElbow': (2, 1)})
    records = np.frombuffer(datagrams[0][24:], protocol.JOINT_RECORD)
    # 256 * segment id + point id (spec section 2.5.10): right upper arm 9, forearm 10.
    assert records['parent'][0] == 256 * 9 + 2 and records['child'][0] == 256 * 10 + 1
    # MVN's ergonomic joints connect other segments: counted, not matched.
    extra = np.zeros(1, protocol.JOINT_RECORD)
    extra[0] = (256 * 5 + 1, 256 * 13 + 1, (1.0, 2.0, 3.0))
    data = (protocol.encode_header('20', 3, 0, True, 3, 60) + datagrams[0][24:]
            + extra.tobytes())
    decoder = StreamDecoder()
    assert decoder.feed(data) is None
    assert decoder.counts.joint_angle_samples == 1
    got = protocol.decode_joint_angles(data[24:], protocol.parse_header(data))
    assert set(got) == set(angles)
    np.testing.assert_allclose(got['jRightElbow'], angles['jRightElbow'])


@pytest.mark.parametrize('record, reason', [
    ((256 * 40 + 1, 256 * 2, (0.0, 0.0, 0.0)), 'unknown segment id 40'),
    ((256 * 1, 256 * 2, (0.0, np.nan, 0.0)), 'joint angle of segments (1, 2) is not finite'),
])
def test_malformed_joint_angles(record, reason):
    records = np.zeros(1, protocol.JOINT_RECORD)
    records[0] = record
    data = protocol.encode_header('20', 1, 0, True, 1, 20) + records.tobytes()
    with pytest.raises(StreamError) as caught:
        StreamDecoder().feed(data)
    assert reason in str(caught.value) and 'MXTP20, sample 1' in str(caught.value)


def test_every_mvn_joint_connects_adjacent_segments():
    assert len(protocol.JOINT_NAMES) == 22
    assert len(protocol.JOINT_BY_SEGMENT_IDS) == 22
    for parent, child in protocol.JOINT_BY_SEGMENT_IDS:
        assert 1 <= parent < child <= 23


MVNX = pathlib.Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'xsens' / \
    'kicking-003.mvnx'


@pytest.fixture
def receiver():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(('127.0.0.1', 0))
    sock.settimeout(5.0)
    yield sock
    sock.close()


def _receive(sock, decoder, samples):
    out = []
    while len(out) < samples:
        got = decoder.feed(sock.recv(65535))
        if got is not None:
            out.append(got)
    return out


def test_stream_command_sends_the_recording(receiver, capsys):
    recording = read_mvnx(MVNX)
    port = receiver.getsockname()[1]
    status = cli.main(['stream', str(MVNX), '--port', str(port), '--rate', '40',
                       '--joint-angles'])
    assert status == 0
    assert 'sent 540 samples (1080 datagrams)' in capsys.readouterr().err
    decoder = StreamDecoder()
    samples = _receive(receiver, decoder, 540)
    last = receiver.recv(65535)  # the last frame's joint angles follow its pose
    decoder.feed(last)
    assert [s.sample_counter for s in samples] == list(range(540))
    assert [s.time_code_ms for s in samples] == list(np.round(recording.time_s * 1000))
    positions = np.stack([s.pose.positions_m for s in samples])
    np.testing.assert_allclose(positions, recording.segment_positions_m, atol=1e-6)
    assert decoder.counts.joint_angle_samples == 540
    # The file's jointAngle of the last frame, matched back to its joint by the segments.
    assert set(protocol.decode_joint_angles(last[24:], protocol.parse_header(last))) == set(
        protocol.JOINT_NAMES)


def test_stream_loop_keeps_counting(receiver):
    stop = threading.Event()
    port = receiver.getsockname()[1]
    result = {}
    sender = threading.Thread(target=lambda: result.update(sent=replay_mvnx(
        MVNX, port, rate=40.0, loop=True, stop=stop)))
    sender.start()
    try:
        samples = _receive(receiver, StreamDecoder(), 600)
    finally:
        stop.set()
        sender.join()
    assert [s.sample_counter for s in samples] == list(range(600))
    times = np.array([s.time_code_ms for s in samples])
    assert np.all(np.diff(times) > 0)
    assert result['sent'].passes >= 2


@pytest.mark.parametrize('argv, message', [
    (['--rate', '0'], 'rate must be a positive number'),
    (['--port', '0'], 'port must be 1..65535, got 0'),
    (['--character-id', '300'], '--character-id must be 0..255'),
])
def test_stream_command_bad_options(argv, message, capsys):
    assert cli.main(['stream', str(MVNX), *argv]) == 2
    assert message in capsys.readouterr().err


def test_stream_command_missing_file(tmp_path, capsys):
    assert cli.main(['stream', str(tmp_path / 'none.mvnx'), '--port', '9']) == 2
    assert 'none.mvnx' in capsys.readouterr().err


def test_far_forward_counter_is_a_restart_not_a_loss():
    decoder = StreamDecoder()
    decoder.feed(_datagram(sample=10))
    assert decoder.feed(_datagram(sample=10 + MAX_GAP + 1)) is not None
    assert (decoder.counts.restarts, decoder.counts.lost) == (1, 0)
    assert decoder.feed(_datagram(sample=10 + MAX_GAP + 3)) is not None
    assert decoder.counts.lost == 1
