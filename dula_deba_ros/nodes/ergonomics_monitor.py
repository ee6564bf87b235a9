"""``ergonomics_monitor``: live RULA, REBA, DULA and DEBA of the human's joint states.

Subscribes to ``human/joint_states`` (sensor_msgs/JointState, canonical or human model joint
names, radians; sensor-data QoS) and publishes, for every message and stamped with its header
stamp: ``ergonomics/assessment`` (diagnostic_msgs/DiagnosticArray, one status per method and
one for the input), ``ergonomics/<method>`` (std_msgs/Float64), ``ergonomics/dula_gradient``
and ``ergonomics/deba_gradient`` (sensor_msgs/JointState: canonical names, ``position`` the
posture, ``effort`` the gradient in score per radian), and ``ergonomics/markers``
(visualization_msgs/MarkerArray, gradient arrows; at most ``markers_max_rate_hz``, for the
newest message). A bad message publishes no scores: the statuses go to ERROR and say why, and
a throttled error is logged; the node keeps running. The input status counts what was scored
and rejected, and what the middleware reported lost before the node's queue (``lost``).

Messages that queue up while one is scored are taken together and scored as one batch (the
scoring core is vectorized), so the node keeps up with rates above its single-message speed:
the subscription's callback only queues a message, and a guard condition scores the queue once
the subscription has nothing more to give (public rclpy only; see :meth:`_on_backlog`). A
message that finds the node idle is scored at once.
"""
from collections import deque
import struct
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from dula_deba_ros.ergonomics.joints import (
    check_range_of_motion, DEFAULT_ROM_MARGIN_DEG, NUM_JOINTS)
from dula_deba_ros.exceptions import JointError
from dula_deba_ros.inputs.bags import CDR_LE
from dula_deba_ros.inputs.joint_state import canonical_posture, check_neutral
from dula_deba_ros.nodes import monitor_messages as messages
from dula_deba_ros.nodes.assessment import (
    Assessor, config_from_parameters, error_statuses, METHODS, MonitorConfig, SIDE_CHOICES,
    status_name, SURROGATES)
from dula_deba_ros.nodes.diagnostic_cdr import (
    diagnostic_array, DiagnosticSerializer, ERROR, OK, serializer_matches, StatusContent)
from dula_deba_ros.nodes.runner import (
    accept_changes, declare, ParameterSpec, run_nodes, scoring_parameter_specs,
    sensor_data_qos, validate)
from dula_deba_ros.nodes.skeleton_markers import skeleton_parameter_specs, SkeletonPublisher

NODE_NAME = 'ergonomics_monitor'
INPUT_TOPIC = 'human/joint_states'
# At most this many queued messages are scored in one batch.
MAX_BATCH = 256
# A message that comes this long after the last batch was done is scored without the guard
# condition's extra executor wait: a message that arrives after the node's own work is done
# is alone (docs/reliability.md, "Intake on public rclpy").
IDLE_S = 0.002
# How often the monitor looks up which of its topics have subscribers, s: a new subscriber
# (say, a restarted node) gets its first message at most this long after it matched.
LISTENER_REFRESH_S = 0.05
# Scores, assessments and gradients: reliable, volatile, keep-last 1000 (1 s at 1 kHz). A
# reliable writer resends lost samples from its own history, so that history must outlast
# the longest gap a reader can fall behind (a burst of MAX_BATCH, a descheduled reader, a
# lost datagram awaiting its NACK); keep-last 1000 covers a second of the advertised rate.
OUTPUT_DEPTH = 1000
# std_msgs/Float64 as CDR bytes (the encapsulation header, then the little-endian double):
# rclpy's conversion of the message took 8-14 us of each 40-50 us publish. Checked against the
# middleware at start-up, as the assessment's bytes are.
_FLOAT64_CDR = struct.Struct('<4sd')
OUTPUT_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE,
                        history=HistoryPolicy.KEEP_LAST, depth=OUTPUT_DEPTH)


def parameter_specs() -> list:
    """Every parameter of the node, with its default and description."""
    return scoring_parameter_specs() + [
        ParameterSpec('methods', list(METHODS), f'methods to score, a subset of {METHODS}',
                      read_only=True, list_of_str=True),
        ParameterSpec('side', 'worse', 'side published on the score and gradient topics, one '
                      f'of {SIDE_CHOICES}', choices=SIDE_CHOICES),
        ParameterSpec('dula_model', '', 'DULA checkpoint; empty: the installed models/dula.pt',
                      read_only=True),
        ParameterSpec('deba_model', '', 'DEBA checkpoint; empty: the installed models/deba.pt',
                      read_only=True),
        ParameterSpec('gradient_temperature_deg', 2.0, 'steering-gradient temperature of '
                      "DULA/DEBA, degrees; 0: the models' own gradients", read_only=True),
        ParameterSpec('neutral_joints', [], 'canonical joints a message may omit; they are '
                      'taken as 0 (neutral)', list_of_str=True, check=check_neutral),
        ParameterSpec('qos_depth', 1000, 'depth of the sensor-data subscription queue (1 s at '
                      '1 kHz)', read_only=True, above=0),
        ParameterSpec('frame_id', 'world', "frame of the marker arrows (the human model's "
                      'world: x forward, y left, z up, floor at z = 0)'),
        ParameterSpec('human_height_m', 1.75, 'body height of the model the arrows are drawn '
                      'on, m', read_only=True, above=0),
        ParameterSpec('markers', True, 'publish gradient arrows on ergonomics/markers'),
        ParameterSpec('markers_max_rate_hz', 30.0, 'most marker arrays per second; 0: one '
                      'for every message', at_least=0),
        ParameterSpec('arrow_scale_m', 0.05, 'arrow length per unit of gradient norm, m per '
                      '(score/rad)', above=0),
        ParameterSpec('arrow_max_length_m', 0.3, 'longest arrow, m', above=0),
        ParameterSpec('error_throttle_s', 1.0, 'at most one error log per this many seconds',
                      at_least=0),
        *skeleton_parameter_specs(),
        ParameterSpec('rom_margin_deg', DEFAULT_ROM_MARGIN_DEG, 'an angle beyond its range of '
                      'motion (spec section 1) by more than this is a bad message, deg; '
                      '.inf: no check', at_least=0),
        ParameterSpec('lazy_publishing', True, 'skip topics that have no subscriber (looked '
                      'up twenty times a second)'),
        ParameterSpec('assessment_as_cdr', True, 'publish the assessment, the scores and the '
                      'gradients as CDR bytes written directly (each checked against the '
                      'middleware at start-up; false: as messages, which rclpy converts in '
                      'about 0.2 ms more)', read_only=True),
    ]


def check_options(values: dict) -> MonitorConfig:
    """Validate the parameter values; return their scoring configuration.

    Raises:
        ConfigError: A value is invalid; the message names the parameter.
    """
    validate(parameter_specs(), values)
    return config_from_parameters(values)


class ErgonomicsMonitor(Node):
    """The monitor node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Declare and validate the parameters, load the models, create the topics."""
        super().__init__(NODE_NAME, **kwargs)
        self._values = declare(self, parameter_specs())
        config = config_from_parameters(self._values)
        # The subscription first: the middleware matches it with the joint states' writers
        # while the models load (a second or more), so a restarted monitor scores the
        # messages as soon as it spins; what arrives before then waits in its queue. Then
        # the messages taken but not scored yet, and the guard condition that scores them.
        self._backlog = deque()
        self._drain_pending, self._fresh = False, False
        self._idle_since_s = -np.inf
        self._drain = self.create_guard_condition(self._on_backlog)
        # rclpy's qos_profile_sensor_data (best effort, volatile) with a deeper queue.
        qos = sensor_data_qos(self._values['qos_depth'])
        # Joint states the middleware reports lost before this node could take them (a gap
        # in the writer's sequence numbers: best effort, or gone from the writer's history).
        self.input_lost = 0
        self._sub = self.create_subscription(
            JointState, INPUT_TOPIC, self._on_joint_state, qos,
            event_callbacks=SubscriptionEventCallbacks(message_lost=self._on_input_lost))
        self._assessor = Assessor(config)
        for kind, surrogate in self._assessor.surrogates.items():
            if surrogate.thresholds != config.thresholds:
                self.get_logger().warning(
                    f'{kind.upper()} was trained with other thresholds '
                    f'({surrogate.thresholds.as_dict()}); its scores follow those')
        from dula_deba_ros.kinematics.human import HumanModel
        human = HumanModel(self._values['human_height_m'])
        self._arrow_model = None
        if any(m in config.methods for m in SURROGATES):
            from dula_deba_ros.nodes.gradient_arrows import ArrowModel
            self._arrow_model = ArrowModel(human)
        # A batch publishes up to MAX_BATCH messages on each topic at once: the writers keep a
        # second of them until delivered (OUTPUT_QOS). No QoS event handlers on the writers:
        # rclpy adds two to each by default (incompatible QoS and type warnings, which the
        # reader's side logs too), and the executor visits every handler on every wait; the
        # monitor's fourteen took half of each wait's CPU (113 against 49-66 us) at one or two
        # waits per posture.
        events = PublisherEventCallbacks(use_default_callbacks=False)

        def publisher(kind, topic, qos=OUTPUT_QOS):
            return self.create_publisher(kind, topic, qos, event_callbacks=events)
        self._assessment_pub = publisher(DiagnosticArray, 'ergonomics/assessment')
        self._score_pubs = {m: publisher(Float64, f'ergonomics/{m}') for m in config.methods}
        self._gradient_pubs = {m: publisher(JointState, f'ergonomics/{m}_gradient')
                               for m in config.methods if m in SURROGATES}
        self._marker_pub = publisher(MarkerArray, 'ergonomics/markers', 10)
        self._skeleton = SkeletonPublisher(self, self._values, config.methods, human)
        # The assessment goes out as CDR bytes written directly (a fifth of rclpy's message
        # conversion time), where they read back exactly on this RMW; else as a message.
        self._cdr = DiagnosticSerializer(messages.HARDWARE_ID)
        sample = self._warm_up()
        if not self._values['assessment_as_cdr']:
            self._cdr = None
        elif not serializer_matches(self._cdr, sample + error_statuses(config.methods, 'check')):
            self.get_logger().info('publishing the assessment as messages (the direct CDR '
                                   'bytes do not read back on this middleware)')
            self._cdr = None
        as_cdr = self._values['assessment_as_cdr']
        self._gradients = {m: messages.GradientBuilder(as_cdr) for m in self._gradient_pubs}
        self._markers = messages.MarkerBuilder(list(self._gradient_pubs))
        self._score_msg = Float64()
        self._score_cdr = as_cdr and _FLOAT64_CDR.pack(CDR_LE, -1.25) == serialize_message(
            Float64(data=-1.25))
        # Topics nobody subscribes to are not published (publishing costs about 0.1 ms a
        # message); who listens is looked up every LISTENER_REFRESH_S, not for every message.
        self._listened = set()
        self._all_publishers = ([self._assessment_pub, self._marker_pub]
                                + list(self._score_pubs.values())
                                + list(self._gradient_pubs.values()))
        self._published = ''
        self._refresh_listeners()
        self.create_timer(LISTENER_REFRESH_S, self._refresh_listeners)
        self._last_markers_s = -np.inf
        self._last_error_s, self._errors_skipped = -np.inf, 0
        self.scored = 0
        self.rejected = 0
        self.batches = 0
        accept_changes(self, self._values, check_options, self._apply)
        self.get_logger().info(
            f'scoring {", ".join(config.methods)} of {INPUT_TOPIC} ({config.side} side)')

    def _warm_up(self) -> list:
        """Score batches of every size class once; return the statuses of one posture.

        The first batch through each path (one posture, small batches, the vectorized and the
        torch steering-gradient paths, the CDR string cache) allocates its buffers and caches;
        done here, memory does not grow when the first burst of messages arrives, nor does
        that burst wait.
        """
        rng = np.random.default_rng(0)
        for n in (1, 3, 9, 17, MAX_BATCH):
            assessment = self._assessor.assess(rng.normal(0.0, 0.3, (n, NUM_JOINTS)))
            # The statuses take every surrogate's gradient (its norm is a key-value).
            for index in range(n):
                self._cdr.serialize(assessment.statuses(index), 0, 0)
        return self._assessor.assess(np.zeros((1, NUM_JOINTS))).statuses(0)

    def _apply(self, values: dict, config) -> None:
        """Take changed parameter values and their configuration (:func:`check_options`)."""
        self._values = values
        self._assessor.configure(config)

    def _refresh_listeners(self) -> None:
        if not self._values['lazy_publishing']:
            self._listened = set(self._all_publishers)
        else:
            self._listened = {p for p in self._all_publishers
                              if p.get_subscription_count() > 0}
        # The input status says which outputs go out (key-value 'published').
        self._published = ' '.join(p.topic_name.rsplit('/', 1)[-1] for p in self._all_publishers
                                   if p in self._listened)

    def _on_input_lost(self, status) -> None:
        self.input_lost = status.total_count

    def _on_joint_state(self, msg: JointState) -> None:
        """Queue ``msg``; the guard condition scores the queue (:meth:`_on_backlog`).

        A message that finds the node idle for IDLE_S (nothing queued, the last batch done
        that long ago) is scored at once: messages slower than the node's scoring come one at
        a time, and the guard's wait would only delay them.
        """
        self._backlog.append(msg)
        if len(self._backlog) >= MAX_BATCH or (
                not self._drain_pending and len(self._backlog) == 1
                and time.perf_counter() - self._idle_since_s > IDLE_S):
            self._score_backlog()
        elif not self._drain_pending:
            self._drain_pending, self._fresh = True, False
            self._drain.trigger()
        else:
            self._fresh = True

    def _on_backlog(self) -> None:
        """Score the queued messages once the subscription has no more of them.

        The executor takes one message per subscription per wait, and within a wait it runs
        a node's subscription callbacks before its guard conditions. A message taken since
        the guard was triggered (``_fresh``) means more may be waiting: the guard is triggered
        again, so the next wait takes the next message first. A wait that brings none scores
        the queue: a backlog is one batch (a lone message after an idle spell does not come
        here, :meth:`_on_joint_state`).
        """
        if self._fresh and self._backlog:
            self._fresh = False
            self._drain.trigger()
            return
        self._drain_pending = False
        if self._backlog:
            self._score_backlog()

    def _score_backlog(self) -> None:
        """Score every queued message in one batch; publish every result."""
        try:
            self._score_queued()
        finally:
            self._idle_since_s = time.perf_counter()

    def _score_queued(self) -> None:
        start = time.perf_counter()
        batch = list(self._backlog)
        self._backlog.clear()
        good, postures = [], []
        neutral = self._values['neutral_joints']
        margin_deg = self._values['rom_margin_deg']
        for each in batch:
            try:
                angles, _ = canonical_posture(each.name, each.position, each.velocity,
                                              each.effort, neutral=neutral)
                check_range_of_motion(angles, margin_deg)
            except JointError as error:
                self._reject(each, str(error))
                continue
            good.append(each)
            postures.append(angles)
        if not good:
            return
        assessment = self._assessor.assess(np.stack(postures))
        self.batches += 1
        elapsed_s = time.perf_counter() - start
        for index, each in enumerate(good):
            self._publish(assessment, index, each.header.stamp, elapsed_s, len(batch))
        self.scored += len(good)
        self._publish_markers(assessment, good[-1].header.stamp)
        self._skeleton.publish(assessment, good[-1].header.stamp)

    def _reject(self, msg: JointState, problem: str) -> None:
        """Publish ERROR statuses (no scores) for a bad message and log it, throttled."""
        self.rejected += 1
        methods = self._assessor.config.methods
        statuses = error_statuses(methods, problem) + [StatusContent(
            status_name('input'), ERROR, f'bad joint state: {problem}',
            (('rejected', str(self.rejected)), ('scored', str(self.scored))))]
        if self._assessment_pub in self._listened:
            self._publish_statuses(statuses, msg.header.stamp)
        self._log_error(f'{INPUT_TOPIC}: {problem}; not scored')

    def _log_error(self, text: str) -> None:
        """Log an error at most once per ``error_throttle_s``, saying how many were skipped.

        Throttled here rather than by rclpy's ``throttle_duration_sec``: rclpy locates the
        caller's source line (``inspect.getframeinfo``) on every call, logged or not, which
        made a bad message cost more than a good one.
        """
        now = time.monotonic()
        if now - self._last_error_s < self._values['error_throttle_s']:
            self._errors_skipped += 1
            return
        skipped = f' ({self._errors_skipped} more since the last log)' if (
            self._errors_skipped) else ''
        self._last_error_s, self._errors_skipped = now, 0
        self.get_logger().error(text + skipped)

    def _publish(self, assessment, index: int, stamp, elapsed_s: float, batch: int) -> None:
        listened = self._listened
        if self._assessment_pub in listened:
            statuses = assessment.statuses(index) + [StatusContent(
                status_name('input'), OK, f'scored {self.scored + index + 1} joint states',
                (('processing_ms', f'{elapsed_s * 1e3:.3f}'), ('batch', str(batch)),
                 ('batches', str(self.batches)), ('rejected', str(self.rejected)),
                 ('lost', str(self.input_lost)), ('published', self._published)))]
            self._publish_statuses(statuses, stamp)
        for method, publisher in self._score_pubs.items():
            if publisher in listened:
                score = float(assessment.score(method)[index])
                if self._score_cdr:
                    publisher.publish(_FLOAT64_CDR.pack(CDR_LE, score))
                else:
                    self._score_msg.data = score
                    publisher.publish(self._score_msg)
        for method, publisher in self._gradient_pubs.items():
            if publisher in listened:
                builder = self._gradients[method]
                publisher.publish((builder.cdr or builder.build)(
                    assessment.angles_rad[index], assessment.gradient(method)[index], stamp))

    def _publish_statuses(self, statuses, stamp) -> None:
        if self._cdr is None:
            self._assessment_pub.publish(diagnostic_array(statuses, stamp, messages.HARDWARE_ID))
        else:
            self._assessment_pub.publish(self._cdr.serialize(statuses, stamp.sec, stamp.nanosec))

    def _publish_markers(self, assessment, stamp) -> None:
        rate = self._values['markers_max_rate_hz']
        now = time.monotonic()
        if (not self._values['markers'] or self._arrow_model is None
                or self._marker_pub not in self._listened
                or (rate > 0 and now - self._last_markers_s < 1.0 / rate)):
            return
        self._last_markers_s = now
        angles = assessment.angles_rad[-1]
        arrows = self._arrow_model.arrows_of(
            angles, {m: assessment.gradient(m)[-1] for m in self._gradient_pubs},
            scale_m=self._values['arrow_scale_m'],
            max_length_m=self._values['arrow_max_length_m'])
        self._marker_pub.publish(self._markers.build(arrows, stamp, self._values['frame_id']))


def main(args=None) -> int:
    """Run the node until Ctrl-C or shutdown; return the exit status."""
    return run_nodes([ErgonomicsMonitor], args, one_math_thread=True)


if __name__ == '__main__':
    raise SystemExit(main())
