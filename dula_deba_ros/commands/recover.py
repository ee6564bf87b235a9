"""``dula-deba recover BAG``: close a bag whose recorder was killed, in place.

``bag_record`` flushes its bag every ``flush_period_s``; a SIGKILL leaves an MCAP file without
its footer (and a ``metadata.yaml`` of the last flush). This command cuts the file after its
last whole record, closes it, and rewrites ``metadata.yaml``, so that rosbags and ``ros2 bag``
read the bag (:func:`dula_deba_ros.inputs.bags.recording.recover_bag`). ``dula-deba report``
and ``bag_replay`` read an unclosed bag without it.
"""
import argparse


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``recover`` options to ``parser``."""
    parser.add_argument('bag', help='the bag directory')


def run(args) -> int:
    """Recover the bag; print what was done."""
    from dula_deba_ros.inputs.bags.recording import recover_bag
    recovery = recover_bag(args.bag)
    closed = ', '.join(recovery.closed_files) or 'nothing to close'
    print(f'{recovery.bag}: {closed}; {recovery.dropped_bytes} bytes of an unfinished write '
          f'dropped; {recovery.messages} messages')
    return 0
