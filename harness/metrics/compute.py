"""Compute-cost metrics: time percentiles, CPU seconds per sim second, real-time factor, peak memory.

The measuring helpers (cpu_seconds, peak_rss_mb) read the process clock and rusage; the rest is
arithmetic on what the episode recorded.
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np


def percentile(values, q: float) -> float | None:
    """q-th percentile (numpy's linear interpolation) of values, or None when there are none."""
    if values is None:
        return None
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if v.size == 0:
        return None
    if not np.all(np.isfinite(v)):
        raise ValueError("timings must be finite")
    return float(np.percentile(v, q))


def cpu_seconds() -> float:
    """CPU time of this process so far, user + system, all threads (time.process_time), seconds."""
    return time.process_time()


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MiB (ru_maxrss: KiB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return float(peak) / (1024.0 * 1024.0) if sys.platform == "darwin" else float(peak) / 1024.0


def score_compute(
    wall_s: float,
    sim_s: float,
    render_ms: np.ndarray | None,
    slam_ms: np.ndarray | None,
    slam_cpu_s: float | None,
    peak_rss: float | None = None,
) -> dict:
    """The compute.* metrics of metrics.json.

    wall_s: wall-clock seconds of the episode loop; sim_s: simulated seconds it covered.
    render_ms, slam_ms: per-frame times in ms (render: all streams of a frame; slam: on_frame).
    slam_cpu_s: CPU seconds (all threads) spent inside the SLAM system's calls.
    peak_rss: MiB; measured now (peak_rss_mb) when None.
    Returns wall_s, rtf (sim s per wall s), render_ms_p50, slam_ms_p50, slam_ms_p95,
    slam_cpu_s_per_sim_s, peak_rss_mb.
    """
    if not wall_s > 0 or not sim_s >= 0:
        raise ValueError(f"wall_s must be > 0 and sim_s >= 0, got {wall_s}, {sim_s}")
    return {
        "wall_s": float(wall_s),
        "rtf": float(sim_s / wall_s),
        "render_ms_p50": percentile(render_ms, 50.0),
        "slam_ms_p50": percentile(slam_ms, 50.0),
        "slam_ms_p95": percentile(slam_ms, 95.0),
        "slam_cpu_s_per_sim_s": float(slam_cpu_s / sim_s) if (slam_cpu_s is not None and sim_s > 0) else None,
        "peak_rss_mb": float(peak_rss) if peak_rss is not None else peak_rss_mb(),
    }
