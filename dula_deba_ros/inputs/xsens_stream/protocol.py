"""Datagrams of the MVN real-time network streaming protocol: parse and encode, no state.

Source: Xsens, "MVN real-time network streaming protocol specification", document MV0305P,
revision N (September 2018), sections 2.4-2.7 and 3.1. All numbers are big-endian.

Header (24 bytes, section 2.4.1): ``MXTP`` and a two-digit ASCII message type (``02``), sample
counter (u32), datagram counter (u8: index of the datagram within its sample, bit 0x80 set on
the sample's last one), number of items in this datagram (u8), time code (u32, milliseconds of
MVN's clock, which starts with the recording), character id (u8), numbers of body segments,
props and finger tracking segments (u8 each; MVN 2019 and later, else 0), 2 reserved bytes and
the payload size (u16: bytes after the header).

Payloads decoded here:

* type 02, pose quaternions (section 2.5.3): per segment the segment id (i32, from 1, see
  :data:`SEGMENT_LABELS`), its position x y z (f32) and orientation quaternion re i j k (f32),
  32 bytes, global frame z up. Positions are in metres: the Network Streamer sends metres
  ("position units are in meters"), whatever the spec's older section 2.5.6 says (cm).
  Body segments come first, then props and finger segments (section 2.5.1).
* type 20, joint angles (section 2.7.1): per joint the parent and child connection point ids
  (u32, ``256 * segment id + local point id``, section 2.5.10) and the rotation about x, y, z
  (f32, degrees), 20 bytes. A record is matched to an MVN joint by the pair of segments its
  connection ids name (:data:`JOINT_SEGMENTS`).

Every other message type is parsed as far as its header (so a receiver can count and skip it).
Every malformed datagram raises :class:`~dula_deba_ros.exceptions.StreamError` naming what was
wrong.
"""
from dataclasses import dataclass
import struct

import numpy as np

from dula_deba_ros.exceptions import StreamError
from dula_deba_ros.inputs import mvn_body
from dula_deba_ros.inputs.xsens_stream import DEFAULT_PORT  # noqa: F401 - re-exported

MAGIC = b'MXTP'
POSE_QUATERNION = '02'
JOINT_ANGLES = '20'
HEADER = struct.Struct('>4s2sIBBIBBBB2xH')
HEADER_SIZE = HEADER.size
LAST_DATAGRAM = 0x80
# Largest payload per datagram the encoder writes: a 1500-byte Ethernet MTU less the IP (20),
# UDP (8) and MXTP (24) headers.
MAX_PAYLOAD = 1448

# The 23 body segments by id (section 3.1: id = index + 1), labelled as in MVNX files.
SEGMENT_LABELS = mvn_body.SEGMENTS
NUM_SEGMENTS = len(SEGMENT_LABELS)
SEGMENT_ID = {label: index + 1 for index, label in enumerate(SEGMENT_LABELS)}
# The 22 MVN joints by the (parent, child) segments they connect, as in MVNX <joints>: the
# spine's, then each side's arm and leg (segment names without the side, but T8 and Pelvis).
_ARM_JOINTS = (('T4Shoulder', 'T8', 'Shoulder'), ('Shoulder', 'Shoulder', 'UpperArm'),
               ('Elbow', 'UpperArm', 'ForeArm'), ('Wrist', 'ForeArm', 'Hand'))
_LEG_JOINTS = (('Hip', 'Pelvis', 'UpperLeg'), ('Knee', 'UpperLeg', 'LowerLeg'),
               ('Ankle', 'LowerLeg', 'Foot'), ('BallFoot', 'Foot', 'Toe'))
JOINT_SEGMENTS = {
    'jL5S1': ('Pelvis', 'L5'), 'jL4L3': ('L5', 'L3'), 'jL1T12': ('L3', 'T12'),
    'jT9T8': ('T12', 'T8'), 'jT1C7': ('T8', 'Neck'), 'jC1Head': ('Neck', 'Head'),
    **{f'j{side}{joint}': (parent if parent in ('T8', 'Pelvis') else side + parent, side + child)
       for joints in (_ARM_JOINTS, _LEG_JOINTS) for side in ('Right', 'Left')
       for joint, parent, child in joints},
}
JOINT_NAMES = tuple(JOINT_SEGMENTS)
JOINT_BY_SEGMENT_IDS = {(SEGMENT_ID[parent], SEGMENT_ID[child]): name
                        for name, (parent, child) in JOINT_SEGMENTS.items()}

POSE_RECORD = np.dtype([('segment_id', '>i4'), ('position', '>f4', 3), ('quat', '>f4', 4)])
JOINT_RECORD = np.dtype([('parent', '>u4'), ('child', '>u4'), ('angles', '>f4', 3)])
RECORD_SIZES = {POSE_QUATERNION: POSE_RECORD.itemsize, JOINT_ANGLES: JOINT_RECORD.itemsize}
# A quaternion farther than this from unit norm is malformed (the spec: always normalized).
QUAT_NORM_TOLERANCE = 1e-2
_BODY_IDS = np.arange(1, NUM_SEGMENTS + 1)


@dataclass(frozen=True)
class Header:
    """The 24-byte header of one datagram (module docstring).

    Attributes:
        message_type: Two ASCII digits, e.g. ``'02'``.
        sample_counter: Sample number (u32), the same on every datagram of a sample.
        datagram_index: Index of this datagram within its sample (0..127).
        last: Whether this is the sample's last datagram (bit 0x80 of the datagram counter).
        item_count: Records in this datagram.
        time_code_ms: MVN's clock at the sample, milliseconds since the recording started.
        character_id: Which character (avatar) the data is of.
        body_segments: Body segments of the character (23; 0 before MVN 2019).
        props: Prop segments streamed (0-4).
        finger_segments: Finger tracking segments streamed (0 or 40).
        payload_size: Bytes after the header.
    """

    message_type: str
    sample_counter: int
    datagram_index: int
    last: bool
    item_count: int
    time_code_ms: int
    character_id: int
    body_segments: int
    props: int
    finger_segments: int
    payload_size: int


def parse_header(data) -> Header:
    """Parse and check the header of one datagram.

    Args:
        data: The UDP datagram (bytes-like), header and payload.

    Returns:
        The header; its payload size agrees with the datagram's length and, for the types
        decoded here, with its item count.

    Raises:
        StreamError: A short datagram, wrong magic, a message type that is not two digits, or a
            payload size that disagrees with the length or the item count.
    """
    if len(data) < HEADER_SIZE:
        raise StreamError(f'short datagram: {len(data)} bytes, the header alone is '
                          f'{HEADER_SIZE}')
    (magic, kind, sample, counter, items, time_code, character, body, props, fingers,
     payload) = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise StreamError(f'wrong magic {bytes(magic)!r}, expected {MAGIC!r}')
    if not kind.isdigit():
        raise StreamError(f'message type {bytes(kind)!r} is not two ASCII digits')
    kind = kind.decode('ascii')
    if payload != len(data) - HEADER_SIZE:
        raise StreamError(f'payload size {payload} in the header, but {len(data) - HEADER_SIZE}'
                          ' bytes follow it', message_type=kind, sample_counter=sample)
    size = RECORD_SIZES.get(kind)
    if size is not None and payload != items * size:
        raise StreamError(f'payload size {payload} disagrees with {items} items of {size} '
                          f'bytes ({items * size})', message_type=kind, sample_counter=sample)
    return Header(kind, sample, counter & 0x7F, bool(counter & LAST_DATAGRAM), items, time_code,
                  character, body, props, fingers, payload)


@dataclass(frozen=True)
class Pose:
    """The body segments of one type-02 sample, in segment-id order.

    Attributes:
        positions_m: Segment origins, shape (23, 3), metres, global frame z up.
        quats_wxyz: Segment orientations, shape (23, 4), quaternion re i j k.
    """

    positions_m: np.ndarray
    quats_wxyz: np.ndarray


def decode_pose(payload, header: Header) -> Pose:
    """Decode the joined payload of one type-02 sample (all its datagrams, in order).

    Args:
        payload: The records, ``n * 32`` bytes (datagrams :func:`parse_header` accepted hold
            whole records).
        header: A header of the sample (for the prop and finger counts and the error context).

    Returns:
        The 23 body segments; props and finger segments (ids above 23) are skipped.

    Raises:
        StreamError: A segment id that is no segment, a body segment twice or missing, or a
            position or quaternion that is NaN, infinite or (quaternion) not of unit norm.
    """
    context, highest = _sample(header)
    # One record is 8 big-endian words: the id (i32), then 7 floats (f32).
    ids = np.frombuffer(payload, dtype='>i4')[::8]
    floats = np.frombuffer(payload, dtype='>f4').reshape(-1, 8)
    if len(ids) == NUM_SEGMENTS and np.array_equal(ids, _BODY_IDS):
        values = floats[:, 1:].astype(np.float64)  # the usual case: the body, in id order
    else:
        values = floats[_body_rows(ids, highest, context), 1:].astype(np.float64)
    if not np.isfinite(values).all():
        index, column = (int(k[0]) for k in np.nonzero(~np.isfinite(values)))
        name = 'position' if column < 3 else 'quaternion'
        part = values[index, :3] if column < 3 else values[index, 3:]
        raise StreamError(f'{name} of segment {index + 1} ({SEGMENT_LABELS[index]}) is '
                          f'not finite: {part.tolist()}', **context)
    positions, quats = values[:, :3], values[:, 3:]
    norm_sq = np.einsum('ij,ij->i', quats, quats)
    off = np.abs(norm_sq - 1.0) > 2.0 * QUAT_NORM_TOLERANCE
    if off.any():
        index = int(np.flatnonzero(off)[0])
        raise StreamError(f'quaternion of segment {index + 1} ({SEGMENT_LABELS[index]}) has '
                          f'norm {np.sqrt(norm_sq[index]):.4g}, not 1', **context)
    return Pose(positions, quats)


def _sample(header: Header) -> tuple:
    """The error context of a sample's header, and the highest segment id it may name.

    Props (ids from 24) and finger segments follow the body (section 2.5.1, table 2).
    """
    return ({'message_type': header.message_type, 'sample_counter': header.sample_counter},
            NUM_SEGMENTS + 1 + header.props + header.finger_segments)


def _body_rows(ids: np.ndarray, highest: int, context: dict) -> np.ndarray:
    """Rows of the 23 body segments in id order, from records in any order, props and fingers."""
    bad = (ids < 1) | (ids > highest)
    if bad.any():
        raise StreamError(f'unknown segment id {int(ids[bad][0])} (segments are 1..'
                          f'{NUM_SEGMENTS}, props and fingers up to {highest})', **context)
    rows = np.flatnonzero(ids <= NUM_SEGMENTS)
    rows = rows[np.argsort(ids[rows], kind='stable')]
    seen = ids[rows]
    if len(rows) != NUM_SEGMENTS or not np.array_equal(seen, _BODY_IDS):
        twice = np.unique(seen[np.flatnonzero(np.diff(seen) == 0)])
        missing = np.setdiff1d(_BODY_IDS, seen)
        what = (f'segment id {int(twice[0])} ({SEGMENT_LABELS[twice[0] - 1]}) appears twice'
                if len(twice) else
                f'body segments missing: ids {[int(i) for i in missing]}')
        raise StreamError(what, **context)
    return rows


def decode_joint_angles(payload, header: Header) -> dict:
    """Decode the joined payload of one type-20 sample.

    Returns:
        MVN joint name to its (x, y, z) rotation, degrees, for the records whose segments an MVN
        joint connects (:data:`JOINT_SEGMENTS`); other records (MVN's ergonomic joints, say)
        are skipped.

    Raises:
        StreamError: A connection names a segment id outside 1..23 (or the props and finger
            segments), or an angle is not finite.
    """
    context, highest = _sample(header)
    records = np.frombuffer(payload, dtype=JOINT_RECORD)
    angles = {}
    for record in records:
        pair = (int(record['parent']) >> 8, int(record['child']) >> 8)
        for segment in pair:
            if not 1 <= segment <= highest:
                raise StreamError(f'joint connection names unknown segment id {segment} '
                                  f'(connection ids {int(record["parent"])}, '
                                  f'{int(record["child"])})', **context)
        values = record['angles'].astype(np.float64)
        if not np.isfinite(values).all():
            raise StreamError(f'joint angle of segments {pair} is not finite: '
                              f'{values.tolist()}', **context)
        name = JOINT_BY_SEGMENT_IDS.get(pair)
        if name is not None:
            angles[name] = values
    return angles


def encode_header(message_type: str, sample_counter: int, datagram_index: int, last: bool,
                  item_count: int, payload_size: int, *, time_code_ms: int = 0,
                  character_id: int = 0, body_segments: int = NUM_SEGMENTS, props: int = 0,
                  finger_segments: int = 0) -> bytes:
    """Return the 24 header bytes (module docstring); the arguments are the header's fields."""
    counter = (datagram_index & 0x7F) | (LAST_DATAGRAM if last else 0)
    return HEADER.pack(MAGIC, message_type.encode('ascii'), sample_counter & 0xFFFFFFFF,
                       counter, item_count, time_code_ms & 0xFFFFFFFF, character_id,
                       body_segments, props, finger_segments, payload_size)


def _split(message_type: str, records: np.ndarray, sample_counter: int, max_payload: int,
           **fields) -> list:
    """The datagrams of one sample: ``records`` cut into payloads of at most ``max_payload``."""
    per = max(1, max_payload // records.dtype.itemsize)
    parts = [records[start:start + per] for start in range(0, len(records), per)] or [records]
    if len(parts) > 0x7F:
        raise StreamError(f'{len(records)} records need {len(parts)} datagrams, at most 127')
    return [encode_header(message_type, sample_counter, index, index == len(parts) - 1,
                          len(part), part.nbytes, **fields) + part.tobytes()
            for index, part in enumerate(parts)]


def encode_pose(sample_counter: int, positions_m, quats_wxyz, *, segment_ids=None,
                max_payload: int = MAX_PAYLOAD, **fields) -> list:
    """Encode one type-02 sample as datagrams.

    Args:
        sample_counter: The sample's number.
        positions_m: Segment origins, shape (n, 3), metres.
        quats_wxyz: Segment orientations, shape (n, 4), re i j k.
        segment_ids: Shape (n,); default 1..n.
        max_payload: Largest payload of one datagram, bytes; more segments are split over
            several datagrams (the 23 body segments take 736 bytes).
        **fields: Further header fields of :func:`encode_header` (``time_code_ms``,
            ``character_id``, ...).

    Returns:
        The datagrams (bytes) of the sample, in order.
    """
    positions_m = np.asarray(positions_m, dtype=np.float64).reshape(-1, 3)
    records = np.zeros(len(positions_m), dtype=POSE_RECORD)
    records['segment_id'] = (np.arange(1, len(positions_m) + 1) if segment_ids is None
                             else segment_ids)
    records['position'] = positions_m
    records['quat'] = np.asarray(quats_wxyz, dtype=np.float64).reshape(-1, 4)
    return _split(POSE_QUATERNION, records, sample_counter, max_payload, **fields)


def encode_joint_angles(sample_counter: int, angles_deg: dict, *, point_ids=None,
                        max_payload: int = MAX_PAYLOAD, **fields) -> list:
    """Encode one type-20 sample as datagrams.

    Args:
        sample_counter: The sample's number.
        angles_deg: MVN joint name (:data:`JOINT_SEGMENTS`) to its (x, y, z), degrees.
        point_ids: Joint name to its (parent, child) local point ids; default 0 and 0 (a
            receiver matches joints by segment; MVN's own point ids are in its user manual).
        max_payload: Largest payload of one datagram, bytes.
        **fields: Further header fields of :func:`encode_header`.

    Returns:
        The datagrams (bytes) of the sample, in order.
    """
    records = np.zeros(len(angles_deg), dtype=JOINT_RECORD)
    for index, (name, values) in enumerate(angles_deg.items()):
        parent, child = JOINT_SEGMENTS[name]
        points = (point_ids or {}).get(name, (0, 0))
        records[index] = (256 * SEGMENT_ID[parent] + points[0],
                          256 * SEGMENT_ID[child] + points[1], values)
    return _split(JOINT_ANGLES, records, sample_counter, max_payload, **fields)
