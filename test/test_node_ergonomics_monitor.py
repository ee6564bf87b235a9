"""The ergonomics_monitor node, run as its own process, against the scoring core.

A peer node in this process publishes postures on ``human/joint_states`` and collects every
output topic; RULA and REBA are recomputed with the exact scorer and DULA/DEBA with the shipped
surrogates. The node under test is stopped with SIGINT and must exit with status 0.
"""
import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer, subprocess_env
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import Marker, MarkerArray

from dula_deba_ros.ergonomics import (
    CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG, reba, REBA_PARTS, rula, RULA_PARTS,
    TaskParameters)
from dula_deba_ros.ergonomics.bands import reba_risk_level, rula_action_level
from dula_deba_ros.kinematics.joint_names import canonical_to_human
from dula_deba_ros.surrogates.model import Surrogate

MODULE = 'dula_deba_ros.nodes.ergonomics_monitor'
METHODS = ('rula', 'reba', 'dula', 'deba')
START_TIMEOUT_S = 60.0


def random_postures(n, seed):
    """Canonical postures (rad) drawn uniformly inside the default ranges of motion, (n, 22)."""
    low, high = np.deg2rad(np.array([DEFAULT_RANGE_OF_MOTION_DEG[j] for j in CANONICAL_JOINTS]).T)
    return np.random.default_rng(seed).uniform(low, high, (n, len(CANONICAL_JOINTS)))


def stamp_of(index):
    """A distinct header stamp per message: 1000 s + index ms."""
    return Time(sec=1000 + index // 1000, nanosec=(index % 1000) * 1_000_000)


def key(stamp):
    """A stamp as integer nanoseconds."""
    return stamp.sec * 10**9 + stamp.nanosec


class MonitorPeer(Peer):
    """The test node: publishes joint states, records every monitor output by stamp."""

    def __init__(self, name='monitor_test_peer', namespace=''):
        """Create the publisher and one subscription per output topic."""
        super().__init__(name, namespace)
        self.publisher = self.node.create_publisher(
            JointState, 'human/joint_states',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.assessments, self.gradients, self.markers = {}, {}, []
        self.scores = {m: [] for m in METHODS}
        self.node.create_subscription(
            DiagnosticArray, 'ergonomics/assessment',
            lambda m: self.assessments.__setitem__(key(m.header.stamp), m), 100)
        for method in METHODS:
            self.node.create_subscription(
                Float64, f'ergonomics/{method}',
                lambda m, method=method: self.scores[method].append(m.data), 100)
        for method in ('dula', 'deba'):
            self.node.create_subscription(
                JointState, f'ergonomics/{method}_gradient',
                lambda m, method=method: self.gradients.__setitem__(
                    (method, key(m.header.stamp)), m), 100)
        self.node.create_subscription(MarkerArray, 'ergonomics/markers',
                                      self.markers.append, 10)

    def wait_for_monitor(self, process, methods=METHODS):
        """Wait until messages go both ways: publish probes until every topic answers.

        Matching is not symmetric in time (our publisher may see the monitor's subscription
        before the monitor accepts our data), so only an answer proves the connection.
        """
        self.spin_until(lambda: self.publisher.get_subscription_count() > 0,
                        START_TIMEOUT_S, 'the monitor to subscribe', process)
        probes = []

        def answered():
            probe = JointState(name=list(CANONICAL_JOINTS), position=[0.0] * 22)
            probe.header.stamp = Time(sec=1, nanosec=len(probes))
            probes.append(key(probe.header.stamp))
            self.publisher.publish(probe)
            self.spin_for(0.1)
            topics = [set(self.assessments)] + [
                {k for m, k in self.gradients if m == method}
                for method in methods if method in ('dula', 'deba')]
            return (all(topics_seen & set(probes) for topics_seen in topics)
                    and all(self.scores[method] for method in methods))

        self.spin_until(answered, START_TIMEOUT_S, 'an answer to a probe', process)
        self.spin_for(0.3)
        for outputs in self.scores.values():
            outputs.clear()

    def send(self, index, names, positions, velocity=(), effort=()):
        """Publish one joint state stamped ``stamp_of(index)``."""
        msg = JointState(name=list(names), position=[float(p) for p in positions],
                         velocity=[float(v) for v in velocity],
                         effort=[float(e) for e in effort])
        msg.header.stamp = stamp_of(index)
        self.publisher.publish(msg)

    def wait_for(self, indices, process, timeout_s=30.0, gradients=()):
        """Wait until the assessments (and the ``gradients`` named) of ``indices`` arrived."""
        wanted = {key(stamp_of(i)) for i in indices}
        self.spin_until(lambda: wanted <= set(self.assessments), timeout_s,
                        f'assessments of messages {sorted(indices)}', process)
        wanted = {(m, k) for m in gradients for k in wanted}
        self.spin_until(lambda: wanted <= set(self.gradients), timeout_s,
                        f'{gradients} gradients of messages {sorted(indices)}', process)


def statuses(array):
    """Status name to (level, message, key-value dict) of a DiagnosticArray."""
    return {s.name: (s.level[0] if isinstance(s.level, bytes) else s.level, s.message,
                     {v.key: v.value for v in s.values}) for s in array.status}


@pytest.fixture(scope='module')
def monitor(tmp_path_factory):
    """The monitor with its default parameters (errors not throttled), and a peer."""
    process = NodeProcess(MODULE, subprocess_env(), tmp_path_factory.mktemp('monitor'),
                          {'error_throttle_s': 0.0, 'markers_max_rate_hz': 0.0})
    peer = MonitorPeer()
    try:
        peer.wait_for_monitor(process)
        yield process, peer
    finally:
        peer.close()
        status = process.stop()
        assert status == 0, process.output()


def test_scores_gradients_and_markers_match_the_core(monitor):
    process, peer = monitor
    # The assessment goes out as direct CDR bytes on this middleware (no fallback).
    assert 'do not read back' not in process.output()
    postures = random_postures(12, seed=1)
    for index, posture in enumerate(postures):
        peer.send(index, CANONICAL_JOINTS, posture)
    peer.wait_for(range(len(postures)), process, gradients=('dula', 'deba'))
    degrees = np.rad2deg(postures)
    exact = {'rula': rula(degrees), 'reba': reba(degrees)}
    surrogate = {m: Surrogate.shipped(m).evaluate(postures) for m in ('dula', 'deba')}
    for index in range(len(postures)):
        got = statuses(peer.assessments[key(stamp_of(index))])
        assert set(got) == {f'ergonomics: {m}' for m in (*METHODS, 'input')}
        for method, parts in (('rula', RULA_PARTS), ('reba', REBA_PARTS)):
            level, message, values = got[f'ergonomics: {method}']
            result = exact[method]
            assert int(values['score']) == result.score[index]
            assert values['worse_side'] == ('left' if result.worse_side[index] else 'right')
            for side in ('right', 'left'):
                for part in parts:
                    expected = getattr(result.side(side), part)[index]
                    assert int(values[f'{side}.{part}']) == expected, (method, side, part)
            band = (result.action_level if method == 'rula' else result.risk_level)[index]
            assert level == expected_level(method, band)
            assert message.startswith(f'{method.upper()} {result.score[index]} ')
        for method in ('dula', 'deba'):
            level, message, values = got[f'ergonomics: {method}']
            ref = surrogate[method]
            assert float(values['score']) == pytest.approx(ref.value[index], abs=0.006)
            assert float(values['right']) == pytest.approx(ref.right[index], abs=0.0006)
            assert float(values['left']) == pytest.approx(ref.left[index], abs=0.0006)
            worse = 'left' if ref.left[index] > ref.right[index] else 'right'
            assert values['side'] == values['worse_side'] == worse
            rounded = int(np.clip(np.rint(ref.value[index]), 1, 7 if method == 'dula' else 15))
            assert int(values['rounded']) == rounded
            band = (rula_action_level if method == 'dula' else reba_risk_level)(rounded)
            band_key = 'action_level' if method == 'dula' else 'risk_level'
            assert int(values[band_key]) == band
            assert level == expected_level('rula' if method == 'dula' else 'reba', band)
            assert message.startswith(f'{method.upper()} {values["score"]} ({worse} side)')
            assert float(values['gradient_norm']) == pytest.approx(
                np.linalg.norm(ref.gradient[index]), rel=1e-3, abs=0.0011)
            gradient = peer.gradients[method, key(stamp_of(index))]
            assert list(gradient.name) == list(CANONICAL_JOINTS)
            np.testing.assert_allclose(gradient.position, postures[index], atol=1e-12)
            np.testing.assert_allclose(gradient.effort, surrogate[method].gradient[index],
                                       rtol=1e-3, atol=1e-3)
    for method in METHODS:
        # Float64 topics arrive in publishing order, one per message.
        expected = (exact[method].score if method in exact else surrogate[method].value)
        np.testing.assert_allclose(peer.scores[method][-len(postures):], expected,
                                   rtol=0, atol=1e-4)
    peer.spin_until(lambda: peer.markers, 10.0, 'markers', process)
    arrows = [m for m in peer.markers[-1].markers if m.action == Marker.ADD]
    assert arrows and all(m.type == Marker.ARROW and len(m.points) == 2 for m in arrows)
    assert {m.ns for m in peer.markers[-1].markers} == {'dula_gradient', 'deba_gradient'}
    assert all(m.header.frame_id == 'world' for m in arrows)


def expected_level(method, band):
    """Return the DiagnosticStatus level of a RULA action level or REBA risk level."""
    if method == 'rula':
        return {1: 0, 2: 1, 3: 1, 4: 2}[int(band)]
    return {0: 0, 1: 0, 2: 1, 3: 1, 4: 2}[int(band)]


def test_human_model_joint_names_score_the_same(monitor):
    process, peer = monitor
    postures = random_postures(4, seed=2)
    for offset, posture in enumerate(postures):
        model = canonical_to_human(dict(zip(CANONICAL_JOINTS, posture)))
        # A full model state also has joints without a canonical joint; they are ignored.
        names = list(model) + ['left_hip_Z', 'right_ankle_X']
        peer.send(100 + offset, names, [*model.values(), 0.3, -0.2])
    peer.wait_for(range(100, 104), process, gradients=('dula',))
    result = rula(np.rad2deg(postures))
    for offset in range(4):
        _, _, values = statuses(peer.assessments[key(stamp_of(100 + offset))])['ergonomics: rula']
        assert int(values['score']) == result.score[offset]
        gradient = peer.gradients['dula', key(stamp_of(100 + offset))]
        np.testing.assert_allclose(gradient.position, postures[offset], atol=1e-9)


BURST = 80


def test_a_burst_is_scored_in_fewer_batches_every_message_answered_in_order(monitor):
    process, peer = monitor
    postures = random_postures(BURST, seed=5)
    indices = range(400, 400 + BURST)
    before = {m: len(peer.scores[m]) for m in METHODS}
    for index, posture in zip(indices, postures):
        peer.send(index, CANONICAL_JOINTS, posture)
    peer.wait_for(indices, process)
    peer.spin_until(lambda: all(len(peer.scores[m]) >= before[m] + BURST for m in METHODS),
                    30.0, 'the scores of the burst', process)
    wanted = [key(stamp_of(i)) for i in indices]
    # The assessments arrived in the order sent (the dict keeps arrival order), each with
    # its own posture's scores.
    assert [k for k in peer.assessments if k in set(wanted)] == wanted
    exact = rula(np.rad2deg(postures)).score
    # The RULA topic, in publishing order: the burst's scores in the order sent.
    assert peer.scores['rula'][before['rula']:] == [float(x) for x in exact]
    batches = []
    for i, stamp in enumerate(wanted):
        got = statuses(peer.assessments[stamp])
        assert int(got['ergonomics: rula'][2]['score']) == exact[i]
        inputs = got['ergonomics: input'][2]
        batches.append((int(inputs['batches']), int(inputs['batch'])))
        # Every message came: the middleware reported none lost on the input.
        assert inputs['lost'] == '0', inputs
    # Fewer batches than messages; a batch's size is how many of the burst carry its number.
    numbers = [number for number, _ in batches]
    assert len(set(numbers)) < BURST, batches
    assert numbers == sorted(numbers)
    for number, size in batches[1:-1]:
        assert numbers.count(number) == size, batches


BAD_MESSAGES = {
    'nan': (list(CANONICAL_JOINTS), [math.nan] + [0.0] * 21, 'not finite'),
    'missing': (list(CANONICAL_JOINTS[1:]), [0.0] * 21, 'missing joints'),
    'unknown': (list(CANONICAL_JOINTS) + ['tail_wag'], [0.0] * 23, "unknown joints: ['tail_wag']"),
    'unequal': (list(CANONICAL_JOINTS), [0.0] * 20, 'unequal length'),
    'empty': ([], [], 'empty joint state'),
    'garbage_names': (['a', 'b'], [0.0, 0.0], 'unknown joints'),
}


def test_bad_messages_publish_errors_and_no_scores(monitor):
    process, peer = monitor
    before = {m: len(peer.scores[m]) for m in METHODS}
    for offset, (names, positions, _) in enumerate(BAD_MESSAGES.values()):
        peer.send(200 + offset, names, positions)
    peer.wait_for(range(200, 200 + len(BAD_MESSAGES)), process)
    for offset, (case, (_, _, problem)) in enumerate(BAD_MESSAGES.items()):
        got = statuses(peer.assessments[key(stamp_of(200 + offset))])
        assert set(got) == {f'ergonomics: {m}' for m in (*METHODS, 'input')}
        for name, (level, message, values) in got.items():
            assert level == DiagnosticStatus.ERROR[0], (case, name)
            assert problem in message, (case, message)
            assert 'score' not in values
    # Velocity of another length is an error too; then a good message is still scored.
    peer.send(300, CANONICAL_JOINTS, np.zeros(22), velocity=[0.0] * 3)
    peer.send(301, CANONICAL_JOINTS, np.zeros(22))
    peer.wait_for([300, 301], process)
    assert 'velocity' in statuses(peer.assessments[key(stamp_of(300))])['ergonomics: rula'][1]
    level, _, values = statuses(peer.assessments[key(stamp_of(301))])['ergonomics: rula']
    assert int(values['score']) == rula(np.zeros(22)).score
    peer.spin_for(0.2)
    assert {m: len(peer.scores[m]) for m in METHODS} == {m: before[m] + 1 for m in METHODS}
    assert process.alive()
    log = process.output()
    assert 'not finite' in log and 'unequal length' in log


def test_parameters_side_task_neutral_joints_and_runtime_changes(ros_env, tmp_path):
    process = NodeProcess(MODULE, ros_env, tmp_path, {
        'side': 'left', 'task.load_kg': 12.0, 'methods': ['rula', 'dula'],
        'neutral_joints': ['neck_rotation', 'trunk_rotation'], 'markers': False,
        # The assessment, scores and gradients as messages here (the other tests get them as
        # direct CDR bytes).
        'assessment_as_cdr': False},
        namespace='/parameter_test')
    peer = MonitorPeer('monitor_parameter_peer', '/parameter_test')
    try:
        peer.wait_for_monitor(process, methods=('rula', 'dula'))
        posture = random_postures(1, seed=3)[0]
        posture[[CANONICAL_JOINTS.index('neck_rotation'),
                 CANONICAL_JOINTS.index('trunk_rotation')]] = 0.0
        names = [n for n in CANONICAL_JOINTS if n not in ('neck_rotation', 'trunk_rotation')]
        values = [p for n, p in zip(CANONICAL_JOINTS, posture) if n in names]
        peer.send(0, names, values)
        peer.wait_for([0], process, gradients=('dula',))
        task = TaskParameters(load_kg=12.0)
        result = rula(np.rad2deg(posture), task)
        got = statuses(peer.assessments[key(stamp_of(0))])
        assert set(got) == {'ergonomics: rula', 'ergonomics: dula', 'ergonomics: input'}
        assert got['ergonomics: rula'][2]['side'] == 'left'
        assert peer.scores['rula'] == [float(result.left.score)]
        left = Surrogate.shipped('dula').evaluate(posture, task)
        gradient = peer.gradients['dula', key(stamp_of(0))]
        np.testing.assert_allclose(gradient.effort, left.gradient_left, rtol=1e-3, atol=1e-3)
        assert peer.scores['dula'][0] == pytest.approx(float(left.left), abs=1e-4)
        # A bad value is rejected with a reason; a good one changes the scores.
        assert 'load_kg' in set_parameter(peer, 'task.load_kg', -1.0).reason
        assert set_parameter(peer, 'task.load_kg', 0.0).successful
        peer.send(1, names, values)
        peer.wait_for([1], process)
        values = statuses(peer.assessments[key(stamp_of(1))])['ergonomics: rula'][2]
        assert int(values['score']) == rula(np.rad2deg(posture)).left.score
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()


def set_parameter(peer, name, value):
    """Set a double parameter of the monitor through its service; return the result."""
    client = peer.node.create_client(SetParameters, 'ergonomics_monitor/set_parameters')
    peer.spin_until(client.service_is_ready, 20.0, 'the set_parameters service')
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    future = client.call_async(request)
    peer.spin_until(future.done, 20.0, 'the set_parameters answer')
    peer.node.destroy_client(client)
    return future.result().results[0]


# The other invalid values are checked without ROS in test_node_assessment.py.
@pytest.mark.parametrize('parameters, problem', [
    ({'task.coupling': 7}, 'coupling'),
    ({'neutral_joints': ['elbow']}, 'neutral_joints'),
])
def test_bad_parameters_stop_the_node_with_a_clear_error(ros_env, tmp_path, parameters,
                                                         problem):
    process = NodeProcess(MODULE, ros_env, tmp_path, parameters)
    status = process.wait()
    assert status == 2
    assert 'configuration error' in process.output() and problem in process.output()


def test_lazy_publishing_publishes_only_the_topics_listened_to(ros_env, tmp_path):
    namespace = '/lazy_test'
    process = NodeProcess(MODULE, ros_env, tmp_path, {'markers': False, 'skeleton': False},
                          namespace=namespace)
    peer = Peer('lazy_peer', namespace)
    try:
        publisher = peer.node.create_publisher(
            JointState, 'human/joint_states',
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        assessments = []
        peer.node.create_subscription(DiagnosticArray, 'ergonomics/assessment',
                                      assessments.append, 100)
        sent = [0]

        def published(topics):
            """Publish a posture; true once its assessment says exactly ``topics`` go out."""
            msg = JointState(name=list(CANONICAL_JOINTS), position=[0.1] * 22)
            msg.header.stamp = stamp_of(sent[0])
            sent[0] += 1
            publisher.publish(msg)
            peer.spin_for(0.1)
            return bool(assessments) and statuses(assessments[-1])['ergonomics: input'][2][
                'published'] == topics

        peer.spin_until(lambda: published('assessment'), START_TIMEOUT_S,
                        'the assessment alone published', process)
        reba_scores = []
        listener = peer.node.create_subscription(Float64, 'ergonomics/reba',
                                                 reba_scores.append, 100)
        peer.spin_until(lambda: published('assessment reba') and reba_scores, 30.0,
                        'the REBA scores published once listened to', process)
        assert reba_scores[-1].data == float(reba(np.full(22, 0.1)).score)
        peer.node.destroy_subscription(listener)
        peer.spin_until(lambda: published('assessment'), 30.0,
                        'the REBA scores no longer published', process)
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()
