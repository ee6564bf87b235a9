"""No public scorer returns a non-finite value, or raises a foreign error, on finite input.

Property-based (hypothesis) over extreme finite inputs: +-1e300, the largest floats, subnormals,
zeros, and batches mixing them with ordinary angles. For each scorer -- exact RULA and REBA, the
smooth relaxation (numpy and plain floats), the DULA/DEBA surrogates (batch, one posture, own and
steering gradients), the optimization objectives and the monitor's assessment -- the result is
finite, or the call raises the package's own error.
"""
import math

from hypothesis import given, HealthCheck, settings, strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest

from dula_deba_ros.ergonomics import NUM_JOINTS, reba, rula
from dula_deba_ros.ergonomics.joints import check_range_of_motion, DEFAULT_ROM_MARGIN_DEG
from dula_deba_ros.exceptions import DulaDebaError, JointError
from dula_deba_ros.nodes.assessment import Assessor, MonitorConfig
from dula_deba_ros.optimization.objective import make_objective
from dula_deba_ros.surrogates.encoding import FEATURES, JOINT_FEATURES
from dula_deba_ros.surrogates.model import Surrogate
from dula_deba_ros.surrogates.smooth_numpy import SmoothGradient
from dula_deba_ros.surrogates.smooth_scalar import ScalarSmooth

EXTREMES = (1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308, 5e-324, -5e-324,
            2.2250738585072014e-308, 3.4e38, -3.4e38, 1e10, 0.0, -0.0)
SETTINGS = settings(max_examples=25, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])
# One angle: an extreme, or any finite double.
angle = st.one_of(st.sampled_from(EXTREMES), st.floats(allow_nan=False, allow_infinity=False))
posture = hnp.arrays(np.float64, (NUM_JOINTS,), elements=angle)
batch = st.integers(1, 20).flatmap(
    lambda n: hnp.arrays(np.float64, (n, NUM_JOINTS), elements=angle))


def mixed_batch(seed: int, n: int = 3000) -> np.ndarray:
    """A large batch (n, 22): ordinary angles (rad) with extremes at random places."""
    rng = np.random.default_rng(seed)
    out = rng.normal(0.0, 1.0, (n, NUM_JOINTS))
    where = rng.random(out.shape) < 0.3
    # Extremes whose degrees are finite too (1.8e308 rad is inf deg: a package error).
    out[where] = rng.choice([v for v in EXTREMES if abs(v) <= 1e300], int(where.sum()))
    return out


def finite(*arrays) -> bool:
    """Whether every array given (None skipped) is finite throughout."""
    return all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays if a is not None)


def outcome(call):
    """Run ``call``; return its result, or None where it raised the package's own error."""
    try:
        with np.errstate(all='ignore'):
            return call()
    except DulaDebaError:
        return None


@pytest.fixture(scope='module')
def surrogates():
    """The shipped DULA and DEBA, with steering and with their own gradients."""
    return {(kind, t): Surrogate.shipped(kind, t) for kind in ('dula', 'deba')
            for t in (2.0, None)}


@pytest.fixture(scope='module')
def assessor(surrogates):
    """The monitor's scorer over every method."""
    return Assessor(MonitorConfig(), {k: surrogates[k, 2.0] for k in ('dula', 'deba')})


@pytest.fixture(scope='module')
def objectives():
    """Every optimization objective of the node and the command."""
    return {model: make_objective(model) for model in ('dula', 'deba', 'soft', 'rula', 'reba')}


@SETTINGS
@given(angles=batch)
def test_exact_scores_are_finite(angles):
    for scorer in (rula, reba):
        result = outcome(lambda: scorer(np.rad2deg(angles)))
        if result is not None:
            for side in (result.right, result.left):
                assert finite(side.score), (scorer.__name__, angles)
                assert np.all((side.score >= 1) & (side.score <= 15))


@SETTINGS
@given(angles=st.one_of(batch, posture))
def test_surrogates_are_finite(surrogates, angles):
    for (kind, temperature), surrogate in surrogates.items():
        for gradient in (True, False, 'worse'):
            result = outcome(lambda: surrogate.evaluate(angles, gradient=gradient))
            if result is None:
                continue
            assert finite(result.right, result.left, result.value, result.gradient,
                          result.gradient_right, result.gradient_left), (kind, temperature)
            low, high = (1, 7) if kind == 'dula' else (1, 15)
            assert np.all((result.rounded >= low) & (result.rounded <= high))


@SETTINGS
@given(angles=posture, gradient=st.sampled_from(('both', 'worse', 'right', 'left', 'none')))
def test_one_posture_path_is_finite(surrogates, angles, gradient):
    for surrogate in surrogates.values():
        result = outcome(lambda: surrogate.one_posture(angles, gradient=gradient))
        if result is not None:
            assert finite(result.value, result.gradient_right, result.gradient_left,
                          result.rounded)


@SETTINGS
@given(angles=batch)
def test_smooth_relaxation_is_finite(angles):
    for kind in ('dula', 'deba'):
        smooth = Surrogate.smooth(kind, 2.0)
        result = outcome(lambda: smooth.evaluate(angles))
        if result is not None:
            assert finite(result.value, result.gradient), kind


@SETTINGS
@given(features=st.lists(angle, min_size=14, max_size=14))
def test_smooth_modules_are_finite_on_encoded_inputs(features):
    for kind in ('dula', 'deba'):
        n, joints = len(FEATURES[kind]), len(JOINT_FEATURES[kind])
        inputs = [float(v) for v in features[:joints]] + [0.0] * (n - joints)
        value, gradient = outcome(lambda: ScalarSmooth(kind, 2.0).value_and_gradient(
            inputs, joints)) or (0.0, [])
        assert math.isfinite(value) and finite(gradient), kind
        out = outcome(lambda: SmoothGradient(kind, 2.0).value_and_gradient(np.array([inputs])))
        if out is not None:
            assert finite(*out), kind


@SETTINGS
@given(angles=batch)
def test_objectives_are_finite(objectives, angles):
    for model, objective in objectives.items():
        values = outcome(lambda: objective.values(angles))
        assert values is None or finite(values), model
        if objective.differentiable:
            got = outcome(lambda: objective.value_and_gradient(angles[0]))
            assert got is None or (math.isfinite(got[0]) and finite(got[1])), model


@SETTINGS
@given(angles=st.one_of(batch, posture.map(lambda p: p[None])))
def test_the_monitor_assessment_is_finite(assessor, angles):
    assessment = outcome(lambda: assessor.assess(angles))
    if assessment is None:
        # Only where an angle in degrees is not finite (beyond 3e306 rad).
        assert not finite(np.rad2deg(angles))
        return
    for index in range(len(assessment)):
        for status in assessment.statuses(index):
            score = dict(status.values)['score']
            assert math.isfinite(float(score)), status
    for method in ('dula', 'deba'):
        assert finite(assessment.score(method), assessment.gradient(method))


@settings(max_examples=5, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_huge_mixed_batches_are_finite(surrogates, objectives, assessor, seed):
    angles = mixed_batch(seed)
    with np.errstate(all='ignore'):
        for scorer in (rula, reba):
            result = scorer(np.rad2deg(angles))
            assert finite(result.right.score, result.left.score)
        for surrogate in surrogates.values():
            result = surrogate.evaluate(angles)
            assert finite(result.value, result.gradient_right, result.gradient_left)
        assert finite(objectives['dula'].values(angles), objectives['soft'].values(angles))
        assessment = assessor.assess(angles[:300])
        assert finite(*(assessment.score(m) for m in ('rula', 'reba', 'dula', 'deba')))
        assert all(assessment.statuses(i) for i in range(0, 300, 37))


@SETTINGS
@given(angles=posture)
def test_the_range_check_passes_or_names_a_joint(angles):
    try:
        check_range_of_motion(angles)
    except JointError as error:
        assert 'beyond the range of motion' in str(error)
        return
    # Passed: every angle is within its range by the margin, so no extreme got through.
    assert np.all(np.abs(np.rad2deg(angles)) <= 180.0 + DEFAULT_ROM_MARGIN_DEG)
