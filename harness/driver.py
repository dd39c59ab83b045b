"""One SLAM system driven through an episode or a replay: the same code for `hsb run` and `hsb replay`.

The driver resets the system with a RigInfo that describes only the streams it declared, hands an
oracle system its ground-truth lookup (and only an oracle: `oracle` is read once, here), feeds IMU
samples only to a system that declared "imu" and frames stripped to its declared images, checks and
times every estimate, times finish() (compute.slam_finish_s), and keeps the online estimates, their
statuses and the per-frame timings for scoring and the trajectory files.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np

from harness.types import STREAM_DEPTH, STREAM_IMU, STREAM_LEFT, STREAM_RIGHT, Frame, ImuSample, RigInfo, Trajectory


def rig_for_streams(rig: RigInfo, streams: frozenset[str]) -> RigInfo:
    """rig as a system that takes only `streams` is told it: the right camera only with "right",
    has_depth / has_right / has_imu as declared (the left camera stays: depth is aligned with it)."""
    cameras = {k: c for k, c in rig.cameras.items() if k != STREAM_RIGHT or STREAM_RIGHT in streams}
    return dataclasses.replace(rig, cameras=cameras, has_depth=rig.has_depth and STREAM_DEPTH in streams,
                               has_right=rig.has_right and STREAM_RIGHT in streams,
                               has_imu=rig.has_imu and STREAM_IMU in streams)


def frame_for_streams(frame: Frame, streams: frozenset[str]) -> Frame:
    """frame with the images outside `streams` set to None (the same object when nothing is dropped)."""
    keep = {k: getattr(frame, k) if k in streams else None for k in (STREAM_LEFT, STREAM_RIGHT, STREAM_DEPTH)}
    if all(keep[k] is getattr(frame, k) for k in keep):
        return frame
    return dataclasses.replace(frame, **keep)


def checked_estimate(est, system: str, index: int) -> tuple[np.ndarray, str]:
    """(T_world_cam 4x4, status string) of a SLAM estimate; ValueError naming the system and frame if
    the pose is not a finite 4x4 matrix."""
    T = np.asarray(est.T_world_cam, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"SLAM system {system!r} returned a non-finite or non-4x4 pose at frame {index}")
    return T, str(getattr(est.status, "value", est.status))


class SlamDriver:
    """Feeds one SLAM system and keeps what it answered. Times: wall ms per on_frame (slam_ms), CPU
    seconds of all its calls, all threads (cpu_s), wall seconds of finish() (finish_s)."""

    def __init__(self, system, name: str) -> None:
        self.system = system
        self.name = name
        self.streams = frozenset(system.streams)
        if not isinstance(getattr(system, "oracle", None), bool):  # the protocol's attribute, checked once
            raise TypeError(f"SLAM system {name!r} must declare `oracle = True | False` (slam/interface.py)")
        self.oracle = system.oracle
        self.frame_t: list[float] = []
        self.est_T: list[np.ndarray] = []
        self.statuses: list[str] = []
        self.slam_ms: list[float] = []
        self.cpu_s = 0.0
        self.finish_s: float | None = None

    def reset(self, rig: RigInfo, T_world_cam_of_frame: Callable[[int], np.ndarray]) -> None:
        """Tell the system its rig; an oracle first gets the ground-truth lookup (frame index -> 4x4)."""
        if self.oracle:
            self.system.attach_ground_truth(T_world_cam_of_frame)
        self.system.reset(rig_for_streams(rig, self.streams))

    def on_imu(self, sample: ImuSample) -> None:
        if STREAM_IMU in self.streams:
            c0 = time.process_time()
            self.system.on_imu(sample)
            self.cpu_s += time.process_time() - c0

    def on_frame(self, frame: Frame) -> tuple[np.ndarray, str]:
        """The system's checked (T_world_cam, status) for frame, recorded for scoring."""
        frame = frame_for_streams(frame, self.streams)
        c0, w0 = time.process_time(), time.perf_counter()
        est = self.system.on_frame(frame)
        self.slam_ms.append(1e3 * (time.perf_counter() - w0))
        self.cpu_s += time.process_time() - c0
        T, status = checked_estimate(est, self.name, frame.index)
        self.frame_t.append(frame.t)
        self.est_T.append(T)
        self.statuses.append(status)
        return T, status

    def finish(self) -> Trajectory:
        """The system's final trajectory; finish_s is how long it took (wall seconds)."""
        w0, c0 = time.perf_counter(), time.process_time()
        final = self.system.finish()
        self.finish_s = time.perf_counter() - w0
        self.cpu_s += time.process_time() - c0
        return final

    def online(self) -> Trajectory:
        """The online estimates, one per frame, at the frames' stamps."""
        return Trajectory.from_matrices(np.array(self.frame_t), np.array(self.est_T).reshape(-1, 4, 4))

    @property
    def stats(self) -> dict | None:
        """The system's optional `stats` dict (loop closure counts), None without one."""
        return getattr(self.system, "stats", None)
