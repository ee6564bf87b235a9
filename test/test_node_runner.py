"""run_nodes: configuration errors at start-up, errors escaping callbacks, stop signals.

Each case runs a small node through ``run_nodes`` in its own process (as ``ros2 run`` would)
and checks the exit status and the log.
"""
import re
import signal
import subprocess
import sys
import textwrap

import pytest

NODE = textwrap.dedent("""
    import sys
    import time
    from rclpy.node import Node
    from dula_deba_ros.exceptions import ConfigError, JointError
    from dula_deba_ros.nodes.runner import run_nodes

    CASE = sys.argv[1]


    class Failing(Node):
        def __init__(self):
            super().__init__('runner_case')
            if CASE == 'config':
                raise ConfigError('parameter frame_rate must be > 0, got -1')
            self.calls = 0
            if CASE in ('period', 'mixed'):
                self.spin_period_s = 0.1
                self.start_s = time.monotonic()
            self.create_timer(0.01, self.tick)

        def tick(self):
            self.calls += 1
            if CASE == 'signal':  # a long callback: the signal comes in the middle of it
                print('callback started', flush=True)
                time.sleep(1.0)
                print('callback finished', flush=True)
                return
            if CASE in ('period', 'mixed'):
                if time.monotonic() - self.start_s >= 1.0:
                    print('calls', self.calls, flush=True)
                    self.finished = True
            elif self.calls >= 25:
                print('calls', self.calls, flush=True)
                self.finished = True
            elif CASE == 'bug':
                raise RuntimeError(f'boom {self.calls}')
            elif CASE == 'package' and self.calls == 3:
                raise JointError('unknown joints: [tail]')


        def close(self):
            if CASE == 'signal':
                print('closing', flush=True)
                time.sleep(float(sys.argv[2]))
                print('closed', flush=True)

    # 'mixed': beside a node without a spin period, the period must not slow anything.
    others = [lambda: Node('runner_plain')] if CASE == 'mixed' else []
    raise SystemExit(run_nodes([Failing, *others], []))
""")


def run_case(case, env):
    """Run the node of ``case``; return the completed process (output as text)."""
    return subprocess.run([sys.executable, '-c', NODE, case], env=env, capture_output=True,
                          text=True, timeout=120)


def test_a_configuration_error_at_start_up_exits_2_with_one_line(ros_env):
    done = run_case('config', ros_env)
    assert done.returncode == 2, done.stderr
    assert 'configuration error: parameter frame_rate must be > 0' in done.stderr
    assert 'Traceback' not in done.stderr


@pytest.mark.parametrize('case, error', [('bug', 'RuntimeError: boom 1'),
                                         ('package', 'JointError: unknown joints')])
def test_an_error_escaping_a_callback_is_logged_with_its_traceback_and_the_node_goes_on(
        ros_env, case, error):
    done = run_case(case, ros_env)
    # The node went on to its 25th call and ended normally.
    assert done.returncode == 0, done.stderr
    assert 'calls 25' in done.stdout
    assert 'configuration error' not in done.stderr
    assert 'unexpected error in a callback' in done.stderr
    assert 'Traceback' in done.stderr and error in done.stderr
    assert 'in tick' in done.stderr
    if case == 'bug':
        # 24 failures from one line within a second: logged once (throttled).
        assert done.stderr.count('unexpected error in a callback') == 1


def test_a_node_with_a_spin_period_wakes_once_per_period(ros_env):
    """A 100 Hz timer in a node spun every 0.1 s runs about 10 times a second, not 100."""
    done = run_case('period', ros_env)
    assert done.returncode == 0, done.stderr
    found = re.search(r'calls (\d+)', done.stdout)
    assert found, done.stdout + done.stderr
    # About 10 periods in the second (fewer when the machine is busy).
    assert 4 <= int(found.group(1)) <= 12, done.stdout


def test_a_spin_period_beside_a_node_without_one_changes_nothing(ros_env):
    """Beside a node that did not ask for a period, the 100 Hz timer runs per event."""
    done = run_case('mixed', ros_env)
    assert done.returncode == 0, done.stderr
    found = re.search(r'calls (\d+)', done.stdout)
    assert found, done.stdout + done.stderr
    # About 100 in the second; far more than the 10 that a 0.1 s period would allow.
    assert int(found.group(1)) >= 40, done.stdout


def _stopped(env, signals, close_s):
    """Start the 'signal' case, send ``signals`` (one at each printed line); return the result."""
    process = subprocess.Popen([sys.executable, '-c', NODE, 'signal', str(close_s)], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = []
    for number, wait_for in signals:
        while not lines or lines[-1] != wait_for:
            lines.append(process.stdout.readline().strip())
            assert lines[-1] or process.poll() is None, lines
        process.send_signal(number)
    out, err = process.communicate(timeout=60)
    return process.returncode, lines + out.splitlines(), err


@pytest.mark.parametrize('number', [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_lets_the_running_callback_finish_then_closes_in_order(ros_env, number):
    status, lines, err = _stopped(ros_env, [(number, 'callback started')], 0.0)
    assert status == 0, err
    # The callback was not cut off; one callback at most after the signal; then close().
    assert lines[-3:] == ['callback finished', 'closing', 'closed'], lines
    assert 'Traceback' not in err


def test_a_second_signal_while_closing_stops_at_once_with_130(ros_env):
    status, lines, err = _stopped(ros_env, [(signal.SIGINT, 'callback started'),
                                            (signal.SIGINT, 'closing')], 30.0)
    assert status == 130, err
    assert 'closed' not in lines and 'Traceback' not in err
