"""Anatomical joint angles from body geometry: batched frames/s and one call's time, as JSON.

:func:`~dula_deba_ros.inputs.anatomy.joint_angles` alone (the geometry built beforehand), for two
kinds of input: ``axes`` (long axes, a head axis, no segment frames: the least a keypoint layout
gives) and ``frames`` (every segment frame and the pelvis: what Xsens gives). Random unit axes
and rotations; the goals are the keypoint input's (issue 11, item 5), which spends part of them
building the geometry.

Run: ``.venv/bin/python benchmarks/anatomy.py [--frames N] [--repeats R]``.
"""
import argparse
import json
import time

import numpy as np
from scipy.spatial.transform import Rotation

from dula_deba_ros.inputs.anatomy import BodyGeometry, joint_angles, SideGeometry

BATCH_GOAL_FPS = 200_000
ONE_FRAME_GOAL_MS = 0.1


def random_geometry(m: int, frames: bool, seed: int = 0) -> BodyGeometry:
    """Random geometry of m frames: unit axes, rotations where ``frames``."""
    rng = np.random.default_rng(seed)

    def axis():
        v = rng.normal(size=(m, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    def mats():
        return Rotation.random(m, random_state=rng).as_matrix()

    def side():
        return SideGeometry(axis(), axis(), axis(), axis(),
                            *((mats(), mats(), mats()) if frames else ()))

    return BodyGeometry(mats(), side(), side(), pelvis_frame=mats() if frames else None,
                        head_frame=mats() if frames else None,
                        head_axis=None if frames else axis())


def figures(frames: int, repeats: int) -> dict:
    """Median batched rate and single-call times of both input kinds.

    Args:
        frames: Frames per batched call.
        repeats: Timed repeats; the median is reported (single calls: 2,000 a repeat).

    Returns:
        Per kind: ``batched_frames_per_s``, ``one_frame_ms`` (median) and ``one_frame_p99_ms``.
    """
    out = {}
    for kind in ('axes', 'frames'):
        batch = random_geometry(frames, kind == 'frames')
        one = random_geometry(1, kind == 'frames', seed=1)
        joint_angles(batch)
        rates = []
        for _ in range(repeats):
            start = time.perf_counter()
            joint_angles(batch)
            rates.append(frames / (time.perf_counter() - start))
        singles = []
        for _ in range(repeats):
            for _ in range(2000):
                start = time.perf_counter()
                joint_angles(one)
                singles.append(time.perf_counter() - start)
        out[kind] = {
            'batched_frames_per_s': round(float(np.median(rates))),
            'one_frame_ms': round(float(np.median(singles)) * 1e3, 4),
            'one_frame_p99_ms': round(float(np.percentile(singles, 99)) * 1e3, 4),
        }
    return out


def main():
    """Print the figures as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--frames', type=int, default=100_000)
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    result = figures(args.frames, args.repeats)
    result['goals'] = {'batched_frames_per_s': BATCH_GOAL_FPS,
                       'one_frame_ms': ONE_FRAME_GOAL_MS}
    result['batch_frames'] = args.frames
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
