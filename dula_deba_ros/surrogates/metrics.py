"""Agreement of a continuous surrogate with exact integer scores (paper's accuracy)."""
import numpy as np


def rounded(values: np.ndarray, low: int, high: int) -> np.ndarray:
    """Round continuous scores and clip them to ``low..high`` (spec section 6), int."""
    return np.clip(np.rint(values), low, high).astype(int)


def agreement(predicted: np.ndarray, exact: np.ndarray, low: int, high: int) -> dict:
    """Accuracy and per-label recall (the confusion matrix's normalized diagonal).

    Args:
        predicted: Continuous surrogate outputs (n,).
        exact: Exact labels (n,).
        low: Lowest score.
        high: Highest score.

    Returns:
        ``accuracy`` (fraction), ``lowest_diagonal`` (the worst per-label recall, over labels
        present), ``diagonal`` (list per label, None where absent), ``confusion`` (list of
        lists), ``n``.
    """
    # Confusion counts: row is the exact label, column the rounded prediction.
    labels = high - low + 1
    index = (np.asarray(exact, dtype=int) - low) * labels + (rounded(predicted, low, high) - low)
    matrix = np.bincount(index, minlength=labels * labels).reshape(labels, labels)
    totals = matrix.sum(axis=1)
    diagonal = [float(matrix[i, i] / totals[i]) if totals[i] else None
                for i in range(len(totals))]
    present = [d for d in diagonal if d is not None]
    n = int(totals.sum())
    return {'accuracy': float(np.trace(matrix) / n) if n else float('nan'),
            'lowest_diagonal': min(present) if present else float('nan'),
            'diagonal': diagonal, 'confusion': matrix.tolist(), 'n': n}
