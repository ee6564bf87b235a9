"""The MVNX byte scanner's fast path: every tag of a buffer of frames found in one array pass.

``bytes.find`` over a frame's 7-8 kB and a dozen calls per frame cost about 20 microseconds a
frame. Here one comparison over the buffer flags every ``<`` (about 26 a frame), read 8 flags a
word so that the search for them runs over an eighth of the bytes; the offsets are kept
(:class:`Offsets`) for the next pass over the same buffer. 8-byte loads at those offsets name
the tags the scanner needs (``<frame ``, ``</frame>``, ``<orientation>``, ``</orientation>``,
``<jointAngle>``, ``</jointAngle>``), and array comparisons check the layout of all frames at
once: frames one after another with only white space between them, the start tag as Xsens
writes it for data frames, ``<orientation>`` the first child and exactly one ``<jointAngle>``
in each. The ``<jointAngle>`` texts are joined (one ``join`` of memoryview slices) and each
one's spaces counted by one ``reduceat`` over the joined text. The ``<orientation>`` texts are
copied out as rows of a 2-D array (one fancy index over a strided view), their spaces counted
by one ``reduceat`` over the rows, and T8's values placed from the spaces of a window of the
rows around where the first row holds them (where a row's lie outside, from the whole rows).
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
_SPAN_BYTES = 8 << 10  # longest text copied out with arrays (longer: the frame loop's job)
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
    ('joint_angle', b'<jointAngle>'), ('joint_angle_end', b'</jointAngle>'))}


class Frames(NamedTuple):
    """Data frames found by :func:`scan_frames`.

    Attributes:
        end: Offset just after the last frame's end tag.
        count: Frames found.
        joint_angles: The frames' ``<jointAngle>`` texts, joined by single spaces.
        t8: The frames' T8 quaternion texts (4 values each), joined by single spaces, or
            empty when not needed.
        stamps_ms: Each frame's ``time`` attribute, as text.
        indices: Each frame's ``index`` attribute, as text (may be empty).
    """

    end: int
    count: int
    joint_angles: bytes
    t8: bytes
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


def _fits(size: int, starts: np.ndarray, stops: np.ndarray) -> int:
    """Leading spans that :func:`_rows` can copy: at most _SPAN_BYTES, rows inside the buffer."""
    n = _prefix(stops - starts <= _SPAN_BYTES)
    if n == 0:
        return 0
    return _prefix(starts[:n] + int((stops[:n] - starts[:n]).max()) <= size)


def _rows(raw: np.ndarray, starts: np.ndarray, stops: np.ndarray):
    """Each span ``raw[starts[i]:stops[i]]`` as a row of the longest's width; and lengths."""
    lengths = stops - starts
    width = max(int(lengths.max()), 1) if len(lengths) else 1
    windows = np.ndarray((len(raw) - width + 1, width), dtype=np.uint8, buffer=raw,
                         strides=(1, 1))
    return windows[starts], lengths


def _space_columns(rows: np.ndarray, lengths: np.ndarray):
    """Columns of the spaces in the rows' spans, row by row, and the spaces of each row."""
    at = np.flatnonzero(rows == 32)
    row, column = np.divmod(at, rows.shape[1])
    inside = column < lengths[row]
    return column[inside], np.bincount(row[inside], minlength=len(rows))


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


def _row_spaces(raw: np.ndarray, starts: np.ndarray, stops: np.ndarray):
    """Spans copied out as rows (:func:`_rows`): which bytes are spaces, and each span's count.

    One ``reduceat`` over the flat rows sums each span and, apart, the rest of its row.
    """
    rows, lengths = _rows(raw, starts, stops)
    n, width = rows.shape
    flat = np.zeros(n * width + 1, dtype=np.uint8)
    spaces = flat[:-1].view(bool).reshape(n, width)
    np.equal(rows, 32, out=spaces)
    at = np.empty(2 * n, dtype=np.intp)
    at[0::2] = np.arange(0, n * width, width)
    at[1::2] = at[0::2] + lengths
    counts = np.add.reduceat(flat, at, dtype=np.uint16)[0::2]
    return spaces, lengths, np.where(lengths > 0, counts, 0)


def _t8_columns(spaces: np.ndarray, lengths: np.ndarray, n_orientation: int, t8: int):
    """Where values ``t8..t8+3`` start and end in rows of ``n_orientation`` spaces, or None.

    The spaces are searched in a window of the rows around where the first row holds those
    values (those of the other rows, a few bytes longer or shorter, lie nearby); those before
    the window are only counted. None where a row's values lie outside the window (the caller
    then uses :func:`_t8_spans`).
    """
    n, width = spaces.shape
    end = t8 + 4 <= n_orientation  # a space after the values (else: the text's end)
    columns = spaces[0, :lengths[0]].nonzero()[0].tolist()
    if len(columns) < t8 + 4 * end:
        return None
    slack = 2 * (t8 + 4) + 16  # each value up to T8's last 2 bytes longer or shorter
    low = max(columns[t8 - 1] + 1 - slack, 0) if t8 > 0 else 0
    high = min((columns[t8 + 3] if end else int(lengths[0])) + slack, width)
    before = spaces[:, :low].sum(axis=1, dtype=np.uint16).astype(np.intp)
    wide = high - low
    at = spaces[:, low:high].ravel().nonzero()[0]
    begin = at.searchsorted(np.arange(0, (n + 1) * wide, wide))
    # The row's space number t8 (1-based) is its space k = t8 - before in the window.
    k = t8 - before
    inside = (k >= 1) if t8 > 0 else (before == 0)
    if not (inside & (begin[1:] - begin[:-1] >= k + 4 * end)).all():
        return None
    base = np.arange(n) * wide - low
    first = at[begin[:-1] + k - 1] + 1 - base if t8 > 0 else np.zeros(n, dtype=np.intp)
    last = at[begin[:-1] + k + 3] - base if end else lengths
    return first, last


def _t8_spans(raw: np.ndarray, starts: np.ndarray, stops: np.ndarray, t8: int):
    """Per ``<orientation>`` text: its spaces, and where its values ``t8..t8+3`` start and end.

    The starts and ends hold for the texts whose spaces are at least ``t8 + 3``.
    """
    rows, lengths = _rows(raw, starts, stops)
    columns, counts = _space_columns(rows, lengths)
    before = np.cumsum(counts) - counts  # spaces in the rows before each
    top = max(len(columns) - 1, 0)
    columns = np.append(columns, 0)
    first = (columns[np.minimum(before + t8 - 1, top)] + 1 if t8 > 0
             else np.zeros(len(rows), dtype=int))
    last = np.where(counts >= t8 + 4, columns[np.minimum(before + t8 + 3, top)], lengths)
    return counts, starts + first, starts + last


def scan_frames(data, pos: int, room: int, n_values: int, n_orientation: int, t8: int,
                offsets: Optional[Offsets] = None) -> Optional[Frames]:
    """Find up to ``room`` complete data frames from ``pos`` (white space, then ``<frame``).

    Args:
        data: The buffer (bytes or bytearray).
        pos: Where to start; only white space may come before the first frame.
        room: Most frames to take.
        n_values: Values each ``<jointAngle>`` must hold.
        n_orientation: Values each ``<orientation>`` must hold (when ``t8 >= 0``).
        t8: Index of T8's first value in ``<orientation>``, or -1 when not needed.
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
    # first, no other start tag, white space before it.
    starts = np.concatenate([[0], ends[:-1] + 1])
    started = np.cumsum(is_start)
    good = is_start[starts] & (started[ends] - started[starts] == 0)
    good[1:] &= _white(raw, lt[ends[:-1]] + 8, lt[starts[1:]])
    n = _prefix(good)
    if n == 0:
        return None

    def tag_at(index, name):
        (value, mask), (rest, rest_mask) = _TAGS[name]
        return ((first[index] & mask) == value) & ((words[lt[index] + 8] & rest_mask) == rest)

    # Exactly one <jointAngle> per frame, its end tag the next tag.
    angles = np.flatnonzero(first[:ends[n - 1] + 1] == _TAGS['joint_angle'][0][0])
    angles = angles[tag_at(angles, 'joint_angle')]
    owner = np.searchsorted(starts[:n], angles, 'right') - 1
    per_frame = np.bincount(owner, minlength=n)[:n]
    good = per_frame == 1
    if t8 >= 0:
        good &= tag_at(starts[:n] + 1, 'orientation') & tag_at(starts[:n] + 2,
                                                               'orientation_end')
    n = _prefix(good)
    if n == 0:
        return None
    # The spans copied out (rows as long as the longest) must lie inside the buffer.
    spans = [(lt[starts[:n]], lt[starts[:n] + 1]), (lt[angles[:n]] + 12, lt[angles[:n] + 1])]
    if t8 >= 0:
        spans.append((lt[starts[:n] + 1] + 13, lt[starts[:n] + 2]))
    n = min(_fits(len(raw), a, b) for a, b in spans)
    with memoryview(data) as view:
        stamps = _frame_tags(data, view, spans[0][0][:n], spans[0][1][:n])
        n = len(stamps)
        if n == 0:
            return None
        angle_text, angle_at, counts = _joined_counts(view, spans[1][0][:n], spans[1][1][:n])
        good = counts == n_values
        good &= tag_at(angles[:n] + 1, 'joint_angle_end')
        quats = b''
        if t8 >= 0:
            starts, stops = spans[2][0][:n], spans[2][1][:n]
            spaces, lengths, counts = _row_spaces(raw, starts, stops)
            good &= counts == n_orientation
            columns = _t8_columns(spaces, lengths, n_orientation, t8)
            if columns is not None:
                first, last = starts + columns[0], starts + columns[1]
            else:
                _, first, last = _t8_spans(raw, starts, stops, t8)
            n = _prefix(good)
            cuts = zip(first[:n].tolist(), last[:n].tolist())
            quats = b' '.join([view[a:b] for a, b in cuts])
    n = _prefix(good)
    if n == 0:
        return None
    if n < len(angle_at):
        angle_text = angle_text[:int(angle_at[n]) - 1]
    stamps_ms, indices = map(list, zip(*stamps[:n]))
    return Frames(int(lt[ends[n - 1]]) + 8, n, angle_text, quats, stamps_ms, indices)
