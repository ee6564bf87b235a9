"""The KUKA LWR 4 (7-DOF) of the paper: forward and inverse kinematics with Pinocchio.

The model is ``models/kuka_lwr4.urdf`` (its header gives the kinematic parameters and their
sources). Frames: the base frame is the URDF root ``lwr_base_link`` (z up along A1 at
``q = 0``); ``KukaModel.base`` places it in the world (default identity), so placements are
world <- ``lwr_tool``, the flange frame. Joint angles are radians, lengths metres.

Inverse kinematics is damped least squares (Levenberg-Marquardt) on the SE(3) error
``log6(tool^-1 * target)`` in the tool frame, stepping through the Jacobian of ``log6``,
with each iterate clipped to the joint limits.
"""
import dataclasses
from dataclasses import dataclass
import logging
import pathlib
from typing import Optional

import numpy as np
import pinocchio as pin

from dula_deba_ros.exceptions import ConfigError, InputFileError
from dula_deba_ros.resources import share_file

_LOG = logging.getLogger(__name__)

URDF_NAME = 'kuka_lwr4.urdf'
TOOL_FRAME = 'lwr_tool'
JOINT_NAMES = tuple(f'lwr_joint_{i}' for i in range(1, 8))
# IK: floor of the Levenberg-Marquardt damping, which is this plus half the squared error norm
# (squared singular-value units); the largest joint step per iteration, rad.
IK_DAMPING = 1e-6
IK_MAX_STEP_RAD = 0.5


def default_urdf_path() -> pathlib.Path:
    """Find ``models/kuka_lwr4.urdf``: in the source tree, else in the ament share directory.

    Raises:
        InputFileError: Neither place has the file.
    """
    return share_file('models', URDF_NAME)


@dataclass(frozen=True)
class IkResult:
    """Outcome of :meth:`KukaModel.inverse_kinematics`.

    Attributes:
        q: Joint angles reached, shape (7,), radians, within the joint limits.
        success: Whether ``error`` fell to the tolerance.
        error: Norm of the SE(3) error twist ``log6(tool^-1 * target)`` (m and rad mixed).
        iterations: Iterations run.
        position_error_m: Tool-to-target distance, m.
    """

    q: np.ndarray
    success: bool
    error: float
    iterations: int
    position_error_m: float


class KukaModel:
    """Pinocchio model of the KUKA LWR 4 with its tool frame.

    Attributes:
        model: Pinocchio model (7 revolute joints, :data:`JOINT_NAMES`).
        data: Its data, reused by every call (not thread safe).
        base: World <- base transform, shape (4, 4).
        lower_rad: Lower joint limits, shape (7,), radians.
        upper_rad: Upper joint limits, shape (7,), radians.
        path: The URDF file.
    """

    def __init__(self, model: pin.Model, path: pathlib.Path,
                 base: Optional[np.ndarray] = None):
        """Wrap a loaded model; use :meth:`load` to read the URDF."""
        names = tuple(model.names[1:])
        if names != JOINT_NAMES or not model.existFrame(TOOL_FRAME):
            raise InputFileError(str(path), f'expected joints {JOINT_NAMES} and frame '
                                            f'{TOOL_FRAME!r}, got joints {names}')
        self.model = model
        self.data = model.createData()
        self.path = path
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        if self.base.shape != (4, 4):
            raise ConfigError(f'base must be a 4x4 transform, got shape {self.base.shape}')
        self._base = pin.SE3(self.base)
        self.lower_rad = model.lowerPositionLimit.copy()
        self.upper_rad = model.upperPositionLimit.copy()
        self._tool = model.getFrameId(TOOL_FRAME)

    @classmethod
    def load(cls, path: Optional[pathlib.Path] = None, *,
             base: Optional[np.ndarray] = None) -> 'KukaModel':
        """Load the URDF at ``path`` (default: :func:`default_urdf_path`).

        Args:
            path: URDF file.
            base: World <- base transform, shape (4, 4); default identity.

        Raises:
            InputFileError: The file is missing, unreadable or not the LWR 4.
        """
        path = pathlib.Path(path) if path is not None else default_urdf_path()
        if not path.is_file():
            raise InputFileError(str(path), 'URDF file not found')
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as error:
            raise InputFileError(str(path), f'cannot parse URDF: {error}') from error
        return cls(model, path, base)

    def _q(self, q: np.ndarray) -> np.ndarray:
        """Validate joint angles, shape (7,)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,):
            raise ConfigError(f'q must have shape ({self.model.nq},), got {q.shape}')
        return q

    def _tool_in_base(self, q: np.ndarray) -> pin.SE3:
        """Base <- tool placement at ``q``."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self._tool)

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Return the world <- tool transform at joint angles ``q`` (7,), shape (4, 4), m."""
        return (self._base * self._tool_in_base(self._q(q))).homogeneous

    def chain_m(self, q: np.ndarray) -> np.ndarray:
        """Joint origins from the base to the flange, world frame, shape (9, 3), m.

        The base, the seven joint origins and the tool frame at joint angles ``q`` (7,),
        radians: the arm as a polyline.
        """
        tool = self._tool_in_base(self._q(q))
        local = [np.zeros(3)] + [self.data.oMi[i].translation
                                 for i in range(1, self.model.njoints)]
        return np.array(local + [tool.translation]) @ self.base[:3, :3].T + self.base[:3, 3]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Return the tool Jacobian, shape (6, 7): linear (m/rad) then angular rows.

        At the tool's origin, in the base frame's axes (``LOCAL_WORLD_ALIGNED``).
        """
        return pin.computeFrameJacobian(self.model, self.data, self._q(q), self._tool,
                                        pin.LOCAL_WORLD_ALIGNED)

    def inverse_kinematics(self, target: np.ndarray, q0: Optional[np.ndarray] = None, *,
                           tol: float = 1e-6, max_iter: int = 500, restarts: int = 0
                           ) -> IkResult:
        """Find joint angles that put the tool at ``target``, by damped least squares.

        Damping :data:`IK_DAMPING`, steps of at most :data:`IK_MAX_STEP_RAD`.

        Args:
            target: World <- tool target transform, shape (4, 4), m.
            q0: Initial joint angles, shape (7,), radians (default: mid-range 0, bent at
                A2, A4 and A6 to keep clear of the straight-up singularity).
            tol: Stop when the error twist norm is below ``tol``.
            max_iter: Iteration limit.
            restarts: Further tries from random joint angles (uniform within the limits, seed
                0) while a try fails; iterations add up over the tries.

        Returns:
            :class:`IkResult` of the best try; ``success`` False when every try reached the
            iteration limit (the target may be out of reach or blocked by the joint limits).
        """
        target = np.asarray(target, dtype=float)
        if target.shape != (4, 4):
            raise ConfigError(f'target must be a 4x4 transform, got shape {target.shape}')
        if not (tol > 0 and max_iter >= 1 and restarts >= 0):
            raise ConfigError(f'need tol > 0, max_iter >= 1, restarts >= 0; '
                              f'got {tol}, {max_iter}, {restarts}')
        goal = self._base.actInv(pin.SE3(target))
        q = self._q(np.array([0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0]) if q0 is None else q0)
        rng = np.random.default_rng(0)
        best, total = None, 0
        for _ in range(restarts + 1):
            result = self._solve(goal, q, tol, max_iter)
            total += result.iterations
            if best is None or result.error < best.error:
                best = result
            if best.success:
                break
            q = rng.uniform(self.lower_rad, self.upper_rad)
        if not best.success:
            _LOG.debug('IK failed after %d iterations: error %.3g', total, best.error)
        return dataclasses.replace(best, iterations=total)

    def _solve(self, goal: pin.SE3, q: np.ndarray, tol: float, max_iter: int) -> IkResult:
        """Run one damped least-squares descent from ``q`` to the base <- tool ``goal``."""
        q = np.clip(q, self.lower_rad, self.upper_rad)
        eye = np.eye(6)
        for iteration in range(max_iter + 1):
            pin.computeJointJacobians(self.model, self.data, q)  # also forward kinematics
            tool = pin.updateFramePlacement(self.model, self.data, self._tool)
            residual = tool.actInv(goal)
            error = pin.log6(residual).vector  # tool frame, linear then angular
            if np.linalg.norm(error) < tol or iteration == max_iter:
                break
            # d(error)/dq = -Jlog6(residual^-1) J_local (Pinocchio's CLIK example): the step
            # solves jac dq = error, so the error shrinks to first order.
            jac = pin.Jlog6(residual.inverse()) @ pin.getFrameJacobian(
                self.model, self.data, self._tool, pin.LOCAL)
            # Damping that shrinks with the error (Sugihara 2011, IEEE T-RO 27(5)): robust
            # far from the target and near singularities, fast convergence close to it.
            lam = 0.5 * float(error @ error) + IK_DAMPING
            step = jac.T @ np.linalg.solve(jac @ jac.T + lam * eye, error)
            scale = max(1.0, np.abs(step).max() / IK_MAX_STEP_RAD)
            q = np.clip(q + step / scale, self.lower_rad, self.upper_rad)
        norm = float(np.linalg.norm(error))
        return IkResult(q=q, success=norm < tol, error=norm, iterations=iteration,
                        position_error_m=float(np.linalg.norm(residual.translation)))
