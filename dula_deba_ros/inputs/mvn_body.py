"""The Xsens MVN body model: 23 segments, their frames, and the canonical joints they give.

One adapter for every source of MVN segment poses (an MVNX file's ``<orientation>`` and
``<position>``, the live MVN network stream's pose datagrams): it turns the segments into a
:class:`~dula_deba_ros.inputs.anatomy.BodyGeometry`, whose anatomical definitions
(:func:`~dula_deba_ros.inputs.anatomy.joint_angles`) give the 22 canonical angles.

Segments (MVN user manual, "Segment and joint labels"; MVNX ``<segment id=...>``, the stream's
segment ids) are :data:`SEGMENTS`, ids 1..23 in that order. Poses are global: x the heading, y
left, z up; a quaternion (w, x, y, z) rotates segment coordinates to global ones, and a
position is the segment's origin, its proximal joint, in metres.

Segment frames. Checked on ``kicking-003.mvnx``: the origin of each child segment is its
parent's origin plus the parent's rotation of a fixed vector (to 1e-6 m), and in the frame of
``<orientation>`` the long axis of every limb segment is -z (upper arm, forearm, hand, thigh,
shank): at identity every segment hangs as in the neutral posture, z up, x anterior. (The
``<points>`` of the file's ``<segments>`` put the arms' long axes along -y and +y instead: they
are written in a T-pose frame, not in the frame of the orientations.) The one departure is the
forearm and hand: their identity is the ISB anatomical position, palm facing forward, while the
spec's neutral (section 1) is the palm facing the thigh. The file's calibration frame (a T-pose,
palms down) has the upper arm rotated by -90 deg about x (right; +90 left) and the forearm and
hand by that times +90 deg about z (right; -90 left), a quarter turn of pronation; so does a
standing frame (forearm vs upper arm about the long axis 101 deg right, -96 deg left, relaxed
arms about 10 deg pronated). The fixed offsets of :data:`SEGMENT_OFFSETS` turn MVN frames into
the anatomical frames of :mod:`~dula_deba_ros.inputs.anatomy` (``anatomical = mvn @ offset``):
Rz(-90 deg) for the right forearm and hand, Rz(+90 deg) for the left, the identity elsewhere.

Long axes come from the segment origins, so that the included elbow and knee angles are those
of the segment geometry: upper arm = forearm origin - upper-arm origin, forearm = hand origin -
forearm origin, thigh = lower-leg origin - upper-leg origin, shank = foot origin - lower-leg
origin.

Bad poses. Arrays of the wrong shape raise :class:`~dula_deba_ros.exceptions.JointError`. A
frame whose used segments hold a non-finite value, a quaternion of norm under
:data:`MIN_QUAT_NORM` or coincident origins gives a row of NaN, so that one bad sample of a
stream does not cost the others; :func:`describe_bad` says which segment of a frame and why, for
the caller's message (the MVNX reader raises ``InputFileError`` naming both).
"""
from dataclasses import replace
from typing import Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX
from dula_deba_ros.exceptions import ConfigError, JointError
from dula_deba_ros.inputs import anatomy

SEGMENTS = (
    'Pelvis', 'L5', 'L3', 'T12', 'T8', 'Neck', 'Head',
    'RightShoulder', 'RightUpperArm', 'RightForeArm', 'RightHand',
    'LeftShoulder', 'LeftUpperArm', 'LeftForeArm', 'LeftHand',
    'RightUpperLeg', 'RightLowerLeg', 'RightFoot', 'RightToe',
    'LeftUpperLeg', 'LeftLowerLeg', 'LeftFoot', 'LeftToe')
N_SEGMENTS = len(SEGMENTS)
SEGMENT_INDEX = {label: number for number, label in enumerate(SEGMENTS)}
SIDES = (('right', 'Right'), ('left', 'Left'))
SHOULDER_REFERENCES = ('trunk', 'shoulder_segment')
# Quaternions shorter than this are no rotation (a zeroed or unset sample).
MIN_QUAT_NORM = 1e-6
# Origins closer than this (metres) give no long axis.
MIN_AXIS_M = 1e-6


def _rz(angle_deg: float) -> np.ndarray:
    c, s = np.cos(np.deg2rad(angle_deg)), np.sin(np.deg2rad(angle_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# MVN segment frame to anatomical frame, right-multiplied (module docstring): the forearm and
# hand's identity is the palm forward, the neutral posture's is the palm facing the thigh.
SEGMENT_OFFSETS = {
    'RightForeArm': _rz(-90.0), 'RightHand': _rz(-90.0),
    'LeftForeArm': _rz(90.0), 'LeftHand': _rz(90.0),
}
# Segments whose frames the mapping uses (the long axes come from the origins, _AXIS_PAIRS).
FRAME_SEGMENTS = ('Pelvis', 'T8', 'Head') + tuple(
    f'{xs}{part}' for _, xs in SIDES for part in ('Shoulder', 'UpperArm', 'ForeArm', 'Hand'))
_SHOULDER_JOINTS = ('shoulder_flexion', 'shoulder_abduction', 'shoulder_rotation')


def _check_shapes(positions_m: np.ndarray, quats_wxyz: np.ndarray):
    positions_m, quats_wxyz = np.asarray(positions_m, float), np.asarray(quats_wxyz, float)
    if positions_m.ndim != 3 or positions_m.shape[1:] != (N_SEGMENTS, 3):
        raise JointError(f'segment positions have shape {positions_m.shape}, expected '
                         f'(m, {N_SEGMENTS}, 3) in the order of mvn_body.SEGMENTS')
    if quats_wxyz.shape != positions_m.shape[:1] + (N_SEGMENTS, 4):
        raise JointError(f'segment quaternions have shape {quats_wxyz.shape}, expected '
                         f'({len(positions_m)}, {N_SEGMENTS}, 4) (w, x, y, z)')
    return positions_m, quats_wxyz


def _unit_matrices(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions (w, x, y, z), shape (..., 4) -> (..., 3, 3)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[..., 0, 1] = 2.0 * (x * y - w * z)
    out[..., 0, 2] = 2.0 * (x * z + w * y)
    out[..., 1, 0] = 2.0 * (x * y + w * z)
    out[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[..., 1, 2] = 2.0 * (y * z - w * x)
    out[..., 2, 0] = 2.0 * (x * z - w * y)
    out[..., 2, 1] = 2.0 * (y * z + w * x)
    out[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return out


_FRAME_COLUMNS = [SEGMENT_INDEX[s] for s in FRAME_SEGMENTS]
_OFFSET_ROWS = [FRAME_SEGMENTS.index(s) for s in SEGMENT_OFFSETS]
_OFFSETS = np.stack(list(SEGMENT_OFFSETS.values()))
# Long axes (distal origin - proximal origin), per side: upper arm, forearm, thigh, shank.
_AXIS_PAIRS = [(SEGMENT_INDEX[xs + a], SEGMENT_INDEX[xs + b]) for _, xs in SIDES
               for a, b in (('UpperArm', 'ForeArm'), ('ForeArm', 'Hand'),
                            ('UpperLeg', 'LowerLeg'), ('LowerLeg', 'Foot'))]
_PROXIMAL, _DISTAL = ([pair[k] for pair in _AXIS_PAIRS] for k in (0, 1))


def _checked(positions_m: np.ndarray, quats_wxyz: np.ndarray) -> tuple:
    """The used quaternions and long axes, their norms and whether each can be used.

    A non-finite value makes its quaternion's norm or its axis's length non-finite, so these
    two are the whole check (module docstring, "Bad poses").

    Returns:
        ``(quats, norm, good_quat, axes, length, good_axis)``: shapes (m, 11, 4), (m, 11),
        (m, 11) for :data:`FRAME_SEGMENTS`; (m, 8, 3), (m, 8), (m, 8) for the long axes.
    """
    quats = quats_wxyz[:, _FRAME_COLUMNS]
    norm = np.linalg.norm(quats, axis=-1)
    axes = positions_m[:, _DISTAL] - positions_m[:, _PROXIMAL]
    length = np.linalg.norm(axes, axis=-1)
    return (quats, norm, np.isfinite(norm) & (norm >= MIN_QUAT_NORM), axes, length,
            np.isfinite(length) & (length >= MIN_AXIS_M))


def describe_bad(positions_m: np.ndarray, quats_wxyz: np.ndarray, frame: int) -> str:
    """Say what is wrong with frame ``frame`` (0-based row): the segments and why.

    Args:
        positions_m: Segment origins, shape (m, 23, 3), metres, in :data:`SEGMENTS` order.
        quats_wxyz: Segment orientations, shape (m, 23, 4).
        frame: The row.

    Returns:
        ``'segment T8 (id 5): zero-norm quaternion; ...'``, in segment order; ``''`` where the
        frame's poses can be used.
    """
    positions_m, quats_wxyz = _check_shapes(positions_m, quats_wxyz)
    rows = slice(frame, frame + 1)
    quats, _, good_quat, _, _, good_axis = _checked(positions_m[rows], quats_wxyz[rows])
    reasons = {}
    for k in np.flatnonzero(~good_quat[0]):
        finite = np.isfinite(quats[0, k]).all()
        reasons[_FRAME_COLUMNS[k]] = 'zero-norm quaternion' if finite else 'non-finite quaternion'
    for k in np.flatnonzero(~good_axis[0]):
        proximal, distal = _PROXIMAL[k], _DISTAL[k]
        for number in (proximal, distal):
            if not np.isfinite(positions_m[frame, number]).all():
                reasons.setdefault(number, 'non-finite position')
                break
        else:
            reasons.setdefault(proximal, 'origin coincides with the distal segment origin '
                                         '(no long axis)')
    return '; '.join(f'segment {SEGMENTS[n]} (id {n + 1}): {reasons[n]}' for n in sorted(reasons))


def _geometry(positions_m: np.ndarray, quats_wxyz: np.ndarray) -> tuple:
    """The geometry of checked arrays, per frame whether a used pose is bad, the frames.

    One pass over the used segments (:func:`_checked`): the quaternions' norms and the long
    axes' lengths give both the normalization and the check, so that the mapping's hot path
    checks nothing twice.
    """
    quats, norm, good_quat, axes, length, good_axis = _checked(positions_m, quats_wxyz)
    with np.errstate(invalid='ignore', divide='ignore'):
        frames = _unit_matrices(quats / np.where(good_quat, norm, np.nan)[..., None])
        axes = axes / np.where(good_axis, length, np.nan)[..., None]
    frames[:, _OFFSET_ROWS] = frames[:, _OFFSET_ROWS] @ _OFFSETS
    frame = dict(zip(FRAME_SEGMENTS, np.moveaxis(frames, 1, 0)))
    axis = iter(np.moveaxis(axes, 1, 0))
    sides = {}
    for side, xs in SIDES:
        sides[side] = anatomy.SideGeometry(
            **{name: next(axis) for name in anatomy.SIDE_AXES},
            upper_arm_frame=frame[f'{xs}UpperArm'], forearm_frame=frame[f'{xs}ForeArm'],
            hand_frame=frame[f'{xs}Hand'])
    geometry = anatomy.BodyGeometry(trunk_frame=frame['T8'], right=sides['right'],
                                    left=sides['left'], pelvis_frame=frame['Pelvis'],
                                    head_frame=frame['Head'])
    bad = ~(good_quat.all(axis=1) & good_axis.all(axis=1))
    return geometry, bad, frame


def canonical_from_segments(positions_m: np.ndarray, quats_wxyz: np.ndarray,
                            options: Optional[anatomy.AnatomyOptions] = None, *,
                            shoulder_reference: str = 'trunk') -> np.ndarray:
    """The 22 canonical joint angles of MVN segment poses.

    Args:
        positions_m: Segment origins, shape (m, 23, 3), metres, global, :data:`SEGMENTS` order.
        quats_wxyz: Segment orientations, shape (m, 23, 4), (w, x, y, z), global.
        options: The anatomical definitions' options (``trunk_reference``: ``'vertical'``,
            the default, or ``'pelvis'``; the humeral-rotation blend); defaults when None.
        shoulder_reference: ``'trunk'`` (default: the humerus vs the thorax, T8, as the spec
            asks) or ``'shoulder_segment'`` (vs MVN's shoulder segment, the clavicle, which
            sits some 10 deg abducted at rest): the three shoulder angles of each side.

    Returns:
        Postures, shape (m, 22), degrees, in ``CANONICAL_JOINTS`` order, as the geometry gives
        them (never clipped); a row of NaN where a frame has a bad segment.

    Raises:
        JointError: An array has the wrong shape.
        ConfigError: ``shoulder_reference`` is unknown.
    """
    if shoulder_reference not in SHOULDER_REFERENCES:
        raise ConfigError(f'shoulder_reference {shoulder_reference!r} is not one of '
                          f'{SHOULDER_REFERENCES}')
    options = anatomy.AnatomyOptions() if options is None else options
    geometry, bad, frames = _geometry(*_check_shapes(positions_m, quats_wxyz))
    if len(bad) == 0:
        return np.zeros((0, len(CANONICAL_JOINTS)))
    angles = np.array(anatomy.joint_angles(geometry, options).angles_deg, dtype=float)
    if shoulder_reference == 'shoulder_segment':
        for side, xs in SIDES:
            # The arms against the shoulder segment instead of the thorax.
            own = anatomy.joint_angles(replace(geometry, trunk_frame=frames[f'{xs}Shoulder']),
                                       options).angles_deg
            columns = [JOINT_INDEX[f'{side}_{name}'] for name in _SHOULDER_JOINTS]
            angles[:, columns] = np.asarray(own)[:, columns]
    angles[bad] = np.nan
    return angles
