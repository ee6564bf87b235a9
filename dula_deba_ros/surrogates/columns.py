"""DULA and DEBA as table columns: continuous scores per side and, optionally, gradients."""
import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, NUM_JOINTS, SIDES
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.surrogates.encoding import KINDS
from dula_deba_ros.surrogates.model import Surrogate

CHUNK = 8192
# Decimals of the written values.
DECIMALS = 4


def value_column_names() -> tuple:
    """``dula``, ``dula_right``, ``dula_left``, then the same for DEBA."""
    return tuple(name for kind in KINDS for name in (kind, f'{kind}_right', f'{kind}_left'))


def gradient_column_names() -> tuple:
    """``dula_right_grad_trunk_flexion``, ...: score per radian, per side and joint."""
    return tuple(f'{kind}_{side}_grad_{joint}' for kind in KINDS for side in SIDES
                 for joint in CANONICAL_JOINTS)


def surrogate_columns(angles_deg: np.ndarray, task: TaskParameters, *,
                      gradient: bool = False) -> dict:
    """Score postures with the shipped DULA/DEBA, in chunks.

    Args:
        angles_deg: Postures, shape (N, 22), degrees.
        task: Task parameters, scalars or arrays of shape (N,).
        gradient: Add the gradient columns (score per radian; the steering gradient, see
            :mod:`dula_deba_ros.surrogates.model`).

    Returns:
        Column name to an array of shape (N,), values first, then gradients, rounded to
        :data:`DECIMALS`.
    """
    angles_deg = np.asarray(angles_deg, dtype=float)
    n = len(angles_deg)
    surrogates = {kind: Surrogate.shipped(kind) for kind in KINDS}
    values = {name: np.zeros(n) for name in value_column_names()}
    # (N, kind, side, joint): the order of gradient_column_names.
    grads = np.zeros((n, len(KINDS), len(SIDES), NUM_JOINTS)) if gradient else None
    for start in range(0, n, CHUNK):
        part = slice(start, min(n, start + CHUNK))
        chunk_task = task.rows(part, n)
        for k, kind in enumerate(KINDS):
            result = surrogates[kind].evaluate(np.deg2rad(angles_deg[part]), chunk_task,
                                               gradient=gradient)
            values[kind][part] = result.value
            values[f'{kind}_right'][part] = result.right
            values[f'{kind}_left'][part] = result.left
            if gradient:
                grads[part, k, 0] = result.gradient_right
                grads[part, k, 1] = result.gradient_left
    columns = {name: np.round(v, DECIMALS) for name, v in values.items()}
    if gradient:
        columns.update(zip(gradient_column_names(),
                           np.round(grads.reshape(n, -1), DECIMALS).T))
    return columns
