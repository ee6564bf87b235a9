"""Xsens MVNX (version 3 and 4) recordings: per-frame joint angles as the 22 canonical joints.

An MVNX file is XML (namespace ``http://www.xsens.com/mvn/mvnx``; files without it are read too).
``<subject frameRate=...>`` holds ``<segments>``, ``<joints>`` and ``<frames>``. Each
``<frame type="normal">`` has ``<orientation>`` (per segment, quaternion w x y z, global frame:
x heading, z up) and ``<jointAngle>`` (3 values per joint, in the order of ``<joints>``, degrees).
Calibration frames (version 3: ``npose``, ``tpose``; version 4: ``identity``, ``tpose``,
``tpose-isb``) are skipped. Version 4 adds ergonomic angles (``<jointAngleErgo>``), foot contacts,
empty ``index`` attributes on calibration frames and names ``jRightC7Shoulder`` as
``jRightT4Shoulder``; this reader accepts both names and ignores the extra elements.

Xsens joint angles (MVN user manual, section "Joint angles"): the child segment relative to the
parent, in ISB axes (x anterior, y superior, z right), Euler sequence Z, X, Y, written x y z;
left joints are mirrored so a sign means the same motion on both sides. Signs checked on
``kicking-003.mvnx`` against the segment orientations (exact to 1e-3 degrees): relative to the
raw ISB decomposition, Xsens negates x on the limbs (abduction is +) and z on the spine, neck and
knees (flexion is +); y (+ internal rotation, + pronation, + twist to the left) is not negated.

Mapping (``a.x``: Xsens value; ``A*B``: rotations of joints A then B composed, read back in the
same convention, so same-axis angles add exactly):

================================  ==========================================================
``trunk_flexion``                 T8 segment pitch vs gravity (``trunk_reference='vertical'``,
                                  the default: the spec's "trunk vs vertical"), heading removed;
                                  or ``(jL5S1*jL4L3*jL1T12*jT9T8).z`` (``'pelvis'``: trunk vs
                                  pelvis). On the test recording, standing gives 2 deg vertical
                                  but 12 deg vs the pelvis, whose tilt the spine joints miss.
``trunk_lateral_bend``            T8 roll vs gravity, + to the right (``'pelvis'``: ``.x``)
``trunk_rotation``                ``(jL5S1*jL4L3*jL1T12*jT9T8).y`` (twist vs the pelvis)
``neck_flexion / _lateral_bend``  ``(jT1C7*jC1Head).z`` / ``.x`` (head vs T8)
``neck_rotation``                 ``(jT1C7*jC1Head).y``
``{side}_shoulder_flexion``       ``(j{Side}T4Shoulder*j{Side}Shoulder).z``: humerus vs T8, as
                                  the spec asks (``shoulder_reference='trunk'``); or
                                  ``j{Side}Shoulder.z`` (``'shoulder_segment'``: humerus vs the
                                  MVN shoulder segment, which sits ~10 deg abducted at rest).
``{side}_shoulder_abduction``     ``.x`` of the same rotation (+ abduction)
``{side}_shoulder_rotation``      ``.y`` of the same rotation (+ internal)
``{side}_elbow_flexion``          ``j{Side}Elbow.z``
``{side}_forearm_pronation``      ``j{Side}Elbow.y - 90``: ISB's zero is the palm facing forward;
                                  the spec's is the palm facing the thigh (standing reads ~95).
``{side}_wrist_flexion``          ``j{Side}Wrist.z`` (+ palmar flexion)
``{side}_wrist_deviation``        ``-j{Side}Wrist.x``: Xsens' + x is abduction, which at the wrist
                                  is radial deviation; the spec's + is ulnar.
``{side}_knee_flexion``           ``j{Side}Knee.z``
================================  ==========================================================

Shoulder-girdle elevation (``j{Side}T4Shoulder``, older ``j{Side}C7Shoulder``) is not a
canonical joint; it stays in ``raw_joint_angles_deg``. Values outside the ranges of motion are
returned as recorded (see :func:`outside_range_of_motion`).
"""
from dataclasses import dataclass
import logging
from typing import Iterator, Optional

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, RangeOfMotion
from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.inputs import rotations as mvnx_rotations
from dula_deba_ros.inputs.mvnx import scan as mvnx_scan
from dula_deba_ros.inputs.mvnx import xml_reader as mvnx_xml

_LOG = logging.getLogger(__name__)

TRUNK_REFERENCES = ('vertical', 'pelvis')
SHOULDER_REFERENCES = ('trunk', 'shoulder_segment')
# 'scan': the byte scanner (mvnx_scan), the XML reader where it stops; 'xml': the XML reader.
PARSERS = ('scan', 'xml')
SPINE = ('jL5S1', 'jL4L3', 'jL1T12', 'jT9T8')
NECK = ('jT1C7', 'jC1Head')
# Per-axis signs (x, y, z) from the raw ISB Euler angles to Xsens' jointAngle (module docstring).
_SPINE_SIGNS = np.array([1.0, 1.0, -1.0])
_LIMB_SIGNS = np.array([-1.0, 1.0, 1.0])
# ISB forearm zero (palm forward) to the spec's zero (palm facing the thigh), degrees.
PRONATION_OFFSET_DEG = 90.0


@dataclass(frozen=True)
class MvnxChunk:
    """Consecutive data frames of an MVNX file, as yielded by :func:`iter_mvnx_frames`.

    Attributes:
        header: The file's header.
        start: 0-based data-frame number of the first row.
        time_s: Frame times, shape (m,), seconds from the first data frame.
        frame_index: Xsens ``index`` attribute of each frame, shape (m,).
        raw_joint_angles_deg: Xsens ``jointAngle``, shape (m, n_joints, 3), (x, y, z) degrees.
        angles_deg: Canonical postures, shape (m, 22), degrees.
    """

    header: mvnx_xml.MvnxHeader
    start: int
    time_s: np.ndarray
    frame_index: np.ndarray
    raw_joint_angles_deg: np.ndarray
    angles_deg: np.ndarray


@dataclass(frozen=True)
class MvnxRecording:
    """A whole MVNX recording, as read by :func:`read_mvnx`.

    Attributes:
        angles_deg: Canonical postures, shape (n_frames, 22), degrees, as recorded (not clipped).
        time_s: Frame times, shape (n_frames,), seconds from the first data frame.
        frame_rate_hz: The subject's ``frameRate``.
        version: The MVNX format version (``'3'``, ``'4'``).
        subject: The subject's ``label``.
        joint_names: Xsens joint names, in the file's order.
        raw_joint_angles_deg: Xsens ``jointAngle``, shape (n_frames, n_joints, 3), degrees.
        source: The file read.
        frame_index: Xsens ``index`` attribute of each frame, shape (n_frames,).
    """

    angles_deg: np.ndarray
    time_s: np.ndarray
    frame_rate_hz: float
    version: str
    subject: str
    joint_names: tuple[str, ...]
    raw_joint_angles_deg: np.ndarray
    source: str
    frame_index: np.ndarray


@dataclass(frozen=True)
class RomReport:
    """Which frames and joints lie outside a range of motion.

    Attributes:
        mask: Shape (n_frames, 22), True where a joint is outside its range.
        frames: 0-based frames with at least one joint outside, shape (k,).
        counts: Canonical joint name to its number of frames outside (joints with none omitted).
    """

    mask: np.ndarray
    frames: np.ndarray
    counts: dict


def outside_range_of_motion(angles_deg, rom: Optional[RangeOfMotion] = None) -> RomReport:
    """Report the frames and joints of a recording outside a range of motion.

    Args:
        angles_deg: Postures, shape (n_frames, 22), degrees, or an :class:`MvnxRecording`.
        rom: Ranges to check; the spec's defaults when None.

    Returns:
        The report; the reader never clips, so the caller decides what to do.
    """
    if isinstance(angles_deg, MvnxRecording):
        angles_deg = angles_deg.angles_deg
    mask = (rom or RangeOfMotion.default()).violations(np.atleast_2d(angles_deg))
    counts = {name: int(n) for name, n in zip(CANONICAL_JOINTS, mask.sum(axis=0)) if n}
    return RomReport(mask=mask, frames=np.flatnonzero(mask.any(axis=1)), counts=counts)


def _compose(angles: list, signs: np.ndarray) -> np.ndarray:
    """Compose joint rotations, parent first; return the (m, 3) angles in Xsens' convention.

    Each joint's Xsens (x, y, z), shape (m, 3), is the raw ISB intrinsic Z-X-Y rotation times
    ``signs``; the product is read back the same way (:mod:`~dula_deba_ros.inputs.rotations`).
    """
    rotation = mvnx_rotations.zxy_matrices((angles[0] * signs)[:, [2, 0, 1]])
    for joint in angles[1:]:
        rotation = rotation @ mvnx_rotations.zxy_matrices((joint * signs)[:, [2, 0, 1]])
    return mvnx_rotations.zxy_angles_deg(rotation)[:, [1, 2, 0]] * signs


def _vertical_tilt_deg(quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pitch (+ forward) and roll (+ right) of segments vs gravity, heading removed.

    Args:
        quat_wxyz: Global segment orientations, shape (m, 4); segment axes x forward, y left,
            z up, so the orientation is heading * pitch about y * roll about x.

    Returns:
        Pitch and roll, each shape (m,), degrees.
    """
    return mvnx_rotations.tilt_deg(quat_wxyz)


def canonical_angles(header: mvnx_xml.MvnxHeader, raw_deg: np.ndarray,
                     t8_quat_wxyz: Optional[np.ndarray], *, trunk_reference: str = 'vertical',
                     shoulder_reference: str = 'trunk') -> np.ndarray:
    """Map Xsens joint angles to canonical postures (mapping in the module docstring).

    Args:
        header: The file's header (joint order).
        raw_deg: Xsens ``jointAngle``, shape (m, n_joints, 3), degrees.
        t8_quat_wxyz: T8 global orientation, shape (m, 4); needed for ``'vertical'``.
        trunk_reference: ``'vertical'`` or ``'pelvis'``.
        shoulder_reference: ``'trunk'`` or ``'shoulder_segment'``.

    Returns:
        Postures, shape (m, 22), degrees.
    """
    def joint(name):
        return raw_deg[:, header.joint(name)]

    out = np.zeros((raw_deg.shape[0], len(CANONICAL_JOINTS)))
    if raw_deg.shape[0] == 0:
        return out
    spine = _compose([joint(name) for name in SPINE], _SPINE_SIGNS)
    neck = _compose([joint(name) for name in NECK], _SPINE_SIGNS)
    if trunk_reference == 'vertical':
        flexion, lateral = _vertical_tilt_deg(t8_quat_wxyz)
    else:
        flexion, lateral = spine[:, 2], spine[:, 0]
    out[:, JOINT_INDEX['trunk_flexion']] = flexion
    out[:, JOINT_INDEX['trunk_lateral_bend']] = lateral
    out[:, JOINT_INDEX['trunk_rotation']] = spine[:, 1]
    for axis, name in ((2, 'flexion'), (0, 'lateral_bend'), (1, 'rotation')):
        out[:, JOINT_INDEX[f'neck_{name}']] = neck[:, axis]
    for side in ('right', 'left'):
        xs = side.capitalize()
        shoulder = joint(f'j{xs}Shoulder')
        if shoulder_reference == 'trunk':
            shoulder = _compose([joint(f'j{xs}T4Shoulder'), shoulder], _LIMB_SIGNS)
        elbow, wrist, knee = joint(f'j{xs}Elbow'), joint(f'j{xs}Wrist'), joint(f'j{xs}Knee')
        values = {
            'shoulder_flexion': shoulder[:, 2],
            'shoulder_abduction': shoulder[:, 0],
            'shoulder_rotation': shoulder[:, 1],
            'elbow_flexion': elbow[:, 2],
            'forearm_pronation': elbow[:, 1] - PRONATION_OFFSET_DEG,
            'wrist_flexion': wrist[:, 2],
            'wrist_deviation': -wrist[:, 0],
            'knee_flexion': knee[:, 2],
        }
        for name, value in values.items():
            out[:, JOINT_INDEX[f'{side}_{name}']] = value
    return out


def _check_options(trunk_reference: str, shoulder_reference: str, chunk_size: int,
                   parser: str = 'scan'):
    """Raise ConfigError for an unknown reference or parser or a chunk size below 1."""
    if parser not in PARSERS:
        raise ConfigError(f'parser {parser!r} is not one of {PARSERS}')
    if trunk_reference not in TRUNK_REFERENCES:
        raise ConfigError(f'trunk_reference {trunk_reference!r} is not one of {TRUNK_REFERENCES}')
    if shoulder_reference not in SHOULDER_REFERENCES:
        raise ConfigError(f'shoulder_reference {shoulder_reference!r} is not one of '
                          f'{SHOULDER_REFERENCES}')
    if int(chunk_size) < 1:
        raise ConfigError(f'chunk_size must be at least 1, got {chunk_size}')


def iter_mvnx_frames(path, chunk_size: int = 1000, *, trunk_reference: str = 'vertical',
                     shoulder_reference: str = 'trunk', progress: bool = False,
                     parser: str = 'scan', scan_process: bool = False,
                     first_chunk_size: Optional[int] = None) -> Iterator[MvnxChunk]:
    """Stream an MVNX file in chunks of data frames; memory stays flat with its length.

    Args:
        path: The ``.mvnx`` file.
        chunk_size: Data frames per chunk (the last may be shorter).
        trunk_reference: ``'vertical'`` (trunk vs gravity) or ``'pelvis'``.
        shoulder_reference: ``'trunk'`` (humerus vs T8) or ``'shoulder_segment'``.
        progress: Show a tqdm bar over the file's bytes.
        parser: ``'scan'`` (fast: :mod:`~dula_deba_ros.inputs.mvnx.scan`, the same frames and
            errors on the files Xsens writes) or ``'xml'`` (the XML reader, which checks every
            element).
        scan_process: ``'scan'``: find the frames in a child process while this one parses
            their numbers (:mod:`~dula_deba_ros.inputs.mvnx.scan_process`); same chunks, errors.
        first_chunk_size: Make the first chunks smaller: from this many frames, doubling up
            to ``chunk_size`` (:func:`~dula_deba_ros.inputs.mvnx.scan.block_sizes`), so that the
            first frames come sooner; from frame ``chunk_size`` on the chunks are as without.

    Yields:
        :class:`MvnxChunk` in file order. On a bad frame or truncated XML, the frames read
        before it are yielded first, then the error is raised.

    Raises:
        InputFileError: The file is missing, truncated or malformed; the message names the
            data frame (0-based) or element.
        ConfigError: An option is invalid.
    """
    for block in iter_mvnx_blocks(path, chunk_size, trunk_reference=trunk_reference,
                                  shoulder_reference=shoulder_reference, progress=progress,
                                  parser=parser, scan_process=scan_process,
                                  first_chunk_size=first_chunk_size):
        yield mvnx_chunk(block, trunk_reference=trunk_reference,
                         shoulder_reference=shoulder_reference)


def iter_mvnx_blocks(path, chunk_size: int = 1000, *, trunk_reference: str = 'vertical',
                     shoulder_reference: str = 'trunk', progress: bool = False,
                     parser: str = 'scan', scan_process: bool = False,
                     first_chunk_size: Optional[int] = None) -> Iterator[mvnx_xml.FrameBlock]:
    """The frame blocks of :func:`iter_mvnx_frames` as read, before :func:`mvnx_chunk`.

    Same arguments, blocks of the same frames and errors; the references only choose what is
    read (the T8 orientation for ``'vertical'``, the T4 shoulders for ``'trunk'``).
    """
    _check_options(trunk_reference, shoulder_reference, chunk_size, parser)
    if first_chunk_size is not None and int(first_chunk_size) < 1:
        raise ConfigError(f'first_chunk_size must be at least 1, got {first_chunk_size}')
    need = mvnx_xml.Needs(t8=trunk_reference == 'vertical',
                          t4_shoulders=shoulder_reference == 'trunk',
                          joints=SPINE + NECK + tuple(
                              f'j{s}{j}' for s in ('Right', 'Left')
                              for j in ('Shoulder', 'Elbow', 'Wrist', 'Knee')))
    if parser == 'scan':
        yield from mvnx_scan.iter_frame_blocks(path, int(chunk_size), need, progress=progress,
                                               scan_process=scan_process,
                                               first_chunk_size=first_chunk_size)
    else:
        yield from mvnx_scan.on_schedule(
            mvnx_xml.iter_frame_blocks(path, int(chunk_size), need, progress=progress),
            int(chunk_size), first_chunk_size)


def mvnx_chunk(block: mvnx_xml.FrameBlock, *, trunk_reference: str = 'vertical',
               shoulder_reference: str = 'trunk') -> MvnxChunk:
    """A block of :func:`iter_mvnx_blocks` with its canonical postures."""
    angles = canonical_angles(block.header, block.raw_joint_angles_deg, block.t8_quat_wxyz,
                              trunk_reference=trunk_reference,
                              shoulder_reference=shoulder_reference)
    return MvnxChunk(header=block.header, start=block.start, time_s=block.time_s,
                     frame_index=block.frame_index,
                     raw_joint_angles_deg=block.raw_joint_angles_deg, angles_deg=angles)


def read_mvnx(path, *, progress: bool = False, trunk_reference: str = 'vertical',
              shoulder_reference: str = 'trunk', parser: str = 'scan') -> MvnxRecording:
    """Read a whole MVNX recording (version 3 or 4).

    Args:
        path: The ``.mvnx`` file.
        progress: Show a tqdm bar over the file's bytes.
        trunk_reference: ``'vertical'`` (trunk vs gravity) or ``'pelvis'``.
        shoulder_reference: ``'trunk'`` (humerus vs T8) or ``'shoulder_segment'``.
        parser: ``'scan'`` or ``'xml'`` (see :func:`iter_mvnx_frames`).

    Returns:
        The recording; angles outside the ranges of motion are kept as recorded.

    Raises:
        InputFileError: The file is missing, truncated, malformed or has no data frames.
        ConfigError: An option is invalid.
    """
    chunks = list(iter_mvnx_frames(path, trunk_reference=trunk_reference,
                                   shoulder_reference=shoulder_reference, progress=progress,
                                   parser=parser))
    if not chunks:
        raise InputFileError(str(path), 'no data frames (type="normal") in <frames>')
    header = chunks[0].header
    _LOG.debug('%s: %d data frames at %g Hz', path, sum(len(c.time_s) for c in chunks),
               header.frame_rate_hz)
    return MvnxRecording(
        angles_deg=np.concatenate([c.angles_deg for c in chunks]),
        time_s=np.concatenate([c.time_s for c in chunks]),
        frame_rate_hz=header.frame_rate_hz,
        version=header.version,
        subject=header.subject,
        joint_names=header.joint_names,
        raw_joint_angles_deg=np.concatenate([c.raw_joint_angles_deg for c in chunks]),
        source=str(path),
        frame_index=np.concatenate([c.frame_index for c in chunks]),
    )
