"""Every node in one process, one SingleThreadedExecutor: ``dula-deba bringup`` and its demo.

:func:`run_bringup` starts the simulated cell (or a bag replay), the ergonomics monitor, the
posture optimizer and optionally a recorder, and spins them until Ctrl-C. :func:`run_demo`
runs the cell's task without and then with posture feedback, in each feedback mode (service:
the cell asks ``optimize_posture`` every ``feedback_period_s`` and accepts the answer;
continuous: the optimizer re-solves at its ``rate_hz`` and the cell accepts its newest posture
that often), observes what the monitor publishes, and writes the comparison
(:mod:`dula_deba_ros.simulation.demo_report`).
Parameters from a ``--params-file`` apply by node name; the ones given here win.
"""
from dataclasses import dataclass
import json
import time
from typing import Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.nodes.ergonomics_dashboard import ErgonomicsDashboard
from dula_deba_ros.nodes.ergonomics_monitor import ErgonomicsMonitor
from dula_deba_ros.nodes.posture_optimizer import PostureOptimizer
from dula_deba_ros.nodes.runner import run_nodes, stamp_ns
from dula_deba_ros.nodes.teleop_sim import TeleopSim


def overrides(values: dict) -> list:
    """Parameter overrides for a node's ``parameter_overrides`` from a plain dict."""
    return [Parameter(name, value=value) for name, value in values.items()]


class DemoObserver(Node):
    """Keeps the monitor's RULA and DULA and the cell's states, joined by header stamp."""

    def __init__(self, **kwargs):
        """Subscribe to ``ergonomics/assessment`` and ``teleop/state``."""
        super().__init__('demo_observer', **kwargs)
        self.scores = {}
        self.states = {}
        self.last_state = None
        self.create_subscription(DiagnosticArray, 'ergonomics/assessment', self._on_assessment,
                                 1000)
        self.create_subscription(String, 'teleop/state', self._on_state, 1000)
        self.solves = []  # optimizer/state of a continuous optimizer, parsed
        self.create_subscription(String, 'optimizer/state',
                                 lambda msg: self.solves.append(json.loads(msg.data)), 1000)

    def _on_assessment(self, msg: DiagnosticArray) -> None:
        values = {status.name.split(': ')[-1]: float(kv.value)
                  for status in msg.status for kv in status.values if kv.key == 'score'}
        if 'rula' in values and 'dula' in values:
            self.scores[stamp_ns(msg.header.stamp)] = values

    def _on_state(self, msg: String) -> None:
        state = json.loads(msg.data)
        self.states[state['stamp_ns']] = state
        self.last_state = state

    def record(self, task: str, optimizations: list):
        """The run as a :class:`~dula_deba_ros.simulation.demo_report.RunRecord`."""
        from dula_deba_ros.simulation.demo_report import RunRecord
        run = RunRecord(task=task, optimizations=optimizations)
        for stamp, state in sorted(self.states.items()):
            score = self.scores.get(stamp)
            if score is None:
                continue
            run.time_s.append(state['time_s'])
            run.rula.append(score['rula'])
            run.dula.append(score['dula'])
            run.phase.append(state['phase'])
        last = self.last_state or {}
        run.completion_s = last.get('time_s') if last.get('phase') == 'done' else None
        run.clutches = last.get('clutches', 0)
        run.suggestions = last.get('suggestions', 0)
        return run


@dataclass(frozen=True)
class DemoOptions:
    """Settings of the demo.

    Attributes:
        task: Task type of the cell.
        feedback_period_s: How often the cell asks for a posture in the feedback run, s.
        acceptance: Alpha of the operator model.
        time_scale: Simulated seconds per second.
        rate_hz: Cell ticks per second.
        max_run_s: Longest wall-clock time of a run, s.
        feedback_modes: The feedback runs after the one without: ``service``, ``continuous``.
    """

    task: str = 'pick_and_place'
    feedback_period_s: float = 3.0
    acceptance: float = 1.0
    time_scale: float = 1.0
    rate_hz: float = 50.0
    max_run_s: float = 120.0
    feedback_modes: tuple = ('service', 'continuous')


def _spin(executor, done, timeout_s: float) -> bool:
    """Spin until ``done()`` or the timeout; return whether ``done()`` came true."""
    deadline = time.monotonic() + timeout_s
    while rclpy.ok() and not done():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.05)
    return done()


def _demo_run(options: DemoOptions, feedback: Optional[str], dashboard=None):
    """One run of the cell with ``feedback`` (None, ``service``, ``continuous``); its record."""
    executor = SingleThreadedExecutor()
    nodes = [DemoObserver(), ErgonomicsMonitor(parameter_overrides=overrides(
        {'methods': ['rula', 'dula'], 'markers': False}))]
    if feedback:
        nodes.append(PostureOptimizer(parameter_overrides=overrides(
            {'model': 'dula', 'mode': feedback})))
    try:
        for node in nodes:
            executor.add_node(node)
        if dashboard is not None:  # shared by the runs, destroyed by run_demo
            executor.add_node(dashboard)
        _spin(executor, lambda: nodes[1].count_subscribers('ergonomics/assessment') > 0, 10.0)
        cell = TeleopSim(parameter_overrides=overrides({
            'task': options.task, 'time_scale': options.time_scale,
            'rate_hz': options.rate_hz, 'acceptance': options.acceptance,
            'feedback_period_s': options.feedback_period_s if feedback else 0.0,
            'feedback_mode': feedback or 'service',
            'exit_when_done': True, 'wait_for_subscribers': len(nodes) - 1}))
        nodes.append(cell)
        executor.add_node(cell)
        _spin(executor, lambda: cell.finished, options.max_run_s)
        _spin(executor, lambda: False, 0.3)  # the last assessments
        answers = cell.answers if feedback != 'continuous' else [
            {**solve, 'success': solve['published']} for solve in nodes[0].solves]
        return nodes[0].record(options.task, answers)
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()


def run_demo(options: DemoOptions, out_dir, args: Optional[Sequence[str]] = None) -> dict:
    """Run the task without and with each feedback and write the report; return its summary."""
    from dula_deba_ros.threads import limited_threads
    from dula_deba_ros.simulation.demo_report import write_report
    # Without rclpy's signal handlers, as in run_nodes: Ctrl-C is a KeyboardInterrupt on this
    # thread, and the context is shut down here, after the nodes, not from a thread of rclpy's.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    dashboard = None
    try:
        with limited_threads(1):
            try:  # the demo's dashboard (it prints its address), if it can serve
                dashboard = ErgonomicsDashboard()
            except ConfigError as error:
                rclpy.logging.get_logger('dula_deba_ros').warning(f'no dashboard: {error}')
            runs = {'without_feedback': _demo_run(options, None, dashboard)}
            for mode in options.feedback_modes:
                name = 'with_feedback' if mode == 'service' else f'{mode}_feedback'
                runs[name] = _demo_run(options, mode, dashboard)
    finally:
        if dashboard is not None:
            dashboard.close()
            dashboard.destroy_node()
        rclpy.try_shutdown()
    return write_report(runs, out_dir)


def run_bringup(*, replay: Optional[str] = None, record: Optional[str] = None,
                record_topics: Sequence[str] = ('human/joint_states', 'ergonomics/assessment'),
                task: str = 'pick_and_place', feedback_period_s: float = 0.0,
                feedback_mode: Optional[str] = None,
                args: Optional[Sequence[str]] = None) -> int:
    """Run every node in one process until Ctrl-C; return the exit status.

    Args:
        replay: A bag to play instead of running the simulated cell.
        record: A bag directory to record ``record_topics`` into.
        record_topics: Topics to record.
        task: The cell's task type.
        feedback_period_s: How often the cell asks for a posture (0: never).
        feedback_mode: ``service`` (the cell calls optimize_posture) or ``continuous`` (the
            optimizer re-solves continuously; the cell takes its newest posture); None: as
            the parameters say (default service).
        args: rclpy arguments (``--ros-args --params-file ...``).
    """
    from dula_deba_ros.nodes.bag_record import BagRecord
    from dula_deba_ros.nodes.bag_replay import BagReplay
    optimizer, cell = {}, {'task': task, 'feedback_period_s': feedback_period_s, 'loop': True}
    if feedback_mode is not None:
        optimizer['mode'] = cell['feedback_mode'] = feedback_mode
    factories = [ErgonomicsMonitor, lambda: PostureOptimizer(parameter_overrides=overrides(
        optimizer)), ErgonomicsDashboard]
    if replay:
        factories.append(lambda: BagReplay(parameter_overrides=overrides(
            {'bag': replay, 'exit_when_done': False})))
    else:
        factories.append(lambda: TeleopSim(parameter_overrides=overrides(cell)))
    if record:
        factories.append(lambda: BagRecord(parameter_overrides=overrides(
            {'bag': record, 'topics': list(record_topics), 'exit_when_done': False})))
    return run_nodes(factories, args, one_math_thread=True)
