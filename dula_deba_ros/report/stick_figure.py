"""Gradient arrows on a stick figure of the human model, as in the paper's Fig. 9.

The posture is drawn from the forward kinematics of
:class:`~dula_deba_ros.kinematics.human.HumanModel` (world x forward, y left, z up), seen from
the side (x, z) and from the front (y, z). The arrows show the surrogate's steepest descent:
the joints are moved by ``-gradient``, scaled so the largest joint change is
``step_deg``, and each body point's arrow runs from where it is to where that move takes it.
Long arrows mark the body parts whose motion lowers the score most.
"""
import functools
from typing import Sequence

from matplotlib.figure import Figure
import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS

SPINE = ('middle_pelvis', 'middle_abdomen', 'middle_thorax', 'middle_head', 'head_center')
CHAINS = (SPINE,) + tuple(
    chain for side in ('right', 'left') for chain in (
        ('middle_thorax', f'{side}_clavicle', f'{side}_upperarm', f'{side}_lowerarm',
         f'{side}_hand', f'{side}_palm'),
        ('middle_pelvis', f'{side}_upperleg', f'{side}_lowerleg', f'{side}_foot')))
POINTS = tuple(dict.fromkeys(name for chain in CHAINS for name in chain))
# Points that get an arrow (the pelvis is the root and never moves).
ARROW_POINTS = tuple(p for p in POINTS if p not in ('middle_pelvis', 'middle_abdomen'))
ARROW_LENGTH_M = 0.35
VIEWS = (('side', 0, 'x forward (m)'), ('front', 1, 'y left (m)'))


@functools.lru_cache(maxsize=1)
def human_model():
    """The nominal human model, loaded once per process."""
    from dula_deba_ros.kinematics.human import HumanModel
    return HumanModel()


def body_points(angles_rad: np.ndarray) -> np.ndarray:
    """World positions of :data:`POINTS` at one posture, shape (len(POINTS), 3), metres."""
    placements = human_model().forward_kinematics(np.asarray(angles_rad, float), POINTS)
    return np.array([placements[name][:3, 3] for name in POINTS])


def descent_step_rad(gradient: np.ndarray, step_deg: float = 20.0) -> np.ndarray:
    """The move ``-gradient``, scaled so the largest joint change is ``step_deg``, radians."""
    gradient = np.asarray(gradient, dtype=float)
    largest = np.abs(gradient).max()
    if not largest > 0:
        return np.zeros_like(gradient)
    return -gradient / largest * np.deg2rad(step_deg)


def draw_gradient_arrows(axes: Sequence, angles_rad: np.ndarray, gradient: np.ndarray, *,
                         step_deg: float = 20.0, color: str = 'tab:red'):
    """Draw the posture and its descent arrows on a side and a front axis.

    Args:
        axes: Two matplotlib axes: side view, front view.
        angles_rad: Canonical posture, shape (22,), radians.
        gradient: Score per radian, shape (22,).
        step_deg: Largest joint change the arrows show.
        color: Arrow colour.
    """
    here = body_points(angles_rad)
    there = body_points(np.asarray(angles_rad) + descent_step_rad(gradient, step_deg))
    # The longest arrow is drawn ARROW_LENGTH_M long; the others in proportion.
    longest = np.linalg.norm(there - here, axis=1).max()
    arrow_scale = ARROW_LENGTH_M / longest if longest > 0 else 0.0
    index = {name: i for i, name in enumerate(POINTS)}
    arrows = [index[name] for name in ARROW_POINTS]
    for ax, (title, horizontal, label) in zip(axes, VIEWS):
        for chain in CHAINS:
            rows = [index[name] for name in chain]
            ax.plot(here[rows, horizontal], here[rows, 2], '-o', color='0.25', lw=2.2, ms=3)
        delta = (there - here) * arrow_scale
        ax.quiver(here[arrows, horizontal], here[arrows, 2], delta[arrows, horizontal],
                  delta[arrows, 2], angles='xy', scale_units='xy', scale=1, color=color,
                  width=0.012)
        ax.set_aspect('equal')
        ax.set_xlim(-0.8, 0.8)
        ax.set_ylim(-0.05, 2.15)
        ax.set_xlabel(label, fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)


def top_joints(gradient: np.ndarray, count: int = 3) -> list:
    """The ``count`` joints of largest ``|gradient|``, as ``'name: -12.3/rad'`` strings."""
    order = np.argsort(-np.abs(gradient))[:count]
    return [f'{CANONICAL_JOINTS[j]} {gradient[j]:+.2f}/rad' for j in order]


def gradient_figure(panels: Sequence[dict], step_deg: float = 20.0) -> Figure:
    """One side and one front view per panel.

    Args:
        panels: Dicts with ``angles_rad`` (22,), ``gradient`` (22,), ``title`` and ``color``.
        step_deg: Largest joint change the arrows show.
    """
    figure = Figure(figsize=(4.6 * len(panels), 3.9), layout='constrained')
    axes = figure.subplots(1, 2 * len(panels))
    axes = np.atleast_1d(axes)
    for k, panel in enumerate(panels):
        pair = axes[2 * k:2 * k + 2]
        draw_gradient_arrows(pair, panel['angles_rad'], panel['gradient'], step_deg=step_deg,
                             color=panel.get('color', 'tab:red'))
        pair[0].set_ylabel('z up (m)', fontsize=8)
        text = '\n'.join(top_joints(np.asarray(panel['gradient'])))
        pair[0].text(0.02, 0.98, text, transform=pair[0].transAxes, fontsize=6.5,
                     va='top', family='monospace')
        pair[0].set_title(f"{panel['title']}\nside", fontsize=9)
    figure.suptitle('Steepest descent of the surrogates: where each body point goes when the '
                    f'joints move along -gradient\n(at most {step_deg:g} deg per joint; longest '
                    f'arrow drawn {ARROW_LENGTH_M:g} m; hips are not canonical joints, so the '
                    'thighs stay upright)', fontsize=8)
    return figure
