"""Fast MVNX reading: a byte scanner over the layout Xsens writes, the XML reader as fallback.

:mod:`~dula_deba_ros.inputs.mvnx.xml_reader` builds an element for each of a frame's dozen
children, about
140 microseconds a frame. The data frames of an Xsens file are all alike: ``<frame ...>``
with its children one after another, values ``%f`` separated by single spaces. This reader
reads the header (everything before the first ``<frame``) with the XML parser, then finds each
frame, its ``<orientation>`` (the first child) and ``<position>`` (the second) with
``bytes.find`` (:mod:`~dula_deba_ros.inputs.mvnx.bulk`: with array operations over many frames
at once), and parses the segment quaternions and positions of a whole block of frames at once
(:func:`~dula_deba_ros.inputs.mvnx.decimals.parse_decimals`, exact).

It checks what it reads: the frame's start tag (attributes in double quotes, no entities),
the end tags, the number of orientation and position values (all parsed, so all must be
numbers). At anything
else, from a malformed or truncated frame to a comment, it stops and hands the file to the XML
reader, which skips the frames already yielded and reads the rest itself: its messages (which
name the frame or element) and its blocks are what the caller gets. Elements the scanner skips
(velocities, joint angles, ...) are not checked for well-formedness, nor is a frame that lacks
its end tag altogether (the next one's ends both); ``parser='xml'`` of
:func:`~dula_deba_ros.inputs.mvnx.reader.iter_mvnx_frames` reads a file strictly.
"""
import dataclasses
import itertools
import logging
import re
from typing import Iterable, Iterator, NamedTuple, Optional
from xml.etree import ElementTree

import numpy as np

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.mvnx import bulk as mvnx_bulk
from dula_deba_ros.inputs.mvnx import xml_reader as mvnx_xml
from dula_deba_ros.inputs.mvnx.decimals import parse_decimals, parse_micro_decimals

_LOG = logging.getLogger(__name__)

# Bytes read at a time: a 16th of the file, from 64 kB up to 4 MB (a few hundred frames, so
# the array pass of mvnx_bulk has enough frames to work on); memory stays flat.
READ_BYTES = (64 << 10, 4 << 20)
_START_TAG = re.compile(rb'(?:\s+[A-Za-z_:][\w.:-]*="[^"<&]*")*\s*')
_ATTRIBUTE = re.compile(rb'([A-Za-z_:][\w.:-]*)="([^"<&]*)"')
# Bytes of text parsed at a time (a few hundred frames): the parser's arrays stay in the cache.
PARSE_BYTES = 256 << 10
# Frames read one by one after the array pass (mvnx_bulk) missed, doubling at each miss.
_SLOW_FRAMES = 4
# The start tag's inside as Xsens writes it for data frames (others: :func:`_attributes`).
_XSENS_FRAME = re.compile(
    rb' time="(\d+)" index="(\d*)" tc="[^"<&]*" ms="[^"<&]*" type="normal"')
_FRAME, _FRAME_END = b'<frame', b'</frame>'
_ORIENTATION, _ORIENTATION_END = b'<orientation>', b'</orientation>'
_POSITION, _POSITION_END = b'<position>', b'</position>'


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
        self.times, self.indices, self.quats, self.positions = [], [], [], []
        import os
        size = os.fstat(handle.fileno()).st_size
        self.slow = _SLOW_FRAMES
        self.offsets = mvnx_bulk.Offsets()  # the buffer's '<' offsets, for mvnx_bulk
        self.read_bytes = min(max(size // 16, READ_BYTES[0]), READ_BYTES[1])

    def more(self) -> bool:
        """Append the next bytes of the file to the buffer (dropping what was read)."""
        if self.eof:
            return False
        # One copy, from the file into the buffer behind the unread tail. The buffer is reused
        # while the tail leaves room for ``read_bytes`` (a new one costs zeroing it and
        # faulting its pages in); it is filled as far as it goes.
        tail = len(self.data) - self.pos
        data = self.data
        if not isinstance(data, bytearray) or len(data) < tail + self.read_bytes:
            data = bytearray(tail + self.read_bytes)
        with memoryview(data) as view, memoryview(self.data) as old:
            view[:tail] = old[self.pos:]
            read = self.handle.readinto(view[tail:])
        if tail + read < len(data):
            del data[tail + read:]
        if self.bar is not None:
            self.bar.update(read)
        self.eof = not read
        self.data, self.pos = data, 0
        self.offsets.clear()
        return bool(read)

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
        self.feed(bytes(self.data[:first]), self.parser.handle)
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

    def next_frames(self, room: int) -> bool:
        """Read up to ``room`` frames from ``pos``; return False after the document's end.

        One loop over the buffer with local names: per frame a dozen ``bytes`` calls, the
        scanning itself (``find`` of the end tag) in C.
        """
        data, pos = self.data, self.pos
        find, size = data.find, len(data)
        quats, positions = self.quats, self.positions
        times, indices = self.times, self.indices
        if self.header is None:
            self._first_header()
        n_orientation = 4 * len(self.header.segment_names) - 1
        n_position = 3 * len(self.header.segment_names) - 1
        count = self.count
        found = mvnx_bulk.scan_frames(data, pos, room, n_orientation, n_position, self.offsets)
        if found is not None:
            quats.append(found.orientation)
            positions.append(found.position)
            stamps_ms = np.fromiter(map(float, found.stamps_ms), dtype=float, count=found.count)
            if self.t0_ms is None:
                self.t0_ms = float(stamps_ms[0])
            times += ((stamps_ms - self.t0_ms) / 1000.0).tolist()  # as float() - t0, / 1000
            if all(found.indices):
                indices += map(int, found.indices)
            else:
                indices += [int(index) if index else number
                            for number, index in enumerate(found.indices, start=count)]
            self.count += found.count
            self.pos = found.end
            self.slow = _SLOW_FRAMES
            return True
        # Frame by frame up to the next try of the array pass; longer after each miss.
        room, self.slow = min(room, self.slow), min(2 * self.slow, 1 << 16)
        try:
            while room > 0:
                tag = find(b'<', pos)
                if tag < 0 or size - tag < 16:
                    break  # more bytes needed
                if tag > pos and data[pos:tag].strip():
                    raise _Unusual(f'frame {count}: text between frames')
                pos = tag
                if not data.startswith(_FRAME, tag):
                    if data.startswith(b'</frames>', tag):
                        self.pos = tag
                        return self._finish()
                    raise _Unusual(f'frame {count}: not a <frame>')
                end = find(b'</frame', tag)
                if end < 0 or end + 8 > size:
                    break  # more bytes needed
                if data[end + 7] != 62:  # '>'
                    raise _Unusual(f'frame {count}: end tag')
                close = find(b'>', tag, end)
                if close < 0:
                    raise _Unusual(f'frame {count}: start tag')
                pos = end + 8
                fast = _XSENS_FRAME.fullmatch(data, tag + 6, close)
                if fast is not None:
                    stamp, index = fast.group(1, 2)
                    index = int(index) if index else count
                else:
                    attributes = _attributes(data[tag + 6:close])
                    if attributes.get('type', 'normal') != 'normal':
                        continue
                    stamp = attributes.get('time', attributes.get('ms'))
                    index = attributes.get('index', '')
                    index = int(index) if index.lstrip('-').isdigit() else count
                first = find(_ORIENTATION, close, end)
                if first < 0 or data[close + 1:first].strip():
                    raise _Unusual(f'frame {count}: <orientation> is not the first child')
                first += 13
                last = find(_ORIENTATION_END, first, end)
                orientation = data[first:last]
                if last < 0 or orientation.count(b' ') != n_orientation or b'<' in orientation:
                    raise _Unusual(f'frame {count}: <orientation> values')
                at = find(_POSITION, last, end)
                if at < 0 or data[last + 14:at].strip():
                    raise _Unusual(f'frame {count}: <position> is not the second child')
                at += 10
                stop = find(_POSITION_END, at, end)
                position = data[at:stop]
                if stop < 0 or position.count(b' ') != n_position or b'<' in position:
                    raise _Unusual(f'frame {count}: <position> values')
                quats.append(orientation)
                positions.append(position)
                try:
                    stamp_ms = float(stamp)
                except (TypeError, ValueError):
                    raise _Unusual(f'frame {count}: time {stamp!r}') from None
                if self.t0_ms is None:
                    self.t0_ms = stamp_ms
                times.append((stamp_ms - self.t0_ms) / 1000.0)
                indices.append(index)
                count += 1
                room -= 1
        finally:
            self.count, self.pos = count, pos
        if room > 0 and not self.more():  # stopped for more bytes, and there are none
            raise _Unusual('end of file inside <frames>')
        return True

    def _first_header(self):
        """Build the header (everything before the first frame has been parsed)."""
        try:
            self.header = self.parser._make_header()
        except InputFileError as error:
            raise _Unusual(f'header: {error}') from None

    def _finish(self) -> bool:
        """Feed the rest of the document (from ``</frames>``) to the XML parser; False."""
        while self.more():
            pass
        self.feed(bytes(self.data[self.pos:]))
        self.feed(None)
        return False

    def flush(self) -> 'Texts':
        """The open block's frames, their numbers still text."""
        texts = Texts(self.header, self.start, self.times, self.indices, _grouped(self.quats),
                      _grouped(self.positions))
        self.start = self.count
        self.times, self.indices, self.quats, self.positions = [], [], [], []
        return texts


def _grouped(texts: list) -> list:
    """Texts joined by single spaces into pieces of about ``PARSE_BYTES`` (the last shorter)."""
    pieces, run, size = [], [], 0
    for text in texts:
        run.append(text)
        size += len(text)
        if size >= PARSE_BYTES:
            pieces.append(run[0] if len(run) == 1 else b' '.join(run))
            run, size = [], 0
    if run:
        pieces.append(b' '.join(run))
    return pieces


class Texts(NamedTuple):
    """A block of data frames as scanned: times and indices, the numbers as text.

    Attributes:
        header: The file's header.
        start: 0-based data-frame number of the first frame.
        times: Seconds from the first data frame, per frame.
        indices: Xsens ``index`` of each frame.
        orientation: The frames' ``<orientation>`` texts, space-separated, in pieces (their
            values in turn are the frames' values in turn).
        position: The frames' ``<position>`` texts likewise.
    """

    header: mvnx_xml.MvnxHeader
    start: int
    times: list
    indices: list
    orientation: list
    position: list


def _values(pieces: list):
    """All values of texts of space-separated decimals, exact; None if one is unreadable."""
    parts = []
    for text in pieces:
        values = parse_micro_decimals(text)
        values = parse_decimals(text) if values is None else values
        if values is None:
            return None
        parts.append(values)
    return parts[0] if len(parts) == 1 else np.concatenate(parts or [np.empty(0)])


def parsed(texts: Texts) -> mvnx_xml.FrameBlock:
    """A scanned block with its numbers parsed.

    Raises:
        _Unusual: A value is not a plain decimal, or a count is off.
    """
    n_segments, m = len(texts.header.segment_names), len(texts.times)
    quats, positions = _values(texts.orientation), _values(texts.position)
    if (quats is None or len(quats) != 4 * n_segments * m) or (
            positions is None or len(positions) != 3 * n_segments * m):
        raise _Unusual(f'frames {texts.start}..{texts.start + m - 1}: values')
    return mvnx_xml.FrameBlock(
        header=texts.header, start=texts.start, time_s=np.array(texts.times),
        frame_index=np.array(texts.indices, dtype=int),
        segment_quats_wxyz=quats.reshape(m, n_segments, 4),
        segment_positions_m=positions.reshape(m, n_segments, 3))


def block_sizes(chunk_size: int, first_chunk_size: Optional[int] = None) -> Iterator[int]:
    """Frames per block: ``chunk_size``; or from ``first_chunk_size``, doubling up to it.

    The blocks before the first ``chunk_size`` frames double (``256, 256, 512, 1024, 2048``
    for 4096), so that the first frames are ready sooner; after them every block ends at a
    multiple of ``chunk_size``, as without the ramp.
    """
    done = 0
    while done < chunk_size:
        size = min(max(int(first_chunk_size or chunk_size), done, 1), chunk_size - done)
        yield size
        done += size
    while True:
        yield chunk_size


def on_schedule(blocks: Iterable[mvnx_xml.FrameBlock], chunk_size: int,
                first_chunk_size: Optional[int] = None,
                skip: int = 0) -> Iterator[mvnx_xml.FrameBlock]:
    """Blocks of ``chunk_size`` frames from frame ``skip`` on, cut as :func:`block_sizes` cuts."""
    bounds = itertools.accumulate(block_sizes(chunk_size, first_chunk_size))
    bound = next(bounds)
    for block in blocks:
        end = block.start + len(block.time_s)
        at = max(block.start, skip)
        while at < end:
            while bound <= at:
                bound = next(bounds)
            stop = min(end, bound)
            if at == block.start and stop == end:
                yield block
            else:
                rows = slice(at - block.start, stop - block.start)
                yield dataclasses.replace(
                    block, start=at, time_s=block.time_s[rows],
                    frame_index=block.frame_index[rows],
                    segment_quats_wxyz=block.segment_quats_wxyz[rows],
                    segment_positions_m=block.segment_positions_m[rows])
            at = stop


def scan_texts(path: str, chunk_size: int, needs: mvnx_xml.Needs,
               progress: bool, first_chunk_size: Optional[int] = None) -> Iterator[Texts]:
    """Scan blocks of data frames (sizes of :func:`block_sizes`), numbers unparsed.

    Raises:
        _Unusual: The file departs from the layout the scanner reads.
    """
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
            sizes = block_sizes(chunk_size, first_chunk_size)
            size = next(sizes)
            while scanner.next_frames(size - len(scanner.times)):
                if len(scanner.times) >= size:
                    yield scanner.flush()
                    size = next(sizes)
            if scanner.times:
                yield scanner.flush()
            elif scanner.count == 0:
                raise _Unusual('no data frames')
        finally:
            if bar is not None:
                bar.close()


def iter_frame_blocks(path, chunk_size: int, needs: mvnx_xml.Needs, *,
                      progress: bool = False,
                      scan_process: bool = False,
                      first_chunk_size: Optional[int] = None) -> Iterator[mvnx_xml.FrameBlock]:
    """Parse an MVNX file into blocks of at most ``chunk_size`` data frames, fast.

    Same arguments, blocks and errors as
    :func:`~dula_deba_ros.inputs.mvnx.xml_reader.iter_frame_blocks`
    (which reads the file where this scanner stops; see the module docstring).
    ``scan_process``: scan in a child process (:mod:`~dula_deba_ros.inputs.mvnx.scan_process`)
    while this one parses the numbers of the blocks already scanned. ``first_chunk_size``:
    the first blocks smaller (:func:`block_sizes`), the XML reader's cut alike.
    """
    path = str(path)
    yielded = 0
    if scan_process:
        from dula_deba_ros.inputs.mvnx.scan_process import scanned_in_child
        scanned = scanned_in_child(path, chunk_size, needs, progress,
                                   first_chunk_size=first_chunk_size)
    else:
        scanned = scan_texts(path, chunk_size, needs, progress, first_chunk_size)
    try:
        for texts in scanned:
            block = parsed(texts)
            yield block
            yielded = block.start + len(block.time_s)
    except _Unusual as why:
        scanned.close()  # the child, if any, stops before the XML reader starts
        _LOG.debug('%s: read by the XML reader after %d frames (%s)', path, yielded, why)
        yield from on_schedule(
            mvnx_xml.iter_frame_blocks(path, chunk_size, needs, progress=progress),
            chunk_size, first_chunk_size, skip=yielded)
    finally:
        scanned.close()
