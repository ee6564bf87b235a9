"""The posture optimizer node's core: a solver from parameter values, a result as JSON; no ROS.

Builds the objective and solver of :mod:`dula_deba_ros.optimization` (the API the
``dula-deba optimize`` command uses) from the node's flat parameter values, and turns an
:class:`~dula_deba_ros.optimization.result.OptimizationResult` into the JSON summary the
``optimize_posture`` service answers with; in continuous mode, the
:class:`~dula_deba_ros.optimization.continuous.ContinuousSolver` and the JSON of each of its
solves (``optimizer/state``).
"""
import json
import math
from typing import Optional

from dula_deba_ros.exceptions import check_positive, ConfigError
from dula_deba_ros.nodes.assessment import check_model_kind, task_and_thresholds

# ``service``: solve on optimize_posture only; ``continuous``: also re-solve the newest posture.
MODES = ('service', 'continuous')


def build_solver(values: dict, human):
    """Return the solver the parameters describe.

    Args:
        values: ``model``, ``model_path``, ``solver``, ``side``, ``tolerance_m``,
            ``orientation_tolerance_deg`` (0: free), ``free_joints`` (empty: the default),
            ``deadline_s`` (0: none), ``soft_kind``, ``soft_temperature_deg``,
            ``cem_samples``, ``seed``, and the ``task.*`` and ``thresholds.*`` values.
        human: The :class:`~dula_deba_ros.kinematics.human.HumanModel`.

    Raises:
        ConfigError: A value is invalid or the model and solver do not go together (the
            model, the solver and the mode are checked by the node's parameter specs).
        CheckpointError: ``model_path`` is missing, unreadable or of the other model.
    """
    from dula_deba_ros.optimization.cem import CemSolver
    from dula_deba_ros.optimization.objective import make_objective
    from dula_deba_ros.optimization.problem import ProblemConfig
    from dula_deba_ros.optimization.slsqp import SlsqpSolver

    model, solver = values['model'], values['solver']
    if model in ('rula', 'reba') and solver == 'slsqp':
        raise ConfigError(f'model {model} is piecewise constant: use solver cem')
    task, thresholds = task_and_thresholds(values)
    side = values['side']
    if model == 'soft' and values['soft_kind'] not in ('rula', 'reba'):
        raise ConfigError('parameter soft_kind must be rula or reba, got '
                          f'{values["soft_kind"]!r}')
    objective = make_objective(model, task, side, thresholds, soft_kind=values['soft_kind'],
                               soft_temperature_deg=values['soft_temperature_deg'],
                               model_path=values['model_path'] or None)
    if model in ('dula', 'deba') and values['model_path']:
        check_model_kind(objective.surrogate.kind, model, values['model_path'])
    orientation = values['orientation_tolerance_deg']
    config = ProblemConfig(
        side=side, tolerance_m=values['tolerance_m'],
        orientation_tolerance_deg=orientation if orientation > 0 else None,
        free_joints=tuple(values['free_joints']) or None,
        deadline_s=values['deadline_s'] if values['deadline_s'] > 0 else None)
    if solver == 'slsqp':
        return SlsqpSolver(objective, human, config)
    if values['cem_samples'] < 2:
        raise ConfigError(f'parameter cem_samples must be >= 2, got {values["cem_samples"]}')
    return CemSolver(objective, human, config, samples=values['cem_samples'],
                     seed=values['seed'])


def build_continuous(values: dict, human):
    """Return the continuous solver the parameters describe (its own SLSQP solver).

    Args:
        values: Those of :func:`build_solver`, and ``rate_hz``: the solves are paced by the
            caller (the node's timer), so the solver itself does not limit the rate.
        human: The :class:`~dula_deba_ros.kinematics.human.HumanModel`.

    Raises:
        ConfigError: A value is invalid, the solver is not SLSQP, or ``deadline_s`` is 0.
    """
    from dula_deba_ros.optimization.continuous import ContinuousSolver
    check_positive('parameter rate_hz', values['rate_hz'])
    if values['solver'] != 'slsqp':
        raise ConfigError(f'mode continuous needs solver slsqp (warm-started), got '
                          f'{values["solver"]!r}')
    if not values['deadline_s'] > 0:
        raise ConfigError('mode continuous needs deadline_s > 0 (the budget of each solve), '
                          f'got {values["deadline_s"]}')
    return ContinuousSolver(build_solver(values, human), rate_hz=None,
                            deadline_s=values['deadline_s'])


def _number(value):
    """A float for JSON, None for NaN or None."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    return round(float(value), 6)


def summary(result, posture_stamp_s: float, *, rejected: int = 0,
            last_rejection: Optional[str] = None) -> dict:
    """The service's answer (as JSON): scores before and after, hand error, time, iterations.

    ``rejected`` counts the bad joint states so far; ``last_rejection`` is the problem of the
    last one if it came after the posture solved (else None).
    """
    return {
        'status': result.status, 'message': result.message, 'model': result.objective,
        'solver': result.solver, 'side': result.side, 'exact_kind': result.exact_kind,
        'exact_before': _number(result.exact_before),
        'exact_after': _number(result.exact_after),
        'objective_before': _number(result.score_before),
        'objective_after': _number(result.score_after),
        'hand_error_m': _number(result.hand_error_m),
        'orientation_error_rad': _number(result.orientation_error_rad),
        'time_s': _number(result.wall_time_s), 'iterations': int(result.iterations),
        'evaluations': int(result.evaluations), 'posture_stamp_s': _number(posture_stamp_s),
        'rejected': int(rejected), 'last_rejection': last_rejection,
    }


def continuous_state(continuous, accepted, posture_stamp_s: float, *, rejected: int = 0) -> str:
    """The JSON of one continuous solve, published on ``optimizer/state``.

    Args:
        continuous: The :class:`~dula_deba_ros.optimization.continuous.ContinuousSolver`.
        accepted: What its step returned: a ``ContinuousResult``, or None (late or failed:
            nothing published).
        posture_stamp_s: The solved posture's stamp, s.
        rejected: Bad joint states so far.

    Returns:
        ``published``, the solver's counts (``solves``, ``accepted``, ``late``, ``failed``)
        and, when published, the summary of :func:`summary` with ``warm``.
    """
    out = {'mode': 'continuous', 'published': accepted is not None,
           'posture_stamp_s': _number(posture_stamp_s)}
    if accepted is not None:
        out.update(summary(accepted.result, posture_stamp_s, rejected=rejected))
        out['warm'] = bool(accepted.warm)
    out.update(solves=continuous.solves, accepted=continuous.accepted, late=continuous.late,
               failed=continuous.failed, rejected=int(rejected))
    return json.dumps(out)


def failure(reason: str, *, rejected: int = 0) -> str:
    """The JSON answer of a request that could not be solved at all."""
    return json.dumps({'status': 'not_solved', 'message': reason, 'rejected': int(rejected)})
