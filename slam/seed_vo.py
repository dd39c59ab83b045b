"""`seed-vo`: the textbook two-view visual odometry of the seeds' reference material, kept faithful.

ORB (2000 features) on the left image; brute-force Hamming matching with Lowe's 0.75 ratio test against
the current keyframe; the essential matrix by RANSAC (`findEssentialMat`, 1 px threshold) and
`recoverPose` give the keyframe-to-frame rotation and a unit translation; poses are chained keyframe to
keyframe. A new keyframe is taken every 0.5 m or 0.2 rad of motion from the last one.

Scale rule (the RGB-D chapter's variant): recoverPose also triangulates the inlier matches in the
keyframe's camera frame with the unit-length baseline; the step length is the median, over inliers with
a valid depth in the keyframe's depth image, of measured depth / triangulated depth. A step whose
points all lie behind the camera, or with fewer than `min_depth_points` depths, fails.

When matching, the essential matrix or the scale fails the system says `lost`, holds its last pose and
makes the current frame its keyframe at that pose, so that the next success (`relocalized`) chains on
from there. No map, no loop closure: finish() returns the online poses. It is the floor row.
"""

from __future__ import annotations

import cv2
import numpy as np

from harness.types import Estimate, Frame, ImuSample, RigInfo, TrackingStatus, Trajectory
from slam.frontend import orb_uv_desc
from slam.pnp import rotation_angle_rad


class SeedVO:
    name = "seed-vo"
    streams: frozenset[str] = frozenset({"left", "depth"})
    oracle = False

    def __init__(self, n_features: int = 2000, ratio: float = 0.75, ransac_px: float = 1.0,
                 keyframe_dist_m: float = 0.5, keyframe_angle_rad: float = 0.2, min_inliers: int = 20,
                 min_depth_points: int = 10):
        self.ratio, self.ransac_px, self.min_inliers = ratio, ransac_px, min_inliers
        self.keyframe_dist_m, self.keyframe_angle_rad = keyframe_dist_m, keyframe_angle_rad
        self.min_depth_points = min_depth_points
        self._orb = cv2.ORB_create(nfeatures=n_features)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    def reset(self, rig: RigInfo) -> None:
        if not rig.has_depth:
            raise ValueError("seed-vo needs the depth stream (its step length comes from depth)")
        self.K = rig.cameras["left"].intrinsics.K
        self.depth_range = rig.depth_range_m
        self._kf = None  # (T_world_kf, uv (N,2), desc (N,32), depth image)
        self._T = np.eye(4)
        self._lost = False
        self._t: list[float] = []
        self._poses: list[np.ndarray] = []

    def on_imu(self, sample: ImuSample) -> None:
        pass

    def _features(self, frame: Frame):
        if frame.left is None or frame.depth is None:
            raise ValueError(f"seed-vo: frame {frame.index} has no {'left' if frame.left is None else 'depth'} image")
        return orb_uv_desc(self._orb, frame.left, np.float64)

    def _step(self, uv: np.ndarray, desc: np.ndarray) -> np.ndarray | None:
        """T_kf_cam, or None when the two-view geometry or the scale fails."""
        _, kf_uv, kf_desc, kf_depth = self._kf
        if len(desc) < 2 or len(kf_desc) < 2:
            return None
        pairs = self._matcher.knnMatch(kf_desc, desc, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < self.ratio * p[1].distance]
        if len(good) < self.min_inliers:
            return None
        p_kf = kf_uv[[m.queryIdx for m in good]]
        p_cam = uv[[m.trainIdx for m in good]]
        try:
            E, mask = cv2.findEssentialMat(p_kf, p_cam, self.K, cv2.RANSAC, 0.999, self.ransac_px)
        except cv2.error:  # degenerate matches (OpenCV's five-point solver asserts): the step fails
            return None
        if E is None or E.shape != (3, 3):
            return None
        # distanceThresh: triangulated points farther than this (unit baseline) count as at infinity
        n, R, t, mask, X = cv2.recoverPose(E, p_kf, p_cam, self.K, distanceThresh=1000.0, mask=mask)
        inl = mask.ravel() > 0
        if n < self.min_inliers:
            return None
        z_tri = X[2] / X[3]  # depths in the keyframe for a unit baseline
        h, w = kf_depth.shape
        px = np.clip(np.rint(p_kf).astype(int), [0, 0], [w - 1, h - 1])
        z_meas = kf_depth[px[:, 1], px[:, 0]].astype(np.float64)
        ok = inl & (z_tri > 1e-6) & (z_meas > self.depth_range[0]) & (z_meas < self.depth_range[1])
        if ok.sum() < self.min_depth_points:
            return None
        scale = float(np.median(z_meas[ok] / z_tri[ok]))
        T_cam_kf = np.eye(4)  # recoverPose: x_cam = R x_kf + t
        T_cam_kf[:3, :3], T_cam_kf[:3, 3] = R, scale * t.ravel()
        return np.linalg.inv(T_cam_kf)

    def on_frame(self, frame: Frame) -> Estimate:
        uv, desc = self._features(frame)
        if self._kf is None:
            self._kf = (self._T.copy(), uv, desc, frame.depth)
            status = TrackingStatus.TRACKING
        else:
            T_kf_cam = self._step(uv, desc)
            if T_kf_cam is None:
                self._lost = True
                status = TrackingStatus.LOST
                self._kf = (self._T.copy(), uv, desc, frame.depth)  # start again from here
            else:
                self._T = self._kf[0] @ T_kf_cam
                status = TrackingStatus.RELOCALIZED if self._lost else TrackingStatus.TRACKING
                self._lost = False
                if (np.linalg.norm(T_kf_cam[:3, 3]) > self.keyframe_dist_m
                        or rotation_angle_rad(T_kf_cam[:3, :3]) > self.keyframe_angle_rad):
                    self._kf = (self._T.copy(), uv, desc, frame.depth)
        self._t.append(frame.t)
        self._poses.append(self._T.copy())
        return Estimate(self._T.copy(), status)

    def finish(self) -> Trajectory:
        return Trajectory.from_matrices(np.array(self._t), np.array(self._poses).reshape(-1, 4, 4))
