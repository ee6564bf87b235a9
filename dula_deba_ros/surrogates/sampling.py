"""Seeded sampling of postures and task parameters for training and testing the surrogates.

Two distributions: ``uniform`` (uniform in the ranges of motion, task parameters over their
full ranges) and ``balanced`` (the paper's: sampled around neutral, then thinned until every
label has the same count).
"""
from dataclasses import dataclass
import logging

import numpy as np

from dula_deba_ros.ergonomics.joints import (
    CANONICAL_JOINTS, DEFAULT_RANGE_OF_MOTION_DEG, JOINT_INDEX, NUM_JOINTS)
from dula_deba_ros.ergonomics.task import LOAD_MODES, REBA_LEGS, TaskParameters
from dula_deba_ros.ergonomics.thresholds import Thresholds
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.surrogates.encoding import encode, labels, SCORE_RANGE

LOGGER = logging.getLogger(__name__)

LOW_DEG = np.array([DEFAULT_RANGE_OF_MOTION_DEG[j][0] for j in CANONICAL_JOINTS])
HIGH_DEG = np.array([DEFAULT_RANGE_OF_MOTION_DEG[j][1] for j in CANONICAL_JOINTS])
# Where "around neutral" is centred: 0 everywhere but the elbows, whose RULA/REBA neutral band
# is 60-100 deg of flexion.
NEUTRAL_DEG = np.zeros(NUM_JOINTS)
NEUTRAL_DEG[[JOINT_INDEX['right_elbow_flexion'], JOINT_INDEX['left_elbow_flexion']]] = 80.0
MAX_LOAD_KG = 20.0


@dataclass(frozen=True)
class Sample:
    """Encoded inputs and exact labels of one side.

    Attributes:
        inputs: (n, n_features) float32, :func:`encoding.encode` order.
        labels: (n,) int8 exact scores.
    """

    inputs: np.ndarray
    labels: np.ndarray


def uniform_postures(rng: np.random.Generator, n: int) -> np.ndarray:
    """Postures uniform in the default ranges of motion, (n, 22), degrees."""
    return rng.uniform(LOW_DEG, HIGH_DEG, size=(n, NUM_JOINTS))


def neutral_postures(rng: np.random.Generator, n: int, whole_degrees: float = 0.0
                     ) -> np.ndarray:
    """Postures around neutral with a random spread per posture, (n, 22), degrees.

    Each posture draws a spread in [0.02, 0.7] of the half range, so the sample covers
    everything from near-neutral postures (low scores) to wide ones. A fraction
    ``whole_degrees`` is rounded to whole degrees, which puts joints exactly on band edges.
    """
    spread = rng.uniform(0.02, 0.7, size=(n, 1)) * (HIGH_DEG - LOW_DEG) / 2
    angles = np.clip(NEUTRAL_DEG + rng.standard_normal((n, NUM_JOINTS)) * spread,
                     LOW_DEG, HIGH_DEG)
    whole = rng.random(n) < whole_degrees
    angles[whole] = np.round(angles[whole])
    return angles


def random_tasks(rng: np.random.Generator, n: int, around_neutral: bool = False
                 ) -> TaskParameters:
    """Task parameters over their full ranges, one set per posture.

    Args:
        rng: The generator.
        n: Number of postures.
        around_neutral: Draw a per-posture probability in [0, 0.6] for the score-raising
            flags (and for a non-zero load) instead of 0.5, so that low scores are common.
    """
    flag = rng.random
    p = rng.uniform(0.0, 0.6, n) if around_neutral else np.full(n, 0.5)
    load = np.where(flag(n) < 0.5, rng.uniform(0, MAX_LOAD_KG, n),
                    rng.integers(0, int(MAX_LOAD_KG) + 1, n).astype(float))
    load[flag(n) > p + 0.25] = 0.0
    return TaskParameters(
        shoulder_raised=flag(n) < p, arm_supported=flag(n) < 0.5, load_kg=load,
        shock=flag(n) < 0.6 * p, legs_supported=flag(n) >= p, trunk_supported=flag(n) < 0.3,
        muscle_use=flag(n) < p, load_mode=np.array(LOAD_MODES)[rng.integers(0, 3, n)],
        force_rule=np.where(flag(n) < 0.5, 'worksheet', 'paper'),
        legs=np.array(REBA_LEGS)[rng.integers(0, 4, n)], coupling=rng.integers(0, 4, n))


def uniform_sample(kind: str, rng: np.random.Generator, n: int,
                   thresholds: Thresholds = Thresholds()) -> Sample:
    """Uniform-ROM sample of one side (the right; the left is its mirror image)."""
    angles, task = uniform_postures(rng, n), random_tasks(rng, n)
    return Sample(encode(kind, angles, task), labels(kind, angles, task, 'right', thresholds))


def balanced_sample(kind: str, rng: np.random.Generator, n: int,
                    thresholds: Thresholds = Thresholds(), chunk: int = 200_000,
                    max_chunks: int = 10_000) -> Sample:
    """Label-balanced sample: every label 1..max gets ``n // n_labels`` postures.

    Postures are drawn around neutral in chunks, scored exactly, and each label keeps the
    first draws until its quota is full (the paper's procedure).

    Raises:
        ConfigError: A label cannot be filled within ``max_chunks`` chunks.
    """
    low, high = SCORE_RANGE[kind]
    n_labels = high - low + 1
    quota = max(1, n // n_labels)
    kept_x, kept_y = [], []
    counts = np.zeros(n_labels, dtype=int)
    for _ in range(max_chunks):
        angles, task = neutral_postures(rng, chunk), random_tasks(rng, chunk, True)
        y = labels(kind, angles, task, 'right', thresholds)
        take = np.zeros(chunk, dtype=bool)
        for label in range(low, high + 1):
            where = np.flatnonzero(y == label)[: quota - counts[label - low]]
            take[where] = True
            counts[label - low] += where.size
        if take.any():
            kept_x.append(encode(kind, angles[take], task.rows(take, chunk)))
            kept_y.append(y[take])
        if (counts >= quota).all():
            break
    else:
        raise ConfigError(f'balanced sampling of {kind} could not fill labels '
                          f'{[low + i for i in np.flatnonzero(counts < quota)]}')
    x, y = np.concatenate(kept_x), np.concatenate(kept_y)
    order = rng.permutation(y.size)
    return Sample(x[order], y[order])
