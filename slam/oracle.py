"""The oracle "SLAM system": ground truth through the SLAM interface, a named baseline.

It sees no sensor data. The harness hands it a ground-truth lookup before the episode; every table labels
it oracle. Its trajectories are expressed, like any system's, in its own world frame: the first camera
pose. Useful as the upper bound for navigation and to check the scoring pipeline end to end.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from harness.types import Estimate, Frame, ImuSample, RigInfo, TrackingStatus, Trajectory


class OracleSlam:
    name = "oracle"
    streams: frozenset[str] = frozenset()
    oracle = True
    version = "1.0"  # recorded as versions.slam / versions.nav: bump when what it answers changes

    def __init__(self) -> None:
        self._truth: Callable[[int], np.ndarray] | None = None
        self._T_first_inv: np.ndarray | None = None
        self._t: list[float] = []
        self._T: list[np.ndarray] = []

    def attach_ground_truth(self, T_world_cam_of_frame: Callable[[int], np.ndarray]) -> None:
        """The harness's hook: frame index -> true T_world_cam (4x4) of that frame."""
        self._truth = T_world_cam_of_frame

    def reset(self, rig: RigInfo) -> None:
        if self._truth is None:
            raise RuntimeError("oracle SLAM needs attach_ground_truth() before reset(); only the harness can run it")
        self._T_first_inv = None
        self._t, self._T = [], []

    def on_imu(self, sample: ImuSample) -> None:
        pass

    def on_frame(self, frame: Frame) -> Estimate:
        T_world_cam = self._truth(frame.index)
        if self._T_first_inv is None:
            self._T_first_inv = np.linalg.inv(T_world_cam)
        T_first_cam = self._T_first_inv @ T_world_cam
        self._t.append(frame.t)
        self._T.append(T_first_cam)
        return Estimate(T_first_cam, TrackingStatus.TRACKING)

    def finish(self) -> Trajectory:
        return Trajectory.from_matrices(np.array(self._t), np.array(self._T).reshape(-1, 4, 4))
