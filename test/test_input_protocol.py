"""One check_neutral for every input."""
import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.exceptions import JointError
from dula_deba_ros.inputs import joint_columns, joint_state
from dula_deba_ros.inputs.sources import SourceOptions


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


def test_bag_reading_slices_its_joint_states(tmp_path, monkeypatch):
    """The bag reader decodes repeated layouts by slicing, not by rosbags for every message."""
    from dula_deba_ros.inputs.bags import chunks as bag_chunks
    from dula_deba_ros.inputs.bags import files
    bag = files.write_joint_states(tmp_path / 'bag', np.arange(50) * 0.01, CANONICAL_JOINTS,
                                   np.zeros((50, len(CANONICAL_JOINTS))))
    made = []

    class Counted(files.JointStateDecoder):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(files, 'JointStateDecoder', Counted)
    read = list(bag_chunks.iter_bag_chunks(bag, SourceOptions(chunk_size=20)))
    assert sum(len(t) for _, t, _ in read) == 50
    assert len(made) == 1 and made[0].sliced == 49  # the first decoded by rosbags
