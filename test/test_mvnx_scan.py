"""The MVNX byte scanner reads what the XML reader reads, and fails where and as it fails."""
import numpy as np
import pytest
from test_mvnx import frame_xml, KICKING, write_mvnx

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_frames

FIELDS = ('start', 'time_s', 'frame_index', 'segment_positions_m', 'segment_quats_wxyz',
          'angles_deg')


def read_both(path, **kwargs):
    """Chunks and error message of each parser: {'scan': (chunks, message), 'xml': ...}."""
    out = {}
    for parser in ('scan', 'xml'):
        chunks, message = [], None
        try:
            for chunk in iter_mvnx_frames(path, parser=parser, **kwargs):
                chunks.append(chunk)
        except InputFileError as error:
            message = str(error)
        out[parser] = chunks, message
    return out


def assert_same(both):
    (scan, scan_error), (xml, xml_error) = both['scan'], both['xml']
    assert scan_error == xml_error
    assert len(scan) == len(xml)
    for a, b in zip(scan, xml):
        assert a.header == b.header
        for name in FIELDS:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize('kwargs', [
    {'chunk_size': 100}, {'chunk_size': 4096},
    {'chunk_size': 64, 'trunk_reference': 'pelvis', 'shoulder_reference': 'shoulder_segment'}])
def test_real_recording_reads_the_same(kwargs):
    """Both readers cut chunk_size blocks (the last shorter) with the same values."""
    both = read_both(KICKING, **kwargs)
    assert both['scan'][1] is None
    size = kwargs['chunk_size']
    assert [len(c.time_s) for c in both['scan'][0]] == [size] * (540 // size) + (
        [540 % size] if 540 % size else [])
    assert_same(both)


@pytest.mark.parametrize('fraction', [0.2, 0.5, 0.93, 0.99999])
def test_truncated_real_recording_fails_alike_after_the_same_frames(tmp_path, fraction):
    data = KICKING.read_bytes()
    path = tmp_path / 'cut.mvnx'
    path.write_bytes(data[:int(len(data) * fraction)])
    both = read_both(path, chunk_size=50)
    assert 'truncated XML' in both['scan'][1]
    assert_same(both)


@pytest.mark.parametrize('change', [
    (b'</position>', b'</positionX>', 300),
    (b'<position>', b'<position>abc ', 200),
    (b'</orientation>', b' 1.000000</orientation>', 150),
    (b'<position>', b'<velocity/><position>', 120),
    (b'type="normal"', b'type="normal" type="normal"', 100),
    (b'</frame>', b'</framez>', 250),
    (b'<orientation>', b'<!-- note --><orientation>', 10),
    (b'<frame ', b'<frame time="x" ', 400),
    (b'.', b'..', 539),
])
def test_bad_real_recording_fails_alike_after_the_same_frames(tmp_path, change):
    """One frame of the real file spoilt: the same good frames, then the same error."""
    old, new, frame = change
    data = KICKING.read_bytes()
    at = 0
    for _ in range(frame + 3):  # two calibration frames come first
        at = data.index(b'<frame ', at + 1)
    if old == b'.':  # inside the positions, which the scanner parses
        at = data.index(b'<position>', at)
    at = data.index(old, at)
    path = tmp_path / 'bad.mvnx'
    path.write_bytes(data[:at] + new + data[at + len(old):])
    assert_same(read_both(path, chunk_size=64))
    # Blocks of another size: the XML reader takes over at another place within a block.
    assert_same(read_both(path, chunk_size=256))


@pytest.mark.parametrize('frames, kwargs', [
    ([frame_xml(), frame_xml(position_text=' '.join(['0'] * 63))], {}),
    ([frame_xml(position_text='abc' + ' 0' * 68)], {}),
    ([frame_xml(orientation=False)], {}),
    ([frame_xml()], {'with_joints': False}),
    ([frame_xml({'RightHand': (0, 0, 0, 0)})], {}),
    ([frame_xml(), frame_xml(time='17'), frame_xml(time='33')], {'namespace': False}),
    ([], {}),
])
def test_synthetic_files_read_alike(tmp_path, frames, kwargs):
    """Version 4 layout, 9 and 12 decimals, bad values: the XML reader's frames and errors."""
    assert_same(read_both(write_mvnx(tmp_path / 'v4.mvnx', frames, **kwargs)))


def spoil(old, new, frame):
    """The real file with ``old`` replaced by ``new`` once, in data frame ``frame``."""
    data = KICKING.read_bytes()
    at = 0
    for _ in range(frame + 3):  # two calibration frames come first
        at = data.index(b'<frame ', at + 1)
    at = data.index(old, at)
    return data[:at] + new + data[at + len(old):]


def test_a_nul_after_a_frame_start_tag_fails_alike(tmp_path):
    """The array pass joins the start tags with NUL: a NUL of the file's own is not its case."""
    path = tmp_path / 'nul.mvnx'
    path.write_bytes(spoil(b'<orientation>', b'\0<orientation>', 10))
    both = read_both(path, chunk_size=64)
    assert both['xml'][1] is not None
    assert_same(both)


def test_long_orientation_values_read_alike(tmp_path):
    """A value far longer than Xsens writes: the frame loop's, the XML reader's values."""
    data = spoil(b'<orientation>-0.', b'<orientation>-0.' + b'0' * 400, 20)
    path = tmp_path / 'long.mvnx'
    path.write_bytes(data)
    both = read_both(path, chunk_size=64)
    assert both['scan'][1] is None and sum(len(c.time_s) for c in both['scan'][0]) == 540
    assert_same(both)
