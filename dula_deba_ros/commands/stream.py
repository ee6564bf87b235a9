"""``dula-deba stream``: replay an MVNX recording as a live Xsens MVN network stream (UDP).

Sends each data frame of the recording as the MVN real-time network streaming protocol, pose
datagrams (type 02: the 23 segments' positions and orientations) and with --joint-angles the
joint angles (type 20), at the recording's frame rate times --rate, to --host:--port: what MVN
Analyze/Animate's Network Streamer sends from a suit. Run the ``xsens_stream`` node on that
port to try the live path without a suit.
"""
import argparse

from dula_deba_ros.commands import PROG
from dula_deba_ros.inputs.xsens_stream import DEFAULT_HOST, DEFAULT_PORT

EPILOG = f"""\
example:
  ros2 run dula_deba_ros xsens_stream &
  {PROG} stream kicking-003.mvnx --port {DEFAULT_PORT} --loop

exit status: 0 sent; 2 bad input (the message names the frame or element; frames before it
were sent); 130 interrupted."""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``stream`` options to ``parser``."""
    parser.add_argument('mvnx', metavar='RECORDING.mvnx', help='the Xsens MVNX file')
    parser.add_argument('--port', type=int, default=DEFAULT_PORT,
                        help=f'UDP port of the receiver (default: {DEFAULT_PORT})')
    parser.add_argument('--host', default=DEFAULT_HOST,
                        help=f'address of the receiver (default: {DEFAULT_HOST})')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='multiple of the recorded frame rate (default: 1)')
    parser.add_argument('--loop', action='store_true', help='start again at the end, until '
                                                            'Ctrl-C')
    parser.add_argument('--joint-angles', action='store_true',
                        help='also send the joint angles (type 20) of each frame')
    parser.add_argument('--character-id', type=int, default=0,
                        help='character id in the headers (default: 0)')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba stream``; return the exit status."""
    import sys

    from dula_deba_ros.exceptions import ConfigError
    from dula_deba_ros.inputs.xsens_stream.replay import replay_mvnx

    if not 0 <= args.character_id <= 255:
        raise ConfigError(f'--character-id must be 0..255, got {args.character_id}')
    result = replay_mvnx(args.mvnx, args.port, host=args.host, rate=args.rate, loop=args.loop,
                         joint_angles=args.joint_angles, character_id=args.character_id)
    print(f'sent {result.samples} samples ({result.datagrams} datagrams) to '
          f'{args.host}:{args.port} in {result.duration_s:.2f} s', file=sys.stderr)
    return 0
