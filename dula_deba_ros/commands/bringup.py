"""``dula-deba bringup``: run every ROS 2 node in one process, or the live demo with its report."""
import argparse
import json
import sys

from dula_deba_ros.commands import PROG
from dula_deba_ros.nodes.optimizer_core import MODES as FEEDBACK_MODES
from dula_deba_ros.simulation.tasks import TASK_TYPES

DEFAULT_OUT = 'out/teleop_demo'

DESCRIPTION = """\
Run the package's ROS 2 nodes in one process with one SingleThreadedExecutor: the simulated
teleoperation cell (teleop_sim; or bag_replay with --replay), ergonomics_monitor,
posture_optimizer (optimize_posture service) and, with --record, bag_record. Runs until
Ctrl-C. ROS parameters come from --params-file (by node name, as in config/*.yaml).

--feedback-mode continuous runs posture_optimizer in mode continuous (re-solving the newest
posture at its rate_hz, warm-started) and the cell takes its newest recent suggestion every
--feedback-period-s seconds instead of calling optimize_posture.

--demo instead runs the cell's task without and then with posture feedback, once per feedback
mode (default both: service, where the cell asks optimize_posture every --feedback-period-s
seconds, and continuous), the operator accepting --acceptance of each suggestion; it watches
the monitor's RULA and DULA and writes to --out: scores.png (RULA and DULA over time, every
run), summary.json and report.md (task completion times, mean scores, risk reduction of each
feedback mode)."""

EPILOG = f"""\
exit status: 0 done; 2 bad configuration; 130 interrupted.

examples:
  {PROG} bringup --task welding --feedback-period-s 3
  {PROG} bringup --task welding --feedback-period-s 1 --feedback-mode continuous
  {PROG} bringup --replay recording.mcap --record scored_bag
  {PROG} bringup --demo --task pick_and_place --out {DEFAULT_OUT}"""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``bringup`` options to ``parser``."""
    parser.add_argument('--task', choices=TASK_TYPES, default='pick_and_place',
                        help='task of the simulated cell (default: pick_and_place)')
    parser.add_argument('--feedback-period-s', type=float, default=None,
                        help='ask for a posture this often, simulated s (default: 0, never; '
                             'the demo: 3)')
    parser.add_argument('--feedback-mode', choices=FEEDBACK_MODES, default=None,
                        help='service: the cell calls optimize_posture; continuous: the '
                             'optimizer re-solves continuously (default: service; the demo: '
                             'both, one run each)')
    parser.add_argument('--acceptance', type=float, default=1.0,
                        help='share of a suggestion the operator takes on, 0..1 (default: 1)')
    parser.add_argument('--time-scale', type=float, default=1.0,
                        help='demo: simulated seconds per second (default: 1)')
    parser.add_argument('--replay', metavar='BAG', help='play a bag instead of the cell')
    parser.add_argument('--record', metavar='BAG', help='record into this new bag')
    parser.add_argument('--record-topic', metavar='TOPIC', action='append',
                        help='topic to record (repeat; default: human/joint_states and '
                             'ergonomics/assessment)')
    parser.add_argument('--params-file', metavar='FILE.yaml', help='ROS 2 parameter file')
    parser.add_argument('--ros-args', dest='ros_args', nargs=argparse.REMAINDER, default=[],
                        metavar='ARG', help='the rest goes to ROS 2 for every node, e.g. '
                                            '--ros-args -r __ns:=/cell')
    parser.add_argument('--demo', action='store_true',
                        help='run the task without and with feedback and write the report')
    parser.add_argument('--out', default=DEFAULT_OUT,
                        help=f'demo: folder of the report (default: {DEFAULT_OUT})')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba bringup``; return the exit status."""
    from dula_deba_ros.exceptions import ConfigError
    from dula_deba_ros.nodes import bringup

    if not 0.0 <= args.acceptance <= 1.0:
        raise ConfigError(f'--acceptance must be in [0, 1], got {args.acceptance}')
    if args.feedback_period_s is not None and not args.feedback_period_s >= 0:
        raise ConfigError('--feedback-period-s must be >= 0')
    if not args.time_scale > 0:
        raise ConfigError('--time-scale must be > 0')
    ros_args = [PROG, '--ros-args', *args.ros_args]
    if args.params_file:
        ros_args += ['--params-file', args.params_file]
    if args.demo:
        options = bringup.DemoOptions(
            task=args.task, acceptance=args.acceptance, time_scale=args.time_scale,
            feedback_period_s=3.0 if args.feedback_period_s is None else args.feedback_period_s,
            feedback_modes=(args.feedback_mode,) if args.feedback_mode else FEEDBACK_MODES)
        summary = bringup.run_demo(options, args.out, ros_args)
        print(json.dumps(summary, indent=2))
        print(f'{PROG}: report written to {args.out}/report.md', file=sys.stderr)
        return 0
    return bringup.run_bringup(
        replay=args.replay, record=args.record,
        record_topics=args.record_topic or ('human/joint_states', 'ergonomics/assessment'),
        task=args.task, feedback_period_s=args.feedback_period_s or 0.0,
        feedback_mode=args.feedback_mode, args=ros_args)
