"""Shared pytest set-up: import path and an isolated ROS 2 environment for every test.

This module runs before any test module is imported, so the ROS variables below are in place
before anything imports rclpy: discovery stays on this machine, the run gets its own domain and
ROS logs go to a temporary folder instead of ``~/.ros/log``.
"""
import atexit
import importlib.util
import os
import pathlib
import shutil
import sys
import tempfile

import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]

# Run from a checkout without an install: make the source tree importable.
_ADDED_REPO_ROOT = importlib.util.find_spec('dula_deba_ros') is None
if _ADDED_REPO_ROOT:
    sys.path.insert(0, str(REPO_ROOT))


def _isolated_ros_variables():
    """Return the ROS 2 variables that keep a test run to itself.

    Discovery is always limited to localhost; children dump their stack on a crash
    (``PYTHONFAULTHANDLER``). The domain ID and the log folder are kept when the
    caller (``.ci/run``, ``make test``, a developer) already set them.

    Returns:
        Mapping of variable name to value.
    """
    variables = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    # Domains 1..101 are valid on Linux for any participant count on localhost; derive one from
    # the pid so that concurrent runs on one machine do not see each other's nodes.
    variables['ROS_DOMAIN_ID'] = os.environ.get('ROS_DOMAIN_ID') or str(os.getpid() % 101 + 1)
    log_dir = os.environ.get('ROS_LOG_DIR')
    if not log_dir:
        log_dir = tempfile.mkdtemp(prefix='dula_deba_ros_ros_log_')
        atexit.register(shutil.rmtree, log_dir, ignore_errors=True)
    variables['ROS_LOG_DIR'] = log_dir
    # A child that crashes in C code (SIGSEGV, SIGABRT) prints its Python stack to stderr,
    # which the test's assertion shows: a crash in CI then says where it happened.
    variables['PYTHONFAULTHANDLER'] = '1'
    return variables


ROS_VARIABLES = _isolated_ros_variables()
os.environ.update(ROS_VARIABLES)


@pytest.fixture
def ros_env():
    """Environment for a subprocess that runs ROS 2 nodes or the ``dula-deba`` command.

    A copy of this process's environment with the isolated ROS variables (localhost discovery,
    this run's ``ROS_DOMAIN_ID``, a temporary ``ROS_LOG_DIR``), and the source tree on
    ``PYTHONPATH`` when the package is not installed. Each test gets its own copy to change.

    Returns:
        Dict of environment variables for ``subprocess.run(..., env=ros_env)``.
    """
    env = dict(os.environ)
    env.update(ROS_VARIABLES)
    if _ADDED_REPO_ROOT:
        env['PYTHONPATH'] = os.pathsep.join(
            path for path in (str(REPO_ROOT), env.get('PYTHONPATH')) if path)
    return env
