"""Agreement of a surrogate with the exact scores on held-out test sets."""
import numpy as np
import torch

from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.surrogates.encoding import SCORE_RANGE
from dula_deba_ros.surrogates.metrics import agreement
from dula_deba_ros.surrogates.sampling import balanced_sample, uniform_sample


def make_test_sets(kind: str, n: int, seed: int, thresholds: Thresholds = Thresholds()) -> dict:
    """Held-out test sets: ``balanced`` (label-balanced, paper) and ``uniform`` (uniform ROM).

    Seeds are kept apart from training (``[seed, 7]`` and ``[seed, 8]``).
    """
    return {'balanced': balanced_sample(kind, np.random.default_rng([seed, 7]), n, thresholds),
            'uniform': uniform_sample(kind, np.random.default_rng([seed, 8]), n, thresholds)}


def predict(module, inputs: np.ndarray, batch: int = 65536) -> np.ndarray:
    """Continuous outputs of ``module`` on encoded inputs (n, n_in), float32 (n,).

    ``module`` is a torch module or the smooth relaxation (``smooth_numpy.SmoothGradient``).
    """
    if not isinstance(module, torch.nn.Module):
        return module.value_and_gradient(inputs)[0]
    tensors = list(module.parameters()) + list(module.buffers())
    device = tensors[0].device if tensors else torch.device('cpu')
    out = []
    with torch.no_grad():
        for start in range(0, len(inputs), batch):
            x = torch.from_numpy(np.ascontiguousarray(inputs[start:start + batch]))
            out.append(module(x.to(device)).cpu().numpy())
    return np.concatenate(out) if out else np.zeros(0, dtype=np.float32)


def score_test_sets(module, kind: str, n: int = 200_000, seed: int = 1000,
                    thresholds: Thresholds = Thresholds(), sets: dict = None) -> dict:
    """Accuracy, lowest confusion diagonal and confusion matrix per test set.

    Args:
        module: Encoded inputs (..., n_features) to continuous scores (...).
        kind: ``'dula'`` or ``'deba'``.
        n: Postures per test set.
        seed: Test-set seed.
        thresholds: Thresholds of the exact labels.
        sets: Precomputed :func:`make_test_sets` (to score several models on the same postures).

    Returns:
        Test-set name to :func:`metrics.agreement` output.
    """
    low, high = SCORE_RANGE[kind]
    sets = sets or make_test_sets(kind, n, seed, thresholds)
    return {name: agreement(predict(module, s.inputs), s.labels, low, high)
            for name, s in sets.items()}
