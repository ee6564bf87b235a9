"""Hand position and its Jacobian for a whole population of postures at once (numpy).

Pinocchio evaluates one configuration per call (about 5 us of forward kinematics, 15 us with
Jacobians); a CEM population of 10,000 postures would spend 50-150 ms a pass there. The hand
position depends only on the joints of the chain from the pelvis to the hand, so this module
reads that chain from the Pinocchio model once (joint placements, axes, the affine map from
canonical angles to the model's coordinates) and composes it over a leading batch axis: about
a dozen batched 3x3 products. Where only the hand's position is needed (CEM without an
orientation tolerance), :meth:`HandChain.positions` turns a vector from the hand inward
instead, on postures given joint-major. ``test_optimization_kinematics`` checks both against
Pinocchio.

Frames are the human model's (world: x forward, y left, z up; see
:mod:`dula_deba_ros.kinematics.human`).
"""
import numpy as np
import pinocchio as pin

from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.kinematics.human import HumanModel


class HandChain:
    """The serial chain from the pelvis to one hand frame, batched over postures.

    Args:
        human: The human model (its scale and its map from canonical angles).
        frame: The hand frame, e.g. ``'right_palm'``.
    """

    def __init__(self, human: HumanModel, frame: str):
        """Read the chain's joints, axes and placements from the Pinocchio model."""
        model = human.model
        frame_id = human.frame_id(frame)
        joint = model.frames[frame_id].parentJoint
        chain = []
        while joint > 0:
            chain.append(joint)
            joint = model.parents[joint]
        chain.reverse()
        data = model.createData()
        q0 = human.q_from_canonical(np.zeros(22))
        pin.forwardKinematics(model, data, q0)
        root = chain[0]
        if model.joints[root].nq != 7:
            raise ConfigError(f'expected a free-flyer root, got {model.joints[root].shortname()}')
        # The root does not move with the canonical angles: its world placement is fixed.
        origin = data.oMi[root]
        self.root_rotation = origin.rotation.copy()
        self.root_translation = origin.translation.copy()
        self.placements, indices, signs = [], [], []
        for j in chain[1:]:
            motion = np.asarray(data.joints[j].S).reshape(6)
            axis = motion[3:]
            if model.joints[j].nq != 1 or not np.isclose(np.linalg.norm(axis), 1.0) or \
                    np.linalg.norm(motion[:3]) > 1e-12:
                raise ConfigError(f'joint {model.names[j]} is not a revolute joint')
            nearest = int(np.argmax(np.abs(axis)))
            if not np.isclose(abs(axis[nearest]), 1.0):
                raise ConfigError(f'joint {model.names[j]} does not turn about a coordinate '
                                  f'axis: {axis}')
            indices.append(model.joints[j].idx_q)
            signs.append(np.sign(axis[nearest]))
            placement = model.jointPlacements[j]
            self.placements.append(dict(
                translation=placement.translation.copy(), rotation=placement.rotation.copy(),
                # The columns a turn about axis k mixes: (i, j) cyclic with k.
                columns=((nearest + 1) % 3, (nearest + 2) % 3), axis=placement.rotation @ axis,
                moved=bool(np.any(placement.translation != 0)),
                turned=not np.array_equal(placement.rotation, np.eye(3))))
        # The map is affine: q = q0 + q_map @ angles, read column by column.
        q_map = (human.q_from_canonical(np.eye(22)) - q0).T
        self.q_offsets = q0[indices]
        self.q_rows = q_map[indices]
        self.signs = np.array(signs, dtype=np.float32)
        self.frame_translation = model.frames[frame_id].placement.translation.copy()
        self.frame_rotation = model.frames[frame_id].placement.rotation.copy()

    def _sines_and_cosines(self, joint_rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed sines and cosines of every chain joint, (m, N), from joint-major postures."""
        # Joint coordinates of every chain joint at once, (m, N); sines in float32 (1e-7
        # relative, 0.1 um at the hand), which numpy computes 15 times faster than float64.
        q = (self.q_offsets[:, None] + self.q_rows @ joint_rows).astype(np.float32)
        return (np.sin(q) * self.signs[:, None]).astype(float), np.cos(q).astype(float)

    def positions(self, joint_rows: np.ndarray) -> np.ndarray:
        """Hand positions only, of postures given joint-major (a row per canonical joint).

        The hand is ``t_1 + P_1 R_1 (t_2 + P_2 R_2 (... (t_m + P_m R_m t_hand)))`` in the
        root frame: composed from the hand inward, each joint turns a vector (two of its
        coordinates) instead of a whole rotation matrix, a third of :meth:`forward`'s work.

        Args:
            joint_rows: Canonical postures, shape (22, N), radians: ``angles.T``.

        Returns:
            Positions, shape (3, N), m, world frame.
        """
        sines, cosines = self._sines_and_cosines(joint_rows)
        vector = list(self.frame_translation)  # coordinates: scalars until a turn mixes them
        for m in range(len(self.placements) - 1, -1, -1):
            joint = self.placements[m]
            # A turn about +-e_k by q: (v_i, v_j) -> (c v_i - s v_j, s v_i + c v_j).
            i, j = joint['columns']
            v_i, v_j = vector[i], vector[j]
            vector[i] = cosines[m] * v_i - sines[m] * v_j
            vector[j] = sines[m] * v_i + cosines[m] * v_j
            if joint['turned']:
                vector = [sum(joint['rotation'][a, b] * vector[b] for b in range(3))
                          for a in range(3)]
            if joint['moved']:
                vector = [v + t if t else v for v, t in zip(vector, joint['translation'])]
        n = joint_rows.shape[1]
        vector = np.stack([np.broadcast_to(v, (n,)) for v in vector])
        return self.root_translation[:, None] + self.root_rotation @ vector

    def forward(self, angles_rad: np.ndarray, jacobian: bool = False) -> tuple:
        """Hand positions (and position Jacobians) of a batch of postures.

        Args:
            angles_rad: Canonical postures, shape (N, 22), radians.
            jacobian: Also return d(position)/d(canonical angles).

        Returns:
            ``(position, rotation, jac)``: positions (N, 3) m and orientations world <- hand
            (N, 3, 3) in the world frame; ``jac`` (N, 3, 22) m/rad, or None.
        """
        angles_rad = np.asarray(angles_rad, dtype=float)
        n = angles_rad.shape[0]
        sines, cosines = self._sines_and_cosines(angles_rad.T)
        # Structure of arrays: rotation[a, b] and position[a] are (N,) rows, so that the
        # column operations below run on contiguous memory.
        rotation = np.repeat(self.root_rotation[:, :, None], n, axis=2)
        position = np.broadcast_to(self.root_translation[:, None], (3, n))
        axes, origins = [], []
        for m, joint in enumerate(self.placements):
            # The human model's placements are mostly pure rotations about the parent's origin
            # or pure offsets: the products of a zero offset or an identity turn are skipped.
            t = joint['translation']
            if joint['moved']:
                position = position + t[0] * rotation[:, 0] + t[1] * rotation[:, 1] \
                    + t[2] * rotation[:, 2]
            if jacobian:
                a = joint['axis']
                axes.append(a[0] * rotation[:, 0] + a[1] * rotation[:, 1]
                            + a[2] * rotation[:, 2])
                origins.append(position)
            if joint['turned']:
                rotation = np.matmul(joint['rotation'].T, rotation)
            # A turn about +-e_k mixes columns i and j of R P (i, j, k cyclic).
            i, j = joint['columns']
            column_i = rotation[:, i].copy()
            rotation[:, i] = cosines[m] * column_i + sines[m] * rotation[:, j]
            rotation[:, j] = cosines[m] * rotation[:, j] - sines[m] * column_i
        t = self.frame_translation
        hand = position + t[0] * rotation[:, 0] + t[1] * rotation[:, 1] + t[2] * rotation[:, 2]
        rotation = np.matmul(self.frame_rotation.T, rotation)
        rotation_out = np.ascontiguousarray(rotation.transpose(2, 0, 1))
        if not jacobian:
            return np.ascontiguousarray(hand.T), rotation_out, None
        # A revolute joint moves the hand by axis x (hand - joint origin) per radian; the chain
        # rule through the affine map to canonical angles is one product.
        columns = np.empty((3, len(axes), n))
        for m, (a, origin) in enumerate(zip(axes, origins)):
            r = hand - origin
            columns[0, m] = a[1] * r[2] - a[2] * r[1]
            columns[1, m] = a[2] * r[0] - a[0] * r[2]
            columns[2, m] = a[0] * r[1] - a[1] * r[0]
        jac = (columns.transpose(0, 2, 1) @ self.q_rows).transpose(1, 0, 2)
        return np.ascontiguousarray(hand.T), rotation_out, jac
