"""The fast MVNX path: SWAR decimals equal float, scan used."""
import re

import numpy as np
import pytest
from synthetic_recordings import repeat_mvnx
from test_mvnx import KICKING
from test_mvnx_scan import assert_same, read_both

from dula_deba_ros.inputs.mvnx import reader as mvnx
from dula_deba_ros.inputs.mvnx import scan as mvnx_scan
from dula_deba_ros.inputs.mvnx import xml_reader as mvnx_xml
from dula_deba_ros.inputs.mvnx.decimals import parse_micro_decimals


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


def test_the_scanner_reads_the_real_file_itself(monkeypatch):
    """No block of the real file comes from the XML reader, and the XML reader is not opened.

    The scanner hands a file it cannot read to the XML reader with the same frames, so the
    equality tests alone cannot tell it from its fallback.
    """
    def refused(*args, **kwargs):
        raise AssertionError('the scanner handed the file to the XML reader')

    monkeypatch.setattr(mvnx_xml, 'iter_frame_blocks', refused)
    blocks = list(mvnx.iter_mvnx_blocks(KICKING, 100))
    assert {block.reader for block in blocks} == {'scan'}
    assert sum(len(block.time_s) for block in blocks) == 540
    chunks = list(mvnx.iter_mvnx_frames(KICKING, 4096))
    assert len(chunks) == 1 and chunks[0].angles_deg.shape == (540, 22)


def test_the_scanner_reads_on_after_calibration_frames(tmp_path, monkeypatch):
    """A repeated recording (calibration frames between the copies): scanned, not handed over."""
    path = tmp_path / 'x3.mvnx'
    repeat_mvnx(KICKING, path, 3)
    monkeypatch.setattr(mvnx_xml, 'iter_frame_blocks', None)  # a hand-over would fail
    blocks = list(mvnx.iter_mvnx_blocks(path, 700))
    assert {block.reader for block in blocks} == {'scan'}
    assert sum(len(block.time_s) for block in blocks) == 1620


@pytest.mark.parametrize('spoil', [b'1e+03', b'1.5'])
def test_values_in_another_format_go_to_the_xml_reader(tmp_path, spoil):
    """A value the SWAR parser refuses: the blocks from there on are the XML reader's."""
    data = KICKING.read_bytes()
    at = data.index(b'<position>', len(data) // 2) + len(b'<position>')
    path = tmp_path / 'rec.mvnx'
    path.write_bytes(data[:at] + spoil + data[data.index(b' ', at):])
    both = read_both(path, chunk_size=64)
    assert_same(both)
    blocks = list(mvnx.iter_mvnx_blocks(path, 64))
    readers = [block.reader for block in blocks]
    assert readers[0] == 'scan' and readers[-1] == 'xml'
    assert readers == sorted(readers, key=('scan', 'xml').index)


def test_read_buffer_smaller_than_a_frame_reads_alike(monkeypatch):
    """Frames cut across many reads of the file: the same blocks, all scanned."""
    monkeypatch.setattr(mvnx_scan, 'READ_BYTES', 1000)
    both = read_both(KICKING, chunk_size=300)
    assert_same(both)
    assert {block.reader for block in mvnx.iter_mvnx_blocks(KICKING, 300)} == {'scan'}
