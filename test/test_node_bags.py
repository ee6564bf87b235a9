"""bag_replay and bag_record as processes: round trips through ROS, rates, damaged bags."""
import re
import time

import numpy as np
from ros_harness import NodeProcess

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.inputs.bags.files import (
    read_joint_states, read_messages, TYPESTORE, write_joint_states, write_messages)

REPLAY = 'dula_deba_ros.nodes.bag_replay'
RECORD = 'dula_deba_ros.nodes.bag_record'
TYPES = TYPESTORE.types


def trajectory(n, rate_hz=100.0, seed=0):
    """Times (s) at ``rate_hz`` from 5 s and random postures (rad), shape (n, 22)."""
    rng = np.random.default_rng(seed)
    return 5.0 + np.arange(n) / rate_hz, rng.uniform(-1.0, 1.0, (n, len(CANONICAL_JOINTS)))


def pose(stamp_ns, x):
    """A rosbags PoseStamped at ``x`` metres."""
    sec, nanosec = divmod(stamp_ns, 10**9)
    return TYPES['geometry_msgs/msg/PoseStamped'](
        header=TYPES['std_msgs/msg/Header'](
            stamp=TYPES['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec),
            frame_id='world'),
        pose=TYPES['geometry_msgs/msg/Pose'](
            position=TYPES['geometry_msgs/msg/Point'](x=x, y=0.0, z=1.0),
            orientation=TYPES['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)))


def wait_ok(process, timeout_s=60.0):
    """Wait for a process to end by itself; assert exit status 0."""
    status = process.wait(timeout_s)
    assert status == 0, process.output()


def test_replay_and_record_round_trip_at_twice_the_rate(ros_env, tmp_path):
    time_s, positions = trajectory(60)
    source = write_joint_states(tmp_path / 'source', time_s, CANONICAL_JOINTS, positions)
    poses = [('/robot/pose', int(t * 1e9) + 1000, 'geometry_msgs/msg/PoseStamped',
              pose(int(t * 1e9) + 1000, float(i))) for i, t in enumerate(time_s[::10])]
    extra = write_messages(tmp_path / 'poses', poses)
    recorder = NodeProcess(RECORD, ros_env, tmp_path / 'record', {
        'bag': str(tmp_path / 'recorded'), 'topics': ['human/joint_states'],
        'max_messages': len(time_s)})
    replay = NodeProcess(REPLAY, ros_env, tmp_path / 'replay', {
        'bag': str(source), 'rate': 2.0, 'wait_for_subscribers': 1, 'start_delay_s': 1.0})
    try:
        wait_ok(replay)
        wait_ok(recorder)
    finally:
        for process in (replay, recorder):
            if process.alive():
                process.stop()
    got_time_s, names, got_positions = read_joint_states(tmp_path / 'recorded')
    assert names == CANONICAL_JOINTS
    np.testing.assert_allclose(got_time_s, time_s, atol=1e-9)
    np.testing.assert_array_equal(got_positions, positions)
    received_ns = [t for _, t, _, _ in read_messages(tmp_path / 'recorded')]
    # Recorded every 10 ms, played at rate 2: 5 ms apart, so the last 30 arrive over about
    # 145 ms (at rate 1: 290 ms; unpaced: a few ms). Messages sent before the recorder matched
    # arrive in a burst, so only the last 30 are timed, over their whole span (robust to the
    # jitter of single arrivals on a loaded machine).
    span_s = (received_ns[-1] - received_ns[-30]) * 1e-9
    assert 0.100 < span_s < 0.220, span_s
    assert 'played 60 messages' in replay.output()
    # Any message type plays: a PoseStamped bag, recorded into sqlite3, stopped with SIGINT.
    recorder = NodeProcess(RECORD, ros_env, tmp_path / 'record2', {
        'bag': str(tmp_path / 'poses_copy'), 'topics': ['/robot/pose'], 'storage': 'sqlite3'})
    replay = NodeProcess(REPLAY, ros_env, tmp_path / 'replay2', {
        'bag': str(extra), 'rate': 10.0, 'wait_for_subscribers': 1, 'start_delay_s': 0.5})
    try:
        wait_ok(replay)
        time.sleep(1.0)  # let the last reliable messages arrive
    finally:
        status = recorder.stop()
    assert status == 0, recorder.output()
    copied = list(read_messages(tmp_path / 'poses_copy'))
    assert (tmp_path / 'poses_copy' / 'poses_copy.db3').is_file()
    assert [m.pose.position.x for *_, m in copied] == [float(i) for i in range(len(poses))]
    assert {t for t, *_ in copied} == {'/robot/pose'}


def test_truncated_bag_plays_what_was_read_and_says_so(ros_env, tmp_path):
    time_s, positions = trajectory(6000, rate_hz=1000.0)
    bag = write_joint_states(tmp_path / 'long', time_s, CANONICAL_JOINTS, positions)
    mcap = bag / 'long.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) * 2 // 3])
    (bag / 'metadata.yaml').unlink()
    replay = NodeProcess(REPLAY, ros_env, tmp_path / 'replay', {'bag': str(bag), 'rate': 100.0})
    status = replay.wait(60.0)
    log = replay.output()
    assert status == 1, log
    assert 'truncated bag' in log
    played = int(re.search(r'played (\d+) messages', log).group(1))
    assert 0 < played < len(time_s)


def test_missing_bag_or_topic_is_a_clear_error_at_start_up(ros_env, tmp_path):
    replay = NodeProcess(REPLAY, ros_env, tmp_path / 'missing', {
        'bag': str(tmp_path / 'nothing_here')})
    assert replay.wait(60.0) == 2
    assert 'no such bag' in replay.output()
    time_s, positions = trajectory(3)
    bag = write_joint_states(tmp_path / 'small', time_s, CANONICAL_JOINTS, positions)
    replay = NodeProcess(REPLAY, ros_env, tmp_path / 'topic', {
        'bag': str(bag), 'topics': ['/no/such/topic']})
    assert replay.wait(60.0) == 2
    assert '/no/such/topic' in replay.output()
    recorder = NodeProcess(RECORD, ros_env, tmp_path / 'exists', {
        'bag': str(bag), 'topics': ['human/joint_states']})
    assert recorder.wait(60.0) == 2
    assert 'exists already' in recorder.output()
