"""The monitor's subscription callback: a message that finds it idle is scored at once.

In this process, without spinning: the callback itself scores a message that comes after an
idle spell (no guard condition's wait), and queues one that comes while the last batch is
fresh, for the guard condition to score with whatever else is waiting.
"""
import pytest
import rclpy
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.nodes import ergonomics_monitor
from dula_deba_ros.simulation.cell import default_start_rad


@pytest.fixture
def monitor():
    """An ErgonomicsMonitor in its own context (nothing spins it)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = ergonomics_monitor.ErgonomicsMonitor(context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _message(sec: int) -> JointState:
    msg = JointState(name=list(CANONICAL_JOINTS), position=default_start_rad().tolist())
    msg.header.stamp.sec = sec
    return msg


def test_an_idle_monitor_scores_a_message_in_its_callback(monitor, monkeypatch):
    # Idle means the last batch ended IDLE_S ago: a minute here, so that no pause of this
    # process between two calls makes the second find the node idle.
    monkeypatch.setattr(ergonomics_monitor, 'IDLE_S', 60.0)
    monitor._on_joint_state(_message(1))
    assert monitor.scored == 1 and monitor.batches == 1 and not monitor._backlog
    # Right after that batch: queued for the guard condition, not scored yet.
    monitor._on_joint_state(_message(2))
    assert monitor.scored == 1 and len(monitor._backlog) == 1
    # The guard condition's call (no message came since it was triggered) scores the queue.
    monitor._on_backlog()
    assert monitor.scored == 2 and monitor.batches == 2 and not monitor._backlog
    # After an idle spell (any time at all, now), at once again.
    monkeypatch.setattr(ergonomics_monitor, 'IDLE_S', 0.0)
    monitor._on_joint_state(_message(3))
    assert monitor.scored == 3 and monitor.batches == 3


def test_a_full_queue_is_scored_at_once(monitor, monkeypatch):
    monkeypatch.setattr(ergonomics_monitor, 'IDLE_S', 60.0)
    monitor._on_joint_state(_message(1))
    for sec in range(2, 2 + ergonomics_monitor.MAX_BATCH):
        monitor._on_joint_state(_message(sec))
    assert monitor.scored == 1 + ergonomics_monitor.MAX_BATCH
    assert monitor.batches == 2 and not monitor._backlog
