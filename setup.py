"""Setuptools build of the ament_python package ``dula_deba_ros``.

colcon calls this file (with ``setup.cfg``) for ``colcon build``; ``make venv`` installs it into
``.venv`` with pip. Executables go to ``lib/dula_deba_ros`` (see ``setup.cfg``), where
``ros2 run dula_deba_ros <executable>`` looks for them.
"""
import glob
import os

from setuptools import find_packages
from setuptools import setup

PACKAGE_NAME = 'dula_deba_ros'
SHARE_DIR = os.path.join('share', PACKAGE_NAME)

# One executable per node module `dula_deba_ros/nodes/<name>.py` with a `main()`; the executable
# shares the module's name. Adding a node is one line here.
NODE_MODULES = (
    'ergonomics_monitor',
    'bag_replay',
    'bag_record',
    'teleop_sim',
    'posture_optimizer',
    'ergonomics_dashboard',
    'xsens_stream',
    'keypoints_to_joints',
)

# Shipped weights, URDFs and their metadata, installed under share/dula_deba_ros/models.
MODEL_PATTERNS = ('*.pt', '*.urdf', '*.json')
# Parameter files, the lossy-link Fast DDS profile and the RViz view, under share/.../config.
CONFIG_PATTERNS = ('*.yaml', '*.xml', '*.rviz')


def _tree_data_files(source_dir, patterns):
    """Map ``source_dir`` and every folder below it to its files matching ``patterns``.

    Args:
        source_dir: Folder relative to this file, e.g. ``models``.
        patterns: Glob patterns of the file names to install, e.g. ``('*.yaml',)``.

    Returns:
        ``data_files`` entries ``(share/<package>/<folder>, [files])``. The top folder is always
        listed, even while it is empty or absent from a fresh clone (git keeps no empty
        folders), so the installed share directory always has it.
    """
    entries = [(os.path.join(SHARE_DIR, source_dir), [])]
    for folder, _, _ in sorted(os.walk(source_dir)):
        files = sorted(
            path
            for pattern in patterns
            for path in glob.glob(os.path.join(folder, pattern))
            if os.path.isfile(path))
        if folder == source_dir:
            entries[0][1].extend(files)
        elif files:
            entries.append((os.path.join(SHARE_DIR, folder), files))
    return entries


setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    # The dashboard's page (HTML, CSS, JavaScript) ships inside the package.
    package_data={PACKAGE_NAME: ['dashboard/static/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
        (SHARE_DIR, ['package.xml']),
        *_tree_data_files('models', MODEL_PATTERNS),
        *_tree_data_files('config', CONFIG_PATTERNS),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='dula_deba_ros maintainers',
    maintainer_email='maintainer@dula-deba.invalid',
    description=(
        'RULA and REBA scoring, their differentiable surrogates DULA and DEBA, and ergonomic '
        'posture optimization for ROS 2.'),
    license='Apache-2.0',
    python_requires='>=3.10',
    # `tests_require` is gone from setuptools (>= 72 warns 'Unknown distribution option');
    # the ROS 2 package templates moved to this extra.
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'dula-deba = dula_deba_ros.cli:main',
            *(f'{name} = {PACKAGE_NAME}.nodes.{name}:main' for name in NODE_MODULES),
        ],
    },
)
