"""One posture's surrogate value and gradient without torch: the optimizers' fast path.

SLSQP asks for one value and one gradient at a time, a few hundred times a solve. A torch
forward and backward of one posture costs milliseconds in operator dispatch; this module copies
the network's weights into numpy (a handful of matrix-vector products, backward by hand) and
scores the smooth relaxation with :mod:`~dula_deba_ros.surrogates.smooth_scalar`, for tens to
hundreds of microseconds. It understands the package's modules: the smooth relaxation
(``SmoothErgonomics``) and ``SurrogateNet`` (scaled inputs, soft band features, a ReLU, SiLU,
GELU, Softplus or Tanh MLP, an optional smooth-relaxation prior); for any other module
:func:`lean_module` returns None and the caller falls back to torch.

A temperature given here replaces the smooth relaxation's (for a network, its prior's): the
optimizers' continuation solves on softer versions of the same surrogate first.
"""
import math
from typing import Callable, Optional

import numpy as np
from scipy.special import erf
import torch

from dula_deba_ros.surrogates.network import SurrogateNet
from dula_deba_ros.surrogates.smooth import SmoothErgonomics
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

# value_and_gradient(features (n,), float64) -> (value, d value / d features (n,)).
FeatureFunction = Callable[[np.ndarray], tuple]


def _softplus(z):
    # torch.nn.Softplus(beta=1, threshold=20): linear above the threshold.
    return np.where(z > 20.0, z, np.log1p(np.exp(np.minimum(z, 20.0))))


def _sigmoid(z):
    return 0.5 * (1.0 + np.tanh(0.5 * z))


# Activation module type -> (function, derivative at the pre-activation).
_ACTIVATIONS = {
    torch.nn.ReLU: (lambda z: np.maximum(z, 0.0), lambda z: (z > 0.0).astype(float)),
    torch.nn.SiLU: (lambda z: z * _sigmoid(z),
                    lambda z: _sigmoid(z) * (1.0 + z * (1.0 - _sigmoid(z)))),
    torch.nn.GELU: (lambda z: 0.5 * z * (1.0 + erf(z / math.sqrt(2.0))),
                    lambda z: (0.5 * (1.0 + erf(z / math.sqrt(2.0)))
                               + z * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))),
    torch.nn.Softplus: (_softplus, lambda z: np.where(z > 20.0, 1.0, _sigmoid(z))),
    torch.nn.Tanh: (np.tanh, lambda z: 1.0 - np.tanh(z) ** 2),
}


def _array(tensor) -> np.ndarray:
    return tensor.detach().cpu().double().numpy().copy()


class _LeanNet:
    """A numpy copy of a :class:`SurrogateNet`, value and input gradient of one input."""

    def __init__(self, net: SurrogateNet, prior: Optional[ScalarSmooth], n_joints: int):
        self.offset = _array(net.offset)
        self.scale = _array(net.scale)
        self.band = net.config.band_features
        if self.band:
            self.edge_index = net.edge_index.cpu().numpy().copy()
            self.edge_value = _array(net.edge_value)
            self.edge_temperature = np.exp(_array(net.log_temperature)) * _array(net.edge_unit)
        self.layers = []
        for layer in net.mlp:
            if isinstance(layer, torch.nn.Linear):
                self.layers.append((True, _array(layer.weight), _array(layer.bias)))
            else:
                self.layers.append((False,) + _ACTIVATIONS[type(layer)])
        self.prior = prior
        self.n_joints = n_joints

    def __call__(self, x: np.ndarray) -> tuple:
        h = (x - self.offset) / self.scale
        if self.band:
            steps = _sigmoid((x[self.edge_index] - self.edge_value) / self.edge_temperature)
            h = np.concatenate([h, 2.0 * steps - 1.0])
        tape = []
        for linear, a, b in self.layers:
            if linear:
                h = a @ h + b
            else:
                tape.append(h)
                h = a(h)
        value = float(h[0])
        g = self.layers[-1][1][0]
        for linear, a, b in reversed(self.layers[:-1]):
            if linear:
                g = g @ a
            else:
                g = g * b(tape.pop())
        n = len(x)
        grad = g[:n] / self.scale
        if self.band:
            slope = 2.0 * steps * (1.0 - steps) / self.edge_temperature
            np.add.at(grad, self.edge_index, g[n:] * slope)
        if self.prior is not None:
            prior_value, prior_grad = self.prior.value_and_gradient(x.tolist(), self.n_joints)
            value += prior_value
            for index, d in prior_grad.items():
                grad[index] += d
        return value, grad


def _smooth_function(smooth: ScalarSmooth, n_joints: int, n_features: int,
                     shaping: float) -> FeatureFunction:
    def function(x: np.ndarray) -> tuple:
        value, sparse = smooth.value_and_gradient(x.tolist(), n_joints, shaping)
        grad = np.zeros(n_features)
        for index, d in sparse.items():
            grad[index] = d
        return value, grad

    return function


def lean_module(module: torch.nn.Module, n_joints: int, temperature_deg: Optional[float] = None,
                shaping: float = 0.0) -> Optional[FeatureFunction]:
    """Return a numpy value-and-gradient function of a surrogate module, or None.

    Args:
        module: ``SmoothErgonomics`` or ``SurrogateNet``; anything else gives None.
        n_joints: How many leading encoded features are joints (they get a gradient).
        temperature_deg: Replaces the temperature of the smooth relaxation, or of a network's
            prior; None keeps the module's own.
        shaping: For the smooth relaxation: weight of its group scores added to the value
            (``ScalarSmooth.value_and_gradient``); networks take none.

    Returns:
        ``function(features (n,)) -> (value, gradient (n,))``, degrees and kg as encoded, or
        None if the module is not one this module can copy.
    """
    if isinstance(module, SmoothErgonomics):
        smooth = ScalarSmooth(module.kind, temperature_deg or module.temperature_deg,
                              module.thresholds)
        return _smooth_function(smooth, n_joints, len(smooth.features), shaping)
    if shaping:
        return None
    if isinstance(module, SurrogateNet):
        if not all(isinstance(layer, torch.nn.Linear) or type(layer) in _ACTIVATIONS
                   for layer in module.mlp):
            return None
        prior = None
        if module.prior is not None:
            prior = ScalarSmooth(module.prior.kind,
                                 temperature_deg or module.prior.temperature_deg,
                                 module.prior.thresholds)
        return _LeanNet(module, prior, n_joints)
    return None
