"""Keypoints to canonical joints: batched frames per second and one frame's latency (JSON).

Goals (issue 11, item 5): at least 200,000 frames/s batched, at most 0.1 ms for one frame.
MediaPipe's 33 landmarks (the layout with the most to build: head and hand frames), random
postures at random headings, built by the tests' stick-figure skeleton.

Run: ``.venv/bin/python benchmarks/inputs.py --sections keypoints`` (with the other inputs'
figures and the machine's load), or ``.venv/bin/python benchmarks/inputs_keypoints.py
[--frames N] [--repeats R]``.
"""
import argparse
import json
import os
import pathlib
import sys
import time

import numpy as np

from dula_deba_ros.inputs.keypoints.angles import keypoint_angles_deg, KeypointOptions

BATCH_GOAL_FPS = 200_000
ONE_FRAME_GOAL_MS = 0.1
LAYOUT = 'mediapipe33'


def _skeletons(frames: int, seed: int = 0) -> np.ndarray:
    """``frames`` landmark sets (frames, 33, 3) of random postures and headings."""
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'test'))
    from keypoint_skeleton import keypoints
    rng = np.random.default_rng(seed)
    base = []
    for _ in range(64):
        case = {name: rng.uniform(0.0, 60.0) for name in (
            'trunk_flexion', 'neck_flexion', 'right_shoulder_flexion', 'left_shoulder_abduction',
            'right_elbow_flexion', 'left_elbow_flexion', 'right_knee_flexion')}
        case.update({name: rng.uniform(-30.0, 30.0) for name in (
            'trunk_rotation', 'neck_rotation', 'right_forearm_pronation', 'left_wrist_flexion',
            'right_wrist_deviation')})
        base.append(keypoints(LAYOUT, case, rng.uniform(-180.0, 180.0))[0])
    base = np.stack(base)
    return base[np.arange(frames) % len(base)] + rng.normal(0.0, 1e-4, (frames, 33, 3))


def keypoint_figures(frames: int = 100_000, repeats: int = 5) -> dict:
    """Measure the batched rate and one frame's time; return the figures.

    Args:
        frames: Frames per batched call.
        repeats: Timed repeats of each measurement; the median is reported.

    Returns:
        Figures: ``batched_frames_per_s``, ``one_frame_ms`` (median and p99 of single calls),
        the goals, whether each is met (wall time), and both figures in CPU time.
    """
    options = KeypointOptions(LAYOUT)
    points = _skeletons(frames)
    keypoint_angles_deg(points[:1000], options)
    rates, cpu_rates = [], []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        keypoint_angles_deg(points, options)
        rates.append(frames / (time.perf_counter() - start))
        cpu_rates.append(frames / (time.process_time() - cpu))
    singles, cpu_singles = [], []
    for index in range(200 * repeats):
        frame = points[index % frames]
        start, cpu = time.perf_counter(), time.process_time()
        keypoint_angles_deg(frame, options)
        singles.append(time.perf_counter() - start)
        cpu_singles.append(time.process_time() - cpu)
    singles_ms = np.array(singles[100:]) * 1e3
    batched = float(np.median(rates))
    one_ms = float(np.median(singles_ms))
    return {
        'load_1min': round(os.getloadavg()[0], 2),
        'layout': LAYOUT,
        'frames': frames,
        'batched_frames_per_s': round(batched),
        'batched_frames_per_s_runs': [round(r) for r in rates],
        'batched_goal_frames_per_s': BATCH_GOAL_FPS,
        'batched_goal_met': batched >= BATCH_GOAL_FPS,
        'one_frame_ms': round(one_ms, 4),
        'one_frame_p99_ms': round(float(np.percentile(singles_ms, 99)), 4),
        'one_frame_goal_ms': ONE_FRAME_GOAL_MS,
        'one_frame_goal_met': one_ms <= ONE_FRAME_GOAL_MS,
        # The same, in this process' CPU time: what a machine of its own would give (the load
        # inflates wall time by the waits for a core, not the work).
        'cpu_batched_frames_per_s': round(float(np.median(cpu_rates))),
        'cpu_one_frame_ms': round(float(np.median(cpu_singles[100:])) * 1e3, 4),
    }


def main(argv=None) -> int:
    """Print the figures as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--frames', type=int, default=100_000)
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args(argv)
    print(json.dumps(keypoint_figures(args.frames, args.repeats), indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
