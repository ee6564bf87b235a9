"""Postural optimization: lower-risk postures that keep the hand on its task (paper eq. 1, 2, 5).

Modules (import them directly; this package imports nothing):

- :mod:`~dula_deba_ros.optimization.objective`: what is minimized (DULA, DEBA, the smooth
  relaxation, exact RULA/REBA) for the task side, batched and one posture at a time.
- :mod:`~dula_deba_ros.optimization.problem`: free joints, bounds, the hand constraint.
- :mod:`~dula_deba_ros.optimization.slsqp`: SLSQP with analytic gradients, continuation, warm
  starts and a deadline.
- :mod:`~dula_deba_ros.optimization.continuous`: re-solving the newest posture at up to a
  rate, warm-started, within a deadline (the node's continuous mode).
- :mod:`~dula_deba_ros.optimization.cem`: the cross-entropy method with projection.
- :mod:`~dula_deba_ros.optimization.initial_posture`: start postures for path and trajectory
  tasks, and interface reconfiguration.
- :mod:`~dula_deba_ros.optimization.result`: the one result type of every solver.
- :mod:`~dula_deba_ros.optimization.batch_kinematics`, :mod:`~dula_deba_ros.optimization.ik`,
  :mod:`~dula_deba_ros.optimization.base`: batched kinematics, differential IK and the shared
  solver logic (the fast one-posture scoring path is the objective's, through
  :mod:`~dula_deba_ros.surrogates.fast` and :mod:`~dula_deba_ros.surrogates.smooth_scalar`).
"""
