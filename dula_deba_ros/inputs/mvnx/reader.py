"""Xsens MVNX (version 3 and 4) recordings: per-frame segment poses as the 22 canonical joints.

An MVNX file is XML (namespace ``http://www.xsens.com/mvn/mvnx``; files without it are read too).
``<subject frameRate=...>`` holds ``<segments>``, ``<joints>`` and ``<frames>``. Each
``<frame type="normal">`` has ``<orientation>`` (per segment, quaternion w x y z, global frame:
x heading, z up) and ``<position>`` (per segment, its origin, x y z metres), first and second,
then velocities, ``<jointAngle>`` and more, which are not read. Calibration frames (version 3:
``npose``, ``tpose``; version 4: ``identity``, ``tpose``, ``tpose-isb``) are skipped. Version 4
adds ergonomic angles, foot contacts and empty ``index`` attributes on calibration frames.

Mapping. The canonical joints come from the 23 segments' poses through the MVN body model
(:mod:`dula_deba_ros.inputs.mvn_body`, the live stream's path too) and the anatomical
definitions (:mod:`dula_deba_ros.inputs.anatomy`); ``docs/mvnx.md`` has the table of each
joint (and the references' options) and the measurements. Values outside the ranges of motion
are returned as recorded (:meth:`~dula_deba_ros.ergonomics.joints.RangeOfMotion.violations`
says where). A frame whose segment poses cannot be used (a zero-norm quaternion, coincident
origins) raises ``InputFileError`` naming the frame and the segment, after the frames before it.
"""
from dataclasses import dataclass, replace
import logging
from typing import Iterator, Optional

import numpy as np

from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.inputs import anatomy, mvn_body
from dula_deba_ros.inputs.mvnx import scan as mvnx_scan
from dula_deba_ros.inputs.mvnx import xml_reader as mvnx_xml

_LOG = logging.getLogger(__name__)

# 'scan': the byte scanner (mvnx_scan), the XML reader where it stops; 'xml': the XML reader.
PARSERS = ('scan', 'xml')


@dataclass(frozen=True)
class MvnxChunk:
    """Consecutive data frames of an MVNX file, as yielded by :func:`iter_mvnx_frames`.

    :func:`read_mvnx` returns one of every data frame (``start`` 0).

    Attributes:
        header: The file's header.
        start: 0-based data-frame number of the first row.
        time_s: Frame times, shape (m,), seconds from the first data frame.
        frame_index: Xsens ``index`` attribute of each frame, shape (m,).
        segment_positions_m: Segment origins, shape (m, 23, 3), metres, in the order of
            :data:`~dula_deba_ros.inputs.mvn_body.SEGMENTS`.
        segment_quats_wxyz: Segment orientations, shape (m, 23, 4), (w, x, y, z), likewise.
        angles_deg: Canonical postures, shape (m, 22), degrees.
    """

    header: mvnx_xml.MvnxHeader
    start: int
    time_s: np.ndarray
    frame_index: np.ndarray
    segment_positions_m: np.ndarray
    segment_quats_wxyz: np.ndarray
    angles_deg: np.ndarray


# The per-frame fields of MvnxChunk, which read_mvnx joins.
_FRAME_FIELDS = ('time_s', 'frame_index', 'segment_positions_m', 'segment_quats_wxyz',
                 'angles_deg')


def iter_mvnx_frames(path, chunk_size: int = 1000, *, trunk_reference: str = 'vertical',
                     shoulder_reference: str = 'trunk', progress: bool = False,
                     parser: str = 'scan') -> Iterator[MvnxChunk]:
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

    Yields:
        :class:`MvnxChunk` in file order. On a bad frame or truncated XML, the frames read
        before it are yielded first, then the error is raised.

    Raises:
        InputFileError: The file is missing, truncated or malformed, or a frame's segment
            poses cannot be used; the message names the data frame (0-based) or element.
        ConfigError: An option is invalid.
    """
    anatomy.AnatomyOptions(trunk_reference=trunk_reference)  # checks it
    if shoulder_reference not in mvn_body.SHOULDER_REFERENCES:
        raise ConfigError(f'shoulder_reference {shoulder_reference!r} is not one of '
                          f'{mvn_body.SHOULDER_REFERENCES}')
    for block in iter_mvnx_blocks(path, chunk_size, progress=progress, parser=parser):
        chunk, error = mvnx_chunk(block, trunk_reference=trunk_reference,
                                  shoulder_reference=shoulder_reference)
        if len(chunk.time_s):
            yield chunk
        if error is not None:
            raise error


def iter_mvnx_blocks(path, chunk_size: int = 1000, *, progress: bool = False,
                     parser: str = 'scan') -> Iterator[mvnx_xml.FrameBlock]:
    """The frame blocks of :func:`iter_mvnx_frames` as read, before :func:`mvnx_chunk`.

    Same arguments but the references (every block holds every segment's pose), blocks of the
    same frames and errors.
    """
    if parser not in PARSERS:
        raise ConfigError(f'parser {parser!r} is not one of {PARSERS}')
    if int(chunk_size) < 1:
        raise ConfigError(f'chunk_size must be at least 1, got {chunk_size}')
    read = mvnx_scan.iter_frame_blocks if parser == 'scan' else mvnx_xml.iter_frame_blocks
    yield from read(path, int(chunk_size), mvn_body.SEGMENTS, progress=progress)


def mvnx_chunk(block: mvnx_xml.FrameBlock, *, trunk_reference: str = 'vertical',
               shoulder_reference: str = 'trunk') -> tuple[MvnxChunk, Optional[InputFileError]]:
    """A block of :func:`iter_mvnx_blocks` with its canonical postures.

    Returns:
        The chunk, and None; or, where a frame's segment poses cannot be used, the chunk of the
        frames before it and the error to raise (naming the frame and the segment).
    """
    positions, quats = block.segment_positions_m, block.segment_quats_wxyz
    names = block.header.segment_names
    if names != mvn_body.SEGMENTS:  # the MVN segments' columns in the file's order
        order = [names.index(label) for label in mvn_body.SEGMENTS]
        positions, quats = positions[:, order], quats[:, order]
    angles = mvn_body.canonical_from_segments(
        positions, quats, anatomy.AnatomyOptions(trunk_reference=trunk_reference),
        shoulder_reference=shoulder_reference)
    bad = np.flatnonzero(np.isnan(angles).any(axis=1))
    rows, error = slice(None), None
    if len(bad):
        row = int(bad[0])
        reason = mvn_body.describe_bad(positions, quats, row) or 'degenerate segment poses'
        error = InputFileError(block.header.source, f'data frame {block.start + row}: {reason}')
        rows = slice(0, row)
    chunk = MvnxChunk(header=block.header, start=block.start, time_s=block.time_s[rows],
                      frame_index=block.frame_index[rows], segment_positions_m=positions[rows],
                      segment_quats_wxyz=quats[rows], angles_deg=angles[rows])
    return chunk, error


def read_mvnx(path, *, progress: bool = False, trunk_reference: str = 'vertical',
              shoulder_reference: str = 'trunk', parser: str = 'scan') -> MvnxChunk:
    """Read a whole MVNX recording (version 3 or 4).

    Args:
        path: The ``.mvnx`` file.
        progress: Show a tqdm bar over the file's bytes.
        trunk_reference: ``'vertical'`` (trunk vs gravity) or ``'pelvis'``.
        shoulder_reference: ``'trunk'`` (humerus vs T8) or ``'shoulder_segment'``.
        parser: ``'scan'`` or ``'xml'`` (see :func:`iter_mvnx_frames`).

    Returns:
        Every data frame as one chunk; angles outside the ranges of motion are kept as recorded.

    Raises:
        InputFileError: The file is missing, truncated, malformed or has no data frames.
        ConfigError: An option is invalid.
    """
    chunks = list(iter_mvnx_frames(path, trunk_reference=trunk_reference,
                                   shoulder_reference=shoulder_reference, progress=progress,
                                   parser=parser))
    if not chunks:
        raise InputFileError(str(path), 'no data frames (type="normal") in <frames>')
    _LOG.debug('%s: %d data frames at %g Hz', path, sum(len(c.time_s) for c in chunks),
               chunks[0].header.frame_rate_hz)
    return replace(chunks[0], **{name: np.concatenate([getattr(c, name) for c in chunks])
                                 for name in _FRAME_FIELDS})
