"""Fast MVNX reading: a frame loop over the layout Xsens writes, the XML reader as fallback.

The XML reader (:mod:`~dula_deba_ros.inputs.mvnx.xml_reader`) builds an element for each of a
frame's dozen children, about 140 microseconds a frame. The data frames of an Xsens file are
all alike: ``<frame time="..." index="..." tc="..." ms="..." type="normal">``, then
``<orientation>`` and ``<position>`` (its first two children), values ``%f`` separated by
single spaces. This reader parses the header (everything before the first ``<frame``) with the
XML parser, finds each frame's start tag, first two children and end tag with one regular
expression and ``bytes.find``, and parses the values of a whole block of frames at once
(:func:`~dula_deba_ros.inputs.mvnx.decimals.parse_micro_decimals`, exact).

It checks what it reads: the start tag as Xsens writes it, ``<orientation>`` the first child
and ``<position>`` the second with only white space around them, the end tags, white space
between frames, the number of values of each element (all parsed, so all must be numbers).
Calibration frames (another ``type``) are skipped. At anything else, from a malformed or
truncated frame to a comment or values in another format, it stops and hands the file to the
XML reader, which skips the frames already yielded and reads the rest itself: its messages
(which name the frame or element) and its blocks are what the caller gets. Elements the
scanner skips (velocities, joint angles, ...) are not checked for well-formedness, nor is a
frame that lacks its end tag altogether (the next one's ends both); ``parser='xml'`` of
:func:`~dula_deba_ros.inputs.mvnx.reader.iter_mvnx_frames` reads a file strictly. Each block
says which reader made it (:attr:`~dula_deba_ros.inputs.mvnx.xml_reader.FrameBlock.reader`).
"""
import logging
import os
import re
from typing import Iterator, Optional
from xml.etree import ElementTree

import numpy as np

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs import progress_bar
from dula_deba_ros.inputs.mvnx import xml_reader as mvnx_xml
from dula_deba_ros.inputs.mvnx.decimals import parse_micro_decimals

_LOG = logging.getLogger(__name__)

# Bytes read at a time: a 16th of the file, from 64 kB up to 4 MB (some 500 frames of an Xsens
# file), so that memory stays flat and small files need little.
MIN_READ_BYTES, READ_BYTES = 64 << 10, 4 << 20
# A data frame's start tag as Xsens writes it and its first child's start tag; the groups are
# the time (ms) and the index.
_XSENS_FRAME = re.compile(
    rb'<frame time="(\d+)" index="(\d*)" tc="[^"<&]*" ms="[^"<&]*" type="normal">'
    rb'[ \t\r\n]*<orientation>')
_START_TAG = re.compile(rb'(?:\s+[A-Za-z_:][\w.:-]*="[^"<&]*")*\s*')
_ATTRIBUTE = re.compile(rb'([A-Za-z_:][\w.:-]*)="([^"<&]*)"')
_WHITE = b' \t\r\n'


class _Unusual(Exception):
    """The file departs from the layout the scanner reads; the XML reader takes over."""


def _attributes(tag: bytes) -> dict:
    """Attributes of a start tag's inside: double-quoted, no entities, no repeats; else raise."""
    found = _ATTRIBUTE.findall(tag)
    if not _START_TAG.fullmatch(tag) or len({name for name, _ in found}) != len(found):
        raise _Unusual('frame start tag')
    return dict(found)


class _Scanner:
    """One scan of a file: the buffer, the header, the frames of the open block."""

    def __init__(self, path: str, segments: tuple, handle, bar):
        self.handle, self.bar = handle, bar
        self.data, self.pos, self.eof = bytearray(), 0, False
        self.parser = mvnx_xml._Parser(path, segments)  # the header, and the blocks it makes
        self.count = 0  # data frames found
        self.stamps, self.indices, self.quats, self.positions = [], [], [], []
        size = os.fstat(handle.fileno()).st_size
        self.read_bytes = min(max(size // 16, MIN_READ_BYTES), READ_BYTES)

    def more(self) -> bool:
        """Append the next bytes of the file to the unread rest of the buffer."""
        read = b'' if self.eof else self.handle.read(self.read_bytes)
        if self.bar is not None:
            self.bar.update(len(read))
        self.eof = not read
        del self.data[:self.pos]  # in place: the frames before it are read
        self.data += read
        self.pos = 0
        return bool(read)

    def read_header(self):
        """Parse everything before the first ``<frame`` with the XML reader's handler."""
        while True:
            frames = self.data.find(b'<frames')
            first = self.data.find(b'<frame ', frames) if frames >= 0 else -1
            if first >= 0:
                break
            if not self.more():
                raise _Unusual('no data frames')
        self.pull = ElementTree.XMLPullParser(events=('start', 'end'))
        self.feed(bytes(self.data[:first]), self.parser.handle)
        if self.parser.frames_elem is None:
            raise _Unusual('no <frames> before the first frame')
        try:
            self.parser.header = self.parser._make_header()
        except InputFileError as error:
            raise _Unusual(f'header: {error}') from None
        self.pos = first

    def feed(self, text: Optional[bytes], handle=None):
        """Feed the XML parser the document outside the frames; None: its end."""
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

    def next_frames(self, room: int) -> bool:
        """Read up to ``room`` data frames from ``pos``; False after the document's end.

        Per frame one regular expression (the start tag and the first child's) and five
        ``find`` calls; local names, as this loop is the reader's hot path.
        """
        data, pos = self.data, self.pos
        find, size, match = data.find, len(data), _XSENS_FRAME.match
        stamps, indices = self.stamps, self.indices
        quats, positions = self.quats, self.positions
        n_quat = 4 * len(self.parser.header.segment_names) - 1  # spaces between the values
        n_position = 3 * len(self.parser.header.segment_names) - 1
        count = self.count
        try:
            while room > 0:
                tag = find(b'<', pos)
                if tag < 0 or size - tag < 16:
                    break  # more bytes needed
                if tag > pos and data[pos:tag].translate(None, _WHITE):
                    raise _Unusual(f'frame {count}: text between frames')
                pos = tag
                frame = match(data, tag)
                if frame is None:
                    if data.startswith(b'</frames>', tag):
                        self.pos = tag
                        return self._finish()
                    if not data.startswith(b'<frame', tag):
                        raise _Unusual(f'frame {count}: not a <frame>')
                    close = find(b'>', tag)
                    end = find(b'</frame', tag)
                    if close < 0 or end < 0 or end + 8 > size:
                        break
                    if _attributes(data[tag + 6:close]).get(b'type', b'normal') == b'normal':
                        raise _Unusual(f'frame {count}: start tag')
                    if data[end + 7] != 62:  # '>'
                        raise _Unusual(f'frame {count}: end tag')
                    pos = end + 8  # a calibration frame, skipped
                    continue
                first = frame.end()
                last = find(b'</orientation>', first)
                at = find(b'<position>', last)
                stop = find(b'</position>', at)
                end = find(b'</frame', stop)
                if last < 0 or at < 0 or stop < 0 or end < 0 or end + 8 > size:
                    break
                quat, position = data[first:last], data[at + 10:stop]
                if (data[last + 14:at].translate(None, _WHITE) or data[end + 7] != 62
                        or quat.count(b' ') != n_quat or position.count(b' ') != n_position
                        or b'<' in quat or b'<' in position):
                    raise _Unusual(f'frame {count}: layout')
                stamp, index = frame.groups()
                stamps.append(stamp)
                indices.append(int(index) if index else count)
                quats.append(quat)
                positions.append(position)
                pos = end + 8
                count += 1
                room -= 1
        finally:
            self.count, self.pos = count, pos
        if room > 0 and not self.more():  # stopped for more bytes, and there are none
            raise _Unusual('end of file inside <frames>')
        return True

    def _finish(self) -> bool:
        """Feed the rest of the document (from ``</frames>``) to the XML parser; False."""
        while self.more():
            pass
        self.feed(bytes(self.data[self.pos:]))
        self.feed(None)
        return False

    def flush(self) -> mvnx_xml.FrameBlock:
        """The open block's frames, their values parsed.

        Raises:
            _Unusual: A value is not a ``%f`` decimal.
        """
        m, n_segments = len(self.stamps), len(self.parser.header.segment_names)
        quats = parse_micro_decimals(b' '.join(self.quats))
        positions = parse_micro_decimals(b' '.join(self.positions))
        if quats is None or positions is None:
            raise _Unusual(f'frames {self.parser.start}..{self.count - 1}: values')
        block = self.parser.block(
            np.array([float(stamp) for stamp in self.stamps]), self.indices,
            quats.reshape(m, n_segments, 4), positions.reshape(m, n_segments, 3), reader='scan')
        self.stamps, self.indices, self.quats, self.positions = [], [], [], []
        return block


def _scanned(path: str, chunk_size: int, segments: tuple,
             progress: bool) -> Iterator[mvnx_xml.FrameBlock]:
    """Scan blocks of ``chunk_size`` data frames (the last may be shorter).

    Raises:
        _Unusual: The file departs from the layout the scanner reads.
    """
    try:
        handle = open(path, 'rb')
    except OSError:
        raise _Unusual('cannot open') from None
    with handle:
        bar = progress_bar(os.fstat(handle.fileno()).st_size, 'B', path) if progress else None
        try:
            scanner = _Scanner(path, segments, handle, bar)
            scanner.read_header()
            while scanner.next_frames(chunk_size - len(scanner.stamps)):
                if len(scanner.stamps) == chunk_size:
                    yield scanner.flush()
            if scanner.stamps:
                yield scanner.flush()
            elif scanner.count == 0:
                raise _Unusual('no data frames')
        finally:
            if bar is not None:
                bar.close()


def iter_frame_blocks(path, chunk_size: int, segments: tuple, *,
                      progress: bool = False) -> Iterator[mvnx_xml.FrameBlock]:
    """Parse an MVNX file into blocks of at most ``chunk_size`` data frames, fast.

    Same arguments, blocks and errors as
    :func:`~dula_deba_ros.inputs.mvnx.xml_reader.iter_frame_blocks`, which reads the file
    from the first frame not yet yielded where this scanner stops (see the module docstring).
    """
    path = str(path)
    yielded = 0
    scanned = _scanned(path, chunk_size, segments, progress)
    try:
        for block in scanned:
            yield block
            yielded = block.start + len(block.time_s)
    except _Unusual as why:
        _LOG.debug('%s: read by the XML reader after %d frames (%s)', path, yielded, why)
        yield from mvnx_xml.iter_frame_blocks(path, chunk_size, segments, progress=progress,
                                              skip=yielded)
    finally:
        scanned.close()
