"""One posture's surrogate value and gradient without torch: the optimizers' fast path.

SLSQP asks for one value and one gradient at a time, a few hundred times a solve. A torch
forward and backward of one posture costs milliseconds in operator dispatch; this module copies
the network's weights into numpy (:mod:`~dula_deba_ros.surrogates.fast`, backward by hand) and
scores the smooth relaxation with :mod:`~dula_deba_ros.surrogates.smooth_scalar`, for tens to
hundreds of microseconds. It understands the package's surrogates: the smooth relaxation
(``SmoothGradient``) and ``SurrogateNet`` (scaled inputs, soft band features, a ReLU, SiLU,
GELU, Softplus or Tanh MLP); for any other module :func:`lean_module` returns None and the
caller falls back to torch.
"""
from typing import Callable, Optional

import numpy as np

from dula_deba_ros.surrogates.fast import ACTIVATIONS as NUMPY_ACTIVATIONS, NumpyNet
from dula_deba_ros.surrogates.network import SurrogateNet
from dula_deba_ros.surrogates.smooth_numpy import SmoothGradient
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

# value_and_gradient(features (n,), float64) -> (value, d value / d features (n,)).
FeatureFunction = Callable[[np.ndarray], tuple]


def _net_function(net: NumpyNet) -> FeatureFunction:
    def function(x: np.ndarray) -> tuple:
        values, grads = net.value_and_gradient(np.asarray(x, dtype=np.float64)[None])
        return float(values[0]), grads[0]

    return function


def _smooth_function(smooth: ScalarSmooth, n_joints: int, n_features: int,
                     shaping: float) -> FeatureFunction:
    def function(x: np.ndarray) -> tuple:
        value, joint_grad = smooth.value_and_gradient(x.tolist(), n_joints, shaping)
        grad = np.zeros(n_features)
        grad[:n_joints] = joint_grad
        return value, grad

    return function


def lean_module(module, n_joints: int, shaping: float = 0.0) -> Optional[FeatureFunction]:
    """Return a numpy value-and-gradient function of a surrogate module, or None.

    Args:
        module: ``SmoothGradient`` or ``SurrogateNet``; anything else gives None.
        n_joints: How many leading encoded features are joints (they get a gradient).
        shaping: For the smooth relaxation: weight of its group scores added to the value
            (``ScalarSmooth.value_and_gradient``); networks take none.

    Returns:
        ``function(features (n,)) -> (value, gradient (n,))``, degrees and kg as encoded, or
        None if the module is not one this module can copy.
    """
    if isinstance(module, SmoothGradient):
        smooth = ScalarSmooth(module.kind, module.temperature_deg, module.thresholds)
        return _smooth_function(smooth, n_joints, len(smooth.features), shaping)
    if shaping or not isinstance(module, SurrogateNet):
        return None
    if module.config.activation not in NUMPY_ACTIVATIONS:
        return None
    return _net_function(NumpyNet(module, dtype=np.float64))
