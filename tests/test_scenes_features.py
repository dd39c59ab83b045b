"""ORB feature statistics, and that a rendered scene gives ORB what it needs."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np
import pytest

import scenes
from scenes.features import frame_feature_stats, frame_ok, summarize_feature_stats


def _textured(seed: int, shape=(480, 640)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = cv2.resize(rng.integers(0, 256, (shape[0] // 8, shape[1] // 8), dtype=np.uint8), shape[::-1], interpolation=cv2.INTER_NEAREST)
    return cv2.GaussianBlur(img, (3, 3), 0)


def test_stats_of_a_shifted_textured_image_match_well():
    a = _textured(0)
    b = np.roll(a, (3, 5), axis=(0, 1))
    s = frame_feature_stats(a, b)
    assert s["keypoints"] >= 1000 and s["grid_cells"] == 16 and s["inliers"] >= 300
    assert frame_ok(s)


def test_stats_of_blank_and_unrelated_frames_fail():
    blank = np.full((480, 640), 128, np.uint8)
    assert frame_feature_stats(None, blank) == {"keypoints": 0, "grid_cells": 0, "inliers": 0}
    # Texture in the left half only: keypoints there, but at most half the grid cells.
    half = _textured(1).copy()
    half[:, 320:] = 128
    assert frame_feature_stats(None, half)["grid_cells"] <= 8
    # Two unrelated images: few matches survive RANSAC.
    assert frame_feature_stats(_textured(2), _textured(3))["inliers"] < 150


def test_summary_fractions_and_percentiles():
    good = {"keypoints": 900, "grid_cells": 15, "inliers": 400}
    bad = {"keypoints": 100, "grid_cells": 4, "inliers": 10}
    first = {"keypoints": 900, "grid_cells": 15, "inliers": 0}  # no previous frame: left out
    s = summarize_feature_stats([first] + [good] * 3 + [bad])
    assert s["frames"] == 4 and s["frac_ok"] == pytest.approx(0.75)
    assert s["frac_keypoints"] == pytest.approx(0.75) and s["keypoints_p5"] < 900
    with pytest.raises(ValueError):
        summarize_feature_stats([])
    with pytest.raises(ValueError, match="grey uint8"):
        frame_feature_stats(None, np.zeros((10, 10, 3), np.uint8))


def test_rendered_apartment_view_has_orb_features(tmp_path):
    """A head-height view from the start of an apartment: enough keypoints, spread, and matchable."""
    sc = scenes.generate("apartment", 0, tmp_path)
    body = sc.spec.worldbody.add_body(name="cam", mocap=True)
    body.add_camera(name="cam", fovy=60.0, xyaxes=[0, -1, 0, 0, 0, 1])
    model = sc.spec.compile()
    data = mujoco.MjData(model)
    x, y, yaw = sc.start
    grays = []
    with mujoco.Renderer(model, 480, 640) as r:
        for k in range(2):
            psi = yaw + 0.02 * k
            data.mocap_pos[0] = (x + 0.03 * k * np.cos(yaw), y + 0.03 * k * np.sin(yaw), 1.55)
            data.mocap_quat[0] = (np.cos(psi / 2), 0, 0, np.sin(psi / 2))
            mujoco.mj_forward(model, data)
            r.update_scene(data, camera="cam")
            grays.append(cv2.cvtColor(r.render(), cv2.COLOR_RGB2GRAY))
    s = frame_feature_stats(grays[0], grays[1])
    assert s["keypoints"] >= 500 and s["grid_cells"] >= 10 and s["inliers"] >= 150, s
