"""A numpy copy of a trained :class:`SurrogateNet` with a hand-written backward pass.

For one posture, torch's per-operation overhead (and autograd's) dominates a network this
small; the same arithmetic in numpy gives value and input gradient in a fraction of the time.
:class:`~dula_deba_ros.surrogates.model.Surrogate` uses it in float32 for batches, the
optimizers (``optimization/lean_surrogate.py``) in float64 for one posture at a time. Tests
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


def _relu_in_place(z):
    return np.maximum(z, 0, out=z)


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
    """Value and input gradient of a band-feature MLP.

    Args:
        module: A :class:`network.SurrogateNet` with an activation in :data:`ACTIVATIONS`.
        dtype: Arithmetic precision.
        without_prior: Copy only the MLP of a network with a smooth-relaxation prior (the
            caller adds the prior); otherwise such a network is refused.
    """

    def __init__(self, module, dtype=np.float32, without_prior: bool = False):
        """Copy the weights of ``module`` as arrays of ``dtype``."""
        config = module.config
        if config.activation not in ACTIVATIONS or (module.prior is not None
                                                    and not without_prior):
            raise ConfigError('the numpy path needs a network without a prior and an '
                              f'activation in {sorted(ACTIVATIONS)}')
        self.activation = ACTIVATIONS[config.activation]
        self.activation_value = (_relu_in_place if config.activation == 'relu'
                                 else lambda z: self.activation(z)[0])
        self.offset = module.offset.numpy().astype(dtype)
        self.inv_scale = (1 / module.scale.numpy()).astype(dtype)
        self.band = config.band_features
        if self.band:
            self.edge_index = module.edge_index.numpy()
            self.edge_value = module.edge_value.numpy().astype(dtype)
            self.edge_unit = module.edge_unit.numpy().astype(dtype)
            self.temperature = (np.exp(module.log_temperature.detach().numpy())
                                * self.edge_unit).astype(dtype)
            # (n_edges, n_inputs): 1 where an edge belongs to an input, to sum edge gradients.
            self.edge_to_input = np.zeros((len(self.edge_index), config.n_inputs), dtype=dtype)
            self.edge_to_input[np.arange(len(self.edge_index)), self.edge_index] = 1
        linear = [layer for layer in module.mlp if hasattr(layer, 'weight')]
        self.weights = [layer.weight.detach().numpy().astype(dtype) for layer in linear]
        self.biases = [layer.bias.detach().numpy().astype(dtype) for layer in linear]
        self.n_inputs = config.n_inputs

    def value_and_gradient(self, x: np.ndarray, gradient: bool = True) -> tuple:
        """Forward and backward pass.

        Args:
            x: Encoded inputs, (B, n_inputs), of the copy's dtype.
            gradient: Also return d(value)/d(x).

        Returns:
            (values (B,), gradients (B, n_inputs) or None).
        """
        return self._forward(x, gradient)

    def values(self, x: np.ndarray, block_rows: int = 1024) -> np.ndarray:
        """Forward pass only, for large batches: the values of :meth:`value_and_gradient`.

        The same arithmetic without the activations' derivatives, in place, over blocks of
        rows small enough for the intermediate layers to stay in the CPU cache. Every block
        has at least ``block_rows`` rows (or is the whole batch): BLAS computes a row of a
        small matrix product (under a few hundred rows) with another kernel, whose float32
        rounding differs, so blocks that large give the very values of one whole-batch pass.

        Args:
            x: Encoded inputs, (B, n_inputs), of the copy's dtype.
            block_rows: Fewest rows per block (blocks have at most twice as many).

        Returns:
            Values, (B,).
        """
        out = np.empty(len(x), dtype=self.weights[-1].dtype)
        bounds = np.linspace(0, len(x), max(1, len(x) // block_rows) + 1).astype(int)
        for start, stop in zip(bounds[:-1], bounds[1:]):
            out[start:stop] = self._block_values(x[start:stop])
        return out

    def _block_values(self, x):
        h = (x - self.offset) * self.inv_scale
        if self.band:
            steps = _sigmoid((x[:, self.edge_index] - self.edge_value) / self.temperature)
            h = np.concatenate([h, 2 * steps - 1], axis=1)
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            h = h @ w.T
            h += b
            h = self.activation_value(h)
        return (h @ self.weights[-1].T + self.biases[-1])[:, 0]

    def _forward(self, x, backward):
        scaled = (x - self.offset) * self.inv_scale
        if self.band:
            temperature = self.temperature
            steps = _sigmoid((x[:, self.edge_index] - self.edge_value) / temperature)
            h = np.concatenate([scaled, 2 * steps - 1], axis=1)
        else:
            h = scaled
        derivatives = []
        for w, b in zip(self.weights[:-1], self.biases[:-1]):
            h, d = self.activation(h @ w.T + b)
            derivatives.append(d)
        value = (h @ self.weights[-1].T + self.biases[-1])[:, 0]
        if not backward:
            return value, None
        g = self.weights[-1]                                      # (1, width): broadcasts
        for w, d in zip(reversed(self.weights[:-1]), reversed(derivatives)):
            g = (g * d) @ w                                       # (B, width_in)
        grad = g[:, :self.n_inputs] * self.inv_scale
        if self.band:
            # d/dx of 2 * sigmoid((x - e) / T) - 1 is 2 s (1 - s) / T, summed per input.
            ds = g[:, self.n_inputs:] * 2 * steps * (1 - steps) / temperature
            grad = grad + ds @ self.edge_to_input
        return value, grad
