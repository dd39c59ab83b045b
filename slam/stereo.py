"""`stereo`: keyframe SLAM (slam.keyframe_slam) whose landmarks are triangulated from the left/right
pair, taken as rectified with the rig's nominal baseline (RigInfo.baseline_m).

A left feature's right match is the ORB feature of the right image on the same row (within 2 px x its
pyramid scale) with the smallest Hamming distance (<= `max_hamming`, ratio 0.8 to the next), at a
disparity the depth range allows; the disparity is refined to sub-pixel by sum-of-absolute-differences
of an 11x11 patch along the row and a parabola through the best three offsets (a whole-pixel disparity
is 4 % of depth at 3 m with an 8 cm baseline). z = fx * b / disparity.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np

from harness.types import Frame, RigInfo
from slam.frontend import Features
from slam.keyframe_slam import LOOP_DEFAULTS, MAP_DEFAULTS, KeyframeSlam

_HALF_PATCH = 5  # 11x11 SAD patch
_SEARCH_PX = 3  # +-3 px around the descriptor match


class StereoSlam(KeyframeSlam):
    name = "stereo"
    # the gyro is its motion prior between frames and its dead reckoning while blind (slam/keyframe_slam.py)
    streams: frozenset[str] = frozenset({"left", "right", "imu"})
    # 4: loop fusion, smoothed online pose; 5: global BA with odometry factors; 6: LOOP_DEFAULTS and
    # loops across a reinitialization held for 3 agreeing keyframes (rgbd's loop_reinit_corr_m)
    version = "7"

    # No dense fallback (KeyframeSlam.dense_depth gives none): block matching (cv2.StereoBM) found
    # disparities on 5-7 % of the pixels of apartment s1's plain-wall frames, too scattered for a
    # single surface normal at ICP's 8 px grid, so where ORB fails stereo dead-reckons on the gyro.

    # vio, its subclass, declares its own
    # 7: a loop refused when the two-view pose turns from it by more than 2.5 deg (KeyframeSlam._two_view_pose)
    map_defaults: ClassVar[dict] = {**MAP_DEFAULTS, **LOOP_DEFAULTS, "loop_reinit_corr_m": 0.75, "loop_two_view_deg": 2.5}

    def __init__(self, max_hamming: int = 60, disparity_sigma_px: float = 0.3, **options):
        super().__init__(**{**self.map_defaults, **options})
        self.options.update(max_hamming=max_hamming, disparity_sigma_px=disparity_sigma_px)
        self.disparity_sigma = disparity_sigma_px  # sub-pixel SAD on a noisy, blurred pair
        self.max_hamming = max_hamming
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    def _check_rig(self, rig: RigInfo) -> None:
        if not rig.has_right or "right" not in rig.cameras:
            raise ValueError("stereo needs the right camera stream (RigInfo.has_right is false)")

    def _baseline(self, rig: RigInfo) -> float:
        return rig.baseline_m

    def _disparity_sigma_px(self) -> float:
        return self.disparity_sigma

    def feature_depths(self, frame: Frame, feats: Features) -> tuple[np.ndarray, np.ndarray]:
        if frame.right is None:
            raise ValueError(f"stereo: frame {frame.index} has no right image (stream 'right')")
        n = len(feats)
        z, u_right = np.full(n, np.nan), np.full(n, np.nan)
        right = self.frontend.extract(frame.right)
        if n == 0 or len(right) < 2:
            return z, u_right
        max_disp = self.fxb / self.depth_range[0]
        tol = 2.0 * self.sigma_of_octave[feats.octave]
        dv = np.abs(feats.uv[:, None, 1] - right.uv[None, :, 1])
        du = feats.uv[:, None, 0] - right.uv[None, :, 0]
        mask = ((dv <= tol[:, None]) & (du > 0.0) & (du < max_disp)).astype(np.uint8)
        pairs = self._matcher.knnMatch(feats.desc, right.desc, k=2, mask=mask)
        li, ri = [], []
        for p in pairs:
            if not p or p[0].distance > self.max_hamming:
                continue
            if len(p) == 2 and p[0].distance >= 0.8 * p[1].distance:
                continue
            li.append(p[0].queryIdx)
            ri.append(p[0].trainIdx)
        if not li:
            return z, u_right
        li, ri = np.array(li), np.array(ri)
        ur = self._subpixel(frame, feats.uv[li], right.uv[ri, 0])
        disp = feats.uv[li, 0] - ur
        ok = np.isfinite(ur) & (disp > self.fxb / self.depth_range[1])
        z[li[ok]] = self.fxb / disp[ok]
        u_right[li[ok]] = ur[ok]
        return z, u_right

    def _subpixel(self, frame: Frame, uv_left: np.ndarray, u_right0: np.ndarray) -> np.ndarray:
        """Sub-pixel right u (NaN where the patch leaves the image or the best offset is at the edge)."""
        gl = cv2.cvtColor(frame.left, cv2.COLOR_RGB2GRAY).astype(np.float32)
        gr = cv2.cvtColor(frame.right, cv2.COLOR_RGB2GRAY).astype(np.float32)
        h, w = gl.shape
        r, s = _HALF_PATCH, _SEARCH_PX
        ul, vl = np.rint(uv_left[:, 0]).astype(int), np.rint(uv_left[:, 1]).astype(int)
        ur = np.rint(u_right0).astype(int)
        inside = (vl - r >= 0) & (vl + r < h) & (ul - r >= 0) & (ul + r < w) & (ur - r - s >= 0) & (ur + r + s < w)
        out = np.full(len(ul), np.nan)
        idx = np.flatnonzero(inside)
        if len(idx) == 0:
            return out
        d = np.arange(-r, r + 1)
        rows = vl[idx, None, None] + d[None, :, None]  # (M, 11, 1)
        pl = gl[rows, ul[idx, None, None] + d[None, None, :]]  # (M, 11, 11)
        pl = pl - pl.mean(axis=(1, 2), keepdims=True)  # brightness offset between the cameras
        offs = np.arange(-s, s + 1)
        sad = np.empty((len(idx), len(offs)))
        for j, o in enumerate(offs):
            pr = gr[rows, ur[idx, None, None] + o + d[None, None, :]]
            pr = pr - pr.mean(axis=(1, 2), keepdims=True)
            sad[:, j] = np.abs(pl - pr).sum(axis=(1, 2))
        best = sad.argmin(axis=1)
        interior = (best > 0) & (best < len(offs) - 1)
        b = np.clip(best, 1, len(offs) - 2)
        m = np.arange(len(idx))
        s0, s1, s2 = sad[m, b - 1], sad[m, b], sad[m, b + 1]
        denom = s0 - 2 * s1 + s2
        delta = np.where(denom > 0, 0.5 * (s0 - s2) / np.where(denom > 0, denom, 1.0), 0.0)
        ok = interior & (np.abs(delta) <= 1.0)
        out[idx[ok]] = ur[idx[ok]] + offs[b[ok]] + delta[ok]
        return out
