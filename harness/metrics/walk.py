"""How far the robot walked: path length of its base after smoothing away the sway of each step."""

from __future__ import annotations

import numpy as np

from harness.metrics.navigation import path_length_m


def walked_distance(base_xy: np.ndarray, rate_hz: float, window_s: float = 1.0, keep_ends: bool = False) -> float:
    """Path length of the base (m) sampled at rate_hz, after a moving average over about one stride:
    the trunk's sideways sway with every step is not distance walked (it would add some 20 % at 0.45 m/s).
    keep_ends: join the first and last raw positions to the smoothed path (the average alone starts and
    ends half a window in, short by about one window of walking: negligible over an episode, not over
    one pointnav leg)."""
    base_xy = np.asarray(base_xy, dtype=np.float64).reshape(-1, 2)
    n = max(1, int(round(window_s * rate_hz)))
    if len(base_xy) <= n:
        return path_length_m(base_xy) if len(base_xy) > 1 else 0.0
    kernel = np.ones(n) / n
    smooth = np.stack([np.convolve(base_xy[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    if keep_ends:
        smooth = np.concatenate([base_xy[:1], smooth, base_xy[-1:]])
    return path_length_m(smooth)
