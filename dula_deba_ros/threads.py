"""Thread counts of the compute libraries: the one place that sets them.

Used by the report (``dula-deba report --threads``) and by every node process
(:func:`dula_deba_ros.nodes.runner.run_nodes` with ``one_math_thread``), so it lives below
both ``report/`` and ``nodes/``.

DULA runs through numpy (:class:`~dula_deba_ros.surrogates.fast.NumpyNet`), DEBA through
torch. OpenBLAS starts one thread per core for every matrix product; on a shared or busy
machine those threads wait for each other, and a product of a few hundred rows took 35 times
as long with two threads as with one (measured on a 2-core machine running two trainings).
numpy reads ``OPENBLAS_NUM_THREADS`` only when it loads, long before a subcommand runs, so
:func:`limited_threads` sets the loaded OpenBLAS through its C interface, where it can find it.
"""
import contextlib
import ctypes
import logging

_LOG = logging.getLogger(__name__)

# OpenBLAS's setter under its plain name and under the names of numpy's and scipy's builds.
_SETTERS = ('openblas_set_num_threads', 'scipy_openblas_set_num_threads64_',
            'scipy_openblas_set_num_threads', 'openblas_set_num_threads64_')


def _loaded_openblas() -> list:
    """Paths of the OpenBLAS libraries this process has loaded (Linux), else none."""
    try:
        with open('/proc/self/maps') as maps:
            return sorted({line.split()[-1] for line in maps if 'openblas' in line.lower()
                           and line.split()[-1].startswith('/')})
    except OSError:
        return []


def _openblas_functions() -> list:
    """``(set, get)`` C functions of each loaded OpenBLAS."""
    functions = []
    for path in _loaded_openblas():
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(library, name, None)
            getter = getattr(library, name.replace('_set_', '_get_'), None)
            if setter is not None and getter is not None:
                getter.restype = ctypes.c_int
                functions.append((setter, getter))
                break
    return functions


@contextlib.contextmanager
def limited_threads(threads: int):
    """Use ``threads`` threads in torch and every loaded OpenBLAS inside the block.

    The previous counts come back on leaving, so a caller in the same process (a test, a
    notebook) keeps its own. Where no OpenBLAS is found (macOS, Windows, numpy on another
    BLAS) only torch is set.

    Args:
        threads: Threads per library (>= 1).

    Yields:
        The number of OpenBLAS libraries set.
    """
    import numpy  # noqa: F401  (loads OpenBLAS, so that it can be found)
    import torch
    previous_torch = torch.get_num_threads()
    functions = _openblas_functions()
    previous = [getter() for _, getter in functions]
    torch.set_num_threads(threads)
    for setter, _ in functions:
        setter(ctypes.c_int(threads))
    _LOG.debug('torch and %d OpenBLAS libraries set to %d threads', len(functions), threads)
    try:
        yield len(functions)
    finally:
        torch.set_num_threads(previous_torch)
        for (setter, _), count in zip(functions, previous):
            setter(ctypes.c_int(count))
