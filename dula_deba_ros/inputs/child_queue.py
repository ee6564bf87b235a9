"""A queue from a reader in a child process to its parent, as both readers' processes use it.

The child puts items while its parent lives (:func:`put`) and at its end flushes them to a
living parent or drops them (:func:`close`); the parent takes them while the child lives
(:func:`received`) and, however it leaves, stops the child (:func:`stop`).
:mod:`~dula_deba_ros.inputs.mvnx.scan_process` and :mod:`~dula_deba_ros.inputs.prefetch` send
their own items over it.
"""
import os
import queue
from typing import Iterator

# How long either side waits before checking that the other is still there, seconds.
POLL_S = 1.0


def put(items, item, parent: int) -> bool:
    """Put ``item`` on the queue (child side); False when the parent has gone meanwhile."""
    while True:
        try:
            items.put(item, timeout=POLL_S)
            return True
        except queue.Full:
            if os.getppid() != parent:
                return False


def close(items, parent: int):
    """End the child's side: the last items reach a living parent, else are dropped."""
    items.close()
    if os.getppid() == parent:
        items.join_thread()
    else:
        items.cancel_join_thread()  # nobody reads them: exit without flushing


def received(items, child, what: str) -> Iterator:
    """Yield the queue's items (parent side) while ``child`` lives.

    Raises:
        RuntimeError: The child died with nothing left on the queue (``what`` names it).
    """
    while True:
        try:
            yield items.get(timeout=POLL_S)
        except queue.Empty:
            if not child.is_alive():
                raise RuntimeError(f'{what} died (exit code {child.exitcode})') from None


def stop(items, child):
    """End the parent's side: the child stopped if still running, the queue closed."""
    if child.is_alive():
        child.terminate()
        child.join()
    items.close()
    items.cancel_join_thread()
