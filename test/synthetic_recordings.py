"""Long synthetic recordings from a short one, for the report's benchmark and the MVNX tests.

:func:`repeat_mvnx` writes an MVNX file whose data frames are a real file's, repeated: the
header and calibration frames are copied once, then the data frames ``repeats`` times with
their ``time``, ``index`` and ``ms`` attributes shifted, so times keep increasing. It streams:
one copy of the source's bytes is held, whatever ``repeats`` is.
"""
import pathlib
import re

from dula_deba_ros.exceptions import InputFileError

_FRAME = re.compile(rb'<frame ([^>]*type="normal"[^>]*)>')
_ATTRIBUTE = re.compile(rb'\b(time|index|ms)="(-?\d+)"')


def repeat_mvnx(source, target, repeats: int) -> pathlib.Path:
    """Write ``target``: ``source``'s data frames ``repeats`` times, times shifted.

    Args:
        source: An MVNX file with data frames (``type="normal"``) and integer ``time``
            attributes in milliseconds.
        target: The file to write.
        repeats: Copies of the data frames (>= 1).

    Returns:
        ``target``.

    Raises:
        InputFileError: ``source`` has no data frames.
    """
    data = pathlib.Path(source).read_bytes()
    frames = list(_FRAME.finditer(data))
    end = data.rfind(b'</frames>')
    if not frames or end < 0:
        raise InputFileError(str(source), 'no data frames (type="normal") to repeat')
    first = data.rfind(b'<frame ', 0, frames[0].start() + 1)
    head, body, tail = data[:first], data[first:end], data[end:]
    times = [int(m.group(2)) for f in frames for m in _ATTRIBUTE.finditer(f.group(1))
             if m.group(1) == b'time']
    # One period past the last frame, so the copies join at the source's own rate.
    span_ms = times[-1] - times[0] + (times[-1] - times[0]) / max(len(times) - 1, 1)
    with open(target, 'wb') as out:
        out.write(head)
        for r in range(int(repeats)):
            shift = {b'time': round(r * span_ms), b'ms': round(r * span_ms),
                     b'index': r * len(frames)}

            def shifted(match, shift=shift):
                tag = _ATTRIBUTE.sub(
                    lambda m: b'%s="%d"' % (m.group(1), int(m.group(2)) + shift[m.group(1)]),
                    match.group(1))
                return b'<frame ' + tag + b'>'

            out.write(body if r == 0 else _FRAME.sub(shifted, body))
        out.write(tail)
    return pathlib.Path(target)
