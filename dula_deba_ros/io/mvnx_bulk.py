"""The MVNX byte scanner's fast path: every tag of a buffer of frames found in one array pass.

``bytes.find`` over a frame's 7-8 kB and a dozen calls per frame cost about 20 microseconds a
frame. Here one comparison over the buffer gives the offset of every ``<`` (about 26 a frame);
8-byte loads at those offsets name the tags the scanner needs (``<frame ``, ``</frame>``,
``<orientation>``, ``</orientation>``, ``<jointAngle>``, ``</jointAngle>``), and array
comparisons check the layout of all frames at once: frames one after another with only white
space between them, the start tag as Xsens writes it for data frames, ``<orientation>`` the
first child and exactly one ``<jointAngle>`` in each. Only slicing the texts out and counting
their values stays per frame. Where anything departs (calibration frames, other attributes, a
comment, a missing element), :func:`scan_frames` returns None and
:mod:`~dula_deba_ros.io.mvnx_scan` reads that stretch frame by frame, with its own checks.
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
_TOKEN_BYTES = 16  # bytes read per orientation value before T8's (more: the whole text)
_FRAME_BYTES = 16 << 10  # most bytes a frame is expected to take (longer: fewer per pass)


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
        joint_angles: Each frame's ``<jointAngle>`` text.
        t8: Each frame's T8 quaternion text (4 values), or empty when not needed.
        stamps_ms: Each frame's ``time`` attribute, as text.
        indices: Each frame's ``index`` attribute, as text (may be empty).
    """

    end: int
    joint_angles: list
    t8: list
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
    tags = []
    for at in lt[starts[:n]].tolist():
        tag = FRAME_TAG.match(data, at)
        if tag is None:
            break
        tags.append(tag)
    n = len(tags)
    if n == 0:
        return None
    at = lt[angles[:n]]
    texts = [data[a:b] for a, b in zip((at + 12).tolist(), lt[angles[:n] + 1].tolist())]
    counts = np.array([text.count(b' ') for text in texts])
    good = (counts == n_values) & tag_at(angles[:n] + 1, 'joint_angle_end')
    quats = []
    if t8 >= 0:
        child = starts[:n] + 1
        good &= _white(raw, np.array([tag.end() for tag in tags]), lt[child])
        spans = list(zip((lt[child] + 13).tolist(), lt[child + 1].tolist()))
        good &= np.array([data.count(b' ', a, b) for a, b in spans]) == n_orientation
        n = _prefix(good)
        # T8's values from the text's head (``_TOKEN_BYTES`` a value at most), else all of it.
        head = _TOKEN_BYTES * (t8 + 4)
        for a, b in spans[:n]:
            values = data[a:min(a + head, b)].split(b' ', t8 + 4)
            if len(values) <= t8 + 4:
                values = data[a:b].split(b' ', t8 + 4)
            quats.append(b' '.join(values[t8:t8 + 4]))
    n = _prefix(good)
    if n == 0:
        return None
    return Frames(int(lt[ends[n - 1]]) + 8, texts[:n], quats,
                  [tag.group(1) for tag in tags[:n]], [tag.group(2) for tag in tags[:n]])
