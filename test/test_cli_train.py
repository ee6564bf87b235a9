"""``dula-deba dataset`` and ``dula-deba train`` end to end, at tiny sizes."""
import json

import numpy as np

from dula_deba_ros import cli
from dula_deba_ros.ergonomics import TaskParameters
from dula_deba_ros.surrogates.checkpoint import read_checkpoint
from dula_deba_ros.surrogates.encoding import FEATURES, joint_columns, JOINT_FEATURES, labels
from dula_deba_ros.surrogates.model import Surrogate


def test_dataset_writes_balanced_chunks_with_an_80_20_split_and_resumes(tmp_path, capsys):
    out = tmp_path / 'data'
    argv = ['dataset', str(out), '--kind', 'deba', '--size', '2400', '--chunk', '1200',
            '--no-progress']
    assert cli.main(argv) == 0
    manifest = json.loads((out / 'manifest.json').read_text())
    assert manifest['features'] == list(FEATURES['deba'])
    train = [np.load(p) for p in sorted((out / 'train').glob('*.npz'))]
    test = [np.load(p) for p in sorted((out / 'test').glob('*.npz'))]
    assert [len(t['labels']) for t in train] == [960, 960]
    assert [len(t['labels']) for t in test] == [240, 240]
    every = np.concatenate([t['labels'] for t in train + test])
    assert set(np.unique(every)) == set(range(1, 13))
    assert np.bincount(every)[1:].min() == np.bincount(every)[1:].max() == 200
    stamp = (out / 'train' / '00000.npz').stat().st_mtime_ns
    capsys.readouterr()
    assert cli.main(argv) == 0
    assert (out / 'train' / '00000.npz').stat().st_mtime_ns == stamp
    assert cli.main(['dataset', str(out), '--kind', 'dula', '--size', '10',
                     '--no-progress']) == 2


def test_dataset_labels_are_the_exact_scores_of_the_inputs(tmp_path):
    out = tmp_path / 'data'
    assert cli.main(['dataset', str(out), '--kind', 'dula', '--distribution', 'uniform',
                     '--size', '500', '--no-progress']) == 0
    chunk = np.load(out / 'train' / '00000.npz')
    x = chunk['inputs']
    assert x.shape == (400, len(FEATURES['dula']))
    # Decode the inputs back into postures and task parameters, then score them again.
    f = {name: x[:, i].astype(float) for i, name in enumerate(FEATURES['dula'])}
    angles = np.zeros((len(x), 22))
    for name, column in zip(JOINT_FEATURES['dula'], joint_columns('dula')):
        angles[:, column] = f[name]
    task = TaskParameters(
        shoulder_raised=f['shoulder_raised'] > 0.5, arm_supported=f['arm_supported'] > 0.5,
        legs_supported=f['legs_supported'] > 0.5, trunk_supported=f['trunk_supported'] > 0.5,
        muscle_use=f['muscle_use'] > 0.5, load_kg=f['load_kg'], shock=f['shock'] > 0.5,
        load_mode=np.where(f['load_static'] > 0.5, 'static',
                           np.where(f['load_repeated'] > 0.5, 'repeated', 'intermittent')),
        force_rule=np.where(f['paper_rule'] > 0.5, 'paper', 'worksheet'))
    np.testing.assert_array_equal(labels('dula', angles, task), chunk['labels'])


def test_train_writes_a_checkpoint_the_surrogate_loads(tmp_path, capsys):
    path = tmp_path / 'tiny.pt'
    assert cli.main(['train', str(path), '--kind', 'dula', '--hidden', '16,16',
                     '--epochs', '2', '--samples-per-epoch', '7000', '--batch-size', '256',
                     '--test-size', '1400', '--threads', '1', '--no-progress']) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(summary['accuracy']) == {'balanced', 'uniform'}
    payload = read_checkpoint(path)
    assert payload['metrics']['test']['balanced']['n'] == 1400
    assert len(payload['metrics']['learning_curve']) == 2
    surrogate = Surrogate.load(path)
    assert surrogate.evaluate(np.zeros(22)).gradient.shape == (22,)
