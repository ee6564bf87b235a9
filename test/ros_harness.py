"""Helpers of the node tests: a node under test in its own process, a peer node in this one.

The node under test runs as ``python -m dula_deba_ros.nodes.<name> --ros-args ...`` with the
``ros_env`` environment of ``conftest.py`` (localhost discovery, this run's domain, temporary
logs). The test's own node lives in a private rclpy ``Context`` with its own
``SingleThreadedExecutor``, spun from the test thread only while a test waits for something.
"""
import os
import pathlib
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

STOP_TIMEOUT_S = 20.0


def subprocess_env() -> dict:
    """The environment of ``conftest.ros_env`` for fixtures wider than one test.

    ``conftest`` has already put its isolated ROS variables into ``os.environ``; the package
    this process imports is put first on ``PYTHONPATH``, so the child imports the same one.
    """
    import dula_deba_ros
    env = dict(os.environ)
    parent = str(pathlib.Path(dula_deba_ros.__file__).resolve().parents[1])
    env['PYTHONPATH'] = os.pathsep.join(p for p in (parent, env.get('PYTHONPATH')) if p)
    return env


def ros_arg(value) -> str:
    """Format a parameter value for ``-p name:=value`` (YAML, as ``ros2 run`` reads it)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(ros_arg(v) for v in value) + ']'
    return str(value)


class NodeProcess:
    """A node module started as a separate process; output goes to files in ``folder``.

    Args:
        module: Module name, e.g. ``'dula_deba_ros.nodes.ergonomics_monitor'``.
        env: The environment (the ``ros_env`` fixture).
        folder: Where ``stdout.txt`` and ``stderr.txt`` go.
        parameters: Parameter name to value, passed as ``-p``.
        args: Further command-line arguments (before ``--ros-args``).
        namespace: The node's namespace (``-r __ns:=...``), to keep tests apart.
    """

    def __init__(self, module: str, env: dict, folder: pathlib.Path, parameters=None,
                 args=(), namespace: str = ''):
        """Start the process."""
        command = [*self.command(module, args), '--ros-args']
        if namespace:
            command += ['-r', f'__ns:={namespace}']
        for name, value in (parameters or {}).items():
            command += ['-p', f'{name}:={ros_arg(value)}']
        self.folder = pathlib.Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._out = open(self.folder / 'stdout.txt', 'w')
        self._err = open(self.folder / 'stderr.txt', 'w')
        self.process = subprocess.Popen(command, env=env, stdout=self._out, stderr=self._err,
                                        cwd=self.folder)

    def command(self, module: str, args) -> list:
        """The command line before ``--ros-args``: ``python -m module args``."""
        return [sys.executable, '-m', module, *args]

    def output(self) -> str:
        """Everything the process wrote so far, stdout then stderr."""
        for stream in (self._out, self._err):
            if not stream.closed:
                stream.flush()
        return ((self.folder / 'stdout.txt').read_text()
                + (self.folder / 'stderr.txt').read_text())

    def alive(self) -> bool:
        """Whether the process is still running."""
        return self.process.poll() is None

    def wait(self, timeout_s: float = 60.0) -> int:
        """Wait for the process to exit on its own; return its exit status."""
        try:
            return self.process.wait(timeout=timeout_s)
        finally:
            self._close_files()

    def stop(self) -> int:
        """Send SIGINT (Ctrl-C) and return the exit status; kill it if it hangs."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout=STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
            raise AssertionError(f'process did not stop after SIGINT:\n{self.output()}')
        finally:
            self._close_files()

    def _close_files(self):
        for stream in (self._out, self._err):
            if not stream.closed:
                stream.close()


class Peer:
    """The test's node, in a private context, with a SingleThreadedExecutor.

    Args:
        name: Node name.
        namespace: Node namespace; relative topic names resolve in it.
    """

    def __init__(self, name: str, namespace: str = ''):
        """Create the context, the node and the executor."""
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context, namespace=namespace)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout_s: float, what: str = 'condition',
                   process: NodeProcess = None):
        """Spin until ``predicate()`` is true; fail after ``timeout_s`` saying ``what``."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                detail = '' if process is None else f'\nnode output:\n{process.output()}'
                raise AssertionError(f'timed out after {timeout_s} s waiting for {what}{detail}')
            if process is not None and not process.alive():
                raise AssertionError(f'node exited ({process.process.returncode}) while '
                                     f'waiting for {what}:\n{process.output()}')
            self.executor.spin_once(timeout_sec=0.02)

    def spin_for(self, duration_s: float):
        """Spin for ``duration_s`` seconds."""
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
