"""Read a recording in a worker process while the report scores the chunks already read.

Parsing (the MVNX byte scanner, bag decoding, CSV cells) is Python work that holds the GIL, so
a thread would not overlap it with the scoring. :func:`prefetched` runs
:func:`~dula_deba_ros.inputs.sources.iter_recording` in a child process (``spawn``: the
parent has torch loaded, which must not be forked) that puts each chunk on a queue of at most
``depth`` chunks, so memory stays bounded by a few chunks, and yields them in the parent.

For MVNX files the worker finds the frames and parses their numbers
(:func:`~dula_deba_ros.inputs.sources.mvnx_blocks`) and sends the blocks as read; the
mapping to canonical joints (:func:`~dula_deba_ros.inputs.sources.mvnx_recording_chunk`,
rotation maths) is done in the consumer's process, beside the scoring, which splits the work
about evenly between the two processes (a third, scanning apart, made three share two cores,
and was slower).

The child sends what went wrong as data: an :class:`~dula_deba_ros.exceptions.InputFileError`
(or a group of them) is rebuilt in the parent with the same message, after the chunks read
before it, as the in-process reader raises it; a :class:`~dula_deba_ros.exceptions.ConfigError`
likewise; anything else becomes a ``RuntimeError`` with the child's traceback. The child
ignores SIGINT (Ctrl-C reaches the whole process group): the parent stops it when the
consumer stops early, fails or is interrupted.
"""
import logging
import multiprocessing
import os
import signal
import threading
import traceback
from typing import Iterator, Optional

from dula_deba_ros.exceptions import ConfigError, InputFileError, InputFileErrorGroup
from dula_deba_ros.inputs import child_queue

_LOG = logging.getLogger(__name__)

# Chunks read ahead at most (each 4096 frames of 22 angles: about 0.7 MB).
DEPTH = 3
# Recordings at least this large (bytes; about 4,000 frames: below it starting the worker, about
# half a second, may cost more than it saves) are read in a worker by default.
WORKER_MIN_BYTES = {'mvnx': 32 << 20, 'bag': 4 << 20, 'csv': 1 << 20}
_DONE, _CHUNK, _BLOCK, _ERROR = 'done', 'chunk', 'block', 'error'


def _pack(error: BaseException) -> tuple:
    """An exception as plain data the queue can carry (InputFileError does not pickle)."""
    if isinstance(error, InputFileErrorGroup):
        return ('group', [_pack(e) for e in error.errors], error.total)
    if isinstance(error, InputFileError):
        return ('input', error.path, error.reason, error.row, error.column)
    if isinstance(error, ConfigError):
        return ('config', str(error))
    return ('other', ''.join(traceback.format_exception(error)))


def _unpack(packed: tuple) -> BaseException:
    """The exception :func:`_pack` describes."""
    kind = packed[0]
    if kind == 'group':
        return InputFileErrorGroup([_unpack(p) for p in packed[1]], total=packed[2])
    if kind == 'input':
        return InputFileError(packed[1], packed[2], row=packed[3], column=packed[4])
    if kind == 'config':
        return ConfigError(packed[1])
    return RuntimeError(f'the recording reader failed:\n{packed[1]}')


def _terminated(signum, frame):
    """SIGTERM in the child: unwind, so that the readers' own children are stopped too."""
    raise SystemExit(128 + signum)


def _work(path: str, options, kind: str, chunks: multiprocessing.Queue, parent: int):
    """The child: read the recording onto ``chunks``, then ``_DONE`` or ``_ERROR``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _terminated)
    from dula_deba_ros.inputs.sources import iter_recording, mvnx_blocks
    try:
        if kind == 'mvnx':  # the blocks as read; the consumer maps them (module docstring)
            items = ((_BLOCK, block) for block in mvnx_blocks(path, options))
        else:
            items = ((_CHUNK, chunk) for chunk in iter_recording(path, options, kind=kind))
        for item in items:
            if not child_queue.put(chunks, item, parent):
                break
        else:
            child_queue.put(chunks, (_DONE, None), parent)
    except SystemExit:
        chunks.cancel_join_thread()  # told to stop: nobody reads the rest
        raise
    except BaseException as error:  # noqa: B902  (every failure goes to the parent)
        child_queue.put(chunks, (_ERROR, _pack(error)), parent)
    child_queue.close(chunks, parent)


def use_worker(path, worker: Optional[bool], kind: str) -> bool:
    """Whether to read ``path`` in a worker: ``worker``, or by default for large recordings.

    Args:
        path: The recording (a file, or a bag directory: its files' sizes add up).
        worker: True or False to choose; None: when it has ``WORKER_MIN_BYTES[kind]``.
        kind: ``'mvnx'``, ``'bag'`` or ``'csv'``.
    """
    if worker is not None:
        return bool(worker)
    try:
        if os.path.isdir(path):
            size = sum(entry.stat().st_size for entry in os.scandir(path) if entry.is_file())
        else:
            size = os.path.getsize(path)
    except OSError:
        return False
    return size >= WORKER_MIN_BYTES.get(kind, WORKER_MIN_BYTES['mvnx'])


def prefetched(path, options, kind: str, *, depth: int = DEPTH) -> Iterator:
    """The chunks of :func:`~dula_deba_ros.inputs.sources.iter_recording`, read ahead.

    The worker starts at once (its start-up overlaps the caller's, e.g. loading the
    surrogates); the chunks come from the returned iterator.

    Args:
        path: The recording.
        options: Its :class:`~dula_deba_ros.inputs.sources.SourceOptions`.
        kind: ``'mvnx'``, ``'bag'`` or ``'csv'``.
        depth: Most chunks waiting in the queue.

    Returns:
        An iterator of the same chunks, in the same order, as the in-process reader. It
        raises as that reader (InputFileError after the chunks read before it, ConfigError),
        or RuntimeError where the worker failed otherwise or died. Its ``close()`` stops the
        worker, whether iterated or not.
    """
    context = multiprocessing.get_context('spawn')
    chunks = context.Queue(maxsize=max(1, int(depth)))
    # Not a daemon: it may start the MVNX scanner's process. It stops when told to or when
    # this process is gone.
    child = context.Process(target=_work, args=(str(path), options, kind, chunks, os.getpid()),
                            name='dula-deba-reader')
    # The child starts with SIGINT ignored (inherited through exec), so that a Ctrl-C while it
    # imports does not print its traceback; this process stops it.
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    try:
        child.start()
    except BaseException:  # noqa: B902  (interrupted while starting: no orphan left)
        if child.pid is not None:
            child.terminate()
            child.join()
        raise
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    return _Prefetched(child, chunks, options)


class _Prefetched:
    """Iterator over the child's chunks; :meth:`close` stops the child, iterated or not."""

    def __init__(self, child, chunks, options):
        self.child = child
        self.chunks = _received(child, chunks, options)

    def __iter__(self):
        return self

    def __next__(self):
        return next(self.chunks)

    def close(self):
        """Stop reading: end the iteration and the child."""
        self.chunks.close()
        if self.child.is_alive():
            self.child.terminate()
            self.child.join()


def _received(child, chunks, options) -> Iterator:
    """Yield the child's chunks; stop it on leaving early (error, close, interrupt)."""
    from dula_deba_ros.inputs.sources import mvnx_recording_chunk
    try:
        for tag, payload in child_queue.received(chunks, child, 'the recording reader'):
            if tag == _CHUNK:
                yield payload
            elif tag == _BLOCK:
                yield mvnx_recording_chunk(payload, options)
            elif tag == _DONE:
                break
            else:
                raise _unpack(payload)
        child.join()
    finally:
        child_queue.stop(chunks, child)
        _LOG.debug('reader process %s ended (exit code %s)', child.pid, child.exitcode)
