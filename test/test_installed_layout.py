"""The package installed the way colcon installs it, checked the way ROS 2 finds it.

colcon's ament_python build runs ``setup.py egg_info build install`` with an out-of-tree egg
and build base, so ``setup.cfg`` sends the executables to ``lib/dula_deba_ros`` where
``ros2 run`` looks. This test repeats that build into a temporary prefix (nothing is written to
the source tree), then looks the package up through ``ament_index_python`` and runs the
installed ``dula-deba`` from the installed files only.
"""
import glob
import json
import os
import pathlib
import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ElementTree

import pytest

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = 'dula_deba_ros'
MODEL_PATTERNS = ('*.pt', '*.urdf', '*.json')
CONFIG_PATTERNS = ('*.yaml', '*.xml', '*.rviz')


def _source_files(folder, patterns):
    """Relative paths of the files under ``REPO_ROOT/folder`` matching ``patterns``."""
    root = REPO_ROOT / folder
    return sorted(
        str(path.relative_to(root))
        for pattern in patterns
        for path in root.rglob(pattern)
        if path.is_file())


def _installed_files(folder):
    """Relative paths of all files under the installed share ``folder``."""
    return sorted(
        str(path.relative_to(folder)) for path in pathlib.Path(folder).rglob('*')
        if path.is_file())


def _node_modules():
    """Names of the node modules in the source tree that define ``main()``."""
    names = []
    for path in sorted((REPO_ROOT / PACKAGE / 'nodes').glob('*.py')):
        if not path.name.startswith('_') and re.search(r'^def main\(', path.read_text(), re.M):
            names.append(path.stem)
    return names


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """Build and install the package like colcon does; return the prefix and site-packages.

    Returns:
        Dict with ``prefix``, ``site_packages`` (both ``pathlib.Path``) and ``env``, an
        environment whose ``PYTHONPATH`` is the installed site-packages alone and whose
        ``AMENT_PREFIX_PATH`` is the prefix alone.
    """
    work = tmp_path_factory.mktemp('colcon_like')
    prefix = work / 'install'
    build_base = work / 'build'
    build_base.mkdir()
    command = [
        sys.executable, 'setup.py',
        'egg_info', '--egg-base', str(build_base),
        'build', '--build-base', str(build_base / 'build'),
        'install', '--prefix', str(prefix), '--record', str(build_base / 'install.log'),
        '--single-version-externally-managed',
        'install_data',
    ]
    result = subprocess.run(
        command, cwd=REPO_ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, f'setup.py install failed:\n{result.stdout}\n{result.stderr}'
    site_packages = glob.glob(str(prefix / 'lib' / 'python*' / 'site-packages'))
    assert len(site_packages) == 1, f'expected one site-packages under {prefix}/lib'
    env = {key: value for key, value in os.environ.items() if key != 'PYTHONPATH'}
    env['PYTHONPATH'] = site_packages[0]
    env['AMENT_PREFIX_PATH'] = str(prefix)
    return {'prefix': prefix, 'site_packages': pathlib.Path(site_packages[0]), 'env': env}


def _run_python(code, env, cwd):
    """Run ``code`` in a fresh interpreter and return its stdout parsed as JSON."""
    result = subprocess.run(
        [sys.executable, '-c', textwrap.dedent(code)], env=env, cwd=cwd,
        capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_ament_index_finds_the_installed_package(install, tmp_path):
    """The resource index marker, share directory and prefix resolve to the install."""
    found = _run_python(
        """
        import json
        from ament_index_python.packages import get_package_prefix
        from ament_index_python.packages import get_package_share_directory
        import dula_deba_ros
        print(json.dumps({
            'share': get_package_share_directory('dula_deba_ros'),
            'prefix': get_package_prefix('dula_deba_ros'),
            'module': dula_deba_ros.__file__,
            'version': dula_deba_ros.__version__,
        }))
        """, install['env'], tmp_path)
    prefix = install['prefix']
    assert pathlib.Path(found['prefix']) == prefix
    share = pathlib.Path(found['share'])
    assert share == prefix / 'share' / PACKAGE
    # The imported package is the installed copy, not the source tree.
    assert pathlib.Path(found['module']).is_relative_to(install['site_packages'])
    installed_xml = share / 'package.xml'
    assert installed_xml.read_bytes() == (REPO_ROOT / 'package.xml').read_bytes()
    xml_version = ElementTree.parse(installed_xml).getroot().findtext('version')
    assert found['version'] == xml_version


def test_package_xml_declares_an_ament_python_package():
    """package.xml is format 3 with build type ament_python and the package's own name."""
    root = ElementTree.parse(REPO_ROOT / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('export/build_type') == 'ament_python'


def test_models_and_config_are_installed_to_share(install):
    """Every shipped model and parameter file lands in share/, and the folders always exist."""
    share = install['prefix'] / 'share' / PACKAGE
    assert (share / 'models').is_dir()
    assert (share / 'config').is_dir()
    assert _installed_files(share / 'models') == _source_files('models', MODEL_PATTERNS)
    assert _installed_files(share / 'config') == _source_files('config', CONFIG_PATTERNS)


def test_executables_are_in_lib_package_for_ros2_run(install):
    """``dula-deba`` and one executable per node module are in lib/dula_deba_ros, not bin/."""
    lib_dir = install['prefix'] / 'lib' / PACKAGE
    expected = sorted(['dula-deba', *_node_modules()])
    assert sorted(os.listdir(lib_dir)) == expected
    for name in expected:
        assert os.access(lib_dir / name, os.X_OK), f'{lib_dir / name} is not executable'
    assert not (install['prefix'] / 'bin').exists()


def test_installed_cli_runs_from_the_install_alone(install, tmp_path):
    """``lib/dula_deba_ros/dula-deba --help`` runs with only the install on PYTHONPATH."""
    executable = install['prefix'] / 'lib' / PACKAGE / 'dula-deba'
    result = subprocess.run(
        [str(executable), '--help'], env=install['env'], cwd=tmp_path,
        capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert 'usage' in result.stdout.lower()
    assert 'dula-deba' in result.stdout


def test_dashboard_page_is_installed_with_the_package(install):
    """The dashboard's page files (no CDN) are installed beside its server module."""
    static = install['site_packages'] / PACKAGE / 'dashboard' / 'static'
    expected = sorted(p.name for p in (REPO_ROOT / PACKAGE / 'dashboard' / 'static').iterdir())
    assert expected == ['dashboard.css', 'dashboard.js', 'index.html']
    assert sorted(p.name for p in static.iterdir()) == expected
