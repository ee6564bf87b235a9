"""The installed executables (colcon's layout, lib/dula_deba_ros), run from the install alone."""
import glob
import os
import pathlib
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
import pytest
from ros_harness import NodeProcess, Peer
from sensor_msgs.msg import JointState

from dula_deba_ros.ergonomics import CANONICAL_JOINTS

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = 'dula_deba_ros'


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """Install the package as colcon's ament_python build does; return prefix and env."""
    work = tmp_path_factory.mktemp('installed_nodes')
    prefix, build = work / 'install', work / 'build'
    build.mkdir()
    result = subprocess.run(
        [sys.executable, 'setup.py', 'egg_info', '--egg-base', str(build), 'build',
         '--build-base', str(build / 'build'), 'install', '--prefix', str(prefix),
         '--single-version-externally-managed', '--record', str(build / 'record.txt'),
         'install_data'], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    (site,) = glob.glob(str(prefix / 'lib' / 'python*' / 'site-packages'))
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    env.update(PYTHONPATH=site, AMENT_PREFIX_PATH=str(prefix))
    return prefix, env


class Installed(NodeProcess):
    """An installed executable started like ``ros2 run dula_deba_ros <name>``."""

    def __init__(self, prefix, name, env, folder, parameters=None, namespace=''):
        """Start ``prefix/lib/dula_deba_ros/<name>``."""
        self.executable = prefix / 'lib' / PACKAGE / name
        super().__init__('unused', env, folder, parameters, namespace=namespace)

    def command(self, module, args):
        """The executable instead of ``python -m``."""
        return [str(self.executable), *args]


def test_installed_monitor_scores_with_the_installed_models(install, tmp_path):
    prefix, env = install
    process = Installed(prefix, 'ergonomics_monitor', env, tmp_path, {'markers': False},
                        namespace='/installed')
    peer = Peer('installed_peer', '/installed')
    try:
        got = []
        peer.node.create_subscription(DiagnosticArray, 'ergonomics/assessment', got.append, 10)
        publisher = peer.node.create_publisher(JointState, 'human/joint_states', 10)

        def answered():
            publisher.publish(JointState(name=list(CANONICAL_JOINTS), position=[0.0] * 22))
            peer.spin_for(0.2)
            return bool(got)

        peer.spin_until(answered, 60.0, 'an assessment', process)
        names = {s.name for s in got[-1].status}
        assert {'ergonomics: dula', 'ergonomics: deba'} <= names
    finally:
        peer.close()
        status = process.stop()
    assert status == 0, process.output()
    # The models came from the install's share directory, not the source tree.
    assert (prefix / 'share' / PACKAGE / 'models' / 'dula.pt').is_file()


def test_installed_bag_replay_reports_a_missing_bag(install, tmp_path):
    prefix, env = install
    process = Installed(prefix, 'bag_replay', env, tmp_path, {'bag': str(tmp_path / 'none')})
    assert process.wait(60.0) == 2
    assert 'no such bag' in process.output()
