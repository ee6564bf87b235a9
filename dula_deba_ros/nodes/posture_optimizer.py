"""``posture_optimizer``: an ergonomic posture on request (``optimize_posture``) or continuously.

Keeps the latest valid posture from ``human/joint_states`` (canonical or human model joint
names, sensor-data QoS). A call of ``optimize_posture`` (std_srvs/Trigger) optimizes it with
the configured model (DULA, DEBA, the smooth relaxation, or exact RULA/REBA with CEM) and
solver (SLSQP or CEM; :mod:`dula_deba_ros.optimization`), keeping the task side's hand where it
is (within ``tolerance_m``), and answers with ``success`` and a JSON summary: scores before and
after, hand error, time, iterations. A successful posture is published on ``optimal_posture``
(sensor_msgs/JointState, canonical names, radians; reliable, transient local, so a late
subscriber still gets the last one), stamped with the posture it started from. No posture yet,
a failed solve (unreachable hand, start outside the ranges of motion) or a missed
``deadline_s`` answer ``success`` false with the reason, and publish nothing. A bad joint state
(NaN, unknown or missing joints, an angle beyond its range of motion by more than
``rom_margin_deg``) is not kept: it is counted, logged (at most once a second) and named in the
next answer (``rejected``, ``last_rejection``); the posture before it stays the latest.

Continuous mode (``mode`` ``continuous``; the service stays): a timer at ``rate_hz`` (wall
clock) solves the latest posture if a new one came since the last solve, warm-started from the
previous solution (:class:`~dula_deba_ros.optimization.continuous.ContinuousSolver`, its own
solver), within ``deadline_s``, and publishes it on ``optimal_posture`` with the posture's
stamp. A solve that misses the deadline or fails publishes nothing new. Every solve is
reported on ``optimizer/state`` (std_msgs/String, JSON: published or not, warm, status,
iterations, time, scores, and the counts of solves, accepted, late and failed ones). All in
one SingleThreadedExecutor: intake waits for at most one solve (``deadline_s``), and a timer
tick missed while a solve runs is not made up.
"""
import json
import time

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, check_range_of_motion, DEFAULT_ROM_MARGIN_DEG)
from dula_deba_ros.exceptions import DulaDebaError, JointError
from dula_deba_ros.inputs.joint_state import canonical_posture, check_neutral
from dula_deba_ros.nodes.optimizer_core import (
    build_continuous, build_solver, continuous_state, failure, MODES, summary)
from dula_deba_ros.nodes.runner import (
    declare, ParameterSpec, run_nodes, scoring_parameter_specs, sensor_data_qos)
from dula_deba_ros.nodes.skeleton_markers import GhostPublisher, LATCHED_QOS
from dula_deba_ros.optimization.names import MODELS, SOLVERS

NODE_NAME = 'posture_optimizer'


def parameter_specs() -> list:
    """Every parameter of the node, with its default and description."""
    return scoring_parameter_specs() + [
        ParameterSpec('mode', 'service', f'one of {MODES}: solve on optimize_posture only, or '
                      'also re-solve the newest posture continuously', read_only=True,
                      choices=MODES),
        ParameterSpec('rate_hz', 30.0, 'continuous mode: most solves per second (wall clock)',
                      read_only=True),
        ParameterSpec('model', 'dula', f'what to minimize, one of {MODELS}', read_only=True,
                      choices=MODELS),
        ParameterSpec('model_path', '', 'checkpoint of a dula/deba model; empty: the '
                      'installed one', read_only=True),
        ParameterSpec('solver', 'slsqp', f'one of {SOLVERS}', read_only=True, choices=SOLVERS),
        ParameterSpec('side', 'right', 'task side: its hand is kept, its score minimized',
                      read_only=True),
        ParameterSpec('tolerance_m', 0.005, 'largest hand displacement, m', read_only=True),
        ParameterSpec('orientation_tolerance_deg', 0.0, 'largest hand rotation, deg; 0: free',
                      read_only=True),
        ParameterSpec('free_joints', [], 'canonical joints the solver moves; empty: trunk, '
                      'neck and the task arm', read_only=True, list_of_str=True),
        ParameterSpec('deadline_s', 0.5, 'wall-clock budget of a solve, s; 0: none',
                      read_only=True),
        ParameterSpec('soft_kind', 'rula', 'score the soft model relaxes: rula or reba',
                      read_only=True),
        ParameterSpec('soft_temperature_deg', 2.0, 'temperature of the soft model, deg',
                      read_only=True),
        ParameterSpec('cem_samples', 2000, 'CEM population per iteration', read_only=True),
        ParameterSpec('seed', 0, 'CEM seed', read_only=True),
        ParameterSpec('human_height_m', 1.75, 'body height of the human model, m',
                      read_only=True),
        ParameterSpec('neutral_joints', [], 'canonical joints a message may omit (taken as 0)',
                      read_only=True, list_of_str=True, check=check_neutral),
        ParameterSpec('rom_margin_deg', DEFAULT_ROM_MARGIN_DEG, 'a posture with an angle beyond '
                      'its range of motion by more than this is a bad message, deg; .inf: no '
                      'check', read_only=True, at_least=0),
    ]


class PostureOptimizer(Node):
    """The optimizer node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Declare and check the parameters, build the solver, create the interfaces."""
        super().__init__(NODE_NAME, **kwargs)
        from dula_deba_ros.kinematics.human import HumanModel
        self._values = values = declare(self, parameter_specs())
        human = HumanModel(values['human_height_m'])
        self._solver = build_solver(values, human)
        self._continuous = None
        if values['mode'] == 'continuous':
            self._continuous = build_continuous(values, human)
        self._ghost = GhostPublisher(self, human)
        self._latest = None
        self._received = self._solved = 0  # valid postures kept; the last one solved
        self.rejected = 0
        self._last_problem = None
        self._last_error_s = -float('inf')
        self.create_subscription(JointState, 'human/joint_states', self._on_joint_state,
                                 sensor_data_qos(5))
        self._publisher = self.create_publisher(JointState, 'optimal_posture',
                                                LATCHED_QOS)
        self.create_service(Trigger, 'optimize_posture', self._on_optimize)
        if self._continuous is not None:
            self._state = self.create_publisher(String, 'optimizer/state', 10)
            self.create_timer(1.0 / values['rate_hz'], self._on_timer)
        self.get_logger().info(f'optimize_posture: {values["model"]} by {values["solver"]}, '
                               f'{values["side"]} hand held; mode {values["mode"]}')

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            posture, _ = canonical_posture(msg.name, msg.position, msg.velocity, msg.effort,
                                           neutral=self._values['neutral_joints'])
            check_range_of_motion(posture, self._values['rom_margin_deg'])
        except JointError as error:
            self.rejected += 1
            self._last_problem = str(error)
            # Throttled here, not by rclpy (which inspects the caller's frame on every call).
            now = time.monotonic()
            if now - self._last_error_s >= 1.0:
                self._last_error_s = now
                self.get_logger().error(f'human/joint_states: {error}; posture not kept '
                                        f'({self.rejected} rejected in all)')
            return
        self._latest = (posture, msg.header.stamp)
        self._received += 1
        self._last_problem = None

    def _on_timer(self) -> None:
        """Continuous mode: solve the latest posture if it is new; publish it if in time."""
        if self._latest is None or self._solved == self._received:
            return
        self._solved = self._received
        posture, stamp = self._latest
        stamp_s = stamp.sec + stamp.nanosec * 1e-9
        try:
            accepted = self._continuous.step(posture, stamp_s=stamp_s)
        except DulaDebaError as error:
            now = time.monotonic()
            if now - self._last_error_s >= 1.0:
                self._last_error_s = now
                self.get_logger().error(f'continuous solve: {error}')
            return
        if accepted is not None:
            self._publish(accepted.result.posture_rad, stamp)
        self._state.publish(String(data=continuous_state(
            self._continuous, accepted, stamp_s, rejected=self.rejected)))

    def _publish(self, posture_rad, stamp) -> None:
        msg = JointState(name=list(CANONICAL_JOINTS), position=posture_rad.tolist())
        msg.header.stamp = stamp
        self._publisher.publish(msg)
        self._ghost.publish(posture_rad, stamp)

    def _on_optimize(self, request, response):
        """Optimize the latest posture; answer with success and a JSON summary."""
        if self._latest is None:
            response.success = False
            reason = 'no posture received on human/joint_states yet'
            if self._last_problem is not None:
                reason = f'no valid posture yet; last rejected: {self._last_problem}'
            response.message = failure(reason, rejected=self.rejected)
            return response
        posture, stamp = self._latest
        result = self._solver.solve(posture)
        response.success = bool(result.success)
        response.message = json.dumps(summary(
            result, stamp.sec + stamp.nanosec * 1e-9, rejected=self.rejected,
            last_rejection=self._last_problem))
        if result.success:
            self._publish(result.posture_rad, stamp)
        else:
            self.get_logger().warning(f'optimize_posture: {result.status}: {result.message}')
        return response


def main(args=None) -> int:
    """Run the node until Ctrl-C or shutdown; return the exit status."""
    return run_nodes([PostureOptimizer], args, one_math_thread=True)


if __name__ == '__main__':
    raise SystemExit(main())
