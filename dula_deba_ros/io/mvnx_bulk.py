"""The MVNX byte scanner's fast path: every tag of a buffer of frames found in one array pass.

``bytes.find`` over a frame's 7-8 kB and a dozen calls per frame cost about 20 microseconds a
frame. Here one comparison over the buffer gives the offset of every ``<`` (about 26 a frame);
8-byte loads at those offsets name the tags the scanner needs (``<frame ``, ``</frame>``,
``<orientation>``, ``</orientation>``, ``<jointAngle>``, ``</jointAngle>``), and array
comparisons check the layout of all frames at once: frames one after another with only white
space between them, the start tag as Xsens writes it for data frames, ``<orientation>`` the
first child and exactly one ``<jointAngle>`` in each. The ``<jointAngle>`` and
``<orientation>`` texts are joined (one ``join`` of slices each) and the spaces of the joined
text found in one pass: where each separator is the space after the expected count, every
frame holds its count, and the spaces give T8's values. The start tags are copied out as rows
of a 2-D array (one fancy index over a strided view) and read with one ``findall``. Where
anything departs (calibration frames, other attributes, a comment, a missing element),
:func:`scan_frames` returns None and :mod:`~dula_deba_ros.io.mvnx_scan` reads that stretch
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
_TAG_BYTES = 512  # longest start tag (with the white space after it) read from the copies
# A frame's start tag, the white space after it and the NUL the copies are joined with.
_TAG_PIECE = re.compile(
    rb'<frame time="(\d+)" index="(\d*)" tc="[^"<&\0]*" ms="[^"<&\0]*" type="normal">'
    rb'[ \t\r\n]*\0')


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
    at = starts[:, None] + np.arange(_GAP)
    inside = np.arange(_GAP) < gaps[:, None]
    white = np.all(_WHITE[raw[np.minimum(at, len(raw) - 1)]] | ~inside, axis=1)
    return white & (gaps >= 0) & (gaps <= _GAP)


def _prefix(good: np.ndarray) -> int:
    """Length of the leading run of True."""
    bad = np.flatnonzero(~good)
    return int(bad[0]) if len(bad) else len(good)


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
    windows = np.lib.stride_tricks.as_strided(raw, (len(raw) - width + 1, width), (1, 1))
    return windows[starts], lengths


def _space_columns(rows: np.ndarray, lengths: np.ndarray):
    """Columns of the spaces in the rows' spans, row by row, and the spaces of each row."""
    at = np.flatnonzero(rows == 32)
    row, column = np.divmod(at, rows.shape[1])
    inside = column < lengths[row]
    return column[inside], np.bincount(row[inside], minlength=len(rows))


def _joined(rows: np.ndarray, lengths: np.ndarray, separator: int) -> bytes:
    """The rows' spans, one ``separator`` byte between each two."""
    n, width = rows.shape
    if n == 0:
        return b''
    out = np.empty((n, width + 1), dtype=np.uint8)
    out[:, :width] = rows
    out[np.arange(n), lengths] = separator
    return out[np.arange(width + 1) <= lengths[:, None]].tobytes()[:-1]


def _frame_tags(data, raw: np.ndarray, starts: np.ndarray, stops: np.ndarray) -> list:
    """(time, index) of the leading frames whose start tag Xsens wrote, white space after it.

    ``starts``, ``stops``: each frame's ``<`` and its first child's. All tags are copied
    out and read with one ``findall``; where one departs, tag by tag up to it.
    """
    if len(starts) == 0:
        return []
    if int((stops - starts).max()) <= _TAG_BYTES:
        found = _TAG_PIECE.findall(_joined(*_rows(raw, starts, stops), 0) + b'\0')
        if len(found) == len(starts):  # each match is one whole copy (only they hold NUL)
            return found
    found = []
    for at, stop in zip(starts.tolist(), stops.tolist()):
        tag = FRAME_TAG.match(data, at)
        if tag is None or data[tag.end():stop].translate(None, b' \t\r\n'):
            break
        found.append(tag.groups())
    return found


def _joined_texts(data, starts: np.ndarray, stops: np.ndarray):
    """The spans of ``data`` joined by single spaces; each one's offset in it; its spaces."""
    text = b' '.join([data[a:b] for a, b in zip(starts.tolist(), stops.tolist())])
    lengths = stops - starts + 1
    spaces = np.flatnonzero(np.frombuffer(text, dtype=np.uint8) == 32)
    return text, np.cumsum(lengths) - lengths, spaces


def _counts(spaces: np.ndarray, offsets: np.ndarray, each: int, check_only: bool = False):
    """Spaces in each joined span (separators not counted), from :func:`_joined_texts`.

    Where every span has ``each``, one comparison shows it (each separator is the space after
    ``each`` more). Otherwise ``check_only``: None; else each span's count.
    """
    n = len(offsets)
    if len(spaces) == n * (each + 1) - 1 and np.array_equal(spaces[each::each + 1],
                                                            offsets[1:] - 1):
        return np.ones(n, dtype=bool) if check_only else np.full(n, each)
    if check_only:
        return None
    counts = np.bincount(np.searchsorted(offsets, spaces, 'right') - 1, minlength=n)
    counts[:-1] -= 1  # the separator after each span but the last
    return counts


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


def scan_frames(data, pos: int, room: int, n_values: int, n_orientation: int,
                t8: int) -> Optional[Frames]:
    """Find up to ``room`` complete data frames from ``pos`` (white space, then ``<frame``).

    Args:
        data: The buffer (bytes or bytearray).
        pos: Where to start; only white space may come before the first frame.
        room: Most frames to take.
        n_values: Values each ``<jointAngle>`` must hold.
        n_orientation: Values each ``<orientation>`` must hold (when ``t8 >= 0``).
        t8: Index of T8's first value in ``<orientation>``, or -1 when not needed.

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
    lt = np.flatnonzero(raw[pos:last + 8] == 60) + pos
    if len(lt) < 2 or not _white(raw, np.array([pos]), lt[:1])[0]:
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
    stamps = _frame_tags(data, raw, spans[0][0][:n], spans[0][1][:n])
    n = len(stamps)
    if n == 0:
        return None
    angle_text, angle_at, spaces = _joined_texts(data, spans[1][0][:n], spans[1][1][:n])
    good = _counts(spaces, angle_at, n_values) == n_values
    good &= tag_at(angles[:n] + 1, 'joint_angle_end')
    quats = b''
    if t8 >= 0:
        text, at, spaces = _joined_texts(data, spans[2][0][:n], spans[2][1][:n])
        regular = _counts(spaces, at, n_orientation, check_only=True)
        if regular is not None:
            good &= regular
            # Per text: its spaces, then the separator (or the end of the last).
            spaces = np.append(spaces, len(text)).reshape(n, n_orientation + 1)
            first = spaces[:, t8 - 1] + 1 if t8 > 0 else at
            last = spaces[:, t8 + 3]
        else:
            counts, first, last = _t8_spans(raw, spans[2][0][:n], spans[2][1][:n], t8)
            good &= counts == n_orientation
            text = data
        n = _prefix(good)
        quats = b' '.join([text[a:b] for a, b in zip(first[:n].tolist(), last[:n].tolist())])
    n = _prefix(good)
    if n == 0:
        return None
    if n < len(angle_at):
        angle_text = angle_text[:int(angle_at[n]) - 1]
    return Frames(int(lt[ends[n - 1]]) + 8, n, angle_text, quats,
                  [stamp for stamp, _ in stamps[:n]], [index for _, index in stamps[:n]])
