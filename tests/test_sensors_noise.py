"""Camera noise models on real renders: motion blur against real sub-frame renders, read noise, depth."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display; before mujoco loads

import cv2
import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness.sim.demo_scene import build_demo_rig
from harness.sim.render import RigRenderer
from harness.sim.rig import T_body_optical, T_world_optical, true_rig_info
from harness.sim.sensors import CameraNoiseModel
from harness.spec import CameraNoiseConfig, RigConfig

W, H = 320, 240


@pytest.fixture(scope="module")
def world():
    rig = RigConfig(camera={"width": W, "height": H})
    model, data, mount = build_demo_rig(rig, head="mocap", seed=5)
    r = RigRenderer(model, mount, rig, frozenset({"left", "depth"}))
    K = true_rig_info(model, mount, rig, frozenset({"left"})).cameras["left"].intrinsics
    yield model, data, mount, r, K
    r.close()


def _pose_cam(model, data, mount, T_world_cam):
    """Put the mocap head where the left camera has pose T_world_cam."""
    T_world_head = T_world_cam @ np.linalg.inv(T_body_optical(model, mount.left_cam))
    data.mocap_pos[0] = T_world_head[:3, 3]
    data.mocap_quat[0] = Rotation.from_matrix(T_world_head[:3, :3]).as_quat(scalar_first=True)
    mujoco.mj_forward(model, data)


def _rngs(seed):
    return [np.random.default_rng([seed, i]) for i in (1, 2, 3)]


def test_motion_blur_matches_rendered_subframes(world):
    """The homography blur equals the mean of real renders with the camera turned about its centre."""
    model, data, mount, r, K = world
    cfg = CameraNoiseConfig(pixel_noise_std=0.0, exposure_s=0.008, blur_samples=5)
    omega = np.array([0.3, 3.0, 0.5])  # rad/s in the optical frame: a fast head turn
    data.mocap_pos[0] = [0, 0, 1.5]
    data.mocap_quat[0] = Rotation.from_euler("z", 40, degrees=True).as_quat(scalar_first=True)
    mujoco.mj_forward(model, data)
    T0 = T_world_optical(model, data, mount.left_cam)
    sharp = r.render(data)["left"]
    blurred = CameraNoiseModel(cfg, K, *_rngs(0)).apply({"left": sharp}, omega)["left"]
    subs = []
    for i in range(cfg.blur_samples):
        s = cfg.exposure_s * ((i + 0.5) / cfg.blur_samples - 0.5)
        T = T0.copy()
        T[:3, :3] = T0[:3, :3] @ Rotation.from_rotvec(omega * s).as_matrix()
        _pose_cam(model, data, mount, T)
        subs.append(r.render(data)["left"].astype(np.float32))
    reference = np.mean(subs, axis=0)
    m = 8  # the warp replicates borders: compare the interior
    inner = (slice(m, H - m), slice(m, W - m))
    err_blur = np.abs(blurred.astype(np.float32) - reference)[inner].mean()
    err_sharp = np.abs(sharp.astype(np.float32) - reference)[inner].mean()
    print(f"blur vs rendered sub-frames: {err_blur:.2f} grey levels; unblurred vs them: {err_sharp:.2f}")
    assert err_blur < 0.35 * err_sharp
    assert CameraNoiseModel(cfg, K, *_rngs(0)).blur_extent_px(omega) > 3.0


def test_pixel_noise_and_determinism(world):
    model, data, mount, r, K = world
    cfg = CameraNoiseConfig(pixel_noise_std=2.0, exposure_s=0.0)
    clean = r.render(data)["left"]
    a = CameraNoiseModel(cfg, K, *_rngs(1)).apply({"left": clean}, np.zeros(3))["left"]
    b = CameraNoiseModel(cfg, K, *_rngs(1)).apply({"left": clean}, np.zeros(3))["left"]
    c = CameraNoiseModel(cfg, K, *_rngs(2)).apply({"left": clean}, np.zeros(3))["left"]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    mid = (clean > 10) & (clean < 245)  # away from clipping
    d = a.astype(float)[mid] - clean.astype(float)[mid]
    # rounding adds 1/12 grey level^2 of variance
    assert np.sqrt(d.var() - 1 / 12) == pytest.approx(2.0, rel=0.05)
    assert abs(d.mean()) < 0.02


def test_depth_noise_grows_with_range_and_limits(world):
    model, data, mount, r, K = world
    data.mocap_pos[0] = [0, 0, 1.5]
    data.mocap_quat[0] = Rotation.from_euler("z", 200, degrees=True).as_quat(scalar_first=True)
    mujoco.mj_forward(model, data)
    z = r.render(data)["depth"]
    cfg = CameraNoiseConfig(depth_noise_coeff=0.004, depth_min_m=0.2, depth_max_m=4.0, depth_dropout_frac=0.05)
    zn = CameraNoiseModel(cfg, K, *_rngs(3)).apply({"depth": z}, np.zeros(3))["depth"]
    assert zn.dtype == np.float32
    ok = (z > 0) & (zn > 0)
    rel = (zn[ok] - z[ok]) / z[ok] ** 2
    assert rel.std() == pytest.approx(cfg.depth_noise_coeff, rel=0.05)  # sigma = coeff * z^2
    assert zn.max() <= 4.0 and (zn[z > 4.7] == 0).all()  # beyond range: no return
    inside = (z > 0.5) & (z < 3.5)
    assert (zn[inside] == 0).mean() == pytest.approx(0.05, abs=0.015)  # dropouts
    assert np.ptp(z[z > 0]) > 2.0  # the view spans a range of depths
