"""``dula-deba assess`` with the DULA/DEBA value and gradient columns."""
import csv

import numpy as np

from dula_deba_ros import cli
from dula_deba_ros.ergonomics import CANONICAL_JOINTS, TaskParameters
from dula_deba_ros.surrogates.columns import gradient_column_names, value_column_names
from dula_deba_ros.surrogates.model import Surrogate
from dula_deba_ros.surrogates.sampling import uniform_postures


def write_postures(path, angles_deg, load_kg):
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow([*CANONICAL_JOINTS, 'load_kg'])
        for row, load in zip(angles_deg, load_kg):
            writer.writerow([*row, load])


def read_rows(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def sample(rng, n):
    return uniform_postures(rng, n), rng.uniform(0, 12, n)


def test_assess_writes_surrogate_values_equal_to_the_api(tmp_path):
    angles, load = sample(np.random.default_rng(1), 40)
    write_postures(tmp_path / 'in.csv', angles, load)
    assert cli.main(['assess', str(tmp_path / 'in.csv'), '-o', str(tmp_path / 'out.csv')]) == 0
    rows = read_rows(tmp_path / 'out.csv')
    assert set(value_column_names()) <= set(rows[0])
    assert not set(gradient_column_names()) & set(rows[0])
    angles_rad = np.deg2rad(np.array([[float(r) for r in row] for row in angles]))
    for kind in ('dula', 'deba'):
        direct = Surrogate.shipped(kind).evaluate(angles_rad, TaskParameters(load_kg=load),
                                                  gradient=False)
        for side, values in (('', direct.value), ('_right', direct.right),
                             ('_left', direct.left)):
            written = np.array([float(row[f'{kind}{side}']) for row in rows])
            np.testing.assert_allclose(written, values, atol=1e-3)


def test_gradient_columns_and_no_surrogates(tmp_path):
    angles, load = sample(np.random.default_rng(2), 5)
    write_postures(tmp_path / 'in.csv', angles, load)
    assert cli.main(['assess', str(tmp_path / 'in.csv'), '--gradient',
                     '-o', str(tmp_path / 'grad.csv')]) == 0
    header = read_rows(tmp_path / 'grad.csv')[0]
    assert set(gradient_column_names()) <= set(header)
    assert len(gradient_column_names()) == 2 * 2 * 22
    assert cli.main(['assess', str(tmp_path / 'in.csv'), '--no-surrogates',
                     '-o', str(tmp_path / 'plain.csv')]) == 0
    plain = read_rows(tmp_path / 'plain.csv')[0]
    assert 'dula' not in plain and 'rula' in plain
