"""Fast MVNX reading: a byte scanner over the layout Xsens writes, the XML reader as fallback.

:mod:`~dula_deba_ros.io.mvnx_xml` builds an element for each of a frame's dozen children, about
140 microseconds a frame. The data frames of an Xsens file are all alike: ``<frame ...>``
with its children one after another, values ``%f`` separated by single spaces. This reader
reads the header (everything before the first ``<frame``) with the XML parser, then finds each
frame, its ``<orientation>`` (the first child) and its last ``<jointAngle>`` with
``bytes.find``, and parses the joint angles and the T8 quaternion of a whole block of frames at
once (:func:`~dula_deba_ros.io.decimals.parse_decimals`, exact).

It checks what it reads: the frame's start tag (attributes in double quotes, no entities),
the end tags, the number of joint angle values (all parsed, so all must be numbers) and the
number of orientation values (the 88 of other segments are counted, not parsed). At anything
else, from a malformed or truncated frame to a comment, it stops and hands the file to the XML
reader, which skips the frames already yielded and reads the rest itself: its messages (which
name the frame or element) and its blocks are what the caller gets. Elements the scanner skips
(velocities, positions, ...) are not checked for well-formedness, nor is a frame that lacks
its end tag altogether (the next one's ends both); ``parser='xml'`` of
:func:`~dula_deba_ros.io.mvnx.iter_mvnx_frames` reads a file strictly.
"""
import logging
import re
from typing import Iterator
from xml.etree import ElementTree

import numpy as np

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.io import mvnx_xml
from dula_deba_ros.io.decimals import parse_decimals

_LOG = logging.getLogger(__name__)

READ_BYTES = 256 << 10  # a few dozen frames; memory stays flat
_START_TAG = re.compile(rb'(?:\s+[A-Za-z_:][\w.:-]*="[^"<&]*")*\s*')
_ATTRIBUTE = re.compile(rb'([A-Za-z_:][\w.:-]*)="([^"<&]*)"')
_SPACE = re.compile(rb'\s*')
_FRAME, _FRAME_END = b'<frame', b'</frame>'
_ORIENTATION, _ORIENTATION_END = b'<orientation>', b'</orientation>'
_JOINT_ANGLE, _JOINT_ANGLE_END = b'<jointAngle>', b'</jointAngle>'


class _Unusual(Exception):
    """The file departs from the layout the scanner reads; the XML reader takes over."""


def _attributes(tag: bytes) -> dict:
    """Attributes of a start tag's inside: double-quoted, no entities, no repeats; else raise."""
    found = _ATTRIBUTE.findall(tag)
    if not _START_TAG.fullmatch(tag) or len({name for name, _ in found}) != len(found):
        raise _Unusual('frame start tag')
    try:
        return {name.decode('ascii'): value.decode('ascii') for name, value in found}
    except UnicodeDecodeError:
        raise _Unusual('frame start tag') from None


class _Scanner:
    """State of one scan: the buffer, the header, the frames of the open block."""

    def __init__(self, path: str, needs: mvnx_xml.Needs, handle, bar):
        self.path, self.needs, self.handle, self.bar = path, needs, handle, bar
        self.data, self.pos, self.eof = b'', 0, False
        self.parser = mvnx_xml._Parser(path, needs)
        self.header = None
        self.count = self.start = 0
        self.t0_ms = None
        self.times, self.indices, self.texts = [], [], []

    def more(self) -> bool:
        """Append the next bytes of the file to the buffer (dropping what was read)."""
        if self.eof:
            return False
        block = self.handle.read(READ_BYTES)
        if self.bar is not None:
            self.bar.update(len(block))
        self.eof = not block
        self.data = self.data[self.pos:] + block
        self.pos = 0
        return bool(block)

    def read_header(self):
        """Parse everything before the first ``<frame`` with the XML reader's handler."""
        while True:
            frames = self.data.find(b'<frames')
            first = self.data.find(_FRAME + b' ', frames) if frames >= 0 else -1
            if first >= 0:
                break
            if not self.more():
                raise _Unusual('no data frames')
        self.pull = ElementTree.XMLPullParser(events=('start', 'end'))
        self.feed(self.data[:first], self.parser.handle)
        if self.parser.frames_elem is None:
            raise _Unusual('no <frames> before the first frame')
        self.pos = first

    def feed(self, text: bytes, handle=None):
        """Feed the XML parser the document outside the frames; None: to its end."""
        try:
            if text is None:
                self.pull.close()
                return
            self.pull.feed(text)
            for event, elem in self.pull.read_events():
                if handle is not None:
                    handle(event, elem)
        except (ElementTree.ParseError, InputFileError) as error:
            raise _Unusual(f'outside the frames: {error}') from None

    def next_frame(self) -> bool:
        """Read the frame at ``pos``; return False after the document's end."""
        self.pos = _SPACE.match(self.data, self.pos).end()
        if self.pos == len(self.data):
            if self.more():
                return True
            raise _Unusual('end of file inside <frames>')
        data, pos = self.data, self.pos
        if data.startswith(b'</frames>', pos):
            while self.more():
                pass
            self.feed(self.data[self.pos:])
            self.feed(None)
            return False
        if not data.startswith(_FRAME, pos):
            if len(data) - pos < 16 and self.more():
                return True
            raise _Unusual(f'frame {self.count}: not a <frame>')
        end = data.find(_FRAME_END[:-1], pos)
        if end < 0 or end + len(_FRAME_END) > len(data):
            if self.more():
                return True
            raise _Unusual('truncated frame')
        if data[end + len(_FRAME_END) - 1] != ord('>'):
            raise _Unusual(f'frame {self.count}: end tag')
        close = data.find(b'>', pos, end)
        if close < 0:
            raise _Unusual(f'frame {self.count}: start tag')
        attributes = _attributes(data[pos + len(_FRAME):close])
        self.pos = end + len(_FRAME_END)
        if attributes.get('type', 'normal') == 'normal':
            self.add(data, close + 1, end, attributes)
        return True

    def add(self, data: bytes, inside: int, end: int, attributes: dict):
        """Keep one data frame's texts and attributes (parsed per block)."""
        if self.header is None:
            try:
                self.header = self.parser._make_header()
            except InputFileError as error:
                raise _Unusual(f'header: {error}') from None
        n_joints = len(self.header.joint_names)
        angles = data.rfind(_JOINT_ANGLE, inside, end)
        angles_end = data.find(_JOINT_ANGLE_END, angles, end)
        if angles < 0 or angles_end < 0:
            raise _Unusual(f'frame {self.count}: <jointAngle>')
        text = data[angles + len(_JOINT_ANGLE):angles_end]
        if text.count(b' ') != 3 * n_joints - 1 or b'<' in text:
            raise _Unusual(f'frame {self.count}: <jointAngle> values')
        self.texts.append(text)
        if self.needs.t8:
            segments = self.header.segment_names
            first = data.find(_ORIENTATION, inside, end)
            if first < 0 or data[inside:first].strip():
                raise _Unusual(f'frame {self.count}: <orientation> is not the first child')
            first += len(_ORIENTATION)
            last = data.find(_ORIENTATION_END, first, end)
            orientation = data[first:last]
            if last < 0 or orientation.count(b' ') != 4 * len(segments) - 1 or (
                    b'<' in orientation):
                raise _Unusual(f'frame {self.count}: <orientation> values')
            t8 = segments.index('T8')
            self.texts.append(b' '.join(orientation.split(b' ', 4 * t8 + 4)[4 * t8:4 * t8 + 4]))
        stamp = attributes.get('time', attributes.get('ms'))
        try:
            stamp_ms = float(stamp)
        except (TypeError, ValueError):
            raise _Unusual(f'frame {self.count}: time {stamp!r}') from None
        if self.t0_ms is None:
            self.t0_ms = stamp_ms
        index = attributes.get('index', '')
        self.times.append((stamp_ms - self.t0_ms) / 1000.0)
        self.indices.append(int(index) if index.lstrip('-').isdigit() else self.count)
        self.count += 1

    def flush(self) -> mvnx_xml.FrameBlock:
        """The open block's frames, their numbers parsed."""
        n_joints = len(self.header.joint_names)
        width = 3 * n_joints + (4 if self.needs.t8 else 0)
        values = parse_decimals(b' '.join(self.texts))
        if values is None or len(values) != width * len(self.times):
            raise _Unusual(f'frames {self.start}..{self.count - 1}: values')
        values = values.reshape(len(self.times), width)
        block = mvnx_xml.FrameBlock(
            header=self.header, start=self.start, time_s=np.array(self.times),
            frame_index=np.array(self.indices, dtype=int),
            raw_joint_angles_deg=np.ascontiguousarray(values[:, :3 * n_joints]).reshape(
                -1, n_joints, 3),
            t8_quat_wxyz=np.ascontiguousarray(values[:, 3 * n_joints:]) if self.needs.t8
            else None)
        self.start = self.count
        self.times, self.indices, self.texts = [], [], []
        return block


def _scan(path: str, chunk_size: int, needs: mvnx_xml.Needs,
          progress: bool) -> Iterator[mvnx_xml.FrameBlock]:
    try:
        handle = open(path, 'rb')
    except OSError:
        raise _Unusual('cannot open') from None
    bar = None
    with handle:
        if progress:
            import os

            from tqdm import tqdm
            bar = tqdm(total=os.fstat(handle.fileno()).st_size, unit='B', unit_scale=True,
                       desc=os.path.basename(path))
        try:
            scanner = _Scanner(path, needs, handle, bar)
            scanner.read_header()
            while scanner.next_frame():
                if len(scanner.times) >= chunk_size:
                    yield scanner.flush()
            if scanner.times:
                yield scanner.flush()
            elif scanner.count == 0:
                raise _Unusual('no data frames')
        finally:
            if bar is not None:
                bar.close()


def iter_frame_blocks(path, chunk_size: int, needs: mvnx_xml.Needs, *,
                      progress: bool = False) -> Iterator[mvnx_xml.FrameBlock]:
    """Parse an MVNX file into blocks of at most ``chunk_size`` data frames, fast.

    Same arguments, blocks and errors as :func:`~dula_deba_ros.io.mvnx_xml.iter_frame_blocks`
    (which reads the file where this scanner stops; see the module docstring).
    """
    path = str(path)
    yielded = 0
    try:
        for block in _scan(path, chunk_size, needs, progress):
            yield block
            yielded = block.start + len(block.time_s)
    except _Unusual as why:
        _LOG.debug('%s: read by the XML reader after %d frames (%s)', path, yielded, why)
        for block in mvnx_xml.iter_frame_blocks(path, chunk_size, needs, progress=progress):
            if block.start >= yielded:
                yield block
