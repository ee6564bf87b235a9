"""``dula-deba bringup``: every node in one process; the demo run with and without feedback."""
import json

from diagnostic_msgs.msg import DiagnosticArray
from ros_harness import NodeProcess, Peer
from std_msgs.msg import String
from std_srvs.srv import Trigger

CLI = 'dula_deba_ros.cli'


def test_bringup_runs_cell_monitor_and_optimizer_in_one_process(ros_env, tmp_path):
    process = NodeProcess(CLI, ros_env, tmp_path, args=['bringup', '--task', 'valve_turning'],
                          namespace='/bringup_test')
    peer = Peer('bringup_test_peer', '/bringup_test')
    try:
        assessments = []
        peer.node.create_subscription(DiagnosticArray, 'ergonomics/assessment',
                                      assessments.append, 10)
        peer.spin_until(lambda: len(assessments) > 5, 60.0, 'assessments', process)
        names = {s.name for s in assessments[-1].status}
        assert {'ergonomics: rula', 'ergonomics: dula', 'ergonomics: deba'} <= names
        client = peer.node.create_client(Trigger, 'optimize_posture')
        peer.spin_until(client.service_is_ready, 30.0, 'optimize_posture', process)
        future = client.call_async(Trigger.Request())
        peer.spin_until(future.done, 30.0, 'the answer', process)
        answer = json.loads(future.result().message)
        assert future.result().success, answer
        assert answer['exact_after'] <= answer['exact_before']
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()


def test_bringup_with_continuous_feedback(ros_env, tmp_path):
    process = NodeProcess(CLI, ros_env, tmp_path, args=[
        'bringup', '--task', 'welding', '--feedback-period-s', '1', '--feedback-mode',
        'continuous'], namespace='/bringup_continuous')
    peer = Peer('bringup_continuous_peer', '/bringup_continuous')
    try:
        states, solves = [], []
        peer.node.create_subscription(String, 'teleop/state',
                                      lambda m: states.append(json.loads(m.data)), 10)
        peer.node.create_subscription(String, 'optimizer/state',
                                      lambda m: solves.append(json.loads(m.data)), 10)
        peer.spin_until(lambda: states and states[-1]['suggestions'] >= 1, 60.0,
                        'a continuous suggestion taken', process)
        assert any(s['published'] for s in solves)
        assert states[-1]['feedback']['requests'] == 0
        assert states[-1]['feedback']['received'] >= states[-1]['suggestions']
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()


def test_demo_writes_the_report_and_feedback_lowers_the_risk(ros_env, tmp_path):
    out = tmp_path / 'demo'
    process = NodeProcess(CLI, ros_env, tmp_path / 'run', args=[
        'bringup', '--demo', '--task', 'welding', '--time-scale', '6', '--out', str(out)],
        namespace='/demo_test')
    assert process.wait(120.0) == 0, process.output()
    summary = json.loads((out / 'summary.json').read_text())
    without, with_ = summary['without_feedback'], summary['with_feedback']
    assert without['completion_s'] and with_['completion_s']
    assert without['samples'] > 50 and with_['samples'] > 50
    assert with_['optimizations_succeeded'] >= 1 and with_['clutches'] >= 1
    assert with_['mean_rula'] < without['mean_rula']
    assert summary['comparison']['rula_risk_reduction'] > 0
    # The continuous optimizer: solves published, suggestions taken, lower risk too.
    continuous = summary['continuous_feedback']
    assert continuous['completion_s'] and continuous['samples'] > 50
    assert continuous['optimizations_succeeded'] >= 3 and continuous['suggestions'] >= 1
    assert summary['comparison']['continuous_rula_risk_reduction'] > 0
    assert (out / 'scores.png').is_file() and (out / 'report.md').is_file()
