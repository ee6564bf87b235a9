"""Euler angles of the anatomical mapping, written out as arctangent pairs.

:mod:`~dula_deba_ros.inputs.anatomy_angles` reads joint rotations back as Euler angles in
scipy's conventions: intrinsic Z-X-Y for the joint angles, intrinsic Z-Y-X for the trunk tilt;
tests keep both within 1e-9 degrees of scipy.

Intrinsic Z-X-Y with angles (a, b, c) is ``R = Rz(a) Rx(b) Ry(c)``::

    R = [[ca cc - sa sb sc, -sa cb, ca sc + sa sb cc],
         [sa cc + ca sb sc,  ca cb, sa sc - ca sb cc],
         [-cb sc,            sb,    cb cc           ]]

so ``b = atan2(R21, hypot(R01, R11))``, ``a = atan2(-R01, R11)``, ``c = atan2(-R20, R22)``.
"""
from dula_deba_ros.inputs.vectors import dot, hypot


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


def zxy_relative(xp, parent, child):
    """Intrinsic Z-X-Y angles (ISB axes) of frame ``child`` in the axes of frame ``parent``.

    The rotation is ``R = P^T C`` (``R[i, j] = P_i . C_j``), in body axes; the ISB matrix is
    ``C R C^T`` with ``C`` the body-to-ISB axis change, and the entries the decomposition above
    uses are body entries: ``a = atan2(-R02, R22)``, ``b = atan2(-R12, hypot(R02, R22))``,
    ``c = atan2(R10, R11)``.

    Args:
        xp: The :class:`~dula_deba_ros.inputs.vectors.Backend` of the components.
        parent, child: Frames (their three axes, body axes: x anterior, y left, z up), each
            axis a coordinate-major vector (floats or rows of shape (m,)).

    Returns:
        ``(a, b, c)`` as arctangent pairs ``(y, x)``.
    """
    r02, r12, r22 = dot(parent[0], child[2]), dot(parent[1], child[2]), dot(parent[2], child[2])
    return ((-r02, r22), (-r12, hypot(xp, r02, r22)),
            (dot(parent[1], child[0]), dot(parent[1], child[1])))


def tilt_of_entries(xp, r00, r10, r20, r21, r22):
    """Pitch and roll of intrinsic Z-Y-X angles (heading dropped), from five entries.

    ``R = Rz(yaw) Ry(pitch) Rx(roll)`` gives ``pitch = atan2(-R20, hypot(R00, R10))``,
    ``roll = atan2(R21, R22)``; both depend only on where the global z axis lies in the frame.

    Args:
        xp: The :class:`~dula_deba_ros.inputs.vectors.Backend` of the entries.
        r00, r10, r20, r21, r22: Entries ``R[i, j]``, floats or rows of shape (m,).

    Returns:
        Pitch and roll as arctangent pairs ``(y, x)``.
    """
    return (-r20, hypot(xp, r00, r10)), (r21, r22)
