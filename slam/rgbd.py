"""`rgbd`: keyframe SLAM (slam.keyframe_slam) whose landmarks take their depth from the depth image.

A feature's depth is the depth pixel under it (0 = no return, outside depth_range_m: none); in bundle
adjustment it is a stereo factor with a virtual right camera `virtual_baseline_m` to the right
(u_right = u - fx * b / z, ORB-SLAM's RGB-D formulation), so depth and pixels share one noise model.
"""

from __future__ import annotations

import numpy as np

from harness.types import Frame, RigInfo
from slam.frontend import Features
from slam.keyframe_slam import KeyframeSlam


class RgbdSlam(KeyframeSlam):
    name = "rgbd"
    streams: frozenset[str] = frozenset({"left", "depth"})
    version = "1"

    def __init__(self, virtual_baseline_m: float = 0.08, **options):
        super().__init__(**options)
        self.options["virtual_baseline_m"] = virtual_baseline_m
        self.virtual_baseline_m = virtual_baseline_m

    def _check_rig(self, rig: RigInfo) -> None:
        if not rig.has_depth:
            raise ValueError("rgbd needs the depth stream (RigInfo.has_depth is false)")

    def _baseline(self, rig: RigInfo) -> float:
        return self.virtual_baseline_m

    def feature_depths(self, frame: Frame, feats: Features) -> tuple[np.ndarray, np.ndarray]:
        if frame.depth is None:
            raise ValueError(f"rgbd: frame {frame.index} has no depth image (stream 'depth')")
        h, w = frame.depth.shape
        px = np.clip(np.rint(feats.uv).astype(int), [0, 0], [w - 1, h - 1])
        z = frame.depth[px[:, 1], px[:, 0]].astype(np.float64)
        z = np.where((z > self.depth_range[0]) & (z < self.depth_range[1]), z, np.nan)
        return z, feats.uv[:, 0] - self.fxb / z
