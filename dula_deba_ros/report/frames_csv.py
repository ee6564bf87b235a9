"""``frames.csv``: per frame RULA, REBA, DULA and DEBA of both sides, written as it goes.

:func:`~dula_deba_ros.report.build.report_chunks` appends the rows chunk by chunk to a
temporary file beside the target (:func:`~dula_deba_ros.report.score_table.atomic_open`),
renamed into place when the recording is done; a failed run leaves no partial ``frames.csv``.

Columns (:data:`FRAME_COLUMNS`): ``frame`` (0-based), ``time_s`` (from the first frame),
``rula``/``reba`` (worse side), ``rula_right``, ``rula_left``, ``rula_action_level``,
``reba_right``, ``reba_left``, ``reba_risk_level``; ``dula``, ``deba`` (continuous, worse
side), their ``_right`` and ``_left`` sides and ``dula_rounded``/``deba_rounded`` (the worse
side rounded and clipped to the score range). With part scores, every RULA and REBA part of
both sides follows (``rula_right_upper_arm``, ..., as ``dula-deba assess`` names them).
"""
import numpy as np

from dula_deba_ros.report.score_table import part_columns

FRAME_COLUMNS = (
    'frame', 'time_s', 'rula', 'rula_right', 'rula_left', 'rula_action_level', 'reba',
    'reba_right', 'reba_left', 'reba_risk_level', 'dula', 'dula_right', 'dula_left',
    'dula_rounded', 'deba', 'deba_right', 'deba_left', 'deba_rounded')
SURROGATE_DECIMALS = 4
TIME_DECIMALS = 6


def frame_columns(start: int, time_s: np.ndarray, rula_result, reba_result, dula, deba, *,
                  parts: bool = False) -> dict:
    """Return the columns of a chunk, name to array of shape (m,).

    Args:
        start: 0-based frame number of the first row.
        time_s: Seconds from the first frame, shape (m,).
        rula_result: RulaResult of the chunk.
        reba_result: RebaResult of the chunk.
        dula: SurrogateResult of DULA.
        deba: SurrogateResult of DEBA.
        parts: Add every part score column of both sides.
    """
    columns = {
        'frame': start + np.arange(len(time_s)),
        'time_s': np.round(time_s, TIME_DECIMALS),
        'rula': rula_result.score, 'rula_right': rula_result.right.score,
        'rula_left': rula_result.left.score, 'rula_action_level': rula_result.action_level,
        'reba': reba_result.score, 'reba_right': reba_result.right.score,
        'reba_left': reba_result.left.score, 'reba_risk_level': reba_result.risk_level,
    }
    for name, result in (('dula', dula), ('deba', deba)):
        # float64 first: a float32 rounded to 4 decimals prints as 2.0027999877929688.
        for column, values in ((name, result.value), (f'{name}_right', result.right),
                               (f'{name}_left', result.left)):
            columns[column] = np.round(np.asarray(values, dtype=float), SURROGATE_DECIMALS)
        columns[f'{name}_rounded'] = result.rounded
    if parts:
        columns.update(part_columns(rula_result, reba_result))
    return columns
