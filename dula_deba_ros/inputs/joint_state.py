"""JointState contents (names and positions) to canonical postures, validated; no ROS imports.

A ``sensor_msgs/msg/JointState`` from a motion-capture pipeline names its joints either by the
22 canonical names (radians, spec section 1) or by the example-robot-data ``human`` model's
joints (:mod:`dula_deba_ros.kinematics.joint_names`). :func:`canonical_posture` takes the
message's arrays (any sequences: an rclpy message's fields, a rosbags message's, lists) and
returns one canonical posture, or raises :class:`JointError` naming what was wrong: empty
message, arrays of unequal length, repeated, unknown or missing joints, mixed name sets, a
value that is not finite. Nothing is ever filled in silently; only the joints named neutral may
be absent, and they are 0.
"""
import functools
from typing import Iterable, Sequence

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, JOINT_INDEX, NUM_JOINTS
from dula_deba_ros.exceptions import JointError
from dula_deba_ros.kinematics.joint_names import (
    CANONICAL_OF_HUMAN, HUMAN_MODEL_JOINTS, human_to_canonical, UNMAPPED_HUMAN_JOINTS)

NAME_SETS = ('canonical', 'human')
_CANONICAL = frozenset(CANONICAL_JOINTS)
_HUMAN = frozenset(HUMAN_MODEL_JOINTS) | frozenset(UNMAPPED_HUMAN_JOINTS)


def check_neutral(neutral: Iterable[str]) -> tuple[str, ...]:
    """The joints named neutral (scored at 0) as canonical joints, for every input.

    Args:
        neutral: Canonical joint names, or human model joint names (each mapped to its
            canonical joint); a node's ``neutral_joints``, ``--neutral`` of the commands.

    Returns:
        Canonical joint names, each once, in the order first named.

    Raises:
        JointError: A name is neither a canonical nor a mapped human model joint.
    """
    neutral = tuple(str(name) for name in neutral)
    unknown = [n for n in neutral if n not in _CANONICAL and n not in CANONICAL_OF_HUMAN]
    if unknown:
        raise JointError(f'unknown joints named neutral: {unknown}; expected canonical '
                         f'joints such as {CANONICAL_JOINTS[0]!r} or human model joints')
    return tuple(dict.fromkeys(CANONICAL_OF_HUMAN.get(n, n) for n in neutral))


def name_set(names: Sequence[str]) -> str:
    """Tell which joint name set ``names`` use: ``'canonical'`` or ``'human'``.

    Raises:
        JointError: No name is known, or the names mix both sets.
    """
    names = set(names)
    canonical, human = names & _CANONICAL, names & _HUMAN
    if canonical and human:
        raise JointError(f'joint names mix canonical ({sorted(canonical)[:3]}...) and human '
                         f'model names ({sorted(human)[:3]}...)')
    if canonical:
        return 'canonical'
    if human:
        return 'human'
    raise JointError(f'unknown joints {sorted(names)[:5]}: neither canonical joint names '
                     f'(e.g. {CANONICAL_JOINTS[0]!r}) nor human model joint names (e.g. '
                     f'{HUMAN_MODEL_JOINTS[0]!r})')


def _check_arrays(names: Sequence[str], position: Sequence[float], velocity: Sequence[float],
                  effort: Sequence[float]) -> np.ndarray:
    """Check lengths, repeats and finiteness; return the positions as float64 (n,)."""
    if len(names) == 0:
        raise JointError('empty joint state: no joint names')
    for field, values in (('position', position), ('velocity', velocity),
                          ('effort', effort)):
        # JointState allows an empty velocity or effort; position is required.
        if len(values) != len(names) and (field == 'position' or len(values)):
            raise JointError(f'arrays of unequal length: {len(names)} names but '
                             f'{len(values)} {field} values')
    if len(set(names)) != len(names):
        repeated = sorted({name for name in names if list(names).count(name) > 1})
        raise JointError(f'repeated joint names: {repeated}')
    position = np.asarray(position, dtype=float)
    bad = ~np.isfinite(position)
    if bad.any():
        shown = [f'{names[i]}={position[i]}' for i in np.flatnonzero(bad)[:5]]
        raise JointError(f'position not finite: {", ".join(shown)}')
    return position


def canonical_posture(names: Sequence[str], position: Sequence[float],
                      velocity: Sequence[float] = (), effort: Sequence[float] = (), *,
                      neutral: Iterable[str] = ()) -> tuple[np.ndarray, str]:
    """Turn the arrays of one JointState into a canonical posture.

    Args:
        names: Joint names, canonical or human model names (not both).
        position: One angle per name, radians.
        velocity: Empty or one value per name (only its length is checked).
        effort: Empty or one value per name (only its length is checked).
        neutral: Canonical joints that may be absent; they are 0 (the neutral posture). For
            human model names, a canonical joint named neutral lets its model joints be absent.

    Returns:
        ``(angles_rad, name_set)``: the posture, shape (22,), radians, canonical order; and
        ``'canonical'`` or ``'human'``. Human model joints without a canonical joint (hips,
        ankles, clavicles) are ignored.

    Raises:
        JointError: The message is empty, its arrays differ in length, a name repeats, a
            position is NaN or infinite, the names are unknown or mixed, or a joint is missing.
    """
    names = tuple(str(name) for name in names)
    neutral = check_neutral(neutral)
    values = _check_arrays(names, position, velocity, effort)
    which, index = _layout(names, neutral)
    if which == 'human':
        canonical = human_to_canonical(dict(zip(names, values)), neutral=neutral, strict=False)
        return np.array([canonical[name] for name in CANONICAL_JOINTS], dtype=float), which
    angles_rad = np.zeros(NUM_JOINTS)
    angles_rad[index] = values
    return angles_rad, which


@functools.lru_cache(maxsize=64)
def _layout(names: tuple, neutral: tuple) -> tuple:
    """``(name set, canonical index of each name or None)`` of a message's names, checked.

    A stream's messages name the same joints in the same order: the name checks are made once
    per layout (a raised error is not cached: a bad layout is checked, and named, every time).

    Raises:
        JointError: The names are unknown or mixed, or a canonical joint is missing.
    """
    which = name_set(names)
    unknown = sorted(set(names) - (_HUMAN if which == 'human' else _CANONICAL))
    if unknown:
        raise JointError(f'unknown joints: {unknown}')
    if which == 'human':
        return which, None
    missing = [name for name in CANONICAL_JOINTS if name not in names and name not in neutral]
    if missing:
        raise JointError(f'missing joints (name them in neutral_joints to assume 0): {missing}')
    index = np.array([JOINT_INDEX[name] for name in names], dtype=np.intp)
    index.flags.writeable = False
    return which, index
