"""`rgbd_vo`: the seed baseline, frame-to-keyframe RGB-D visual odometry with OpenCV.

ORB features (the reference configuration: 2000 features, scale 1.2, 8 levels) on the left image; the
keyframe's features with a valid depth become 3-D points in the keyframe's camera frame; each new frame
is matched to the keyframe (Hamming, ratio test) and its pose found by PnP with RANSAC, then refined on
the inliers (Levenberg-Marquardt). A new keyframe is taken when the inliers fall below
`keyframe_inliers` or the camera has moved `keyframe_dist_m` / `keyframe_angle_deg` from it.
When PnP fails, or implies a jump from the previous frame no walking head makes (`max_step_m`,
`max_step_deg`: repeated posters can give a consistent wrong match set), the system says `lost` and
holds its last pose; the next success says `relocalized`.
No IMU, no loop closure, no global optimization: finish() returns the online poses. A floor for the
systems to come, and an end-to-end check that the harness scores real estimates.
"""

from __future__ import annotations

import cv2
import numpy as np

from harness.types import Estimate, Frame, ImuSample, RigInfo, TrackingStatus, Trajectory
from slam.frontend import orb_uv_desc
from slam.pnp import rotation_angle_rad


class RgbdVO:
    name = "rgbd_vo"
    streams: frozenset[str] = frozenset({"left", "depth"})
    oracle = False

    def __init__(self, n_features: int = 2000, ratio: float = 0.8, min_inliers: int = 30,
                 keyframe_inliers: int = 150, keyframe_dist_m: float = 0.3, keyframe_angle_deg: float = 15.0,
                 reproj_px: float = 2.0, max_step_m: float = 0.25, max_step_deg: float = 30.0):
        self.n_features, self.ratio, self.min_inliers = n_features, ratio, min_inliers
        self.keyframe_inliers, self.keyframe_dist_m = keyframe_inliers, keyframe_dist_m
        self.keyframe_angle_rad = np.radians(keyframe_angle_deg)
        self.reproj_px = reproj_px
        self.max_step_m, self.max_step_rad = max_step_m, np.radians(max_step_deg)
        self._orb = cv2.ORB_create(nfeatures=n_features, scaleFactor=1.2, nlevels=8)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    def reset(self, rig: RigInfo) -> None:
        if not rig.has_depth:
            raise ValueError("rgbd_vo needs a depth stream (RigInfo.has_depth)")
        intr = rig.cameras["left"].intrinsics
        self.K = intr.K
        self.depth_range = rig.depth_range_m
        self._kf = None  # (T_world_kf, points_kf (N,3), descriptors (N,32))
        self._T = np.eye(4)
        self._lost = False
        self._t: list[float] = []
        self._poses: list[np.ndarray] = []

    def on_imu(self, sample: ImuSample) -> None:
        pass

    def _features(self, frame: Frame):
        return orb_uv_desc(self._orb, frame.left, np.float32)

    def _make_keyframe(self, frame: Frame, uv: np.ndarray, desc: np.ndarray, T_world_cam: np.ndarray) -> None:
        h, w = frame.depth.shape
        px = np.clip(np.rint(uv).astype(int), [0, 0], [w - 1, h - 1])
        z = frame.depth[px[:, 1], px[:, 0]].astype(np.float64)
        ok = (z > self.depth_range[0]) & (z < self.depth_range[1])
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        pts = np.stack([(uv[ok, 0] - cx) * z[ok] / fx, (uv[ok, 1] - cy) * z[ok] / fy, z[ok]], axis=1)
        self._kf = (T_world_cam.copy(), pts, desc[ok])

    def _track(self, uv: np.ndarray, desc: np.ndarray):
        """T_kf_cam and the inlier count, or None."""
        T_world_kf, pts, kf_desc = self._kf
        if len(desc) < self.min_inliers or len(kf_desc) < self.min_inliers:
            return None
        pairs = self._matcher.knnMatch(desc, kf_desc, k=2)
        good = [m[0] for m in pairs if len(m) == 2 and m[0].distance < self.ratio * m[1].distance]
        if len(good) < self.min_inliers:
            return None
        obj = pts[[m.trainIdx for m in good]]
        img = uv[[m.queryIdx for m in good]].astype(np.float64)
        ok, rvec, tvec, inliers = cv2.solvePnPRansac(obj, img, self.K, None, iterationsCount=200,
                                                     reprojectionError=self.reproj_px, confidence=0.999,
                                                     flags=cv2.SOLVEPNP_EPNP)
        if not ok or inliers is None or len(inliers) < self.min_inliers:
            return None
        idx = inliers[:, 0]
        rvec, tvec = cv2.solvePnPRefineLM(obj[idx], img[idx], self.K, None, rvec, tvec)
        R, _ = cv2.Rodrigues(rvec)
        T_cam_kf = np.eye(4)
        T_cam_kf[:3, :3], T_cam_kf[:3, 3] = R, tvec.ravel()
        return np.linalg.inv(T_cam_kf), len(idx)

    def on_frame(self, frame: Frame) -> Estimate:
        uv, desc = self._features(frame)
        if self._kf is None:
            self._make_keyframe(frame, uv, desc, self._T)
            status = TrackingStatus.TRACKING
        else:
            res = self._track(uv, desc)
            if res is not None:
                step = np.linalg.inv(self._T) @ self._kf[0] @ res[0]  # motion since the last pose
                if np.linalg.norm(step[:3, 3]) > self.max_step_m or rotation_angle_rad(step[:3, :3]) > self.max_step_rad:
                    res = None
            if res is None:
                self._lost = True
                status = TrackingStatus.LOST
            else:
                T_kf_cam, n_inliers = res
                self._T = self._kf[0] @ T_kf_cam
                status = TrackingStatus.RELOCALIZED if self._lost else TrackingStatus.TRACKING
                self._lost = False
                if (n_inliers < self.keyframe_inliers or np.linalg.norm(T_kf_cam[:3, 3]) > self.keyframe_dist_m
                        or rotation_angle_rad(T_kf_cam[:3, :3]) > self.keyframe_angle_rad):
                    self._make_keyframe(frame, uv, desc, self._T)
        self._t.append(frame.t)
        self._poses.append(self._T.copy())
        return Estimate(self._T.copy(), status)

    def finish(self) -> Trajectory:
        return Trajectory.from_matrices(np.array(self._t), np.array(self._poses).reshape(-1, 4, 4))
