"""Gradient arrows (paper Fig. 9): each arrow is where its joint group moves its point."""
import numpy as np

from dula_deba_ros.ergonomics.joints import JOINT_INDEX
from dula_deba_ros.kinematics.human import HumanModel
from dula_deba_ros.nodes.gradient_arrows import ArrowModel, GROUPS


def test_arrows_point_where_a_step_down_the_gradient_moves_each_group():
    human = HumanModel(1.75)
    model = ArrowModel(human)
    rng = np.random.default_rng(8)
    angles = rng.normal(0.0, 0.3, 22)
    gradients = {'a': rng.normal(0.0, 2.0, 22), 'b': rng.normal(0.0, 0.5, 22)}
    both = model.arrows_of(angles, gradients, scale_m=0.05, max_length_m=0.3)
    for name, gradient in gradients.items():
        for g, (group, frame, joints) in enumerate(GROUPS):
            columns = [JOINT_INDEX[j] for j in joints]
            step = np.zeros(22)
            step[columns] = -1e-6 * gradient[columns]
            moved = (human.forward_kinematics(angles + step, (frame,))[frame][:3, 3]
                     - human.forward_kinematics(angles, (frame,))[frame][:3, 3])
            arrow = both[name].end_m[g] - both[name].start_m[g]
            norm = np.linalg.norm(gradient[columns])
            assert np.isclose(both[name].norm[g], norm)
            if not both[name].visible[g]:
                assert np.linalg.norm(moved) < 1e-12, group
                continue
            assert np.isclose(np.linalg.norm(arrow), min(0.3, 0.05 * norm)), group
            cosine = arrow @ moved / (np.linalg.norm(arrow) * np.linalg.norm(moved))
            assert cosine > 0.999, (group, cosine)
