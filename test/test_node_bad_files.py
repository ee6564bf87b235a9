"""Bad files at start-up: a clear message naming the file and the problem, exit status 2.

The node executables run as subprocesses (``python -m dula_deba_ros.nodes.<name>``) with a
truncated or foreign checkpoint, a checkpoint of the other model, a missing one, and parameter
files that are missing, malformed YAML or give a parameter a value of the wrong type; the
``dula-deba`` command with a missing and a malformed input file. None may print a traceback.
"""
import pathlib
import subprocess
import sys

import pytest

from dula_deba_ros.ergonomics import CANONICAL_JOINTS

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
MONITOR = 'dula_deba_ros.nodes.ergonomics_monitor'
OPTIMIZER = 'dula_deba_ros.nodes.posture_optimizer'
DEBA_PT = REPO_ROOT / 'models' / 'deba.pt'


@pytest.fixture(scope='module')
def bad_files(tmp_path_factory):
    """Bad checkpoints and parameter files, by name."""
    folder = tmp_path_factory.mktemp('bad_files')
    files = {
        'truncated.pt': (REPO_ROOT / 'models' / 'dula.pt').read_bytes()[:5000],
        'foreign.pt': b'not a checkpoint at all\n',
        'wrong_type.yaml': b'ergonomics_monitor:\n  ros__parameters:\n    qos_depth: "many"\n',
        'malformed.yaml': b'ergonomics_monitor:\n  ros__parameters:\n    qos_depth: [1,\n',
    }
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return folder


def run_node(module, env, cwd, *ros_args):
    """Run a node with ``--ros-args ros_args``; return (exit status, stdout + stderr)."""
    result = subprocess.run([sys.executable, '-m', module, '--ros-args', *ros_args], env=env,
                            cwd=cwd, capture_output=True, text=True, timeout=180)
    return result.returncode, result.stdout + result.stderr


# Case -> (module, ros arguments (file names relative to bad_files), file named, problem shown).
CASES = {
    'truncated_checkpoint': (MONITOR, ['-p', 'dula_model:={}/truncated.pt'], 'truncated.pt',
                             'not a readable checkpoint'),
    'foreign_checkpoint': (MONITOR, ['-p', 'deba_model:={}/foreign.pt'], 'foreign.pt',
                           'not a readable checkpoint'),
    'missing_checkpoint': (MONITOR, ['-p', 'dula_model:={}/none.pt'], 'none.pt',
                           'checkpoint not found'),
    'other_kind': (MONITOR, ['-p', f'dula_model:={DEBA_PT}'], 'deba.pt',
                   'a DEBA checkpoint, given as the DULA model'),
    'wrong_type_yaml': (MONITOR, ['--params-file', '{}/wrong_type.yaml'], 'wrong_type.yaml',
                        "parameter 'qos_depth' to 'many'"),
    'malformed_yaml': (MONITOR, ['--params-file', '{}/malformed.yaml'], 'malformed.yaml',
                       "Couldn't parse params file"),
    'missing_yaml': (OPTIMIZER, ['--params-file', '{}/none.yaml'], 'none.yaml',
                     'Error opening YAML file'),
    'optimizer_other_kind': (OPTIMIZER, ['-p', 'model:=dula', '-p', f'model_path:={DEBA_PT}'],
                             'deba.pt', 'a DEBA checkpoint, given as the DULA model'),
    'optimizer_truncated': (OPTIMIZER, ['-p', 'model:=deba', '-p',
                                        'model_path:={}/truncated.pt'], 'truncated.pt',
                            'not a readable checkpoint'),
}


@pytest.mark.parametrize('case', CASES)
def test_a_bad_file_stops_the_node_with_a_clear_message(case, bad_files, ros_env, tmp_path):
    module, args, named, problem = CASES[case]
    args = [a.format(bad_files) if '{}' in a else a for a in args]
    status, output = run_node(module, ros_env, tmp_path, *args)
    assert status == 2, output
    assert named in output and problem in output, output
    assert 'Traceback' not in output, output


@pytest.mark.parametrize('content, problem', [
    (None, 'cannot read the file'),
    ('{"load_kg": "heavy"}', 'load_kg'),
])
def test_the_command_names_a_bad_file(content, problem, ros_env, tmp_path):
    task = tmp_path / 'task.json'
    if content is not None:
        task.write_text(content)
    postures = tmp_path / 'postures.csv'
    postures.write_text(','.join(CANONICAL_JOINTS) + '\n' + ','.join(['0'] * 22) + '\n')
    result = subprocess.run(
        [sys.executable, '-m', 'dula_deba_ros.cli', 'assess', str(postures), '--task',
         str(task)], env=ros_env, capture_output=True, text=True, timeout=120)
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    assert 'task.json' in output and problem in output, output
    assert 'Traceback' not in output, output
