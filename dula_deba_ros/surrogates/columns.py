"""DULA and DEBA as table columns: continuous scores per side and, optionally, gradients."""
from typing import Sequence

import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS, SIDES
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.surrogates.encoding import KINDS
from dula_deba_ros.surrogates.model import Surrogate

CHUNK = 8192


def value_column_names(kinds: Sequence[str] = KINDS) -> tuple:
    """``dula``, ``dula_right``, ``dula_left``, then the same for DEBA."""
    return tuple(name for kind in kinds for name in (kind, f'{kind}_right', f'{kind}_left'))


def gradient_column_names(kinds: Sequence[str] = KINDS) -> tuple:
    """``dula_right_grad_trunk_flexion``, ...: score per radian, per side and joint."""
    return tuple(f'{kind}_{side}_grad_{joint}' for kind in kinds for side in SIDES
                 for joint in CANONICAL_JOINTS)


def surrogate_columns(angles_deg: np.ndarray, task: TaskParameters, *, gradient: bool = False,
                      kinds: Sequence[str] = KINDS, surrogates: dict = None,
                      decimals: int = 4) -> dict:
    """Score postures with the shipped DULA/DEBA, in chunks.

    Args:
        angles_deg: Postures, shape (N, 22), degrees.
        task: Task parameters, scalars or arrays of shape (N,).
        gradient: Add the gradient columns (score per radian; the steering gradient, see
            :mod:`dula_deba_ros.surrogates.model`).
        kinds: Which surrogates.
        surrogates: Kind to :class:`Surrogate`; default the shipped models.
        decimals: Rounding of the written values.

    Returns:
        Column name to an array of shape (N,), values first, then gradients.
    """
    angles_deg = np.asarray(angles_deg, dtype=float)
    n = len(angles_deg)
    surrogates = surrogates or {kind: Surrogate.shipped(kind) for kind in kinds}
    values = {name: np.zeros(n) for name in value_column_names(kinds)}
    grads = {kind: {side: np.zeros((n, len(CANONICAL_JOINTS))) for side in SIDES}
             for kind in kinds} if gradient else {}
    for start in range(0, n, CHUNK):
        part = slice(start, min(n, start + CHUNK))
        chunk_task = task.rows(part, n)
        for kind in kinds:
            result = surrogates[kind].evaluate(np.deg2rad(angles_deg[part]), chunk_task,
                                               gradient=gradient)
            values[kind][part] = result.value
            values[f'{kind}_right'][part] = result.right
            values[f'{kind}_left'][part] = result.left
            if gradient:
                grads[kind]['right'][part] = result.gradient_right
                grads[kind]['left'][part] = result.gradient_left
    columns = {name: np.round(v, decimals) for name, v in values.items()}
    if gradient:
        stacked = np.concatenate([grads[kind][side] for kind in kinds for side in SIDES], axis=1)
        columns.update(zip(gradient_column_names(kinds), np.round(stacked, decimals).T))
    return columns
