"""Package errors that pickle with their context, one check_neutral, the fast paths in use."""
import pickle

import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.exceptions import (
    CheckpointError, ConfigError, InputFileError, InputFileErrorGroup, JointError, KeypointError,
    StreamError, TaskParameterError)
from dula_deba_ros.inputs import joint_columns, joint_state
from dula_deba_ros.inputs.sources import SourceOptions

ERRORS = [
    InputFileError('rec.csv', 'not a number', row=3, column='right_knee_flexion'),
    InputFileError('rec.mvnx', 'truncated XML at line 9, column 2'),
    InputFileErrorGroup([InputFileError('a.csv', 'bad', row=1, column='x'),
                         InputFileError('a.csv', 'worse', row=2)], total=7),
    StreamError('short datagram', message_type='02', sample_counter=12),
    KeypointError('nan', 'landmark nose is NaN', frame=4),
    ConfigError('chunk_size must be at least 1, got 0'),
    TaskParameterError('load_kg must be a number'), JointError("unknown joints: ['tail']"),
    CheckpointError('format version 9'),
]


@pytest.mark.parametrize('error', ERRORS, ids=lambda e: type(e).__name__)
def test_package_errors_pickle_with_their_context(error):
    error.note = 'set after construction'
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is type(error) and str(again) == str(error)
    assert again.__dict__.keys() == error.__dict__.keys()
    for name, value in error.__dict__.items():
        if name != 'errors':
            assert getattr(again, name) == value, name
    if isinstance(error, InputFileErrorGroup):
        assert [str(e) for e in again.errors] == [str(e) for e in error.errors]
        assert again.total == 7 and again.row == 1 and again.column == 'x'


def test_one_check_neutral_for_every_input():
    """Canonical or human model names, mapped and de-duplicated; unknown names named."""
    assert joint_columns.check_neutral is joint_state.check_neutral
    human = next(iter(joint_state.CANONICAL_OF_HUMAN))
    canonical = joint_state.CANONICAL_OF_HUMAN[human]
    assert joint_state.check_neutral([human, canonical, 'neck_rotation']) == (
        canonical, 'neck_rotation')
    with pytest.raises(JointError, match=r"unknown joints named neutral: \['tail'\]"):
        joint_state.check_neutral(['neck_rotation', 'tail'])
    assert SourceOptions(neutral=(human,)).neutral == (canonical,)
    # The nodes' message check takes them too: the joint may be absent.
    names = [n for n in CANONICAL_JOINTS if n != canonical]
    angles, which = joint_state.canonical_posture(names, np.ones(len(names)), neutral=[human])
    assert which == 'canonical' and angles[CANONICAL_JOINTS.index(canonical)] == 0.0
