"""``teleop_sim``: the paper's simulated teleoperation cell, live on ROS topics.

The operator (human model) holds the leader KUKA, the follower KUKA tracks it with a motion
scale, and the operator works through one task (:mod:`dula_deba_ros.simulation`). Every tick
(``rate_hz``; ``time_scale`` simulated seconds per second) it publishes ``human/joint_states``
(canonical or human model names), ``leader/joint_states`` and ``follower/joint_states``
(sensor_msgs/JointState), ``human/hand_pose``, ``leader/ee_pose``, ``follower/ee_pose`` and
``follower/target_pose`` (geometry_msgs/PoseStamped), ``teleop/progress`` (std_msgs/Float64,
0..1) and ``teleop/state`` (std_msgs/String, JSON: simulated time, phase, progress, task
error, clutches, suggestions, and ``stamp_ns``, the header stamp of the tick's messages).

Posture feedback: postures on ``optimal_posture`` (sensor_msgs/JointState, canonical names,
transient local) are accepted in part (``acceptance``) and may trigger a clutch and
reconfiguration; with ``feedback_period_s`` > 0 the node asks ``optimize_posture``
(std_srvs/Trigger) for one that often, first at 0.5 s. With ``feedback_mode`` ``continuous``
(an optimizer publishing at its own rate) the node calls nothing: at those times it applies the
newest posture received on ``optimal_posture`` if its stamp is at most ``suggestion_max_age_s``
old (else it waits for one; period 0: every new one, each tick). A call unanswered after
``service_timeout_s`` (wall clock) is given up and asked again, at most ``service_retries``
times; then the task goes on without feedback until the next period (an optimizer that was
killed, or a lossy link, never stalls the cell). A retry leaves the earlier calls of the
round open: the first answer to any of them is taken (on a lossy link a lost reply is resent
by DDS a heartbeat later). With ``wait_for_optimizer`` the start waits until
``optimize_posture`` is ready and ``optimal_posture`` has a publisher. ``teleop/state``
counts the requests, answers, timeouts and retries, with the round trip of the latest answer.
Services ``teleop/clutch`` (std_srvs/SetBool) and ``teleop/reset`` (std_srvs/Trigger) work the
clutch and restart the task.
"""
import json
import time

from geometry_msgs.msg import PoseStamped
import numpy as np
import pinocchio as pin
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import SetBool, Trigger

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.exceptions import DulaDebaError
from dula_deba_ros.inputs.joint_state import canonical_posture
from dula_deba_ros.kinematics.joint_names import canonical_to_human
from dula_deba_ros.kinematics.kuka import JOINT_NAMES as KUKA_JOINTS
from dula_deba_ros.nodes.optimizer_core import MODES as FEEDBACK_MODES
from dula_deba_ros.nodes.runner import declare, ParameterSpec, run_nodes, stamp_ns
from dula_deba_ros.nodes.skeleton_markers import (
    LATCHED_QOS, teleop_marker_parameter_specs, TeleopMarkers)
from dula_deba_ros.simulation.cell import CellConfig
from dula_deba_ros.simulation.human_motion import MotionConfig
from dula_deba_ros.simulation.tasks import TASK_TYPES
from dula_deba_ros.simulation.teleop_cell import TeleopCell

NODE_NAME = 'teleop_sim'
NAME_SETS = ('canonical', 'human')
# The first request for posture feedback, simulated s (the optimizer needs a posture first).
FIRST_FEEDBACK_S = 0.5

PARAMETERS = (
    ParameterSpec('task', 'pick_and_place', f'task type, one of {TASK_TYPES}', read_only=True),
    ParameterSpec('rate_hz', 50.0, 'ticks per second', read_only=True, above=0),
    ParameterSpec('time_scale', 1.0, 'simulated seconds per wall-clock second',
                  read_only=True, above=0),
    ParameterSpec('motion_scale', 1.5, 'follower displacement per leader displacement',
                  read_only=True),
    ParameterSpec('acceptance', 1.0, 'how much of a suggested posture the operator takes on, '
                  '0..1 (alpha of paper eq. 4)', read_only=True),
    ParameterSpec('auto_clutch', True, 'clutch and reconfigure for a far suggestion',
                  read_only=True),
    ParameterSpec('human_height_m', 1.75, "operator's body height, m", read_only=True),
    ParameterSpec('hand_speed_mps', 0.4, "operator's largest hand speed, m/s", read_only=True),
    ParameterSpec('posture_gain_per_s', 3.0, 'rate of the move toward an accepted posture, '
                  '1/s', read_only=True),
    ParameterSpec('joint_names', 'canonical', f'names on human/joint_states, one of '
                  f'{NAME_SETS}', read_only=True, choices=NAME_SETS),
    ParameterSpec('feedback_period_s', 0.0, 'ask optimize_posture this often (simulated s); '
                  '0: never', read_only=True, at_least=0),
    ParameterSpec('feedback_mode', 'service', f'one of {FEEDBACK_MODES}: call optimize_posture '
                  'every feedback_period_s, or apply the newest recent optimal_posture then',
                  read_only=True, choices=FEEDBACK_MODES),
    ParameterSpec('suggestion_max_age_s', 0.25, 'continuous feedback: a suggestion stamped '
                  'longer ago than this (wall clock) is stale, s', read_only=True, above=0),
    ParameterSpec('service_timeout_s', 2.0, 'give up an optimize_posture call unanswered this '
                  'long (wall clock), s', read_only=True, above=0),
    ParameterSpec('service_retries', 2, 'ask again this many times after a timeout, then go on '
                  'without feedback until the next period', read_only=True, at_least=0),
    ParameterSpec('wait_for_optimizer', False, 'hold the start until optimize_posture is ready '
                  'and optimal_posture has a publisher', read_only=True),
    ParameterSpec('loop', False, 'start the task again when it is done', read_only=True),
    ParameterSpec('exit_when_done', False, 'stop the process when the task is done',
                  read_only=True),
    ParameterSpec('frame_id', 'world', 'frame of the poses', read_only=True),
    ParameterSpec('wait_for_subscribers', 0, 'hold the start until human/joint_states has '
                  'this many subscribers', read_only=True),
)


def pose_message(placement: np.ndarray, stamp, frame_id: str) -> PoseStamped:
    """Return a homogeneous transform (4, 4), m, as a PoseStamped."""
    msg = PoseStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame_id
    p = msg.pose.position
    p.x, p.y, p.z = (float(v) for v in placement[:3, 3])
    quaternion = pin.Quaternion(placement[:3, :3].copy())
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = quaternion.x, quaternion.y, quaternion.z, quaternion.w
    return msg


class TeleopSim(Node):
    """The simulated cell node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Build the cell and the interfaces; start ticking."""
        super().__init__(NODE_NAME, **kwargs)
        self._values = values = declare(self, PARAMETERS + tuple(teleop_marker_parameter_specs()))
        self.cell = TeleopCell(CellConfig(
            task=values['task'], motion_scale=values['motion_scale'],
            acceptance=values['acceptance'], auto_clutch=values['auto_clutch'],
            human_height_m=values['human_height_m'],
            motion=MotionConfig(hand_speed_mps=values['hand_speed_mps'],
                                posture_gain_per_s=values['posture_gain_per_s'])))
        self._markers = TeleopMarkers(self, self.cell, values)
        self._dt_s = values['time_scale'] / values['rate_hz']
        self._joints = {name: self.create_publisher(JointState, f'{name}/joint_states', 10)
                        for name in ('human', 'leader', 'follower')}
        self._poses = {name: self.create_publisher(PoseStamped, name, 10) for name in (
            'human/hand_pose', 'leader/ee_pose', 'follower/ee_pose', 'follower/target_pose')}
        self._progress = self.create_publisher(Float64, 'teleop/progress', 10)
        self._state = self.create_publisher(String, 'teleop/state', 10)
        self._optimal_subscription = self.create_subscription(
            JointState, 'optimal_posture', self._on_optimal, LATCHED_QOS)
        self.create_service(SetBool, 'teleop/clutch', self._on_clutch)
        self.create_service(Trigger, 'teleop/reset', self._on_reset)
        self._optimizer = self.create_client(Trigger, 'optimize_posture')
        self._calls = []  # this round's unanswered calls: (future, time.monotonic() asked)
        self._retries_left = 0
        self._next_feedback_s = FIRST_FEEDBACK_S
        self.suggestions = 0
        self.answers = []
        self.feedback = {'requests': 0, 'answers': 0, 'timeouts': 0, 'retries': 0,
                         'round_trip_ms': None, 'received': 0, 'stale': 0}
        self._continuous = values['feedback_mode'] == 'continuous'
        self._newest = None  # continuous feedback: (posture, stamp ns) not applied yet
        self.finished = False
        self._waiting = values['wait_for_subscribers'] > 0
        self._waiting_for_optimizer = bool(values['wait_for_optimizer'])
        self.create_timer(1.0 / values['rate_hz'], self._tick)
        if not self._waiting:  # else the first tick after the wait publishes the start
            self._publish(self.cell.state)
        self.get_logger().info(f'{values["task"]} at {values["rate_hz"]:g} Hz, x'
                               f'{values["time_scale"]:g} time, acceptance '
                               f'{values["acceptance"]:g}')

    def _on_optimal(self, msg: JointState) -> None:
        try:
            posture, _ = canonical_posture(msg.name, msg.position, msg.velocity, msg.effort)
            if self._continuous:
                self.feedback['received'] += 1
                self._newest = (posture, stamp_ns(msg.header.stamp))
                return
            self.cell.suggest(posture)
        except DulaDebaError as error:
            self.get_logger().error(f'optimal_posture ignored: {error}',
                                    throttle_duration_sec=1.0)
            return
        self.suggestions += 1

    def _apply_newest(self) -> bool:
        """Continuous feedback: suggest the newest posture if it is recent; say if it was."""
        if self._newest is None:
            return False
        (posture, stamp_ns), self._newest = self._newest, None
        age_s = (self.get_clock().now().nanoseconds - stamp_ns) * 1e-9
        if age_s > self._values['suggestion_max_age_s']:
            self.feedback['stale'] += 1
            return False
        self.cell.suggest(posture)
        self.suggestions += 1
        return True

    def _on_clutch(self, request, response):
        self.cell.clutch(bool(request.data))
        response.success, response.message = True, f'phase {self.cell.phase}'
        return response

    def _on_reset(self, request, response):
        self.cell.reset()
        self._next_feedback_s = FIRST_FEEDBACK_S
        response.success, response.message = True, 'task restarted'
        return response

    def _ask_for_feedback(self, time_s: float) -> None:
        self._check_timeout()
        period = self._values['feedback_period_s']
        if time_s < self._next_feedback_s or self.cell.phase != 'task':
            return
        if self._continuous:
            if self._apply_newest():
                self._next_feedback_s = time_s + period
        elif period and not self._calls:
            self._next_feedback_s = time_s + period
            self._retries_left = self._values['service_retries']
            self._call()

    def _call(self) -> None:
        """Send one optimize_posture request (if the service is there)."""
        if not self._optimizer.service_is_ready():
            self.get_logger().warning('optimize_posture is not available; no feedback',
                                      throttle_duration_sec=5.0)
            return
        self.feedback['requests'] += 1
        future = self._optimizer.call_async(Trigger.Request())
        self._calls.append((future, time.monotonic()))
        future.add_done_callback(self._on_answer)

    def _drop_calls(self) -> None:
        """Forget this round's unanswered calls (a late answer is then ignored)."""
        for future, _ in self._calls:
            self._optimizer.remove_pending_request(future)
            future.cancel()
        self._calls = []

    def _check_timeout(self) -> None:
        """Ask again when the newest call is service_timeout_s old; give up without retries."""
        if not self._calls:
            return
        if time.monotonic() - self._calls[-1][1] < self._values['service_timeout_s']:
            return
        self.feedback['timeouts'] += 1
        if self._retries_left > 0:
            self._retries_left -= 1
            self.feedback['retries'] += 1
            self.get_logger().warning('optimize_posture timed out; asking again',
                                      throttle_duration_sec=5.0)
            self._call()
        else:
            self.get_logger().warning('optimize_posture timed out; going on without feedback',
                                      throttle_duration_sec=5.0)
            self._drop_calls()

    def _on_answer(self, future) -> None:
        """Keep the optimizer's answer (its JSON summary and success)."""
        asked = [at for call, at in self._calls if call is future]
        if future.cancelled() or not asked:
            return
        self._calls = [call for call in self._calls if call[0] is not future]
        self._drop_calls()
        self.feedback['answers'] += 1
        self.feedback['round_trip_ms'] = round((time.monotonic() - asked[0]) * 1e3, 3)
        response = future.result()
        try:
            answer = json.loads(response.message)
        except ValueError:
            answer = {'message': response.message}
        self.answers.append({'success': bool(response.success), **answer})
        if not response.success:
            self.get_logger().info(f'no posture suggestion: {answer.get("message")}')

    def _tick(self) -> None:
        if self.finished:
            return
        if self._waiting:
            if (self._joints['human'].get_subscription_count()
                    < self._values['wait_for_subscribers']):
                return
            self._waiting = False
        if self._waiting_for_optimizer:
            if not (self._optimizer.service_is_ready()
                    and self._optimal_subscription.get_publisher_count() > 0):
                return
            self._waiting_for_optimizer = False
        state = self.cell.step(self._dt_s)
        self._publish(state)
        self._ask_for_feedback(state.time_s)
        if state.phase == 'done':
            if self._values['loop']:
                self.cell.reset()
                self._next_feedback_s = FIRST_FEEDBACK_S
            elif self._values['exit_when_done']:
                self.get_logger().info(f'task done in {state.time_s:.2f} s (simulated)')
                self.finished = True

    def _publish(self, state) -> None:
        stamp = self.get_clock().now().to_msg()
        human = dict(zip(CANONICAL_JOINTS, state.human_rad.tolist()))
        if self._values['joint_names'] == 'human':
            human = canonical_to_human(human)
        for name, joints in (('human', human), ('leader', dict(zip(KUKA_JOINTS, state.leader_q))),
                             ('follower', dict(zip(KUKA_JOINTS, state.follower_q)))):
            msg = JointState(name=list(joints), position=[float(v) for v in joints.values()])
            msg.header.stamp = stamp
            self._joints[name].publish(msg)
        frame = self._values['frame_id']
        target = np.eye(4)
        target[:3, 3] = state.follower_target_m
        for topic, placement in (('human/hand_pose', state.hand),
                                 ('leader/ee_pose', state.leader_tool),
                                 ('follower/ee_pose', state.follower_tool),
                                 ('follower/target_pose', target)):
            self._poses[topic].publish(pose_message(placement, stamp, frame))
        self._progress.publish(Float64(data=state.progress))
        self._markers.publish(state, stamp)
        self._state.publish(String(data=json.dumps({
            'task': self._values['task'], 'time_s': round(state.time_s, 4),
            'phase': state.phase, 'progress': round(state.progress, 4),
            'task_error_m': round(state.task_error_m, 5), 'clutches': state.clutches,
            'suggestions': self.suggestions, 'feedback': self.feedback,
            'stamp_ns': stamp_ns(stamp)})))


def main(args=None) -> int:
    """Run the simulated cell until Ctrl-C, shutdown or (optionally) the task's end."""
    return run_nodes([TeleopSim], args, one_math_thread=True)


if __name__ == '__main__':
    raise SystemExit(main())
