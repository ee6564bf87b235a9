"""Real data: kicking-003's Xsens segment origins as ``xsens23`` keypoints vs the MVNX path.

The MVNX reader maps the segments' orientations to the canonical joints; the keypoint path
sees only the segments' origins (the joints' centres). Trunk flexion, shoulder flexion and
abduction, elbow and knee agree within 5 degrees (p95) over the whole recording.
"""
import pathlib

import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import JOINT_INDEX
from dula_deba_ros.inputs.keypoints.angles import keypoint_angles_deg, KeypointOptions
from dula_deba_ros.inputs.keypoints.layouts import XSENS23
from dula_deba_ros.inputs.mvnx.reader import read_mvnx

MVNX = pathlib.Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'xsens' / (
    'kicking-003.mvnx')
HAND = tuple(f'{s}_{j}' for s in ('right', 'left')
             for j in ('forearm_pronation', 'wrist_flexion', 'wrist_deviation'))
CHECKED = ('trunk_flexion',) + tuple(
    f'{s}_{j}' for s in ('right', 'left')
    for j in ('shoulder_flexion', 'shoulder_abduction', 'elbow_flexion', 'knee_flexion'))


@pytest.fixture(scope='module')
def recording():
    return read_mvnx(MVNX)


def test_xsens23_is_the_mvn_segment_order():
    from dula_deba_ros.inputs.mvn_body import SEGMENTS
    assert tuple(SEGMENTS) == XSENS23


def test_segment_origins_give_the_mvnx_angles(recording):
    options = KeypointOptions('xsens23', neutral=('neck_rotation',) + HAND)
    angles = keypoint_angles_deg(recording.segment_positions_m, options)
    assert angles.shape == recording.angles_deg.shape
    p95 = {name: float(np.percentile(np.abs(
        angles[:, JOINT_INDEX[name]] - recording.angles_deg[:, JOINT_INDEX[name]]), 95))
        for name in CHECKED}
    assert max(p95.values()) <= 5.0, p95
