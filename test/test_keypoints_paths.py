"""One frame on floats, a batch on numpy rows: the same code gives the same angles.

:func:`keypoint_angles_deg` computes one frame with plain floats and a batch with numpy rows,
:data:`CHUNK_FRAMES` frames at a time, through the same coordinate-major code
(:mod:`dula_deba_ros.inputs.vectors`). These tests hold the paths to each other (the same bits,
and 1e-9 deg) on random postures of every layout and up axis, across chunk boundaries, against
the array route (``geometry_from_keypoints`` then ``joint_angles``), and on degenerate input.
"""
import math

from keypoint_skeleton import geometry_from_keypoints, keypoints
import numpy as np
import pytest

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX
from dula_deba_ros.exceptions import KeypointError
from dula_deba_ros.inputs import anatomy
from dula_deba_ros.inputs.keypoints import angles as keypoint_angles
from dula_deba_ros.inputs.keypoints.angles import keypoint_angles_deg, KeypointOptions
from dula_deba_ros.inputs.keypoints.geometry import UP_AXES
from dula_deba_ros.inputs.keypoints.layouts import LAYOUTS
from dula_deba_ros.inputs.vectors import FLOATS, ROWS

HAND_JOINTS = tuple(f'{side}_{joint}' for side in ('right', 'left')
                    for joint in ('forearm_pronation', 'wrist_flexion', 'wrist_deviation'))
NEUTRAL = {'mediapipe33': (), 'kinect32': (), 'coco17': HAND_JOINTS, 'h36m17': HAND_JOINTS,
           'xsens23': ('neck_rotation',) + HAND_JOINTS}


def random_frames(layout: str, count: int, seed: int) -> np.ndarray:
    """``count`` skeletons (count, K, 3) of random postures (every joint) and headings."""
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(count):
        posture = {'trunk_flexion': rng.uniform(-20, 70), 'trunk_rotation': rng.uniform(-40, 40),
                   'neck_flexion': rng.uniform(-30, 40), 'neck_rotation': rng.uniform(-50, 50),
                   'hip_flexion': rng.uniform(0, 60)}
        for side in ('right', 'left'):
            posture.update({
                f'{side}_shoulder_flexion': rng.uniform(-40, 150),
                f'{side}_shoulder_abduction': rng.uniform(-10, 100),
                f'{side}_shoulder_rotation': rng.uniform(-60, 60),
                # Straight, in the blend zone of the humeral rotation, and flexed.
                f'{side}_elbow_flexion': rng.choice([rng.uniform(0, 10), rng.uniform(10, 30),
                                                     rng.uniform(30, 140)]),
                f'{side}_forearm_pronation': rng.uniform(-70, 70),
                f'{side}_wrist_flexion': rng.uniform(-50, 50),
                f'{side}_wrist_deviation': rng.uniform(-20, 20),
                f'{side}_knee_flexion': rng.uniform(0, 120)})
        frames.append(keypoints(layout, posture, rng.uniform(-180, 180))[0])
    # Tracker noise, so that no two frames share a rounding pattern.
    return np.stack(frames) + rng.normal(0.0, 2e-3, (count, LAYOUTS[layout].size, 3))


def native(points: np.ndarray, up_axis: str) -> np.ndarray:
    """z-up points as a tracker with ``up_axis`` up gives them (inverse of ``UP_AXES``)."""
    return points @ UP_AXES[up_axis]


@pytest.mark.parametrize('layout', sorted(LAYOUTS))
def test_one_frame_floats_equal_the_batched_rows_for_every_layout(layout):
    points = random_frames(layout, 60, seed=len(layout))
    options = KeypointOptions(layout, neutral=NEUTRAL[layout])
    batch = keypoint_angles_deg(points, options)
    single = np.concatenate([keypoint_angles_deg(frame, options) for frame in points])
    np.testing.assert_array_equal(single, batch)
    # (K, 3) and (1, K, 3) are the same one-frame input.
    np.testing.assert_array_equal(keypoint_angles_deg(points[:1], options), single[:1])
    assert np.isfinite(batch).all()
    assert np.abs(batch).max() <= 180.0


@pytest.mark.parametrize('up_axis', sorted(UP_AXES))
def test_paths_agree_for_every_up_axis(up_axis):
    points = random_frames('kinect32', 20, seed=4)
    options = KeypointOptions('kinect32', up_axis=up_axis)
    raw = native(points, up_axis)
    batch = keypoint_angles_deg(raw, options)
    single = np.concatenate([keypoint_angles_deg(frame, options) for frame in raw])
    np.testing.assert_array_equal(single, batch)
    np.testing.assert_allclose(batch, keypoint_angles_deg(points, KeypointOptions('kinect32')),
                               atol=1e-9)


@pytest.mark.parametrize('layout', sorted(LAYOUTS))
def test_rows_path_equals_the_array_route(layout):
    """keypoint_angles_deg equals joint_angles(geometry_from_keypoints(...)) to 1e-9 deg."""
    points = random_frames(layout, 40, seed=7)
    options = KeypointOptions(layout, neutral=NEUTRAL[layout])
    geometry, _ = geometry_from_keypoints(points, layout, neutral=NEUTRAL[layout])
    want = anatomy.joint_angles(geometry).angles_deg
    want[:, [JOINT_INDEX[n] for n in NEUTRAL[layout]]] = 0.0
    np.testing.assert_allclose(keypoint_angles_deg(points, options), want, atol=1e-9)
    # The array route for one frame runs on floats too.
    one, _ = geometry_from_keypoints(points[3], layout, neutral=NEUTRAL[layout])
    np.testing.assert_allclose(anatomy.joint_angles(one).angles_deg[0], want[3], atol=1e-9)


def test_chunks_give_the_angles_of_one_call_and_errors_name_the_frame(monkeypatch):
    points = random_frames('mediapipe33', 23, seed=9)
    options = KeypointOptions('mediapipe33')
    whole = keypoint_angles_deg(points, options)
    monkeypatch.setattr(keypoint_angles, 'CHUNK_FRAMES', 5)
    np.testing.assert_array_equal(keypoint_angles_deg(points, options), whole)
    bad = points.copy()
    bad[17, LAYOUTS['mediapipe33'].index('left_wrist')] = bad[17, LAYOUTS[
        'mediapipe33'].index('left_elbow')]
    with pytest.raises(KeypointError, match=r'^frame 17: left forearm') as error:
        keypoint_angles_deg(bad, options)
    assert error.value.frame == 17 and error.value.kind == 'coincident'
    bad = points.copy()
    bad[12, LAYOUTS['mediapipe33'].index('right_hip'), 1] = np.nan
    with pytest.raises(KeypointError, match=r"^frame 12: landmark 'right_hip' is NaN"):
        keypoint_angles_deg(bad, options)


def test_one_frame_errors_are_the_batch_errors():
    points = random_frames('coco17', 1, seed=3)[0]
    options = KeypointOptions('coco17', neutral=HAND_JOINTS)
    index = LAYOUTS['coco17'].index
    cases = []
    coincident = points.copy()
    coincident[index('right_knee')] = coincident[index('right_hip')]
    cases.append(coincident)
    shoulders_on_axis = points.copy()
    centre = (points[index('right_hip')] + points[index('left_hip')]) / 2
    shoulders_on_axis[index('right_shoulder')] = centre + [0, 0, 0.4]
    shoulders_on_axis[index('left_shoulder')] = centre + [0, 0, 0.6]
    cases.append(shoulders_on_axis)
    nan = points.copy()
    nan[index('nose')] = np.nan  # unused by coco17: no error
    for case in cases:
        with pytest.raises(KeypointError) as one:
            keypoint_angles_deg(case, options)
        with pytest.raises(KeypointError) as batch:
            keypoint_angles_deg(np.stack([points, case]), options)
        assert (one.value.kind, one.value.reason, one.value.frame) == (
            batch.value.kind, batch.value.reason, 0)
        assert batch.value.frame == 1
    np.testing.assert_array_equal(keypoint_angles_deg(nan, options),
                                  keypoint_angles_deg(points, options))


def test_degenerate_geometry_gives_the_same_nan_on_floats_and_rows():
    """joint_angles of one frame (floats) and of a batch (rows): NaN in the same joints."""
    geometry, _ = geometry_from_keypoints(random_frames('mediapipe33', 4, seed=5), 'mediapipe33')
    right = geometry.right
    upper = right.upper_arm_axis.copy()
    upper[1] = 0.0
    trunk = geometry.trunk_frame.copy()
    trunk[2] = np.nan
    bad = anatomy.BodyGeometry(
        trunk, anatomy.SideGeometry(upper, right.forearm_axis, right.thigh_axis,
                                    right.shank_axis, forearm_frame=right.forearm_frame,
                                    hand_frame=right.hand_frame),
        geometry.left, geometry.pelvis_frame, geometry.head_frame)
    batch = anatomy.joint_angles(bad).angles_deg
    for i in range(4):
        one = anatomy.BodyGeometry(
            trunk[i:i + 1], anatomy.SideGeometry(
                upper[i:i + 1], right.forearm_axis[i:i + 1], right.thigh_axis[i:i + 1],
                right.shank_axis[i:i + 1], forearm_frame=right.forearm_frame[i:i + 1],
                hand_frame=right.hand_frame[i:i + 1]),
            anatomy.SideGeometry(*(None if v is None else v[i:i + 1] for v in (
                getattr(geometry.left, f) for f in anatomy.SideGeometry.__dataclass_fields__))),
            geometry.pelvis_frame[i:i + 1], geometry.head_frame[i:i + 1])
        np.testing.assert_allclose(anatomy.joint_angles(one).angles_deg[0], batch[i],
                                   atol=1e-9, equal_nan=True)
    nan_right = {CANONICAL_JOINTS[j] for j in np.flatnonzero(np.isnan(batch[1]))}
    assert nan_right == {f'right_{j}' for j in ('shoulder_flexion', 'shoulder_abduction',
                                                'shoulder_rotation', 'elbow_flexion',
                                                'forearm_pronation')}
    wrists = [JOINT_INDEX[f'{s}_wrist_{j}'] for s in ('right', 'left')
              for j in ('flexion', 'deviation')]
    assert np.isnan(np.delete(batch[2], wrists)).all()
    assert not np.isnan(batch[[0, 3]]).any()


@pytest.mark.parametrize('name, args, want', [
    ('div', (0.0, 0.0), math.nan), ('div', (2.0, 0.0), math.inf), ('div', (-2.0, 0.0), -math.inf),
    ('inv', (0.0,), math.inf), ('inv', (math.nan,), math.nan), ('inv', (4.0,), 0.25),
    ('at_least', (math.nan, 1.0), math.nan), ('at_least', (0.5, 1.0), 1.0),
    ('clip01', (math.nan,), math.nan), ('clip01', (-3.0,), 0.0), ('clip01', (3.0,), 1.0),
    ('atan2', (0.3, -0.7), math.atan2(0.3, -0.7)), ('sqrt', (2.0,), math.sqrt(2.0)),
])
def test_float_backend_follows_numpy_rules(name, args, want):
    with np.errstate(invalid='ignore', divide='ignore'):
        rows = float(getattr(ROWS, name)(*(np.array([a]) for a in args))[0])
    got = getattr(FLOATS, name)(*args)
    np.testing.assert_equal(got, rows)
    np.testing.assert_allclose(got, want, rtol=1e-15)
