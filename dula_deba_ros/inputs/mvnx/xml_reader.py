"""Streaming MVNX XML: header, then blocks of data frames, with errors that name the frame.

Each data frame's ``<orientation>`` and ``<position>`` are read whole (every segment);
``<jointAngle>`` and the other elements are not read (the joints come from the segments,
:mod:`dula_deba_ros.inputs.mvn_body`).

The layer under :mod:`dula_deba_ros.inputs.mvnx.reader`: ``xml.etree.ElementTree.iterparse``
over the file, each ``<frame>`` cleared and dropped once read, so memory holds one block of
frames whatever the recording's length. Tags are matched by local name, so MVNX 3 and 4 (namespace
``http://www.xsens.com/mvn/mvnx``) and namespace-less files read alike.
"""
from dataclasses import dataclass
import logging
import os
from typing import Iterator
from xml.etree import ElementTree
from xml.parsers.expat import errors as expat_errors

import numpy as np

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs import progress_bar

_LOG = logging.getLogger(__name__)

SUPPORTED_VERSIONS = ('3', '4')
# Expat errors that mean the document stopped early rather than being badly formed.
_TRUNCATION_CODES = {expat_errors.codes[message] for message in (
    expat_errors.XML_ERROR_NO_ELEMENTS, expat_errors.XML_ERROR_UNCLOSED_TOKEN,
    expat_errors.XML_ERROR_PARTIAL_CHAR, expat_errors.XML_ERROR_UNCLOSED_CDATA_SECTION)}


@dataclass(frozen=True)
class MvnxHeader:
    """What an MVNX file says before its frames.

    Attributes:
        version: ``version`` of ``<mvnx>`` (``'3'``, ``'4'``).
        subject: ``label`` of ``<subject>``, or ``''``.
        frame_rate_hz: ``frameRate`` of ``<subject>``.
        joint_names: ``label`` of each ``<joint>``, in file order (the ``jointAngle`` order).
        segment_names: ``label`` of each ``<segment>`` (the ``orientation`` order).
        source: The file read (for messages about its frames).
    """

    version: str
    subject: str
    frame_rate_hz: float
    joint_names: tuple[str, ...]
    segment_names: tuple[str, ...]
    source: str = ''


@dataclass(frozen=True)
class FrameBlock:
    """Consecutive data frames, as parsed.

    Attributes:
        header: The file's header.
        start: 0-based data-frame number of the first row.
        time_s: Shape (m,), seconds from the first data frame.
        frame_index: Xsens ``index`` attribute, shape (m,).
        segment_quats_wxyz: ``<orientation>``, shape (m, n_segments, 4), (w, x, y, z), in the
            order of ``header.segment_names``.
        segment_positions_m: ``<position>``, shape (m, n_segments, 3), metres, likewise.
        reader: Which reader parsed it: ``'xml'`` (this module) or ``'scan'``
            (:mod:`~dula_deba_ros.inputs.mvnx.scan`).
    """

    header: MvnxHeader
    start: int
    time_s: np.ndarray
    frame_index: np.ndarray
    segment_quats_wxyz: np.ndarray
    segment_positions_m: np.ndarray
    reader: str = 'xml'


class _Source:
    """A binary file that notes end of file and can drive a tqdm bar over its bytes."""

    def __init__(self, handle, progress: bool, path: str):
        self.handle = handle
        self.eof = False
        self.bar = progress_bar(os.fstat(handle.fileno()).st_size, 'B', path) if progress else None

    def read(self, size: int = -1) -> bytes:
        data = self.handle.read(size)
        self.eof = self.eof or not data
        if self.bar is not None:
            self.bar.update(len(data))
        return data

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _local(tag: str) -> str:
    """Return a tag without its ``{namespace}``."""
    return tag.rsplit('}', 1)[-1]


class _Parser:
    """Event handler of one file: collects the header, then rows of data frames.

    Frames before frame ``skip`` are read and checked but not kept (the scanner yielded them).
    """

    def __init__(self, path: str, segments: tuple, skip: int = 0):
        self.path, self.segments = path, segments
        self.attrs = {}
        self.lists = {}
        self.frames_elem = None
        self.header = None
        self.count = 0
        self.start = self.skip = skip
        self.t0_ms = None
        self.rows = ([], [], [], [])

    def error(self, reason: str) -> InputFileError:
        return InputFileError(self.path, reason)

    def handle(self, event: str, elem):
        tag = _local(elem.tag)
        if event == 'start':
            if self.attrs == {} and tag != 'mvnx':
                raise self.error(f'root element is <{tag}>, expected <mvnx>')
            if tag in ('mvnx', 'subject', 'frames'):
                self.attrs.setdefault(tag, dict(elem.attrib))
            if tag == 'frames':
                self.frames_elem = elem
        elif tag in ('segments', 'joints') and tag not in self.lists:
            self.lists[tag] = tuple(child.get('label', '') for child in elem)
            elem.clear()
        elif tag == 'frame':
            self._frame(elem)
            elem.clear()
            if self.frames_elem is not None:
                self.frames_elem.clear()

    def _make_header(self) -> MvnxHeader:
        if 'subject' not in self.attrs:
            raise self.error('missing <subject> element')
        if 'segments' not in self.lists:
            raise self.error('missing <segments> element before the first data frame')
        rate = self.attrs['subject'].get('frameRate')
        try:
            rate_hz = float(rate)
        except (TypeError, ValueError):
            raise self.error(f'<subject> frameRate {rate!r} is not a number') from None
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise self.error(f'<subject> frameRate {rate!r} is not positive')
        version = self.attrs['mvnx'].get('version', '')
        if version not in SUPPORTED_VERSIONS:
            _LOG.warning('%s: MVNX version %r; reading it as version 4', self.path, version)
        header = MvnxHeader(
            version=version, subject=self.attrs['subject'].get('label', ''), frame_rate_hz=rate_hz,
            joint_names=self.lists.get('joints', ()), segment_names=self.lists['segments'],
            source=self.path)
        missing = [name for name in self.segments if name not in header.segment_names]
        if missing:
            raise self.error(f'<segments> lacks {missing}')
        return header

    def _values(self, children: dict, tag: str, expected: int) -> np.ndarray:
        where = f'frame {self.count}'
        if tag not in children or children[tag].text is None:
            raise self.error(f'{where}: missing <{tag}>')
        tokens = children[tag].text.split()
        if len(tokens) != expected:
            raise self.error(f'{where}: <{tag}> has {len(tokens)} values, expected {expected}')
        try:
            values = np.array(tokens, dtype=float)
        except ValueError:
            bad = next(t for t in tokens if not _is_float(t))
            raise self.error(f'{where}: <{tag}> value {bad!r} is not a number') from None
        if not np.all(np.isfinite(values)):
            raise self.error(f'{where}: <{tag}> has a non-finite value')
        return values

    def _frame(self, elem):
        kind = elem.get('type', 'normal')
        if kind != 'normal':
            _LOG.debug('%s: skipping %s frame', self.path, kind)
            return
        if self.header is None:
            self.header = self._make_header()
        children = {_local(child.tag): child for child in elem}
        n_segments = len(self.header.segment_names)
        quats = self._values(children, 'orientation', 4 * n_segments).reshape(n_segments, 4)
        positions = self._values(children, 'position', 3 * n_segments).reshape(n_segments, 3)
        stamp = elem.get('time', elem.get('ms'))
        try:
            stamp_ms = float(stamp)
        except (TypeError, ValueError):
            raise self.error(f'frame {self.count}: time {stamp!r} is not a number') from None
        if self.t0_ms is None:
            self.t0_ms = stamp_ms
        index = elem.get('index', '')
        if self.count >= self.skip:
            for row, value in zip(self.rows, (
                    stamp_ms, int(index) if index.lstrip('-').isdigit() else self.count,
                    quats, positions)):
                row.append(value)
        self.count += 1

    def block(self, stamps_ms: np.ndarray, indices: list, quats: np.ndarray,
              positions: np.ndarray, reader: str = 'xml') -> FrameBlock:
        """The next block, from frame ``start``; times from the first data frame's.

        ``stamps_ms`` (m,), ``quats`` (m, n_segments, 4), ``positions`` (m, n_segments, 3).
        """
        if self.t0_ms is None:
            self.t0_ms = stamps_ms[0]
        block = FrameBlock(
            header=self.header, start=self.start, time_s=(stamps_ms - self.t0_ms) / 1000.0,
            frame_index=np.array(indices, dtype=int), segment_quats_wxyz=quats,
            segment_positions_m=positions, reader=reader)
        self.start += len(stamps_ms)
        return block

    def flush(self) -> FrameBlock:
        stamps, indices, quats, positions = self.rows
        self.rows = ([], [], [], [])
        return self.block(np.array(stamps), indices, np.stack(quats), np.stack(positions))

    def xml_error(self, err: ElementTree.ParseError, at_eof: bool) -> InputFileError:
        line, column = err.position
        if at_eof and err.code in _TRUNCATION_CODES:
            reason = (f'truncated XML at line {line}, column {column} '
                      f'(after {self.count} data frames)')
        else:
            reason = (f'malformed XML at line {line}, column {column}: '
                      f'{expat_errors.messages.get(err.code, err)}')
        return self.error(reason)


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def iter_frame_blocks(path, chunk_size: int, segments: tuple, *, progress: bool = False,
                      skip: int = 0) -> Iterator[FrameBlock]:
    """Parse an MVNX file into blocks of at most ``chunk_size`` data frames.

    Args:
        path: The ``.mvnx`` file.
        chunk_size: Data frames per block; blocks end at its multiples (the last may be
            shorter).
        segments: Segments that ``<segments>`` must list (all are read, in file order).
        progress: Show a tqdm bar over the file's bytes.
        skip: Yield the frames from this data frame on (the scanner's hand-over, a multiple
            of ``chunk_size``).

    Yields:
        :class:`FrameBlock` in file order; before an error, the frames read before it.

    Raises:
        InputFileError: The file cannot be opened, is truncated or malformed, or lacks an
            element or segment; the message names the 0-based data frame or the element.
    """
    path = str(path)
    try:
        handle = open(path, 'rb')
    except OSError as err:
        raise InputFileError(path, f'cannot open: {err.strerror}') from err
    parser = _Parser(path, segments, skip)
    failure, cause = None, None
    with handle:
        source = _Source(handle, progress, path)
        try:
            for event, elem in ElementTree.iterparse(source, events=('start', 'end')):
                parser.handle(event, elem)
                if len(parser.rows[0]) == chunk_size:
                    yield parser.flush()
        except ElementTree.ParseError as err:
            failure, cause = parser.xml_error(err, source.eof), err
        except InputFileError as err:
            failure = err
        finally:
            source.close()
    if failure is None and parser.frames_elem is None:
        failure = parser.error('missing <frames> element')
    if parser.rows[0]:
        yield parser.flush()
    if failure is not None:
        raise failure from cause
