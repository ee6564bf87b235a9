"""BagWriter's flush policy and recover_bag, without ROS: a writer process killed with SIGKILL."""
import dataclasses
import os
import signal
import time

import pytest
from rosbags.highlevel import AnyReader

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.bags.files import read_messages, TYPESTORE
from dula_deba_ros.inputs.bags.recording import BagWriter, recover_bag

STRING = 'std_msgs/msg/String'


def cdr(index):
    """A std_msgs/String holding ``index``, as CDR bytes."""
    return TYPESTORE.serialize_cdr(TYPESTORE.types[STRING](data=str(index)), STRING)


def killed_writer(bag, storage, seconds, flush_period_s=0.1):
    """Write a message every 5 ms in a child process, SIGKILL it after ``seconds``.

    Returns:
        How many messages the child had written (it counts into a pipe) before the last
        flush period began: all of those must be in the bag.
    """
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: write until killed
        os.close(read_end)
        writer = BagWriter(bag, storage=storage, flush_period_s=flush_period_s)
        for index in range(10**6):
            writer.write('/chatter', time.time_ns(), STRING, cdr(index))
            os.write(write_end, b'.')
            time.sleep(0.005)
        os._exit(0)
    os.close(write_end)
    time.sleep(seconds)
    kill_ns = time.time_ns()
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    written = len(os.read(read_end, 10**6))
    os.close(read_end)
    return written, kill_ns


def rosbags_values(bag):
    """The String values rosbags reads from ``bag``."""
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        return [int(reader.deserialize(raw, c.msgtype).data) for c, _, raw in reader.messages()]


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_killed_writer_leaves_every_message_older_than_its_flush_period(tmp_path, storage):
    bag = tmp_path / 'bag'
    written, kill_ns = killed_writer(bag, storage, 1.0)
    values = [int(m.data) for *_, m in read_messages(bag)]
    stamps = [t for _, t, _, _ in read_messages(bag)]
    assert values == list(range(len(values)))
    # The kill can land after a message is written and before the child counts it: one more.
    assert 0 < len(values) <= written + 1
    # The last flush came at most one period (0.1 s) and one message before the kill; 0.5 s
    # leaves room for a loaded machine.
    assert stamps[-1] > kill_ns - 500_000_000
    recovery = recover_bag(bag)
    assert recovery.messages == len(values)
    assert recovery.closed_files == (('bag.mcap',) if storage == 'mcap' else ())
    assert rosbags_values(bag) == values
    assert recover_bag(bag) == dataclasses.replace(recovery, closed_files=(), dropped_bytes=0)


def test_an_unfinished_record_is_cut_and_a_cut_inside_one_is_truncation(tmp_path):
    bag = tmp_path / 'bag'
    killed_writer(bag, 'mcap', 0.5)
    mcap = bag / 'bag.mcap'
    whole = len(list(read_messages(bag)))
    with mcap.open('ab') as handle:
        handle.write(b'\x06' + (1000).to_bytes(8, 'little') + b'half a chunk')
    with pytest.raises(InputFileError, match='truncated bag'):
        list(read_messages(bag))
    recovery = recover_bag(bag)
    assert recovery.dropped_bytes == 21 and recovery.messages == whole
    assert len(rosbags_values(bag)) == whole


def test_sqlite3_bag_without_metadata_is_read_from_its_database(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag, storage='sqlite3') as writer:
        for index in range(5):
            writer.write('chatter', 10**9 + index, STRING, cdr(index))
    (bag / 'metadata.yaml').unlink()
    assert [int(m.data) for *_, m in read_messages(bag)] == list(range(5))
    assert recover_bag(bag).messages == 5
    assert rosbags_values(bag) == list(range(5))


def test_closing_writes_a_whole_bag_and_bad_input_is_named(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag, flush_period_s=10.0) as writer:
        writer.write('chatter', 1, STRING, cdr(0))
        assert writer.durable == 0
        writer.flush()
        assert writer.durable == 1
        writer.write('chatter', 2, STRING, cdr(1))
    assert rosbags_values(bag) == [0, 1]
    with pytest.raises(FileExistsError):
        BagWriter(bag)
    with pytest.raises(InputFileError, match='no such bag directory'):
        recover_bag(tmp_path / 'nothing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(InputFileError, match='no .mcap or .db3'):
        recover_bag(tmp_path / 'empty')
    (tmp_path / 'foreign').mkdir()
    (tmp_path / 'foreign' / 'foreign.mcap').write_bytes(b'not an mcap file')
    with pytest.raises(InputFileError, match='not an MCAP file'):
        recover_bag(tmp_path / 'foreign')
