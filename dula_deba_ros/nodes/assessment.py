"""Score postures with RULA, REBA, DULA and DEBA at once, and describe the result; no ROS.

The core of the ``ergonomics_monitor`` node (and of ``dula-deba bringup``'s report): an
:class:`Assessor` is configured once (:class:`MonitorConfig`) and scores a batch of postures
(radians, shape (n, 22)) with every method asked for, vectorized; an :class:`Assessment`
turns the result into the contents of diagnostic statuses (:class:`StatusContent`, plain
strings and levels), which the node copies into ``diagnostic_msgs`` messages. This module
imports no ROS package.

Levels (``diagnostic_msgs/DiagnosticStatus``): RULA action level 1 and REBA risk levels 0-1
(negligible, low) are OK; RULA 2-3 and REBA 2-3 (medium, high) WARN; RULA 4 and REBA 4 (very
high) ERROR. DULA and DEBA take the level of their rounded score's band.
"""
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Optional

import numpy as np

from dula_deba_ros.ergonomics.bands import (
    reba_risk_level, REBA_RISK_LEVELS, rula_action_level, RULA_ACTION_LEVELS)
from dula_deba_ros.ergonomics.joints import NUM_JOINTS, SIDES
from dula_deba_ros.ergonomics.reba import reba, REBA_PARTS
from dula_deba_ros.ergonomics.rula import rula, RULA_PARTS
from dula_deba_ros.ergonomics.task import TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import check_positive, CheckpointError, ConfigError
from dula_deba_ros.nodes.diagnostic_cdr import ERROR, OK, StatusContent, WARN
from dula_deba_ros.surrogates.encoding import VALUE_RANGE

METHODS = ('rula', 'reba', 'dula', 'deba')
SURROGATES = ('dula', 'deba')
SIDE_CHOICES = ('worse', 'right', 'left')
# Status level by RULA action level (index 1..4) and by REBA risk level (index 0..4).
_RULA_LEVEL = (ERROR, OK, WARN, WARN, ERROR)
_REBA_LEVEL = (OK, OK, WARN, WARN, ERROR)
_PARTS = {'rula': RULA_PARTS, 'reba': REBA_PARTS}
# Key-value keys of the part scores, side by side: right.upper_arm, ..., left.score.
_PART_KEYS = {m: tuple(f'{side}.{part}' for side in SIDES for part in parts)
              for m, parts in _PARTS.items()}
# Highest score of each method's scale (RULA 7, REBA 15), from the surrogates' value range.
_TOP = {'rula': VALUE_RANGE['dula'][1], 'dula': VALUE_RANGE['dula'][1],
        'reba': VALUE_RANGE['deba'][1], 'deba': VALUE_RANGE['deba'][1]}


@dataclass(frozen=True)
class MonitorConfig:
    """What the monitor scores and how; validated here, once.

    Attributes:
        methods: Subset of :data:`METHODS`, in that order.
        side: ``'worse'`` (the worse side of each posture), ``'right'`` or ``'left'``: the
            side whose score and gradient are published.
        task: Task parameters (scalars).
        thresholds: Thresholds of spec section 2.
        model_paths: ``{'dula': path, 'deba': path}``; an empty path means the shipped model.
        gradient_temperature_deg: Steering-gradient temperature of the surrogates (deg); None
            for the models' own gradients.
    """

    methods: tuple = METHODS
    side: str = 'worse'
    task: TaskParameters = TaskParameters()
    thresholds: Thresholds = Thresholds()
    model_paths: dict = field(default_factory=lambda: {'dula': '', 'deba': ''})
    gradient_temperature_deg: Optional[float] = 2.0

    def __post_init__(self):
        """Check the methods, the side and the temperature."""
        methods = tuple(str(m) for m in self.methods)
        unknown = sorted(set(methods) - set(METHODS))
        if unknown or not methods:
            raise ConfigError(f'methods must be a non-empty subset of {METHODS}, '
                              f'got {list(methods)}')
        object.__setattr__(self, 'methods', tuple(m for m in METHODS if m in methods))
        if self.side not in SIDE_CHOICES:
            raise ConfigError(f'side must be one of {SIDE_CHOICES}, got {self.side!r}')
        temperature = self.gradient_temperature_deg
        if temperature is not None:
            check_positive('gradient_temperature_deg', temperature)


def status_name(method: str) -> str:
    """Return the diagnostic status name of ``method`` (or ``'input'``)."""
    return f'ergonomics: {method}'


def error_statuses(methods, problem: str) -> list:
    """Statuses of a message that could not be scored: every method at ERROR, no scores."""
    return [StatusContent(status_name(m), ERROR, f'bad joint state: {problem}',
                          (('error', problem),)) for m in methods]


def load_surrogates(config: MonitorConfig) -> dict:
    """Load the DULA/DEBA models that ``config.methods`` name (torch; slow, once).

    Returns:
        Method name to :class:`~dula_deba_ros.surrogates.model.Surrogate`.

    Raises:
        CheckpointError, InputFileError: A model is missing or unreadable.
    """
    from dula_deba_ros.surrogates.model import Surrogate
    out = {}
    for kind in SURROGATES:
        if kind in config.methods:
            path = config.model_paths.get(kind, '')
            t = config.gradient_temperature_deg
            out[kind] = Surrogate.load(path, t) if path else Surrogate.shipped(kind, t)
            if path:
                check_model_kind(out[kind].kind, kind, path)
    return out


def check_model_kind(found: str, expected: str, path: str) -> None:
    """Refuse a checkpoint of the other surrogate (``deba.pt`` given as the DULA model).

    Raises:
        CheckpointError: ``found`` is not ``expected``; the message names the file.
    """
    if found != expected:
        raise CheckpointError(f'{path}: a {found.upper()} checkpoint, given as the '
                              f'{expected.upper()} model ({expected}_model)')


class Assessor:
    """Scores batches of postures with the configured methods.

    Args:
        config: What to score.
        surrogates: Method name to a loaded surrogate; default :func:`load_surrogates`.
    """

    def __init__(self, config: MonitorConfig, surrogates: Optional[dict] = None):
        """Load (or take) the surrogates and apply ``config``."""
        self.surrogates = load_surrogates(config) if surrogates is None else dict(surrogates)
        self.configure(config)

    def configure(self, config: MonitorConfig) -> None:
        """Apply a new configuration (same methods and models; new task, side, thresholds)."""
        missing = [m for m in SURROGATES if m in config.methods and m not in self.surrogates]
        if missing:
            raise ConfigError(f'no surrogate model for {missing}')
        self.config = config

    def assess(self, angles_rad: np.ndarray) -> 'Assessment':
        """Score postures, shape (n, 22), radians; every method in one vectorized call."""
        angles_rad = np.asarray(angles_rad, dtype=float)
        if angles_rad.ndim != 2 or angles_rad.shape[1] != NUM_JOINTS:
            raise ConfigError(f'postures must have shape (n, {NUM_JOINTS}), '
                              f'got {angles_rad.shape}')
        c = self.config
        angles_deg = np.rad2deg(angles_rad)
        results = {}
        if 'rula' in c.methods:
            results['rula'] = rula(angles_deg, c.task, c.thresholds)
        if 'reba' in c.methods:
            results['reba'] = reba(angles_deg, c.task, c.thresholds)
        for kind in SURROGATES:
            if kind in c.methods:
                # One posture (a live stream's usual batch): the one-posture path, with only
                # the published side's gradient.
                surrogate = self.surrogates[kind]
                if len(angles_rad) == 1 and surrogate.serves_one_posture(angles_rad, c.task):
                    results[kind] = surrogate.one_posture(angles_rad, c.task, gradient=c.side)
                else:
                    results[kind] = self.surrogates[kind].evaluate(angles_rad, c.task)
        return Assessment(angles_rad, results, c.side)


@dataclass(frozen=True)
class Assessment:
    """Scores of a batch of postures by every configured method.

    Attributes:
        angles_rad: The postures, shape (n, 22), radians.
        results: Method name to its result (``RulaResult``, ``RebaResult`` or
            ``SurrogateResult``), arrays over (n,).
        side: The side choice of :class:`MonitorConfig`.
    """

    angles_rad: np.ndarray
    results: dict
    side: str
    # Arrays computed once per method: ``(name, method)`` to array.
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __len__(self) -> int:
        """Number of postures."""
        return len(self.angles_rad)

    def _sides(self, method: str) -> tuple:
        """``(reported, worse, right, left, score)`` of ``method``, per posture, Python lists.

        ``reported`` and ``worse`` index :data:`SIDES` (the published side, and 0 where the
        right side is worse or equal, 1 where the left is); ``right`` and ``left`` are the two
        sides' scores, ``score`` the reported side's. Python lists, made once: a status is
        usually one posture, where numpy's per-call cost dominates.
        """
        if ('sides', method) not in self._cache:
            result = self.results[method]
            if method in SURROGATES:
                right = np.asarray(result.right, dtype=float).tolist()
                left = np.asarray(result.left, dtype=float).tolist()
            else:
                right, left = result.right.score.tolist(), result.left.score.tolist()
            worse = [int(b > a) for a, b in zip(right, left)]
            reported = worse if self.side == 'worse' else [SIDES.index(self.side)] * len(worse)
            scores = [float(b if s else a) for s, a, b in zip(reported, right, left)]
            self._cache['sides', method] = reported, worse, right, left, scores
        return self._cache['sides', method]

    def reported_side(self, method: str) -> np.ndarray:
        """Index into :data:`SIDES` of the side whose score is published, shape (n,).

        With side ``'worse'``: 0 where the right side is worse or equal, 1 where the left is.
        """
        return np.asarray(self._sides(method)[0], dtype=np.intp)

    def score(self, method: str) -> np.ndarray:
        """Score of the reported side, shape (n,): integer for RULA/REBA, continuous else."""
        if ('score', method) not in self._cache:
            self._cache['score', method] = np.asarray(self._sides(method)[4], dtype=float)
        return self._cache['score', method]

    def gradient(self, method: str) -> np.ndarray:
        """Gradient of a surrogate's reported side, shape (n, 22), score per radian."""
        if ('gradient', method) not in self._cache:
            result = self.results[method]
            if result.gradient_left is None or result.gradient_right is None:
                # Only the reported side's gradient was computed (one-posture scoring).
                gradient = (result.gradient_right if result.gradient_left is None
                            else result.gradient_left)
            else:
                gradient = np.where(self.reported_side(method)[:, None] == 1,
                                    result.gradient_left, result.gradient_right)
            self._cache['gradient', method] = gradient
        return self._cache['gradient', method]

    @cached_property
    def _rows(self) -> dict:
        """Method name to the per-posture fields of its status, as Python lists, made once.

        Each is ``(band, extra)``: the reported score's band, and per posture the part scores
        (RULA/REBA, ints in :data:`_PART_KEYS` order) or ``(right, left, rounded, gradient
        norm)`` (DULA/DEBA).
        """
        rows = {}
        for m, result in self.results.items():
            _, _, right, left, scores = self._sides(m)
            # round() of a float rounds half to even, as np.rint.
            rounded = np.array([min(max(round(x), 1), _TOP[m]) for x in scores])
            band = (rula_action_level(rounded) if m in ('rula', 'dula')
                    else reba_risk_level(rounded)).tolist()
            if m in SURROGATES:
                norms = np.linalg.norm(self.gradient(m), axis=-1).tolist()
                extra = list(zip(right, left, rounded.tolist(), norms))
            else:
                extra = np.stack([getattr(of_side, part) for of_side in (result.right, result.left)
                                  for part in _PARTS[m]], axis=-1).tolist()
            rows[m] = (band, extra)
        return rows

    def statuses(self, index: int) -> list:
        """The diagnostic statuses of posture ``index``, one per method."""
        return [self._status(method, index) for method in self.results]

    def _status(self, method: str, i: int) -> StatusContent:
        reported, worse, _, _, scores = self._sides(method)
        bands, extras = self._rows[method]
        side, worse, score, band = SIDES[reported[i]], SIDES[worse[i]], scores[i], bands[i]
        exact = method in ('rula', 'reba')
        if method in ('rula', 'dula'):
            level, text, band_key = _RULA_LEVEL[band], RULA_ACTION_LEVELS[band], 'action_level'
        else:
            level, text, band_key = _REBA_LEVEL[band], REBA_RISK_LEVELS[band], 'risk_level'
        shown = f'{int(score)}' if exact else f'{score:.2f}'
        values = [('score', shown), ('side', side), ('worse_side', worse),
                  (band_key, str(band)), (band_key.split('_')[0], text)]
        if exact:
            values += zip(_PART_KEYS[method], map(str, extras[i]))
        else:
            right, left, rounded, norm = extras[i]
            values += [('right', f'{right:.3f}'), ('left', f'{left:.3f}'),
                       ('rounded', str(rounded)), ('gradient_norm', f'{norm:.3f}')]
        message = f'{method.upper()} {shown} ({side} side): {text}'
        return StatusContent(status_name(method), level, message, tuple(values))


def task_defaults() -> dict:
    """Parameter name (``task.<field>``) to default, for the task fields a scalar can set.

    RULA's optional group-B fields (``*_b``, default "as group A") have no parameter.
    """
    return {f'task.{f.name}': f.default for f in fields(TaskParameters)
            if f.default is not None}


def threshold_defaults() -> dict:
    """Parameter name (``thresholds.<field>``) to default, degrees."""
    return {f'thresholds.{name}': value for name, value in Thresholds().as_dict().items()}


def task_and_thresholds(values: dict) -> tuple:
    """The TaskParameters and Thresholds of flat ``task.*`` and ``thresholds.*`` values."""
    task = {k.split('.', 1)[1]: v for k, v in values.items() if k.startswith('task.')}
    thresholds = {k.split('.', 1)[1]: v for k, v in values.items()
                  if k.startswith('thresholds.')}
    return TaskParameters.from_mapping(task), Thresholds.from_mapping(thresholds)


def config_from_parameters(values: dict) -> MonitorConfig:
    """Build a :class:`MonitorConfig` from flat parameter values.

    Args:
        values: ``task.<field>`` and ``thresholds.<field>`` entries, ``methods``, ``side``,
            ``dula_model``, ``deba_model`` (paths, empty for the shipped models) and
            ``gradient_temperature_deg`` (0 or less: the models' own gradients).

    Raises:
        ConfigError: A value is invalid; the message names the parameter.
    """
    task, thresholds = task_and_thresholds(values)
    temperature = float(values.get('gradient_temperature_deg', 2.0))
    return MonitorConfig(
        methods=tuple(values.get('methods', METHODS)), side=values.get('side', 'worse'),
        task=task, thresholds=thresholds,
        model_paths={kind: str(values.get(f'{kind}_model', '')) for kind in SURROGATES},
        gradient_temperature_deg=temperature if temperature > 0 else None)
