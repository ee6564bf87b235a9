"""Messages written directly as CDR read back as the message rclpy would serialize.

DiagnosticArrays (the assessment), the gradient JointStates and the Float64 scores.
"""
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.inputs.bags import CDR_LE
from dula_deba_ros.nodes.assessment import (
    Assessor, error_statuses, MonitorConfig, StatusContent)
from dula_deba_ros.nodes.diagnostic_cdr import DiagnosticSerializer, serializer_matches
from dula_deba_ros.nodes.ergonomics_monitor import _FLOAT64_CDR
from dula_deba_ros.nodes.monitor_messages import GradientBuilder, HARDWARE_ID


def random_statuses(rng):
    """Statuses whose strings have every length modulo 4, empty and non-ASCII ones."""
    alphabet = list('abcxyz019 _.:') + ['é', '°', '✓']

    def text():
        return ''.join(rng.choice(alphabet, size=rng.integers(0, 9)))
    return [StatusContent(text(), int(rng.integers(0, 4)), text(),
                          tuple((text(), text()) for _ in range(rng.integers(0, 6))))
            for _ in range(rng.integers(0, 5))]


def check(serializer, statuses, sec, nanosec, frame_id=''):
    data = serializer.serialize(statuses, sec, nanosec, frame_id)
    expected_msg = DiagnosticArray(status=[
        DiagnosticStatus(name=s.name, level=bytes([s.level]), message=s.message,
                         hardware_id=serializer.hardware_id,
                         values=[KeyValue(key=k, value=v) for k, v in s.values])
        for s in statuses])
    expected_msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    expected_msg.header.frame_id = frame_id
    expected = serialize_message(expected_msg)
    assert len(data) == len(expected)
    got = deserialize_message(data, DiagnosticArray)
    assert got == deserialize_message(expected, DiagnosticArray)
    return got


def test_random_statuses_read_back_as_rclpy_serializes_them():
    rng = np.random.default_rng(3)
    serializer = DiagnosticSerializer(HARDWARE_ID)
    for trial in range(300):
        statuses = random_statuses(rng)
        got = check(serializer, statuses, int(rng.integers(-2**31, 2**31)),
                    int(rng.integers(0, 10**9)), frame_id='f' * (trial % 6))
        assert [s.name for s in got.status] == [s.name for s in statuses]
        assert all(s.hardware_id == HARDWARE_ID for s in got.status)


def test_the_monitors_statuses_and_errors_round_trip():
    assessor = Assessor(MonitorConfig())
    angles = np.random.default_rng(4).normal(0.0, 0.4, (5, 22))
    assessment = assessor.assess(angles)
    serializer = DiagnosticSerializer(HARDWARE_ID)
    for i in range(len(angles)):
        statuses = assessment.statuses(i)
        got = check(serializer, statuses, 1, 2)
        assert got.status[0].values[0].key == 'score'
        assert serializer_matches(serializer, statuses)
    check(serializer, error_statuses(('rula', 'dula'), 'NaN in right_elbow_flexion'), 3, 4)


def test_a_mismatch_is_detected():
    class Broken(DiagnosticSerializer):
        def serialize(self, statuses, sec, nanosec, frame_id=''):
            return super().serialize(statuses, sec, nanosec, frame_id)[:-3]

    statuses = [StatusContent('ergonomics: rula', 1, 'RULA 4', (('score', '4'),))]
    assert serializer_matches(DiagnosticSerializer(), statuses)
    assert not serializer_matches(Broken(), statuses)


@pytest.mark.parametrize('level', [0, 1, 2, 3])
def test_levels(level):
    got = check(DiagnosticSerializer(), [StatusContent('n', level, 'm', ())], 0, 0)
    assert got.status[0].level == bytes([level])


def test_gradient_and_score_bytes_read_back_as_their_messages():
    builder = GradientBuilder()
    assert builder.cdr is not None
    rng = np.random.default_rng(3)
    for sec, nanosec in ((0, 0), (1_700_000_000, 999_999_999), (-5, 17)):
        angles, gradient = rng.normal(0, 1, 22), rng.normal(0, 10, 22)
        got = deserialize_message(builder.cdr(angles, gradient, Time(sec=sec, nanosec=nanosec)),
                                  JointState)
        assert (got.header.stamp.sec, got.header.stamp.nanosec) == (sec, nanosec)
        assert list(got.name) == list(CANONICAL_JOINTS) and not got.header.frame_id
        assert list(got.position) == angles.tolist() and list(got.effort) == gradient.tolist()
        assert len(got.velocity) == 0
    for value in (0.0, -1.25, 7.0, 1e-300, float('inf')):
        data = _FLOAT64_CDR.pack(CDR_LE, value)
        assert deserialize_message(data, Float64).data == value
        assert data == serialize_message(Float64(data=value))
