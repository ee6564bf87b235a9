"""The MVNX byte scanner's fast path: every tag of a buffer of frames found in one array pass.

``bytes.find`` over a frame's 7-8 kB and a dozen calls per frame cost about 20 microseconds a
frame. Here one comparison over the buffer flags every ``<`` (about 26 a frame), read 8 flags a
word so that the search for them runs over an eighth of the bytes; the offsets are kept
(:class:`Offsets`) for the next pass over the same buffer. 8-byte loads at those offsets name
the tags the scanner needs (``<frame ``, ``</frame>``, ``<orientation>``, ``</orientation>``,
``<position>``, ``</position>``), and array comparisons check the layout of all frames at
once: frames one after another with only white space between them, the start tag as Xsens
writes it for data frames, ``<orientation>`` the first child and ``<position>`` the second.
The ``<orientation>`` texts are joined (one ``join`` of memoryview slices) and each one's
spaces counted by one ``reduceat`` over the joined text; the ``<position>`` texts likewise.
The start tags are joined, each followed by a NUL, and read with one ``findall``. Where
anything departs (calibration frames, other attributes, a comment, a missing element),
:func:`scan_frames` returns None and :mod:`~dula_deba_ros.inputs.mvnx.scan` reads that stretch
frame by frame, with its own checks.
"""
import re
from typing import NamedTuple, Optional

import numpy as np

# A data frame's start tag as Xsens writes it; the groups are time (ms) and index.
FRAME_TAG = re.compile(
    rb'<frame time="(\d+)" index="(\d*)" tc="[^"<&]*" ms="[^"<&]*" type="normal">')
_WHITE = np.zeros(256, dtype=bool)
_WHITE[[9, 10, 13, 32]] = True
_GAP = 16  # most white space between two tags checked with arrays
_FRAME_BYTES = 16 << 10  # most bytes a frame is expected to take (longer: fewer per pass)
_SPAN_BYTES = 8 << 10  # longest text counted with arrays (longer: the frame loop's job)
# A frame's start tag, the white space after it and the NUL the copies are joined with.
_TAG_PIECE = re.compile(
    rb'<frame time="(\d+)" index="(\d*)" tc="[^"<&\0]*" ms="[^"<&\0]*" type="normal">'
    rb'[ \t\r\n]*\0')


# A word of 8 flags (0 or 1 each, little-endian) with only flag k set is 1 << 8k; times this
# (byte j holds 7 - j), its top byte is k.
_FLAG_INDEX = np.uint64(0x0001020304050607)


def _lt_offsets(raw: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Offsets of every ``<`` of ``raw[start:stop]``, in order.

    One comparison gives a flag per byte; the flags are read 8 at a time as words (few words
    hold a ``<``, so the nonzero search runs over an eighth of the bytes), and a word's one
    set flag names its byte. Where a word holds two or more, every flag is searched.
    """
    whole = start + (stop - start) // 8 * 8
    flags = raw[start:whole] == 60
    words = flags.view('<u8')
    hits = np.flatnonzero(words != 0)
    found = words[hits]
    if np.any(found & (found - np.uint64(1))):
        at = np.flatnonzero(flags)
    else:
        at = (hits << 3) | ((found * _FLAG_INDEX) >> np.uint64(56)).astype(np.intp)
    tail = np.flatnonzero(raw[whole:stop] == 60)
    return np.concatenate([at + start, tail + whole]) if len(tail) else at + start


class Offsets:
    """The ``<`` offsets of a stretch of a buffer, kept for the next pass over the buffer.

    Whoever owns the buffer calls :meth:`clear` whenever its bytes change (a reused
    bytearray is the same object with other bytes).
    """

    def __init__(self):
        """Nothing found yet."""
        self.clear()

    def clear(self):
        """Forget the offsets found."""
        self.data, self.start, self.stop, self.lt = None, 0, 0, None

    def find(self, data, raw: np.ndarray, start: int, stop: int) -> np.ndarray:
        """Offsets of every ``<`` of ``raw[start:stop]`` (``raw``: ``data``'s bytes)."""
        if self.data is not data or start < self.start or stop > self.stop:
            self.data, self.start, self.stop = data, start, stop
            self.lt = _lt_offsets(raw, start, stop)
        return self.lt[np.searchsorted(self.lt, start):np.searchsorted(self.lt, stop)]


def _word(text: bytes) -> tuple[np.uint64, np.uint64]:
    """(value, mask) of the first up-to-8 bytes of ``text`` as a little-endian load."""
    padded = text[:8].ljust(8, b'\0')
    mask = (1 << (8 * min(len(text), 8))) - 1
    return np.uint64(int.from_bytes(padded, 'little')), np.uint64(mask)


_FRAME = _word(b'<frame ')
_FRAME_END = _word(b'</frame>')
_TAGS = {name: (_word(text), _word(text[8:])) for name, text in (
    ('orientation', b'<orientation>'), ('orientation_end', b'</orientation>'),
    ('position', b'<position>'), ('position_end', b'</position>'))}


class Frames(NamedTuple):
    """Data frames found by :func:`scan_frames`.

    Attributes:
        end: Offset just after the last frame's end tag.
        count: Frames found.
        orientation: The frames' ``<orientation>`` texts, joined by single spaces.
        position: The frames' ``<position>`` texts, joined by single spaces.
        stamps_ms: Each frame's ``time`` attribute, as text.
        indices: Each frame's ``index`` attribute, as text (may be empty).
    """

    end: int
    count: int
    orientation: bytes
    position: bytes
    stamps_ms: list
    indices: list


def _is(words: np.ndarray, word: tuple) -> np.ndarray:
    value, mask = word
    return (words & mask) == value


def _white(raw: np.ndarray, starts: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """Per i, whether ``raw[starts[i]:stops[i]]`` is white space (at most _GAP bytes)."""
    gaps = stops - starts
    width = min(max(int(gaps.max()), 0), _GAP) if len(gaps) else 0  # longer: not white
    columns = np.arange(width)
    at = np.minimum(starts[:, None] + columns, len(raw) - 1)
    white = (_WHITE[raw[at]] | (columns >= gaps[:, None])).all(axis=1)
    return white & (gaps >= 0) & (gaps <= _GAP)


def _white_text(data, start: int, stop: int) -> bool:
    """Whether ``data[start:stop]`` is white space (at most _GAP bytes), as :func:`_white`."""
    return 0 <= stop - start <= _GAP and not data[start:stop].translate(None, b' \t\r\n')


def _prefix(good: np.ndarray) -> int:
    """Length of the leading run of True."""
    if len(good) == 0:
        return 0
    bad = int(good.argmin())  # the first False, or 0 where all are True
    return bad if not good[bad] else len(good)


def _frame_tags(data, view, starts: np.ndarray, stops: np.ndarray) -> list:
    """(time, index) of the leading frames whose start tag Xsens wrote, white space after it.

    ``starts``, ``stops``: each frame's ``<`` and its first child's. All tags are joined
    (each followed by a NUL) and read with one ``findall``; where one departs, or the tags
    themselves hold a NUL, tag by tag up to the first that departs.
    """
    if len(starts) == 0:
        return []
    pieces = [view[a:b] for a, b in zip(starts.tolist(), stops.tolist())]
    pieces.append(b'')
    text = b'\0'.join(pieces)
    if text.count(0) == len(starts):  # only the joins hold NUL: each match one whole tag
        found = _TAG_PIECE.findall(text)
        if len(found) == len(starts):
            return found
    found = []
    for at, stop in zip(starts.tolist(), stops.tolist()):
        tag = FRAME_TAG.match(data, at)
        if tag is None or data[tag.end():stop].translate(None, b' \t\r\n'):
            break
        found.append(tag.groups())
    return found


def _joined_counts(view, starts: np.ndarray, stops: np.ndarray):
    """The spans of ``view`` joined by single spaces; each one's offset in it; its spaces.

    One ``join`` of memoryview slices (no copy but the join's); the spaces of each span are
    counted by one ``reduceat`` over the joined text (exact: a span is at most _SPAN_BYTES).
    """
    text = b' '.join([view[a:b] for a, b in zip(starts.tolist(), stops.tolist())])
    lengths = stops - starts + 1
    at = lengths.cumsum() - lengths
    spaces = np.ones(len(text) + 1, dtype=np.uint8)  # each span and the space after it
    np.equal(np.frombuffer(text, dtype=np.uint8), 32, out=spaces[:-1].view(bool))
    return text, at, np.add.reduceat(spaces, at, dtype=np.uint16) - 1


def scan_frames(data, pos: int, room: int, n_orientation: int, n_position: int,
                offsets: Optional[Offsets] = None) -> Optional[Frames]:
    """Find up to ``room`` complete data frames from ``pos`` (white space, then ``<frame``).

    Args:
        data: The buffer (bytes or bytearray).
        pos: Where to start; only white space may come before the first frame.
        room: Most frames to take.
        n_orientation: Spaces each ``<orientation>`` text must hold (its values less one).
        n_position: Spaces each ``<position>`` text must hold.
        offsets: The ``<`` offsets found by an earlier call over the same bytes, used and
            kept up to date (None: found anew).

    Returns:
        The leading frames in the expected layout (at least one), or None where the buffer
        holds no complete frame or its first departs from the layout (the caller then reads
        frame by frame).
    """
    if room < 1 or FRAME_TAG.match(data, data.find(b'<', pos)) is None:
        return None  # not a data frame next (a calibration frame, say): no array pass
    # Look no further than room frames could reach (frames of Xsens files: 1-10 kB).
    last = data.rfind(b'</frame>', pos, pos + room * _FRAME_BYTES)
    if last < 0:
        return None
    raw = np.frombuffer(data, dtype=np.uint8)
    if offsets is None:
        lt = _lt_offsets(raw, pos, last + 8)
    else:
        lt = offsets.find(data, raw, pos, last + 8)
    if len(lt) < 2 or not _white_text(data, pos, int(lt[0])):
        return None
    words = np.ndarray((len(raw) - 7,), dtype='<u8', buffer=raw, strides=(1,))
    first = words[lt]
    is_start = _is(first, _FRAME)
    ends = np.flatnonzero(first == _FRAME_END[0])[:room]
    if len(ends) == 0:
        return None
    # Frame i is the tags from just after frame i-1's end to its own end tag: a start tag
    # first, no other start tag, white space before it, room for its first two children.
    starts = np.concatenate([[0], ends[:-1] + 1])
    started = np.cumsum(is_start)
    good = is_start[starts] & (started[ends] - started[starts] == 0) & (ends - starts > 4)
    good[1:] &= _white(raw, lt[ends[:-1]] + 8, lt[starts[1:]])
    n = _prefix(good)
    if n == 0:
        return None
    starts = starts[:n]

    def tag_at(index, name):
        (value, mask), (rest, rest_mask) = _TAGS[name]
        return ((first[index] & mask) == value) & ((words[lt[index] + 8] & rest_mask) == rest)

    # <orientation> the first child, <position> the second, white space between them.
    good = (tag_at(starts + 1, 'orientation') & tag_at(starts + 2, 'orientation_end')
            & tag_at(starts + 3, 'position') & tag_at(starts + 4, 'position_end'))
    good &= _white(raw, lt[starts + 2] + 14, lt[starts + 3])
    spans = [(lt[starts], lt[starts + 1]), (lt[starts + 1] + 13, lt[starts + 2]),
             (lt[starts + 3] + 10, lt[starts + 4])]
    for a, b in spans[1:]:
        good &= b - a <= _SPAN_BYTES  # the space counts below are exact up to there
    n = _prefix(good)
    if n == 0:
        return None
    with memoryview(data) as view:
        stamps = _frame_tags(data, view, spans[0][0][:n], spans[0][1][:n])
        n = len(stamps)
        if n == 0:
            return None
        texts = []
        for (a, b), spaces in zip(spans[1:], (n_orientation, n_position)):
            text, at, counts = _joined_counts(view, a[:n], b[:n])
            texts.append((text, at, counts == spaces))
    n = min(_prefix(good) for _, _, good in texts)
    if n == 0:
        return None
    cut = [text if n == len(at) else text[:int(at[n]) - 1] for text, at, _ in texts]
    stamps_ms, indices = map(list, zip(*stamps[:n]))
    return Frames(int(lt[ends[n - 1]]) + 8, n, cut[0], cut[1], stamps_ms, indices)
