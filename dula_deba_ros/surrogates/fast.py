"""A numpy copy of a trained :class:`SurrogateNet` with a hand-written backward pass.

For one posture, torch's per-operation overhead (and autograd's) dominates a network this
small; the same arithmetic in numpy on float32 gives value and input gradient in a fraction of
the time. Tests keep it equal to the torch module.
"""
import numpy as np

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
    return np.logaddexp(0, z), _sigmoid(z)


# Activation and its derivative, as (value, derivative) of the pre-activation.
ACTIVATIONS = {'relu': _relu, 'silu': _silu, 'tanh': _tanh, 'softplus': _softplus}


class NumpyNet:
    """Value and input gradient of a band-feature MLP without a smooth prior.

    Args:
        module: A :class:`network.SurrogateNet` (no ``prior``; activation in
            :data:`ACTIVATIONS`).
    """

    def __init__(self, module):
        """Copy the weights of ``module`` as float32 arrays."""
        config = module.config
        if module.prior is not None or config.activation not in ACTIVATIONS:
            raise ConfigError('the numpy path needs a network without a prior and an '
                              f'activation in {sorted(ACTIVATIONS)}')
        self.activation = ACTIVATIONS[config.activation]
        self.offset = module.offset.numpy().astype(np.float32)
        self.inv_scale = (1 / module.scale.numpy()).astype(np.float32)
        self.band = config.band_features
        if self.band:
            self.edge_index = module.edge_index.numpy()
            self.edge_value = module.edge_value.numpy().astype(np.float32)
            self.edge_unit = module.edge_unit.numpy().astype(np.float32)
            self.temperature = (np.exp(module.log_temperature.detach().numpy())
                                * self.edge_unit).astype(np.float32)
        linear = [layer for layer in module.mlp if hasattr(layer, 'weight')]
        self.weights = [layer.weight.detach().numpy().astype(np.float32) for layer in linear]
        self.biases = [layer.bias.detach().numpy().astype(np.float32) for layer in linear]
        self.n_inputs = config.n_inputs

    def value_and_gradient(self, x: np.ndarray, gradient: bool = True) -> tuple:
        """Forward and backward pass.

        Args:
            x: Encoded inputs, (B, n_inputs), float32.
            gradient: Also return d(value)/d(x).

        Returns:
            (values (B,), gradients (B, n_inputs) or None).
        """
        return self._forward(x, gradient)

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
        g = np.broadcast_to(self.weights[-1], (len(x), self.weights[-1].shape[1]))
        for w, d in zip(reversed(self.weights[:-1]), reversed(derivatives)):
            g = (g * d) @ w                                       # (B, width_in)
        grad = g[:, :self.n_inputs] * self.inv_scale
        if self.band:
            # d/dx of 2 * sigmoid((x - e) / T) - 1 is 2 s (1 - s) / T, summed per input.
            ds = g[:, self.n_inputs:] * 2 * steps * (1 - steps) / temperature
            np.add.at(grad.T, self.edge_index, ds.T)
        return value, grad
