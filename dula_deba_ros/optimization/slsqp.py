"""Online postural optimization by SLSQP with analytic gradients (paper eq. 1 and 5).

``scipy.optimize.minimize(method='SLSQP', jac=True)`` over the free joints: one objective call
returns value and gradient (the surrogate's, by the lean numpy path or autograd), the hand
constraint's Jacobian comes from the Pinocchio frame Jacobian, and the ranges of motion are
bounds. Continuation: the objective's softer stages are solved first, each warm-started from the
last (a sharp surrogate is flat between band edges). Every stage's best feasible iterate is kept;
the returned posture is the one the objective itself (the last stage) scores lowest, the start
included, so a solve never returns a posture its objective rates worse than where it started.

Warm start (:meth:`SlsqpSolver.solve` with ``warm_start_rad``, e.g. the previous solution
along a trajectory): the solve starts there and runs only the ``warm_stages`` softer stages
before the objective itself (default: the 6 deg one), ``warm_iterations`` SLSQP iterations
each, and the objective picks the best of their postures and the start: the previous solution
already lies in a low band, and what is left is to follow the moving posture and target. The
sharp last stage (flat between band edges) would only polish, at a third of the cost.

Deadline: the objective and the per-iteration callback check the wall clock and stop the solver
(a private exception) once ``config.deadline_s`` is spent; the best feasible posture so far is
returned with status ``'deadline'``.
"""
from typing import Optional

import numpy as np
from scipy.optimize import minimize

from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.optimization.base import Clock, DeadlineReached, PosturalSolver
from dula_deba_ros.optimization.ik import reach
from dula_deba_ros.optimization.objective import PostureObjective
from dula_deba_ros.optimization.problem import HandConstraint, ProblemConfig
from dula_deba_ros.optimization.result import STATUS_DEADLINE, STATUS_OPTIMAL

# Iteration budgets: what each costs in time and in improvement is in docs/optimization.md
# ("Iteration budgets"); most cold solves use every iteration of every stage.
DEFAULT_MAX_ITERATIONS = 10
DEFAULT_FTOL = 1e-2
# The last stage is the objective itself; for a sharp surrogate (flat between band edges) a
# few iterations polish what the softer stages found.
DEFAULT_FINAL_ITERATIONS = 5
# A warm-started solve: the softer stage just before the surrogate itself (6 deg).
DEFAULT_WARM_STAGES = 1
DEFAULT_WARM_ITERATIONS = 3
# Least-squares steps that bring a stage's last iterate back onto the hand constraint.
REPAIR_ITERATIONS = 10


class _Stage:
    """The callbacks of one SLSQP run over the free joints ``z`` of a posture."""

    def __init__(self, objective: PostureObjective, constraint: HandConstraint,
                 base_rad: np.ndarray, solver: 'SlsqpSolver', clock: Clock):
        self.objective = objective
        self.constraint = constraint
        self.base = base_rad.copy()
        self.free = solver.free_index
        self.lower = solver.lower_rad
        self.upper = solver.upper_rad
        self.clock = clock
        self.evaluations = 0
        self.iterations = 0
        self.values = {}
        self.best: Optional[tuple[float, np.ndarray]] = None
        self._posture_key = self._posture = None

    def posture(self, z: np.ndarray) -> np.ndarray:
        key = z.tobytes()
        if key != self._posture_key:
            x = self.base.copy()
            x[self.free] = z
            self._posture_key, self._posture = key, np.clip(x, self.lower, self.upper)
        return self._posture

    def fun(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        self.clock.check()
        self.evaluations += 1
        value, grad = self.objective.value_and_gradient(self.posture(z))
        if len(self.values) > 16:
            self.values.clear()
        self.values[z.tobytes()] = value
        return value, grad[self.free]

    def constraint_values(self, z: np.ndarray) -> np.ndarray:
        return self.constraint.state(self.posture(z)).constraint

    def constraint_jacobian(self, z: np.ndarray) -> np.ndarray:
        return self.constraint.state(self.posture(z)).jacobian[:, self.free]

    def consider(self, z: np.ndarray):
        """Keep ``z`` if it is feasible and the best so far by this stage's objective."""
        x = self.posture(z)
        if not self.constraint.feasible(self.constraint.state(x)):
            return
        value = self.values.get(np.asarray(z).tobytes())
        if value is None:
            value = self.objective.value_and_gradient(x)[0]
        if self.best is None or value < self.best[0]:
            self.best = (value, x)

    def callback(self, z: np.ndarray):
        self.iterations += 1
        self.consider(z)
        self.clock.check()


class SlsqpSolver(PosturalSolver):
    """SLSQP on a differentiable objective, with continuation and a deadline.

    Args:
        objective: A differentiable objective (:class:`SurrogateObjective`).
        human: The human model.
        config: Side, tolerances, free joints, deadline.
        max_iterations: SLSQP iterations of each softer continuation stage.
        ftol: SLSQP's precision goal on the objective.
        final_iterations: SLSQP iterations of the last stage, the objective itself.
        warm_stages: How many of the softer stages before the objective itself a
            warm-started solve runs (the objective itself when it has none).
        warm_iterations: SLSQP iterations of each stage of a warm-started solve.
    """

    solver_name = 'slsqp'

    def __init__(self, objective: PostureObjective, human: HumanModel,
                 config: ProblemConfig = ProblemConfig(), *,
                 max_iterations: int = DEFAULT_MAX_ITERATIONS, ftol: float = DEFAULT_FTOL,
                 final_iterations: int = DEFAULT_FINAL_ITERATIONS,
                 warm_stages: int = DEFAULT_WARM_STAGES,
                 warm_iterations: int = DEFAULT_WARM_ITERATIONS):
        """Check that the objective has a gradient."""
        super().__init__(objective, human, config)
        if not objective.differentiable:
            raise ConfigError(f'SLSQP needs a gradient, and {objective.name} has none; use '
                              'a surrogate (dula, deba, soft) or the CEM solver')
        if min(max_iterations, final_iterations, warm_stages, warm_iterations) < 1 or \
                not ftol > 0:
            raise ConfigError(f'max_iterations, final_iterations, warm_stages and warm_iterations '
                              f'must be >= 1 and ftol > 0, got {max_iterations}, '
                              f'{final_iterations}, {warm_stages}, {warm_iterations}, {ftol}')
        self.max_iterations = int(max_iterations)
        self.final_iterations = int(final_iterations)
        self.ftol = float(ftol)
        self.stages = objective.continuation()
        self.warm_stages = int(warm_stages)
        self.warm_iterations = int(warm_iterations)
        # Reused by every solve: the bounds of the free joints.
        self._bounds = list(zip(self.lower_rad[self.free_index],
                                self.upper_rad[self.free_index]))

    def _optimize(self, initial_rad, constraint, clock, warm):
        candidates = [initial_rad]
        posture = initial_rad
        status, messages = STATUS_OPTIMAL, []
        stages = self.stages
        if warm:
            # Only :attr:`warm_stages` softer stages, :attr:`warm_iterations` iterations each.
            softer = self.stages[:-1]
            stages = softer[-self.warm_stages:] if softer else self.stages
        runs = []
        try:
            for number, objective in enumerate(stages, start=1):
                stage = _Stage(objective, constraint, posture, self, clock)
                runs.append(stage)
                budget = (self.warm_iterations if warm
                          else self.final_iterations if number == len(stages)
                          else self.max_iterations)
                outcome = minimize(
                    stage.fun, posture[self.free_index], jac=True, method='SLSQP',
                    bounds=self._bounds, callback=stage.callback,
                    constraints=[{'type': 'ineq', 'fun': stage.constraint_values,
                                  'jac': stage.constraint_jacobian}],
                    options={'maxiter': budget, 'ftol': self.ftol})
                # The next stage starts where SLSQP stopped (it copes with a small violation).
                posture = stage.posture(outcome.x)
                repaired = posture
                if not constraint.feasible(constraint.state(posture)):
                    # SLSQP's iterates may leave the constraint a little (more so when the
                    # iteration limit stops it): a few least-squares steps bring the hand
                    # back, at little cost to the objective.
                    repaired = reach(constraint, posture, self.free_index, self.lower_rad,
                                     self.upper_rad, max_iterations=REPAIR_ITERATIONS).angles_rad
                stage.consider(repaired[self.free_index])
                messages.append(f'{objective.name}: {outcome.message}')
        except DeadlineReached:
            status = STATUS_DEADLINE
            messages.append(f'deadline of {self.config.deadline_s * 1e3:g} ms reached; '
                            'returning the best feasible posture so far')
        candidates += [stage.best[1] for stage in runs if stage.best is not None]
        # The objective itself (the last stage) picks among the stages' best postures.
        scores = [self.value(c) for c in candidates]
        best = candidates[int(np.argmin(scores))]
        iterations = sum(stage.iterations for stage in runs)
        evaluations = sum(stage.evaluations for stage in runs) + len(candidates)
        return best, iterations, evaluations, status, '; '.join(messages)
