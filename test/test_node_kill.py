"""Nodes killed with SIGKILL in the middle of a run, then restarted (issue 13 item 4).

The monitor killed: teleop_sim and posture_optimizer run on, and scores come again from the
restarted monitor (after its start-up line, logged once its models are loaded, and stamped with
the wall clock; how soon is a speed figure, measured by ``benchmarks/restart.py``, not here).
The optimizer killed while teleop_sim waits for its answer: the call times out
(``service_timeout_s``), the task goes on, and posture feedback comes back once the optimizer
is restarted.
"""
import json
import re
import signal
import time

from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from ros_harness import NodeProcess, Peer
from std_msgs.msg import Float64, String

MONITOR = 'dula_deba_ros.nodes.ergonomics_monitor'
OPTIMIZER = 'dula_deba_ros.nodes.posture_optimizer'
TELEOP = 'dula_deba_ros.nodes.teleop_sim'
START_TIMEOUT_S = 120.0
# The monitor's last start-up line, with its wall-clock stamp (s).
STARTED = re.compile(r'\[INFO\] \[(\d+\.\d+)\] \[[^\]]*ergonomics_monitor\]: scoring ')
TELEOP_PARAMETERS = {'task': 'pick_and_place', 'loop': True, 'feedback_period_s': 1.0,
                     'service_timeout_s': 1.0, 'service_retries': 1}


class CellPeer(Peer):
    """Listens to teleop/state and ergonomics/rula."""

    def __init__(self, namespace):
        """Subscribe."""
        super().__init__('kill_test_peer', namespace)
        self.states, self.scores = [], []
        self.node.create_subscription(
            String, 'teleop/state', lambda m: self.states.append(json.loads(m.data)),
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.node.create_subscription(Float64, 'ergonomics/rula',
                                      lambda m: self.scores.append(time.time()),
                                      qos_profile_sensor_data)

    def feedback(self, key):
        """The latest teleop/state's feedback counter ``key`` (0 before any state)."""
        return self.states[-1]['feedback'][key] if self.states else 0


def stop_all(*processes):
    """Stop the processes still running (SIGINT); return their exit statuses."""
    return [p.stop() if p.alive() else p.process.returncode for p in processes]


def test_killed_monitor_restarts_and_scores_resume(ros_env, tmp_path):
    namespace = '/kill_monitor'
    optimizer = NodeProcess(OPTIMIZER, ros_env, tmp_path / 'optimizer', namespace=namespace)
    monitor = NodeProcess(MONITOR, ros_env, tmp_path / 'monitor', namespace=namespace)
    teleop = NodeProcess(TELEOP, ros_env, tmp_path / 'teleop', TELEOP_PARAMETERS,
                         namespace=namespace)
    peer = CellPeer(namespace)
    restarted = None
    try:
        peer.spin_until(lambda: len(peer.scores) > 20 and peer.feedback('answers') >= 1,
                        START_TIMEOUT_S, 'scores and an optimizer answer', monitor)
        monitor.process.send_signal(signal.SIGKILL)
        assert monitor.wait(20.0) == -signal.SIGKILL
        killed_at, answers = time.time(), peer.feedback('answers')
        peer.spin_for(3.0)
        assert teleop.alive() and optimizer.alive(), teleop.output() + optimizer.output()
        assert not [t for t in peer.scores if t > killed_at + 0.5]
        # The cell ticks on, and the optimizer keeps answering without the monitor.
        peer.spin_until(lambda: peer.feedback('answers') > answers, 20.0,
                        'an optimizer answer while the monitor is down', teleop)
        states = len(peer.states)
        peer.spin_for(0.5)
        assert len(peer.states) > states + 5
        restarted = NodeProcess(MONITOR, ros_env, tmp_path / 'monitor2', namespace=namespace)
        peer.spin_until(lambda: STARTED.search(restarted.output()), START_TIMEOUT_S,
                        'the restarted monitor', restarted)
        up_at = float(STARTED.search(restarted.output()).group(1))
        peer.spin_until(lambda: peer.scores and peer.scores[-1] > up_at, 10.0,
                        'scores from the restarted monitor', restarted)
        assert teleop.alive() and optimizer.alive()
    finally:
        peer.close()
        statuses = stop_all(*(p for p in (restarted, teleop, optimizer) if p is not None))
        if monitor.alive():
            monitor.stop()
    assert statuses == [0] * len(statuses), [p.output() for p in (restarted, teleop, optimizer)]


def test_optimizer_killed_in_a_call_times_out_and_feedback_resumes(ros_env, tmp_path):
    namespace = '/kill_optimizer'
    # CEM with a large population and no deadline: a call lasts seconds, so the kill lands in
    # one (checked below: teleop_sim has a call pending).
    slow = NodeProcess(OPTIMIZER, ros_env, tmp_path / 'slow', {
        'solver': 'cem', 'cem_samples': 200000, 'deadline_s': 0.0}, namespace=namespace)
    teleop = NodeProcess(TELEOP, ros_env, tmp_path / 'teleop', TELEOP_PARAMETERS,
                         namespace=namespace)
    peer = CellPeer(namespace)
    restarted = None

    def pending():
        feedback = peer.states[-1]['feedback'] if peer.states else None
        return bool(feedback) and feedback['requests'] > feedback['answers'] + \
            feedback['timeouts']

    try:
        peer.spin_until(lambda: peer.feedback('requests') >= 1 and pending(),
                        START_TIMEOUT_S, 'a call to the optimizer', slow)
        peer.spin_for(0.3)
        peer.spin_until(pending, 10.0, 'a pending call')
        before = dict(peer.states[-1]['feedback'])
        slow.process.send_signal(signal.SIGKILL)
        assert slow.wait(20.0) == -signal.SIGKILL
        peer.spin_until(lambda: peer.feedback('timeouts') > before['timeouts'], 10.0,
                        'the call to time out', teleop)
        # The task goes on without feedback.
        time_s = peer.states[-1]['time_s']
        peer.spin_for(2.0)
        assert teleop.alive(), teleop.output()
        assert peer.states[-1]['time_s'] > time_s + 1.0 or peer.states[-1]['time_s'] < time_s
        assert peer.feedback('answers') == before['answers']
        assert 'optimize_posture timed out' in teleop.output()
        suggestions = peer.states[-1]['suggestions']
        restarted = NodeProcess(OPTIMIZER, ros_env, tmp_path / 'fast', namespace=namespace)
        peer.spin_until(lambda: peer.feedback('answers') > before['answers']
                        and peer.states[-1]['suggestions'] > suggestions, START_TIMEOUT_S,
                        'feedback from the restarted optimizer', restarted)
    finally:
        peer.close()
        statuses = stop_all(*(p for p in (restarted, teleop) if p is not None))
        if slow.alive():
            slow.stop()
    assert statuses == [0] * len(statuses), teleop.output()
