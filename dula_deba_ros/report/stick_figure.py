"""Gradient arrows on a stick figure of the human model, as in the paper's Fig. 9.

The posture is the stick figure of :mod:`~dula_deba_ros.kinematics.skeleton` (world x
forward, y left, z up), seen from the side (x, z) and from the front (y, z). The arrows show
the surrogate's steepest descent: the joints are moved by ``-gradient``, scaled so the largest
joint change is ``STEP_DEG``, and each segment's end point gets an arrow from where it is to
where that move takes it. Long arrows mark the body parts whose motion lowers the score most.
"""
import functools
from typing import Sequence

from matplotlib.figure import Figure
import numpy as np

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS

ARROW_LENGTH_M = 0.35
# Largest joint change the arrows show, degrees.
STEP_DEG = 20.0
VIEWS = (('side', 0, 'x forward (m)'), ('front', 1, 'y left (m)'))


@functools.lru_cache(maxsize=1)
def skeleton_model():
    """The stick figure of the nominal human model, loaded once per process."""
    from dula_deba_ros.kinematics.human import HumanModel
    from dula_deba_ros.kinematics.skeleton import SkeletonModel
    return SkeletonModel(HumanModel())


def draw_gradient_arrows(axes: Sequence, angles_rad: np.ndarray, gradient: np.ndarray,
                         color: str):
    """Draw the posture and its descent arrows on a side and a front axis.

    Args:
        axes: Two matplotlib axes: side view, front view.
        angles_rad: Canonical posture, shape (22,), radians.
        gradient: Score per radian, shape (22,).
        color: Arrow colour.
    """
    model = skeleton_model()
    figure = model.figure(angles_rad)
    # The move -gradient, scaled so the largest joint change is STEP_DEG (none where it is 0).
    largest = np.abs(gradient).max()
    step_rad = (-gradient / largest * np.deg2rad(STEP_DEG) if largest > 0
                else np.zeros_like(gradient))
    # Every segment ends on its own point; those are the points that get an arrow (the pelvis,
    # the root, never moves).
    here = figure.end_m
    there = model.figure(np.asarray(angles_rad) + step_rad).end_m
    # The longest arrow is drawn ARROW_LENGTH_M long; the others in proportion.
    longest = np.linalg.norm(there - here, axis=1).max()
    arrow_scale = ARROW_LENGTH_M / longest if longest > 0 else 0.0
    delta = (there - here) * arrow_scale
    for ax, (title, horizontal, label) in zip(axes, VIEWS):
        ax.plot(np.stack([figure.start_m[:, horizontal], here[:, horizontal]]),
                np.stack([figure.start_m[:, 2], here[:, 2]]), '-o', color='0.25', lw=2.2, ms=3)
        ax.quiver(here[:, horizontal], here[:, 2], delta[:, horizontal], delta[:, 2],
                  angles='xy', scale_units='xy', scale=1, color=color, width=0.012)
        ax.set_aspect('equal')
        ax.set_xlim(-0.8, 0.8)
        ax.set_ylim(-0.05, 2.15)
        ax.set_xlabel(label, fontsize=8)
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)


def gradient_figure(panels: Sequence[dict]) -> Figure:
    """One side and one front view per panel.

    Args:
        panels: Dicts with ``angles_rad`` (22,), ``gradient`` (22,), ``title`` and ``color``.
    """
    figure = Figure(figsize=(4.6 * len(panels), 3.9), layout='constrained')
    axes = figure.subplots(1, 2 * len(panels))
    for k, panel in enumerate(panels):
        pair = axes[2 * k:2 * k + 2]
        gradient = np.asarray(panel['gradient'], dtype=float)
        draw_gradient_arrows(pair, panel['angles_rad'], gradient, panel['color'])
        pair[0].set_ylabel('z up (m)', fontsize=8)
        # The three joints of largest |gradient|, as 'name -12.30/rad'.
        text = '\n'.join(f'{CANONICAL_JOINTS[j]} {gradient[j]:+.2f}/rad'
                         for j in np.argsort(-np.abs(gradient))[:3])
        pair[0].text(0.02, 0.98, text, transform=pair[0].transAxes, fontsize=6.5,
                     va='top', family='monospace')
        pair[0].set_title(f"{panel['title']}\nside", fontsize=9)
    figure.suptitle('Steepest descent of the surrogates: where each body point goes when the '
                    f'joints move along -gradient\n(at most {STEP_DEG:g} deg per joint; longest '
                    f'arrow drawn {ARROW_LENGTH_M:g} m; hips are not canonical joints, so the '
                    'thighs stay upright)', fontsize=8)
    return figure
