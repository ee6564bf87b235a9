"""Read a recording in a worker process while the report scores the chunks already read.

Parsing (the MVNX byte scanner, bag decoding, CSV cells) is Python work that holds the GIL, so
a thread would not overlap it with the scoring. :func:`prefetched` runs
:func:`~dula_deba_ros.inputs.sources.iter_recording` in a child process (``spawn``: the
parent has torch loaded, which must not be forked) that puts each chunk on a queue of at most
``depth`` chunks, so memory stays bounded by a few chunks, and yields them in the parent.

For MVNX files the worker finds the frames and parses their numbers
(:func:`~dula_deba_ros.inputs.sources.mvnx_blocks`) and sends the blocks as read; the
mapping to canonical joints (:func:`~dula_deba_ros.inputs.sources.mvnx_recording_chunk`) is
done in the consumer's process, beside the scoring, which splits the work about evenly
between the two processes (``docs/speed.md``).

Errors cross as what they are: the child sends the exception itself (the package's errors
pickle with their context, :mod:`~dula_deba_ros.exceptions`), after the chunks read before
it, and the parent raises it as the in-process reader would; an exception that does not
pickle becomes a ``RuntimeError`` with the child's traceback. The child ignores SIGINT
(Ctrl-C reaches the whole process group): the parent stops it when the consumer stops
early, fails or is interrupted, and the child stops when its parent is gone.
"""
import logging
import multiprocessing
import os
import pickle
import queue
import signal
import threading
import traceback
from typing import Iterator, Optional

_LOG = logging.getLogger(__name__)

# Chunks read ahead at most (each 4096 frames of 22 angles: about 0.7 MB).
DEPTH = 3
# Recordings at least this large (bytes; about 4,000 frames: below it starting the worker, about
# half a second, may cost more than it saves) are read in a worker by default.
WORKER_MIN_BYTES = {'mvnx': 32 << 20, 'bag': 4 << 20, 'csv': 1 << 20}
# How long either side waits before checking that the other is still there, seconds.
POLL_S = 1.0
_DONE, _CHUNK, _BLOCK, _ERROR = 'done', 'chunk', 'block', 'error'


def _sendable(error: BaseException) -> BaseException:
    """``error`` if it pickles, else a RuntimeError with its traceback."""
    try:
        pickle.dumps(error)
        return error
    except Exception:  # noqa: B902  (any pickling failure: send the text instead)
        return RuntimeError('the recording reader failed:\n'
                            + ''.join(traceback.format_exception(error)))


def _terminated(signum, frame):
    """SIGTERM in the child: unwind, so that its files are closed."""
    raise SystemExit(128 + signum)


def _put(items, item, parent: int) -> bool:
    """Put ``item`` on the queue (child side); False when the parent has gone meanwhile."""
    while True:
        try:
            items.put(item, timeout=POLL_S)
            return True
        except queue.Full:
            if os.getppid() != parent:
                return False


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
            if not _put(chunks, item, parent):
                break
        else:
            _put(chunks, (_DONE, None), parent)
    except SystemExit:
        chunks.cancel_join_thread()  # told to stop: nobody reads the rest
        raise
    except BaseException as error:  # noqa: B902  (every failure goes to the parent)
        _put(chunks, (_ERROR, _sendable(error)), parent)
    chunks.close()
    if os.getppid() == parent:
        chunks.join_thread()  # the last items reach the parent
    else:
        chunks.cancel_join_thread()  # nobody reads them: exit without flushing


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
        raises what that reader raises (InputFileError after the chunks read before it,
        ConfigError, ...), or RuntimeError where the worker died. Its ``close()`` stops the
        worker, whether iterated or not.
    """
    context = multiprocessing.get_context('spawn')
    chunks = context.Queue(maxsize=max(1, int(depth)))
    child = context.Process(target=_work, args=(str(path), options, kind, chunks, os.getpid()),
                            name='dula-deba-reader', daemon=True)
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
    """Iterator over the child's chunks; :meth:`close` stops the child, iterated or not.

    Attributes:
        child: The worker process.
        received: Items received from it so far (chunks or blocks).
    """

    def __init__(self, child, chunks, options):
        self.child, self.received = child, 0
        self.chunks = self._received(chunks, options)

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

    def _received(self, chunks, options) -> Iterator:
        """Yield the child's chunks; stop it on leaving early (error, close, interrupt)."""
        from dula_deba_ros.inputs.sources import mvnx_recording_chunk
        child = self.child
        try:
            while True:
                try:
                    tag, payload = chunks.get(timeout=POLL_S)
                except queue.Empty:
                    if not child.is_alive():
                        raise RuntimeError(f'the recording reader died (exit code '
                                           f'{child.exitcode})') from None
                    continue
                if tag == _DONE:
                    break
                if tag == _ERROR:
                    raise payload
                self.received += 1
                yield payload if tag == _CHUNK else mvnx_recording_chunk(payload, options)
            child.join()
        finally:
            if child.is_alive():
                child.terminate()
                child.join()
            chunks.close()
            chunks.cancel_join_thread()
            _LOG.debug('reader process %s ended (exit code %s)', child.pid, child.exitcode)
