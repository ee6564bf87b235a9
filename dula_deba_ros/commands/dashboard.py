"""``dula-deba dashboard``: serve the live dashboard (ergonomics_dashboard node) for a browser."""
import argparse

from dula_deba_ros.commands import PROG

DESCRIPTION = """\
Serve the live ergonomics dashboard: a read-only web page showing the monitor's RULA, REBA,
DULA and DEBA with their action/risk levels, a 60 s chart, the body coloured by part risk
(front and side), the three joints to change first, the optimizer's suggested posture and the
teleoperation state. It subscribes to the monitor's, the optimizer's and the cell's topics (run
them with "dula-deba bringup" or as nodes) and prints its address. Bound to 127.0.0.1 unless
--host says otherwise; any other address requires a token (--token, or a random one printed at
start)."""

EPILOG = f"""\
exit status: 0 stopped by Ctrl-C; 2 bad configuration (address in use, no token).

examples:
  {PROG} dashboard
  {PROG} dashboard --port 9000 --ros-args -r __ns:=/cell"""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``dashboard`` options to ``parser``."""
    parser.add_argument('--host', default='127.0.0.1',
                        help='address to serve on (default: 127.0.0.1)')
    parser.add_argument('--port', type=int, default=8765, help='TCP port (default: 8765)')
    parser.add_argument('--token', default='',
                        help='token for the page and the WebSocket (default: none on loopback, '
                             'a random one elsewhere)')
    parser.add_argument('--ros-args', dest='ros_args', nargs=argparse.REMAINDER, default=[],
                        metavar='ARG', help='the rest goes to ROS 2, e.g. --ros-args -p '
                                            'max_rate_hz:=10')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba dashboard`` until Ctrl-C; return the exit status."""
    from dula_deba_ros.nodes.ergonomics_dashboard import main

    # Quoted: ROS reads -p values as YAML, where a token of digits would be a number.
    ros_args = [PROG, '--ros-args', '-p', f"host:='{args.host}'", '-p', f'port:={args.port}']
    if args.token:
        ros_args += ['-p', f"token:='{args.token}'"]
    return main(ros_args + list(args.ros_args))
