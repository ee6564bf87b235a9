"""The fast MVNX path: array rotations equal scipy's, array tag scan equals the frame loop."""
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_mvnx import KICKING
from test_mvnx_scan import assert_same, element_texts, read_both

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.mvnx import bulk as mvnx_bulk
from dula_deba_ros.inputs.mvnx import reader as mvnx
from dula_deba_ros.inputs.mvnx import scan as mvnx_scan
from dula_deba_ros.inputs.mvnx import xml_reader as mvnx_xml
from dula_deba_ros.inputs.mvnx.decimals import parse_micro_decimals
from dula_deba_ros.inputs.rotations import tilt_deg, zxy_angles_deg, zxy_matrices
from dula_deba_ros.report.synthetic import repeat_mvnx

NEEDS = mvnx.NEEDS


@pytest.fixture(scope='module')
def block():
    return next(mvnx_xml.iter_frame_blocks(KICKING, 4096, NEEDS))


def test_trunk_tilt_equals_scipy_on_the_recording(block):
    t8 = block.segment_quats_wxyz[:, block.header.segment_names.index('T8')]
    zyx = Rotation.from_quat(t8, scalar_first=True).as_euler('ZYX', degrees=True)
    pitch, roll = tilt_deg(t8)
    np.testing.assert_allclose(pitch, zyx[:, 1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(roll, zyx[:, 2], rtol=0, atol=1e-9)
    # Unnormalized quaternions are normalized first, as scipy does.
    np.testing.assert_allclose(tilt_deg(3 * t8)[0], pitch, rtol=0, atol=1e-9)


def test_euler_round_trip_and_scipy_matrices():
    rng = np.random.default_rng(0)
    zxy = rng.uniform([-180, -89, -180], [180, 89, 180], (2000, 3))
    matrices = zxy_matrices(zxy)
    expected = Rotation.from_euler('ZXY', zxy, degrees=True).as_matrix()
    np.testing.assert_allclose(matrices, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zxy_angles_deg(matrices), zxy, rtol=0, atol=1e-9)


def test_micro_decimals_equal_float_or_refuse():
    rng = np.random.default_rng(4)
    tokens = [f'{v:f}' for v in rng.normal(0, 200, 5000)]
    tokens += ['-0.000000', '0.000001', '12345678.123456', '-99999999.999999']
    values = parse_micro_decimals(' '.join(tokens).encode())
    expected = np.array([float(t) for t in tokens])
    np.testing.assert_array_equal(values, expected)
    np.testing.assert_array_equal(np.signbit(values), np.signbit(expected))
    for bad in (b'1.5', b'1.1234567', b'.123456', b'1-.000000', b'1.000000  2.000000',
                b'123456789.000000', b'1.000000 2', b'1.000000.000000', b'', b'-1.00000x',
                b'1.000000 -.000000', b'1.000000 2.0000000'):
        assert parse_micro_decimals(bad) is None, bad


# What parse_micro_decimals reads: '%f' tokens of 1-8 integer digits, single spaces between.
MICRO_TEXT = re.compile(rb'-?[0-9]{1,8}\.[0-9]{6}(?: -?[0-9]{1,8}\.[0-9]{6})*')
# Replacement bytes: the ones a token has, and ones a check could let pass (near '.', '0'-'9',
# ' ' or '-' in value, or those with the highest bit set).
SPOILERS = b'0123456789.- +,/:;e\t\x00\x10\x1e\x7f\x80\xae\xb0\xb9\xff'


def expected_micro(text):
    """The rule: float of each token if every token is in the form, else None."""
    if not MICRO_TEXT.fullmatch(text):
        return None
    return np.array([float(t) for t in text.split(b' ')])


def assert_micro_as_rule(text):
    values, expected = parse_micro_decimals(text), expected_micro(text)
    if expected is None:
        assert values is None, text
    else:
        assert values is not None, text
        assert values.dtype == np.float64 and values.tobytes() == expected.tobytes(), text


def random_micro_tokens(rng, count):
    """Tokens of 1-8 integer digits (some with leading zeros), either sign, 6 fraction digits."""
    digits = rng.integers(1, 9, count)
    tokens = []
    for k, negative in zip(digits, rng.random(count) < 0.5):
        whole = ''.join(map(str, rng.integers(0, 10, k)))
        if rng.random() < 0.8:
            whole = str(int(whole))  # as %f writes it
        fraction = ''.join(map(str, rng.integers(0, 10, 6)))
        tokens.append(f"{'-' if negative else ''}{whole}.{fraction}".encode())
    return tokens


def test_micro_decimals_every_digit_count_and_single_byte_spoils():
    rng = np.random.default_rng(11)
    tokens = random_micro_tokens(rng, 30_000) + [
        b'-0.000000', b'0.000000', b'-99999999.999999', b'99999999.999999', b'00000000.000000',
        b'-12345678.000001', b'1.000000', b'-9.999999']
    tokens = [tokens[i] for i in rng.permutation(len(tokens))]
    text = b' '.join(tokens)
    values = parse_micro_decimals(text)
    expected = np.array([float(t) for t in tokens])
    assert values.tobytes() == expected.tobytes()  # bit for bit: -0.0 too
    assert {len(t.lstrip(b'-')) - 7 for t in tokens} == set(range(1, 9))
    # Every single-byte replacement, deletion and insertion in a short text.
    short = b'7.000000 -12345678.123456 0.000001 -1.500000 12.345678 -0.000000'
    for at in range(len(short) + 1):
        assert_micro_as_rule(short[:at] + short[at + 1:])
        for byte in SPOILERS:
            assert_micro_as_rule(short[:at] + bytes([byte]) + short[at:])
            assert_micro_as_rule(short[:at] + bytes([byte]) + short[at + 1:])
    # Random ones anywhere in longer texts, the long text's start and end among them.
    for trial in range(3000):
        start = 0 if trial % 10 == 0 else int(rng.integers(0, len(tokens) - 40))
        piece = bytearray(b' '.join(tokens[start:start + int(rng.integers(1, 40))]))
        at = int(rng.integers(0, len(piece)))
        byte = SPOILERS[int(rng.integers(0, len(SPOILERS)))]
        kind = trial % 3
        if kind == 0:
            piece[at] = byte
        elif kind == 1:
            piece.insert(at, byte)
        else:
            del piece[at]
        assert_micro_as_rule(bytes(piece))
    for bad in (b'', b' ', b'.', b'...', b'1.000000 ', b' 1.000000', b'1.000000 .', b'.123456',
                b'-.123456', b'.123456 1.000000', b'1.000000 -'):
        assert parse_micro_decimals(bad) is None, bad


def test_calibration_frames_between_copies_read_alike(tmp_path):
    """Calibration frames amid the data frames: the array pass stops and goes on after them.

    A repeated recording has them between the copies; the frame loop reads them.
    """
    path = tmp_path / 'x3.mvnx'
    repeat_mvnx(KICKING, path, 3)
    both = read_both(path, chunk_size=700)
    assert both['scan'][1] is None and sum(len(c.time_s) for c in both['scan'][0]) == 1620
    assert_same(both)


def test_array_pass_reads_the_real_frames():
    data = KICKING.read_bytes()
    first = data.index(b'<frame ', data.index(b'type="normal"') - 100)
    found = mvnx_bulk.scan_frames(data, first, 10_000, 91, 68)
    assert found.count == 540
    assert found.orientation == element_texts(data, first, 540, b'orientation')
    assert found.position == element_texts(data, first, 540, b'position')
    assert found.end == data.rindex(b'</frame>') + len(b'</frame>')
    assert found.stamps_ms[:2] == [b'0', b'4'] and found.indices[:2] == [b'0', b'1']
    seven = mvnx_bulk.scan_frames(data, first, 7, 91, 68)
    assert seven.count == 7 and found.orientation.startswith(seven.orientation + b' ')
    assert found.position.startswith(seven.position + b' ')
    assert seven.position.count(b' ') == 7 * 69 - 1
    # A different value count, or a calibration frame first: the frame loop's job.
    assert mvnx_bulk.scan_frames(data, first, 10, 91, 67) is None
    assert mvnx_bulk.scan_frames(data, first, 10, 90, 68) is None
    assert mvnx_bulk.scan_frames(data, data.index(b'<frame '), 10, 91, 68) is None


@pytest.mark.parametrize('tag, extra', [(b'</orientation>', b' '),
                                        (b'</orientation>', b' 1.000000'),
                                        (b'</position>', b' 1.000000'),
                                        (b'<position>', b'<!---->')])
def test_array_pass_stops_at_a_frame_that_departs(tag, extra):
    """The fifth frame spoilt: the array pass takes the four before it."""
    data = KICKING.read_bytes()
    first = data.index(b'<frame ', data.index(b'type="normal"') - 100)
    at = first
    for _ in range(5):
        at = data.index(tag, at + 1)
    spoilt = data[:at] + extra + data[at:]
    assert mvnx_bulk.scan_frames(spoilt, first, 10_000, 91, 68).count == 4


def test_numbers_parsed_in_small_pieces_read_alike(monkeypatch):
    monkeypatch.setattr(mvnx_scan, 'PARSE_BYTES', 1000)
    assert_same(read_both(KICKING, chunk_size=300))


@pytest.mark.parametrize('spoil', [None, 'truncate', 'values'])
def test_scanning_in_a_child_process_reads_alike(tmp_path, spoil):
    """Scanner in a child, numbers parsed here: the same chunks and errors as in one process."""
    data = KICKING.read_bytes()
    if spoil == 'truncate':
        data = data[:len(data) // 2]
    elif spoil == 'values':  # scanned, refused by the array parser, read by the XML reader
        at = data.index(b'<position>', len(data) // 3) + len(b'<position>')
        data = data[:at] + b'1e+03' + data[data.index(b' ', at):]
    path = tmp_path / 'rec.mvnx'
    path.write_bytes(data)
    both = {}
    for child in (False, True):
        chunks, message = [], None
        try:
            chunks.extend(mvnx.iter_mvnx_frames(path, 64, scan_process=child))
        except InputFileError as error:
            message = str(error)
        both[child] = chunks, message
    assert both[True][1] == both[False][1]
    assert (both[True][1] is None) == (spoil != 'truncate')
    assert len(both[True][0]) == len(both[False][0]) > 0
    for a, b in zip(both[True][0], both[False][0]):
        assert a.start == b.start
        np.testing.assert_array_equal(a.angles_deg, b.angles_deg)
        np.testing.assert_array_equal(a.frame_index, b.frame_index)
