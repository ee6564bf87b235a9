"""Coordinate-major 3-vectors: one code for one frame (floats) and for m frames (rows).

A vector is a tuple ``(x, y, z)`` whose components are floats (one frame) or arrays of shape
(m,) (m frames); a frame (a rotation matrix) is the tuple of its three column vectors, the
x, y and z axes. ``+``, ``-`` and ``*`` work on both kinds of component, so the geometry and
the anatomical angles are written once; the few functions that differ (square roots,
arctangents, clipping, checks) come from a :class:`Backend`: :data:`ROWS` (numpy, one pass over
m values an operation) or :data:`FLOATS` (``math``: a fraction of a microsecond an operation,
where numpy's call overhead on a one-frame array is a microsecond or more).

The two give the same bits: the arithmetic is the same IEEE operations in the same order, the
square root is correctly rounded in both, and the arctangents are numpy's in both.
"""
from dataclasses import dataclass
import math
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Backend:
    """The functions that differ between floats and numpy rows (NaN in, NaN out for each).

    Attributes:
        sqrt: As ``math.sqrt`` / ``numpy.sqrt`` (both correctly rounded: the same bits).
        atan2: numpy's arctangent for both (``math.atan2`` differs from it in the last bit in
            some 7 % of values); the angles themselves go through one ``numpy.arctan2`` call
            at the end (:func:`~dula_deba_ros.inputs.anatomy.angles_deg_array`).
        clip01: The value clipped to [0, 1].
        at_least: ``at_least(x, floor)``: the larger of the two.
        inv: ``1 / x``, infinite for 0 (so that ``0 * inv(0)`` is NaN, never an exception).
        div: ``a / b`` with numpy's rules for ``b = 0`` (NaN for ``0 / 0``, else infinite).
        where: ``where(condition, a, b)``.
        first_false: The index of the first False of a check (a bool or a bool row), or None
            where all hold.
    """

    sqrt: Callable
    atan2: Callable
    clip01: Callable
    at_least: Callable
    inv: Callable
    div: Callable
    where: Callable
    first_false: Callable


ROWS = Backend(
    sqrt=np.sqrt, atan2=np.arctan2, clip01=lambda x: np.maximum(np.minimum(x, 1.0), 0.0),
    at_least=np.maximum, inv=lambda x: 1.0 / x, div=np.divide, where=np.where,
    first_false=lambda ok: None if ok.all() else int(np.argmin(ok)))

# The value goes first in max/min: max(nan, c) is nan, as numpy's maximum.
FLOATS = Backend(
    sqrt=math.sqrt, atan2=lambda y, x: float(np.arctan2(y, x)),
    clip01=lambda x: max(min(x, 1.0), 0.0), at_least=max,
    inv=lambda x: 1.0 / x if x else math.inf, div=lambda a, b: a / b if b else a * math.inf,
    where=lambda condition, a, b: a if condition else b,
    first_false=lambda ok: None if ok else 0)


def hypot(xp: Backend, x, y):
    """``sqrt(x^2 + y^2)``, written out so that both backends give the same bits."""
    return xp.sqrt(x * x + y * y)


def dot(a, b):
    """``a . b``."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b) -> tuple:
    """``a x b``."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def sub(a, b) -> tuple:
    """``a - b``."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a, k) -> tuple:
    """``k a`` (``k`` a scalar, or a row per frame)."""
    return (a[0] * k, a[1] * k, a[2] * k)


def neg(a) -> tuple:
    """``-a``."""
    return (-a[0], -a[1], -a[2])


def in_axes(frame, v) -> tuple:
    """``v`` in the axes of ``frame`` (``F^T v``: its dot with each column)."""
    (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = frame
    vx, vy, vz = v
    return (xx * vx + xy * vy + xz * vz, yx * vx + yy * vy + yz * vz,
            zx * vx + zy * vy + zz * vz)


def rows_of_vectors(array: np.ndarray) -> tuple:
    """An (m, 3) array as a vector of three contiguous (m,) rows."""
    rows = np.ascontiguousarray(array.T)
    return (rows[0], rows[1], rows[2])


def rows_of_frames(array: np.ndarray) -> tuple:
    """(m, 3, 3) matrices as a frame: its columns, each a vector of contiguous (m,) rows."""
    rows = np.ascontiguousarray(array.reshape(len(array), 9).T)
    return tuple((rows[j], rows[3 + j], rows[6 + j]) for j in range(3))
