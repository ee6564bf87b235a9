"""A numpy copy of a trained :class:`SurrogateNet` with a hand-written backward pass.

For one posture, torch's per-operation overhead (and autograd's) dominates a network this
small; the same arithmetic in numpy gives value and input gradient in a fraction of the time.
:class:`~dula_deba_ros.surrogates.model.Surrogate` uses it in float32 for batches, the
optimizers (``optimization/objective.py``) in float64 for one posture at a time. Tests
keep it equal to the torch module.
"""
import math

import numpy as np
from scipy.special import erf

from dula_deba_ros.exceptions import ConfigError


def _sigmoid(z):
    """Logistic function without overflow warnings."""
    return 0.5 * (1 + np.tanh(0.5 * z))


def _relu(z):
    return np.maximum(z, 0), (z > 0).astype(z.dtype)


def _silu(z):
    s = _sigmoid(z)
    return z * s, s * (1 + z * (1 - s))


def _tanh(z):
    t = np.tanh(z)
    return t, 1 - t * t


def _softplus(z):
    # torch.nn.Softplus(beta=1, threshold=20): linear above the threshold.
    return (np.where(z > 20.0, z, np.log1p(np.exp(np.minimum(z, 20.0)))),
            np.where(z > 20.0, 1.0, _sigmoid(z)))


def _gelu(z):
    cdf = 0.5 * (1.0 + erf(z / math.sqrt(2.0)))
    return z * cdf, cdf + z * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)


# Activation and its derivative, as (value, derivative) of the pre-activation.
ACTIVATIONS = {'relu': _relu, 'silu': _silu, 'tanh': _tanh, 'softplus': _softplus,
               'gelu': _gelu}


class NumpyNet:
    """Value and input gradient of a band-feature MLP, in one forward and one backward pass.

    The input layer is folded into the first weights: ``(x - offset) / scale`` into its
    columns and offsets, the band features ``2 sigmoid((x - e) / T) - 1`` as
    ``tanh((x - e) / 2 T)``. A ReLU network also carries each bias forward: ``relu(y + c)`` is
    ``max(y, -c) + c``, and the ``+ c`` goes into the next layer's bias, so a hidden layer is
    one matrix product and one ``maximum`` in place (the same function; float32 rounding of
    about 1e-6 against torch).

    Args:
        module: A :class:`network.SurrogateNet` with an activation in :data:`ACTIVATIONS`.
        dtype: Arithmetic precision.
    """

    def __init__(self, module, dtype=np.float32):
        """Copy the weights of ``module`` as arrays of ``dtype``, folded as above."""
        config = module.config
        if config.activation not in ACTIVATIONS:
            raise ConfigError(f'the numpy path needs an activation in {sorted(ACTIVATIONS)}')
        self.activation = ACTIVATIONS[config.activation]
        self.relu = config.activation == 'relu'
        self.n_inputs = n = config.n_inputs
        linear = [layer for layer in module.mlp if hasattr(layer, 'weight')]
        weights = [layer.weight.detach().double().numpy() for layer in linear]
        biases = [layer.bias.detach().double().numpy() for layer in linear]
        inv_scale = 1 / module.scale.double().numpy()
        first = weights[0]
        # W ((x - o) / s) + b = (W / s) x + (b - W (o / s)).
        raw = first[:, :n] * inv_scale
        biases[0] = biases[0] - raw @ module.offset.double().numpy()
        self.band = config.band_features
        self.edge_index = np.zeros(0, dtype=int)
        if self.band:
            self.edge_index = module.edge_index.numpy()
            temperature = np.exp(module.log_temperature.detach().double().numpy()) \
                * module.edge_unit.double().numpy()
            # 2 sigmoid(z) - 1 = tanh(z / 2), z = (x - e) / T.
            self.half_inv_t = (0.5 / temperature).astype(dtype)
            self.band_offset = (-module.edge_value.double().numpy() * 0.5 / temperature
                                ).astype(dtype)
            # (n_edges, n_inputs): 1 where an edge belongs to an input, to sum edge gradients.
            self.edge_to_input = np.zeros((len(self.edge_index), n), dtype=dtype)
            self.edge_to_input[np.arange(len(self.edge_index)), self.edge_index] = 1
        weights[0] = np.concatenate([raw, first[:, n:]], axis=1)
        self.floors = []
        if self.relu:
            for i in range(len(weights) - 1):
                # relu(y + c) = max(y, -c) + c; the next layer takes W c into its bias.
                self.floors.append((-biases[i]).astype(dtype))
                biases[i + 1] = biases[i + 1] + weights[i + 1] @ biases[i]
        self.weights_t = [np.ascontiguousarray(w.T, dtype=dtype) for w in weights]
        self.weights = [np.ascontiguousarray(w, dtype=dtype) for w in weights]
        self.biases = [b.astype(dtype) for b in biases]
        self.dtype = dtype

    def _features(self, x):
        """Raw inputs and band features, (B, n_inputs) -> (B, n_inputs + n_edges)."""
        if not self.band:
            return x
        out = np.empty((len(x), self.n_inputs + len(self.edge_index)), dtype=self.dtype)
        out[:, :self.n_inputs] = x
        bands = out[:, self.n_inputs:]
        np.multiply(x[:, self.edge_index], self.half_inv_t, out=bands)
        bands += self.band_offset
        np.tanh(bands, out=bands)
        return out

    def value_and_gradient(self, x: np.ndarray, gradient: bool = True) -> tuple:
        """Forward and backward pass.

        Args:
            x: Encoded inputs, (B, n_inputs), of the copy's dtype.
            gradient: Also return d(value)/d(x).

        Returns:
            (values (B,), gradients (B, n_inputs) or None).
        """
        features = self._features(x)
        h = features
        derivatives = []
        for i, w in enumerate(self.weights_t[:-1]):
            h = h @ w
            if self.relu:
                np.maximum(h, self.floors[i], out=h)
                if gradient:
                    derivatives.append(h > self.floors[i])
            else:
                h, d = self.activation(h + self.biases[i])
                derivatives.append(d)
        value = (h @ self.weights_t[-1])[:, 0] + self.biases[-1][0]
        if not gradient:
            return value, None
        g = self.weights[-1]                                      # (1, width): broadcasts
        for w, d in zip(reversed(self.weights[1:-1]), reversed(derivatives[1:])):
            g = (g * d) @ w                                       # (B, width_in)
        g = (g * derivatives[0]) @ self.weights[0]                # (B, n_inputs + n_edges)
        grad = g[:, :self.n_inputs]
        if self.band:
            # d/dx tanh(x / 2T - e / 2T) = (1 - tanh^2) / 2T, summed per input.
            bands = features[:, self.n_inputs:]
            ds = g[:, self.n_inputs:] * (1 - bands * bands) * self.half_inv_t
            grad = grad + ds @ self.edge_to_input
        return value, grad

    def values(self, x: np.ndarray, block_rows: int = 1024) -> np.ndarray:
        """Forward pass only, for large batches: the values of :meth:`value_and_gradient`.

        Over blocks of rows small enough for the intermediate layers to stay in the CPU
        cache. Every block has at least ``block_rows`` rows (or is the whole batch): BLAS
        computes a row of a small matrix product (under a few hundred rows) with another
        kernel, whose float32 rounding differs, so blocks that large give the very values of
        one whole-batch pass.

        Args:
            x: Encoded inputs, (B, n_inputs), of the copy's dtype.
            block_rows: Fewest rows per block (blocks have at most twice as many).

        Returns:
            Values, (B,).
        """
        out = np.empty(len(x), dtype=self.dtype)
        bounds = np.linspace(0, len(x), max(1, len(x) // block_rows) + 1).astype(int)
        for start, stop in zip(bounds[:-1], bounds[1:]):
            out[start:stop] = self.value_and_gradient(x[start:stop], False)[0]
        return out
