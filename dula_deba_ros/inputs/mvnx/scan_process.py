"""The MVNX byte scanner in a child process, so that scanning and parsing numbers overlap.

Scanning a frame (finding its tags, slicing its texts) and parsing its numbers (array maths)
take about the same time. :func:`scanned_in_child` runs
:func:`~dula_deba_ros.inputs.mvnx.scan.scan_texts` in a child process that sends each block of
texts (a few hundred kB) over a queue of at most ``depth`` blocks; the caller parses them
(:func:`~dula_deba_ros.inputs.mvnx.scan.parsed`). Where the scanner stops (the file departs from
the layout), the child sends why and the caller's ``_Unusual`` hands the file to the XML
reader as without the child. The child is forked where the platform allows (it uses no BLAS
and no torch, so fork's lost threads do not matter; it starts in milliseconds), and it stops
when its parent is gone or it is told to.
"""
import multiprocessing
import os
import signal
import sys
import traceback
from typing import Iterator, Optional

from dula_deba_ros.inputs import child_queue

from dula_deba_ros.inputs.mvnx import scan as mvnx_scan

from dula_deba_ros.inputs.mvnx import xml_reader as mvnx_xml

DEPTH = 2


def _context():
    """The fork start method on Linux (fast; the child needs no threads), else spawn."""
    if sys.platform.startswith('linux'):
        return multiprocessing.get_context('fork')
    return multiprocessing.get_context('spawn')


def _child(path: str, chunk_size: int, needs: mvnx_xml.Needs, progress: bool, blocks,
           parent: int, first_chunk_size=None):
    """Scan ``path`` onto ``blocks``; then ``('done',)``, ``('unusual', why)`` or an error."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked parent's handler is not ours
    try:
        for texts in mvnx_scan.scan_texts(path, chunk_size, needs, progress, first_chunk_size):
            if not child_queue.put(blocks, ('texts', texts), parent):
                break
        else:
            child_queue.put(blocks, ('done',), parent)
    except mvnx_scan._Unusual as why:
        child_queue.put(blocks, ('unusual', str(why)), parent)
    except BaseException as error:  # noqa: B902  (every failure goes to the parent)
        child_queue.put(blocks, ('error', ''.join(traceback.format_exception(error))), parent)
    child_queue.close(blocks, parent)


def scanned_in_child(path: str, chunk_size: int, needs: mvnx_xml.Needs, progress: bool, *,
                     depth: int = DEPTH,
                     first_chunk_size: Optional[int] = None) -> Iterator[mvnx_scan.Texts]:
    """The blocks of :func:`~dula_deba_ros.inputs.mvnx.scan.scan_texts`, scanned in a child.

    Raises:
        _Unusual: Where the scanner stopped, after the blocks before it.
        RuntimeError: The child failed otherwise or died.
    """
    context = _context()
    blocks = context.Queue(maxsize=max(1, int(depth)))
    child = context.Process(target=_child, name='dula-deba-mvnx-scan', daemon=True,
                            args=(path, chunk_size, needs, progress, blocks, os.getpid(),
                                  first_chunk_size))
    try:
        child.start()
        for item in child_queue.received(blocks, child, 'the MVNX scanner'):
            if item[0] == 'texts':
                yield item[1]
            elif item[0] == 'done':
                break
            elif item[0] == 'unusual':
                raise mvnx_scan._Unusual(item[1])
            else:
                raise RuntimeError(f'the MVNX scanner failed:\n{item[1]}')
        child.join()
    finally:
        child_queue.stop(blocks, child)
