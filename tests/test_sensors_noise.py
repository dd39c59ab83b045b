"""Camera noise models on real renders: motion blur against real sub-frame renders, read noise, depth."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display; before mujoco loads

import cv2
import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness.sensor_models.blur import MAX_LINE_PX, line_kernel, motion_blur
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
    cfg = CameraNoiseConfig(pixel_noise_std=0.0, exposure_s=0.008, blur_samples=9)  # 9 sub-frames ~ continuous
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


def _turned_view(model, data):
    data.mocap_pos[0] = [0, 0, 1.5]
    data.mocap_quat[0] = Rotation.from_euler("z", 40, degrees=True).as_quat(scalar_first=True)
    mujoco.mj_forward(model, data)


def _grad_energy(img):
    """Mean squared horizontal and vertical differences of a grey image (interior)."""
    g = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float64)[8:-8, 8:-8]
    return float(np.mean(np.diff(g, axis=1) ** 2)), float(np.mean(np.diff(g, axis=0) ** 2))


def test_still_head_gets_no_blur(world):
    """A head at rest: the image passes through untouched (and no kernel is built)."""
    model, data, mount, r, K = world
    _turned_view(model, data)
    clean = r.render(data)["left"]
    cfg = CameraNoiseConfig(pixel_noise_std=0.0, exposure_s=0.008)
    m = CameraNoiseModel(cfg, K, *_rngs(0))
    assert m.blur_extent_px(np.zeros(3)) == 0.0
    assert motion_blur(clean, m.blur_motion_px(np.zeros(3))) is None
    assert np.array_equal(m.apply({"left": clean}, np.zeros(3))["left"], clean)
    # a turn makes a difference, so the test above can fail
    assert not np.array_equal(m.apply({"left": clean}, np.array([0.0, 1.0, 0.0]))["left"], clean)


def test_faster_turn_gives_longer_blur(world):
    """The kernel is as long as the image motion across the exposure: |v| = f * |omega| * exposure, and
    the image loses more detail the faster the head turns."""
    model, data, mount, r, K = world
    _turned_view(model, data)
    clean = r.render(data)["left"]
    cfg = CameraNoiseConfig(pixel_noise_std=0.0, exposure_s=0.008)
    m = CameraNoiseModel(cfg, K, *_rngs(0))
    energies, lengths = [], []
    for rate in (0.25, 0.5, 1.0, 2.0, 4.0):  # rad/s of yaw (optical y)
        omega = np.array([0.0, rate, 0.0])
        lengths.append(m.blur_extent_px(omega))
        k = line_kernel(m.blur_motion_px(omega))
        xs = np.arange(k.shape[1]) - k.shape[1] // 2
        spread = float(np.sqrt((k.sum(axis=0) * xs ** 2).sum()))  # std of the PSF along x, px
        # a box of length L has std L / sqrt(12); the bilinear spread of the samples adds a little
        assert spread == pytest.approx(lengths[-1] / np.sqrt(12.0), abs=0.3)
        energies.append(_grad_energy(m.apply({"left": clean}, omega)["left"])[0])
    assert lengths == pytest.approx([K.fx * w * 0.008 for w in (0.25, 0.5, 1.0, 2.0, 4.0)])
    assert all(a > b for a, b in zip(energies, energies[1:])), energies


def test_blur_direction_follows_image_motion(world):
    """Yaw smears along image rows, pitch along columns, and a diagonal turn along the diagonal."""
    model, data, mount, r, K = world
    _turned_view(model, data)
    clean = r.render(data)["left"]
    m = CameraNoiseModel(CameraNoiseConfig(pixel_noise_std=0.0, exposure_s=0.008), K, *_rngs(0))
    gx0, gy0 = _grad_energy(clean)
    gx_yaw, gy_yaw = _grad_energy(m.apply({"left": clean}, np.array([0.0, 2.0, 0.0]))["left"])
    gx_pitch, gy_pitch = _grad_energy(m.apply({"left": clean}, np.array([2.0, 0.0, 0.0]))["left"])
    # detail across the motion survives far better than detail along it (textures have both)
    assert gx_yaw / gx0 < 0.5 * (gy_yaw / gy0)
    assert gy_pitch / gy0 < 0.5 * (gx_pitch / gx0)
    for omega in ([1.0, 2.0, 0.0], [-1.5, 0.7, 0.0]):
        v = m.blur_motion_px(np.array(omega))
        k = line_kernel(v).astype(np.float64)
        ys, xs = np.mgrid[: k.shape[0], : k.shape[1]] - k.shape[0] // 2
        cov = np.cov(np.stack([xs.ravel(), ys.ravel()]), aweights=k.ravel())
        axis = np.linalg.eigh(cov)[1][:, -1]
        assert abs(float(axis @ v) / np.linalg.norm(v)) > np.cos(np.radians(3.0))  # along v, within 3 deg


def test_long_blur_in_pieces_equals_one_kernel(world):
    """A line longer than MAX_LINE_PX is drawn as equal pieces shifted and summed: the same image as
    one convolution with the whole line (away from the replicated borders)."""
    model, data, mount, r, K = world
    _turned_view(model, data)
    clean = r.render(data)["left"]
    v = np.array([2.3 * MAX_LINE_PX, -0.8 * MAX_LINE_PX])
    pieces = motion_blur(clean, v)
    whole = cv2.filter2D(clean, cv2.CV_32F, line_kernel(v), borderType=cv2.BORDER_REPLICATE)
    m = 30
    err = np.abs(pieces - whole)[m:-m, m:-m]
    assert err.mean() < 0.5 and np.abs(whole - clean)[m:-m, m:-m].mean() > 5.0


def test_depth_grid_shortcut_equals_the_uint16_round_trip():
    """depth_on_mm_grid skips the uint16 round trip that the sensor log makes: the same float32 bits for
    every kind of value (on the grid, halfway, below 0.5 mm, beyond 65.535 m, negative, NaN, inf)."""
    from harness.depth_grid import depth_from_mm, depth_on_mm_grid, depth_to_mm_u16

    rng = np.random.default_rng(4)
    z = (rng.random((97, 131)) * 70.0).astype(np.float32)
    z.reshape(-1)[:12] = [np.nan, np.inf, -np.inf, -1.0, 0.0, 0.0004, 0.0005, 0.0015, 65.5354, 65.5356, 2.0, 2.0005]
    got = depth_on_mm_grid(z)
    want = depth_from_mm(depth_to_mm_u16(z))
    assert got.dtype == np.float32 and np.array_equal(got.view(np.uint32), want.view(np.uint32))
    assert (got == 0).sum() > 6 and np.isfinite(got).all()
