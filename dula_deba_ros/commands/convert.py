"""``dula-deba convert``: convert an Xsens MVNX recording to a ROS 2 bag of human joint states.

Each data frame becomes one ``sensor_msgs/msg/JointState`` on ``human/joint_states``: the 22
canonical joint names, positions in radians (the MVNX reader's mapping,
:mod:`dula_deba_ros.inputs.mvnx.reader`), header stamp and bag time equal. Stamps are the
recording's:
its start (MVNX 4 ``recDateMSecsSinceEpoch``, else the first data frame's ``ms`` when that is
a Unix time) plus each frame's ``time``; ``--stamps zero`` starts at 0 instead. The recording
is streamed; a failed conversion leaves no bag behind.

A ROS 2 bag is a folder: ``out.mcap`` makes the folder ``out`` holding ``out.mcap`` and
``metadata.yaml`` (``ros2 bag play out``); ``.db3`` selects sqlite3 storage the same way.
"""
import argparse
from dataclasses import dataclass
import pathlib
import shutil
import sys
from typing import Iterator, Optional
from xml.etree import ElementTree

from dula_deba_ros.commands import PROG
from dula_deba_ros.exceptions import ConfigError, InputFileError

STAMPS = ('recording', 'zero')
SUFFIX_STORAGE = {'.mcap': 'mcap', '.db3': 'sqlite3'}
CHUNK_SIZE = 4096  # frames read at a time
# A first-frame ``ms`` above this (1973 in Unix milliseconds) is a wall-clock time.
_EPOCH_MS_MIN = 1e11


@dataclass(frozen=True)
class ConvertResult:
    """What :func:`convert_mvnx` wrote.

    Attributes:
        bag: The bag folder.
        frames: Messages written, one per data frame.
        start_ns: Stamp of the first message, nanoseconds.
        storage: ``'mcap'`` or ``'sqlite3'``.
    """

    bag: pathlib.Path
    frames: int
    start_ns: int
    storage: str


def recording_start_ns(path) -> int:
    """Return an MVNX recording's start as Unix nanoseconds, or 0 when the file has none.

    MVNX 4 gives ``recDateMSecsSinceEpoch`` on ``<subject>``; MVNX 3 writes Unix milliseconds
    in each frame's ``ms`` (MVN 4.3: ``ms="1490374345320"``).
    """
    try:
        for event, elem in ElementTree.iterparse(str(path), events=('start',)):
            tag = elem.tag.rsplit('}', 1)[-1]
            if tag == 'subject' and elem.get('recDateMSecsSinceEpoch', '').isdigit():
                return int(elem.get('recDateMSecsSinceEpoch')) * 1_000_000
            if tag == 'frame' and elem.get('type', 'normal') == 'normal':
                ms = elem.get('ms', '')
                return int(ms) * 1_000_000 if ms.isdigit() and int(ms) > _EPOCH_MS_MIN else 0
    except ElementTree.ParseError:
        return 0  # the streaming reader reports the error, with its frame
    except OSError as error:
        raise InputFileError(str(path), f'cannot open: {error.strerror}') from None
    return 0


def _messages(chunks: Iterator, start_ns: int, topic: str, frame_id: str, counter: list):
    """Yield one JointState ``(topic, stamp_ns, type, msg)`` per frame of MVNX chunks."""
    import numpy as np

    from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
    from dula_deba_ros.inputs.bags.files import JOINT_STATE, joint_state
    names = list(CANONICAL_JOINTS)
    for chunk in chunks:
        stamps_ns = start_ns + np.round(chunk.time_s * 1e9).astype(np.int64)
        for stamp_ns, row in zip(stamps_ns.tolist(), np.deg2rad(chunk.angles_deg)):
            yield topic, stamp_ns, JOINT_STATE, joint_state(stamp_ns, names, row, frame_id)
            counter[0] += 1


def convert_mvnx(mvnx, output, *, storage: Optional[str] = None,
                 topic: str = 'human/joint_states', stamps: str = 'recording',
                 frame_id: str = '', progress: bool = False, trunk_reference: str = 'vertical',
                 shoulder_reference: str = 'trunk') -> ConvertResult:
    """Convert an MVNX recording to a bag of ``sensor_msgs/msg/JointState``.

    Args:
        mvnx: The ``.mvnx`` file.
        output: The bag folder, or a ``.mcap``/``.db3`` name (module docstring).
        storage: ``'mcap'`` or ``'sqlite3'``; default from the suffix, else mcap.
        topic: The topic.
        stamps: ``'recording'`` (the recording's wall-clock start, else 0) or ``'zero'``.
        frame_id: The header frame_id.
        progress: Show a tqdm bar on stderr.
        trunk_reference: ``'vertical'`` or ``'pelvis'`` (see the MVNX reader).
        shoulder_reference: ``'trunk'`` or ``'shoulder_segment'``.

    Returns:
        The bag written.

    Raises:
        InputFileError: The MVNX file is missing, malformed or truncated (no bag is left).
        ConfigError: A bad option.
        FileExistsError: The bag folder exists.
    """
    from dula_deba_ros.inputs.bags.files import write_messages
    from dula_deba_ros.inputs.mvnx.reader import iter_mvnx_frames
    if stamps not in STAMPS:
        raise ConfigError(f'stamps {stamps!r} is not one of {STAMPS}')
    bag = pathlib.Path(output)
    if bag.suffix.lower() in SUFFIX_STORAGE:
        bag, storage = bag.with_suffix(''), storage or SUFFIX_STORAGE[bag.suffix.lower()]
    storage = storage or 'mcap'
    if bag.exists():
        raise FileExistsError(f'{bag}: exists already; not overwriting a bag')
    start_ns = recording_start_ns(mvnx) if stamps == 'recording' else 0
    chunks = iter_mvnx_frames(mvnx, CHUNK_SIZE, trunk_reference=trunk_reference,
                              shoulder_reference=shoulder_reference, progress=progress)
    counter = [0]
    try:
        write_messages(bag, _messages(chunks, start_ns, topic, frame_id, counter),
                       storage=storage)
    except BaseException:
        shutil.rmtree(bag, ignore_errors=True)
        raise
    if counter[0] == 0:
        shutil.rmtree(bag, ignore_errors=True)
        raise InputFileError(str(mvnx), 'no data frames (type="normal") in <frames>')
    return ConvertResult(bag=bag, frames=counter[0], start_ns=start_ns, storage=storage)


EPILOG = f"""\
example:
  {PROG} convert kicking-003.mvnx out/kicking.mcap
  ros2 bag info out/kicking

exit status: 0 written; 2 bad input (the message names the frame or element; no bag is left);
1 output not written (e.g. the bag exists); 130 interrupted."""


def add_arguments(parser: argparse.ArgumentParser):
    """Add the ``convert`` options to ``parser``."""
    parser.add_argument('mvnx', metavar='RECORDING.mvnx', help='the Xsens MVNX file')
    parser.add_argument('output', metavar='OUT', help='the bag: OUT.mcap, OUT.db3 or a folder')
    parser.add_argument('--storage', choices=sorted(SUFFIX_STORAGE.values()),
                        help='bag storage (default: from the suffix, else mcap)')
    parser.add_argument('--topic', default='human/joint_states',
                        help='topic (default: human/joint_states)')
    parser.add_argument('--stamps', choices=STAMPS, default='recording',
                        help="'recording': the recording's own wall-clock times (default); "
                             "'zero': from 0")
    parser.add_argument('--frame-id', default='', help="header frame_id (default: '')")
    parser.add_argument('--trunk-reference', choices=('vertical', 'pelvis'), default='vertical',
                        help='trunk angles vs gravity (default) or vs the pelvis')
    parser.add_argument('--shoulder-reference', choices=('trunk', 'shoulder_segment'),
                        default='trunk', help='humerus vs the trunk (default) or the MVN '
                                              'shoulder segment')
    parser.add_argument('--progress', action=argparse.BooleanOptionalAction, default=None,
                        help='progress bar on stderr (default: when stderr is a terminal)')


def run(args: argparse.Namespace) -> int:
    """Run ``dula-deba convert``; return the exit status."""
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    result = convert_mvnx(args.mvnx, args.output, storage=args.storage, topic=args.topic,
                          stamps=args.stamps, frame_id=args.frame_id, progress=progress,
                          trunk_reference=args.trunk_reference,
                          shoulder_reference=args.shoulder_reference)
    print(f'{PROG}: {result.frames} joint states on {args.topic} ({result.storage}), first '
          f'stamp {result.start_ns / 1e9:.3f} s', file=sys.stderr)
    print(result.bag)
    return 0
