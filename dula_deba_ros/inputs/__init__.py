"""Every source of human posture, read into chunks of the 22 canonical joints (no rclpy)."""
import os
import sys


def progress_bar(total, unit: str, path, enabled: bool = True):
    """A tqdm bar on stderr, named after the file ``path`` (disabled unless ``enabled``).

    Args:
        total: The bar's end (bytes, messages), or None where unknown.
        unit: What it counts (``'B'``, ``'msg'``).
        path: The file or bag read.
        enabled: False: a bar that shows nothing (its updates cost next to nothing).
    """
    from tqdm import tqdm
    return tqdm(total=total, unit=unit, unit_scale=True, desc=os.path.basename(str(path)),
                disable=not enabled, file=sys.stderr)
