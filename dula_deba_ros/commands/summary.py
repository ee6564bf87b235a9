"""The text summary of an assessment: counts per level and the worst postures."""
from typing import Mapping, Sequence

import numpy as np

from dula_deba_ros.ergonomics.bands import REBA_RISK_LEVELS, RULA_ACTION_LEVELS

WORST_COUNT = 5


def _distribution(levels_of_rows: Sequence[int], levels: dict, title: str) -> list:
    counts = np.bincount(np.asarray(levels_of_rows, dtype=int), minlength=max(levels) + 1)
    total = len(levels_of_rows)
    width = max(len(name) for name in levels.values())
    lines = [f'{title}:']
    for level, name in levels.items():
        share = 100.0 * counts[level] / total if total else 0.0
        lines.append(f'  {level} {name.ljust(width)}  {counts[level]:>7}  {share:5.1f} %')
    return lines


def summary_lines(table: Mapping[str, Sequence], *, source: str) -> list:
    """Return the summary of a scored table (see :func:`score_table.output_table`).

    Args:
        table: Column name to per-posture values: ``row``, optionally ``id``, the score
            columns.
        source: Where the postures came from.

    Returns:
        Lines of text: rows scored, RULA action levels and REBA risk levels (count and share),
        the worst postures with their scores.
    """
    lines = [f'scored {len(table["row"])} postures from {source}']
    lines += _distribution(table['rula_action_level'], RULA_ACTION_LEVELS, 'RULA action levels')
    lines += _distribution(table['reba_risk_level'], REBA_RISK_LEVELS, 'REBA risk levels')
    # The worst postures: highest RULA, then REBA, then row.
    worst = np.lexsort((np.asarray(table['row']), -np.asarray(table['reba']),
                        -np.asarray(table['rula'])))[:WORST_COUNT].tolist()
    lines.append(f'worst {len(worst)} postures (by RULA, then REBA):')
    for index in worst:
        record = {name: values[index] for name, values in table.items()}
        name = f'  row {record["row"]}'
        if 'id' in record:
            name += f' ({record["id"]})'
        lines.append(f'{name}: RULA {record["rula"]} (right {record["rula_right"]}, left '
                     f'{record["rula_left"]}; {record["rula_action"]}), REBA {record["reba"]} '
                     f'(right {record["reba_right"]}, left {record["reba_left"]}; '
                     f'{record["reba_risk"]} risk)')
    return lines
