"""``keypoints_to_joints``: a skeleton tracker's 3D keypoints as the canonical joint states.

Subscribes to ``human/keypoints`` (geometry_msgs/PoseArray: one pose per landmark, in the
order of the ``layout`` parameter, positions in metres; orientations are ignored; sensor-data
QoS) and publishes, for every good message and with its header stamp,
``human/joint_states`` (sensor_msgs/JointState: the 22 canonical joints, radians), the input
of the ergonomics monitor. The angles are those of :mod:`dula_deba_ros.inputs.keypoints`
(the anatomical definitions of :mod:`dula_deba_ros.inputs.anatomy`).

A bad message publishes nothing: a wrong landmark count, NaN coordinates, coincident
landmarks, landmarks that leave a segment frame undefined, or (for a layout without them)
joints that ``neutral_joints`` does not allow as 0. Each is counted, logged (throttled) and
reported on ``diagnostics`` (diagnostic_msgs/DiagnosticArray, one status, every
``diagnostics_period_s``); the node keeps running.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, check_range_of_motion, DEFAULT_ROM_MARGIN_DEG)
from dula_deba_ros.exceptions import ConfigError, DulaDebaError, JointError, KeypointError
from dula_deba_ros.inputs.keypoints.angles import keypoint_angles_deg, KeypointOptions
from dula_deba_ros.inputs.keypoints.layouts import LAYOUTS
from dula_deba_ros.nodes.diagnostic_cdr import diagnostic_array, ERROR, OK, StatusContent, WARN
from dula_deba_ros.nodes.runner import (
    accept_changes, declare, ParameterSpec, run_nodes, sensor_data_qos, validate)

NODE_NAME = 'keypoints_to_joints'
INPUT_TOPIC = 'human/keypoints'
OUTPUT_TOPIC = 'human/joint_states'
DIAGNOSTICS_TOPIC = 'diagnostics'
# The kinds of bad message, each counted on the diagnostics status.
PROBLEMS = ('count', 'nan', 'coincident', 'degenerate', 'undetermined', 'out_of_range')


def parameter_specs() -> list:
    """Every parameter of the node, with its default and description."""
    return [
        ParameterSpec('layout', 'mediapipe33', f'keypoint layout, one of {sorted(LAYOUTS)}',
                      read_only=True),
        ParameterSpec('up_axis', '+z', "the keypoints' up direction: +z, or -y for MediaPipe "
                      'world landmarks and the Azure Kinect camera (any of +-x, +-y, +-z)'),
        ParameterSpec('neutral_joints', [], 'canonical joints published as 0 (neutral); a '
                      'joint the layout cannot determine must be one of them',
                      list_of_str=True),
        ParameterSpec('frame_id', '', "frame_id of the joint states; empty: the keypoints' "
                      'frame_id'),
        ParameterSpec('rom_margin_deg', DEFAULT_ROM_MARGIN_DEG, 'a message with a joint beyond '
                      'its range of motion by more than this is bad (not published), degrees; '
                      '.inf: no check', at_least=0),
        ParameterSpec('qos_depth', 100, 'depth of the sensor-data subscription queue',
                      read_only=True, above=0),
        ParameterSpec('error_throttle_s', 1.0, 'at most one error log per this many seconds',
                      at_least=0),
        ParameterSpec('diagnostics_period_s', 1.0, 'period of the diagnostics status, s',
                      read_only=True, at_least=0),
    ]


def options_of(values: dict) -> KeypointOptions:
    """The conversion options of the parameter values (checked against their specs).

    Raises:
        ConfigError: A value is invalid; the message names the parameter.
    """
    validate(parameter_specs(), values)
    try:
        options = KeypointOptions(values['layout'], neutral=tuple(values['neutral_joints']),
                                  up_axis=values['up_axis'])
    except DulaDebaError as error:
        raise ConfigError(f'parameter layout, up_axis or neutral_joints: {error}') from None
    return options


class KeypointsToJoints(Node):
    """The node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Declare and validate the parameters, create the topics."""
        super().__init__(NODE_NAME, **kwargs)
        self._values = declare(self, parameter_specs())
        self._options = options_of(self._values)
        if self._options.undetermined:
            self.get_logger().warning(
                f'layout {self._options.layout} cannot determine '
                f'{list(self._options.undetermined)}: every message is rejected until '
                'neutral_joints names them')
        self._pub = self.create_publisher(JointState, OUTPUT_TOPIC, 100)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._msg = JointState(name=list(CANONICAL_JOINTS))
        self.create_subscription(PoseArray, INPUT_TOPIC, self._on_keypoints,
                                 sensor_data_qos(self._values['qos_depth']))
        self.published = 0
        self.problems = dict.fromkeys(PROBLEMS, 0)
        self.last_problem = ''
        self.processing_s = 0.0
        accept_changes(self, self._values, options_of, self._apply)
        period = self._values['diagnostics_period_s']
        if period > 0:
            self.create_timer(period, self.publish_diagnostics)
        self.get_logger().info(f'{INPUT_TOPIC} ({self._options.layout}, up '
                               f'{self._options.up_axis}) -> {OUTPUT_TOPIC}')

    def _apply(self, values: dict, options: KeypointOptions) -> None:
        """Take changed parameter values and their options (:func:`options_of`)."""
        self._values, self._options = values, options

    def _on_keypoints(self, msg: PoseArray) -> None:
        """Convert ``msg`` and publish its joint state, or count and log why not."""
        start = time.perf_counter()
        try:
            points_m = np.array([(p.position.x, p.position.y, p.position.z) for p in msg.poses],
                                dtype=float).reshape(-1, 3)  # (K, 3); orientations ignored
            angles_deg = keypoint_angles_deg(points_m[None], self._options)[0]
        except KeypointError as error:
            self._reject(error.kind, error.reason)
            return
        except JointError as error:
            self._reject('undetermined', str(error))
            return
        angles_rad = np.deg2rad(angles_deg)
        try:
            check_range_of_motion(angles_rad, self._values['rom_margin_deg'])
        except JointError as error:
            self._reject('out_of_range', str(error))
            return
        out = self._msg
        out.header.stamp = msg.header.stamp
        out.header.frame_id = self._values['frame_id'] or msg.header.frame_id
        out.position = angles_rad.tolist()
        self._pub.publish(out)
        self.published += 1
        self.processing_s = time.perf_counter() - start

    def _reject(self, kind: str, problem: str) -> None:
        self.problems[kind] += 1
        self.last_problem = f'{kind}: {problem}'
        self.get_logger().error(f'{INPUT_TOPIC}: {problem}; not published',
                                throttle_duration_sec=self._values['error_throttle_s'])

    def publish_diagnostics(self) -> None:
        """Publish the status: counts of published and bad messages, the last problem."""
        bad = sum(self.problems.values())
        level = ERROR if bad and not self.published else WARN if bad else OK
        values = (('published', str(self.published)), ('rejected', str(bad)),
                  *((f'rejected_{kind}', str(n)) for kind, n in self.problems.items()),
                  ('layout', self._options.layout),
                  ('processing_ms', f'{self.processing_s * 1e3:.3f}'),
                  ('last_problem', self.last_problem))
        status = StatusContent(f'{NODE_NAME}: input', level, f'published {self.published} '
                               f'joint states, rejected {bad} keypoint messages', values)
        self._diagnostics_pub.publish(diagnostic_array(
            [status], self.get_clock().now().to_msg(), 'human'))


def main(args=None) -> int:
    """Run the node until Ctrl-C or shutdown; return the exit status."""
    return run_nodes([KeypointsToJoints], args)


if __name__ == '__main__':
    raise SystemExit(main())
