"""What a navigator is handed as its pose: the SLAM online estimate turned into the base's 2-D pose in
the start frame through the rig's nominal extrinsics (DESIGN.md's Navigator contract).

A system's world is its first camera pose (slam/interface.py), so
    T_start_base(t) = T_start_cam0 @ T_slam_cam(t) @ inv(T_base_cam)
with T_base_cam = T_base_imu (the robot's mechanical design at its start posture) @ T_imu_cam (the
nominal, calibrated camera extrinsic that the SLAM system was told), and T_start_cam0 the first camera
pose the robot's start posture implies. What it leaves out: the neck's motion (look-around turns the
camera, and so this yaw, relative to the base) and the base's motion before the first frame (1/15 s).
"""

from __future__ import annotations

import math

import numpy as np

from harness.types import Pose2D, wrap_angle


class BasePoseFromSlam:
    def __init__(self, T_start_base0: np.ndarray, T_base_cam: np.ndarray) -> None:
        """T_start_base0: the base at the start in the start frame (4x4); T_base_cam: nominal (4x4)."""
        self.T_start_cam0 = np.asarray(T_start_base0, dtype=float) @ np.asarray(T_base_cam, dtype=float)
        self.T_cam_base = np.linalg.inv(T_base_cam)

    def pose(self, T_slam_cam: np.ndarray) -> Pose2D:
        """The base Pose2D (start frame: m, m, rad) of a SLAM estimate T_slam_cam (4x4)."""
        T = self.T_start_cam0 @ np.asarray(T_slam_cam, dtype=float) @ self.T_cam_base
        return Pose2D(float(T[0, 3]), float(T[1, 3]), float(wrap_angle(math.atan2(T[1, 0], T[0, 0]))))
