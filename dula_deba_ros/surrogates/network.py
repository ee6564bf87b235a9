"""The DULA/DEBA network: a config dataclass beside the model, input scaling inside it."""
from dataclasses import asdict, dataclass, field
from typing import Optional

import torch
from torch import nn

from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.surrogates.encoding import check_kind, FEATURES

ACTIVATIONS = {'relu': nn.ReLU, 'silu': nn.SiLU, 'gelu': nn.GELU, 'softplus': nn.Softplus,
               'tanh': nn.Tanh}


@dataclass(frozen=True)
class SurrogateConfig:
    """Architecture of a surrogate.

    Attributes:
        kind: ``'dula'`` or ``'deba'``.
        hidden: Hidden layer widths; None gives the paper's.
        activation: One of :data:`ACTIVATIONS`.
        band_features: Add soft band-edge features: ``sigmoid((x - edge) / temperature)`` for
            every edge where the exact score can change (``encoding.band_edges``), beside the
            scaled raw inputs. Off gives the paper's plain network.
        band_temperature: Softness of those steps in each feature's unit (deg; 0.1 kg for
            loads); learnable per edge when ``learn_temperature``.
        learn_temperature: Whether each edge's temperature is trained.
        edges: The band edges (filled in by ``training.build_model``).
    """

    kind: str = 'dula'
    hidden: Optional[tuple] = None
    activation: str = 'relu'
    band_features: bool = False
    band_temperature: float = 1.0
    learn_temperature: bool = True
    edges: tuple = field(default=(), compare=False)

    def __post_init__(self):
        """Validate and fill in the paper's hidden layers."""
        check_kind(self.kind)
        if self.hidden is None:
            # The paper's: 124, 124, 124 and 7 (DULA) or 12 (DEBA) units.
            object.__setattr__(self, 'hidden', (124, 124, 124, 7 if self.kind == 'dula' else 12))
        object.__setattr__(self, 'hidden', tuple(int(h) for h in self.hidden))
        if not self.hidden or min(self.hidden) < 1:
            raise ConfigError(f'hidden layers must be positive widths, got {self.hidden}')
        if self.activation not in ACTIVATIONS:
            raise ConfigError(f'unknown activation {self.activation!r}; '
                              f'expected one of {sorted(ACTIVATIONS)}')
        check_positive('band_temperature', self.band_temperature)
        object.__setattr__(self, 'edges', tuple(tuple(float(v) for v in e)
                                                for e in self.edges))

    @property
    def n_inputs(self) -> int:
        """Number of encoded inputs."""
        return len(FEATURES[self.kind])

    def as_dict(self) -> dict:
        """Return the config as plain values, for checkpoints."""
        out = asdict(self)
        out['hidden'] = list(self.hidden)
        out['edges'] = [list(e) for e in self.edges]
        return out


class SurrogateNet(nn.Module):
    """Fully connected surrogate of RULA (DULA) or REBA Score C (DEBA); one continuous output.

    The input is :func:`encoding.encode`'s (degrees, kg, flags); the network scales it itself
    with fixed ``offset``/``scale`` buffers, so a checkpoint carries its own normalization.
    """

    def __init__(self, config: SurrogateConfig, offset: torch.Tensor = None,
                 scale: torch.Tensor = None):
        """Build the layers; ``offset``/``scale`` (n_inputs,) normalize the raw inputs."""
        super().__init__()
        self.config = config
        n_in = config.n_inputs
        self.register_buffer('offset', torch.zeros(n_in) if offset is None
                             else torch.as_tensor(offset, dtype=torch.float32))
        self.register_buffer('scale', torch.ones(n_in) if scale is None
                             else torch.as_tensor(scale, dtype=torch.float32))
        width = n_in
        if config.band_features:
            if not config.edges:
                raise ConfigError('band_features needs the band edges in the config')
            index, value, unit = zip(*config.edges)
            self.register_buffer('edge_index', torch.tensor(index, dtype=torch.long))
            self.register_buffer('edge_value', torch.tensor(value, dtype=torch.float32))
            self.register_buffer('edge_unit', torch.tensor(unit, dtype=torch.float32))
            # log of the temperature in each edge's unit, so it stays positive.
            log_t = torch.full((len(index),), float(config.band_temperature)).log()
            self.log_temperature = nn.Parameter(log_t, requires_grad=config.learn_temperature)
            width += len(index)
        layers = []
        for hidden in config.hidden:
            layers += [nn.Linear(width, hidden), ACTIVATIONS[config.activation]()]
            width = hidden
        layers.append(nn.Linear(width, 1))
        self.mlp = nn.Sequential(*layers)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Scaled inputs and soft band features, (..., n_in) -> (..., width)."""
        scaled = (x - self.offset) / self.scale
        if not self.config.band_features:
            return scaled
        temperature = self.log_temperature.exp() * self.edge_unit        # (n_edges,)
        steps = torch.sigmoid((x[..., self.edge_index] - self.edge_value) / temperature)
        return torch.cat([scaled, 2.0 * steps - 1.0], dim=-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Return the continuous score, (..., n_in) -> (...)."""
        return self.mlp(self.features(x)).squeeze(-1)
