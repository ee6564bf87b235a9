"""Rotations of the MVNX mapping as array maths over a whole chunk of frames.

:func:`~dula_deba_ros.inputs.mvnx.reader.canonical_angles` composes joint rotations and reads them
back as
Euler angles. scipy's ``Rotation`` does this in about 17 microseconds a frame (object set-up
and quaternion round trips); written out as rotation matrices over a chunk it costs well under
one. The convention is scipy's: intrinsic Z-X-Y for the joint angles, intrinsic Z-Y-X for the
T8 tilt; tests keep both within 1e-9 degrees of scipy on the Xsens recording.

Intrinsic Z-X-Y with angles (a, b, c) is ``R = Rz(a) Rx(b) Ry(c)``::

    R = [[ca cc - sa sb sc, -sa cb, ca sc + sa sb cc],
         [sa cc + ca sb sc,  ca cb, sa sc - ca sb cc],
         [-cb sc,            sb,    cb cc           ]]

so ``b = atan2(R21, hypot(R01, R11))``, ``a = atan2(-R01, R11)``, ``c = atan2(-R20, R22)``.
"""
import numpy as np

from dula_deba_ros.inputs.vectors import hypot, ROWS


def zxy_matrices(zxy_deg: np.ndarray) -> np.ndarray:
    """Rotation matrices of intrinsic Z-X-Y Euler angles.

    Args:
        zxy_deg: Angles (about z, then x, then y), shape (m, 3), degrees.

    Returns:
        Matrices, shape (m, 3, 3).
    """
    radians = np.deg2rad(zxy_deg)
    ca, cb, cc = np.cos(radians).T
    sa, sb, sc = np.sin(radians).T
    out = np.empty((len(zxy_deg), 3, 3))
    out[:, 0, 0] = ca * cc - sa * sb * sc
    out[:, 0, 1] = -sa * cb
    out[:, 0, 2] = ca * sc + sa * sb * cc
    out[:, 1, 0] = sa * cc + ca * sb * sc
    out[:, 1, 1] = ca * cb
    out[:, 1, 2] = sa * sc - ca * sb * cc
    out[:, 2, 0] = -cb * sc
    out[:, 2, 1] = sb
    out[:, 2, 2] = cb * cc
    return out


def zxy_angles_deg(matrices: np.ndarray) -> np.ndarray:
    """Intrinsic Z-X-Y Euler angles of rotation matrices (inverse of :func:`zxy_matrices`).

    Args:
        matrices: Shape (m, 3, 3).

    Returns:
        Angles (about z, x, y), shape (m, 3), degrees; x in [-90, 90].
    """
    out = np.empty((len(matrices), 3))
    out[:, 0] = np.arctan2(-matrices[:, 0, 1], matrices[:, 1, 1])
    out[:, 1] = np.arctan2(matrices[:, 2, 1], np.hypot(matrices[:, 0, 1], matrices[:, 1, 1]))
    out[:, 2] = np.arctan2(-matrices[:, 2, 0], matrices[:, 2, 2])
    return np.rad2deg(out, out=out)


def tilt_deg(quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Y and X angles of intrinsic Z-Y-X Euler angles of quaternions (heading dropped).

    ``R = Rz(yaw) Ry(pitch) Rx(roll)`` gives ``R20 = -sin(pitch)``, ``R21 = cos(pitch)
    sin(roll)``, ``R22 = cos(pitch) cos(roll)``.

    Args:
        quat_wxyz: Quaternions, shape (m, 4), scalar first; normalized here, as scipy does.

    Returns:
        Pitch and roll, each shape (m,), degrees.
    """
    q = quat_wxyz / np.linalg.norm(quat_wxyz, axis=1, keepdims=True)
    w, x, y, z = q.T
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r10 = 2.0 * (x * y + w * z)
    pitch = np.arctan2(-r20, np.hypot(r00, r10))
    roll = np.arctan2(r21, r22)
    return np.rad2deg(pitch), np.rad2deg(roll)


# Below this cos(x angle) an intrinsic Z-X-Y decomposition is in gimbal lock (its y axis lies on
# the x axis): the z angle is then taken as 0 and the whole rotation about y goes to the twist.
GIMBAL_COS = 1e-9


def zxy_swing(xp, y_axis):
    """The first two intrinsic Z-X-Y angles from the rotated y axis alone, and their frame.

    The convention is the one above in ISB axes (x anterior, y superior, z right), evaluated
    on vectors in body axes (x anterior, y left, z up: ISB ``(x, y, z) = (x, z, -y)``). For
    ``R = Rz(a) Rx(b) Ry(c)`` the rotated y axis ``R e_y = (-sa cb, ca cb, sb)`` (ISB) depends
    on ``a`` and ``b`` only; ``Rz(a) Rx(b)`` is the no-twist reference of that axis, and the
    third angle turns the reference's x axis ``x0`` to ``cos(c) x0 - sin(c) z0``, so a
    direction ``d`` across the axis has ``c = atan2(-d.z0, d.x0)``. In gimbal lock (``cb``
    below :data:`GIMBAL_COS`) ``a`` is 0.

    Angles are returned as arctangent pairs ``(y, x)``: the angle is ``atan2(y, x)``.

    Args:
        xp: The :class:`~dula_deba_ros.inputs.vectors.Backend` of the components.
        y_axis: The rotated ISB y axis in body axes, a coordinate-major vector
            (:mod:`~dula_deba_ros.inputs.vectors`: floats, or rows of shape (m,)), unit.

    Returns:
        ``(a, b, x0, z0)``: the z and x angles as pairs, ``b`` in [-pi/2, pi/2]; and the
        reference's ISB x and z axes in body axes, coordinate-major vectors.
    """
    kx, ky, kz = y_axis
    cb = hypot(xp, kx, kz)
    # In gimbal lock a = atan2(0, 1) = 0; multiplying by the check keeps NaN (NaN * 0 is NaN).
    free = cb >= GIMBAL_COS
    sin_a = -kx * free
    cos_a = xp.where(free, kz, 1.0)
    length = xp.where(free, cb, 1.0)
    ca, sa = cos_a / length, sin_a / length
    return (sin_a, cos_a), (-ky, cb), (ca, 0.0, sa), (-sa * ky, -cb, ca * ky)


def zxy_of_entries(xp, r02, r12, r22, r10, r11):
    """Intrinsic Z-X-Y angles (ISB axes) of a rotation given in body axes, from five entries.

    The ISB matrix is ``C R C^T`` with ``C`` the body-to-ISB axis change; its entries used by
    :func:`zxy_angles_deg` are body entries: ``a = atan2(-R02, R22)``,
    ``b = atan2(-R12, hypot(R02, R22))``, ``c = atan2(R10, R11)``.

    Args:
        xp: The :class:`~dula_deba_ros.inputs.vectors.Backend` of the entries.
        r02, r12, r22, r10, r11: Entries ``R[i, j]`` of the rotation (body axes: x anterior,
            y left, z up), floats or rows of shape (m,).

    Returns:
        ``(a, b, c)`` as arctangent pairs ``(y, x)``.
    """
    return (-r02, r22), (-r12, hypot(xp, r02, r22)), (r10, r11)


def tilt_of_entries(xp, r00, r10, r20, r21, r22):
    """Pitch and roll of intrinsic Z-Y-X angles (heading dropped), from five entries.

    ``pitch = atan2(-R20, hypot(R00, R10))``, ``roll = atan2(R21, R22)``: the same angles as
    :func:`tilt_deg`; both depend only on where the global z axis lies in the frame.

    Args:
        xp: The :class:`~dula_deba_ros.inputs.vectors.Backend` of the entries.
        r00, r10, r20, r21, r22: Entries ``R[i, j]``, floats or rows of shape (m,).

    Returns:
        Pitch and roll as arctangent pairs ``(y, x)``.
    """
    return (-r20, hypot(xp, r00, r10)), (r21, r22)


def tilt_rad(frames: np.ndarray):
    """Pitch and roll (:func:`tilt_of_entries`) of rotation matrices.

    Args:
        frames: Rotations, shape (..., 3, 3).

    Returns:
        Pitch and roll, each shape (...), radians.
    """
    pitch, roll = tilt_of_entries(ROWS, frames[..., 0, 0], frames[..., 1, 0],
                                  frames[..., 2, 0], frames[..., 2, 1], frames[..., 2, 2])
    return np.arctan2(*pitch), np.arctan2(*roll)
