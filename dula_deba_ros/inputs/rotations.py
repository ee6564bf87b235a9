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
