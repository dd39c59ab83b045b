"""The IMU against finite differences of ground-truth poses, its noise model, and stream independence."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display; before mujoco loads

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness.sim.demo_scene import build_demo_rig, run_suite
from harness.sim.sensors import ImuModel, SensorSuite
from harness.spec import ImuConfig, RigConfig

IMU_OFF = dict(gyro_noise_density=0, gyro_random_walk=0, accel_noise_density=0, accel_random_walk=0,
               initial_gyro_bias_std=0, initial_accel_bias_std=0)
SMALL_CAM = {"width": 64, "height": 48}


def _swing(rig, streams, seed, seconds=2.0, with_frames=False):
    """A head on a ball joint (spherical pendulum) swinging and spinning under real physics."""
    model, data, mount = build_demo_rig(rig, head="ball", n_boxes=5)
    data.qpos[:4] = Rotation.from_rotvec([0.3, 0.1, 0.0]).as_quat(scalar_first=True)
    data.qvel[:3] = [0.0, 0.5, 2.0]
    mujoco.mj_forward(model, data)
    suite = SensorSuite(model, data, mount, rig, frozenset(streams), seed=seed)
    imu, frames = run_suite(model, data, suite, int(round(seconds * 600)), frames=with_frames)
    suite.close()
    samples, gts = [s for s, _ in imu], [g for _, g in imu]
    return model, suite, samples, gts, frames


def _fd_residuals(model, samples, gts):
    """Readings minus true bias minus what finite differences of the ground-truth poses predict."""
    t = np.array([s.t for s in samples])
    T = np.diff(t).mean()
    assert np.allclose(np.diff(t), T, atol=1e-9)
    gyro = np.array([s.gyro for s in samples])
    acc = np.array([s.accel for s in samples])
    bg = np.array([g["bg"] for g in gts])
    ba = np.array([g["ba"] for g in gts])
    R = Rotation.from_quat(np.array([g["q_wxyz"] for g in gts]), scalar_first=True)
    p = np.array([g["p"] for g in gts])
    # gyro: the reading at t_k averages the rate over (t_k - T, t_k]: the rotation between samples
    w_fd = (R[:-1].inv() * R[1:]).as_rotvec() / T
    res_g = gyro[1:] - bg[1:] - w_fd
    # accel: central second difference of the IMU position at t_k, minus gravity, in the IMU frame;
    # the reading averages the substep states t_k - 2/600 .. t_k, centred T/3 before t_k: interpolate
    f_world = (p[2:] - 2 * p[1:-1] + p[:-2]) / T**2 - model.opt.gravity
    f_imu = R[1:-1].inv().apply(f_world)
    f_pred = (2.0 / 3.0) * f_imu[1:] + (1.0 / 3.0) * f_imu[:-1]
    res_a = acc[2:-1] - ba[2:-1] - f_pred
    return gyro, acc, res_g, res_a


def test_imu_matches_pose_finite_differences_noise_free():
    model, _, samples, gts, _ = _swing(RigConfig(imu=IMU_OFF), {"imu"}, seed=0)
    gyro, acc, res_g, res_a = _fd_residuals(model, samples, gts)
    assert np.abs(gyro).max() > 1.5 and np.ptp(acc) > 1.0  # it really moved
    print(f"noise-free FD residuals: gyro max {np.abs(res_g).max():.2e} rad/s, accel max {np.abs(res_a).max():.2e} m/s^2")
    assert np.abs(res_g).max() < 2e-4  # vs 2.4e-3 rad/s white noise per sample
    assert np.abs(res_a).max() < 1e-2  # vs 2.8e-2 m/s^2


def test_imu_noise_matches_model_and_bias_is_ground_truth():
    rig = RigConfig()
    model, suite, samples, gts, _ = _swing(rig, {"imu"}, seed=4)
    _, _, res_g, res_a = _fd_residuals(model, samples, gts)
    sg, sa = suite.imu.sigma_gyro, suite.imu.sigma_accel
    assert sg == pytest.approx(rig.imu.gyro_noise_density * np.sqrt(200.0))
    print(f"noisy FD residual std: gyro {res_g.std():.3e} (model {sg:.3e}), accel {res_a.std():.3e} (model {sa:.3e})")
    assert 0.85 < res_g.std() / sg < 1.15
    assert 0.85 < res_a.std() / sa < 1.2  # a little discretization error on top of the noise
    assert abs(res_g.mean()) < 4 * sg / np.sqrt(res_g.size) + 1e-5  # the true bias explains the offset
    assert abs(res_a.mean()) < 4 * sa / np.sqrt(res_a.size) + 1e-3


def test_accelerometer_reads_plus_g_up_at_rest():
    rig = RigConfig(imu=IMU_OFF)
    model, data, mount = build_demo_rig(rig, head="fixed", n_boxes=0)
    suite = SensorSuite(model, data, mount, rig, frozenset({"imu"}), seed=0)
    for k in range(1, 7):
        mujoco.mj_step(model, data)
        suite.on_physics_step(data)
    s, gt = suite.sample_imu(data)
    R_world_imu = Rotation.from_quat(gt["q_wxyz"], scalar_first=True)
    np.testing.assert_allclose(R_world_imu.apply(s.accel), [0, 0, 9.81], atol=1e-9)
    np.testing.assert_allclose(s.gyro, 0.0, atol=1e-12)
    assert s.accel[2] > 9.7  # the IMU is nearly level: +z reads almost all of g


def test_imu_bias_random_walk_statistics():
    """After n samples the bias has walked random_walk * sqrt(n / rate), over independent episodes;
    the initial biases have the configured spread."""
    cfg = ImuConfig(gyro_random_walk=1e-2, accel_random_walk=2e-2)
    walked_g, walked_a, init_a = [], [], []
    for seed in range(60):
        m = ImuModel(cfg, np.random.default_rng(seed))
        g0, a0 = m.bg.copy(), m.ba.copy()
        init_a.append(a0)
        for k in range(200):
            _, gt = m.sample(k / 200.0, np.zeros(3), np.zeros(3))
        walked_g.append(m.bg - g0)
        walked_a.append(m.ba - a0)
    assert 0.8 < np.std(walked_g) / (cfg.gyro_random_walk * np.sqrt(1.0)) < 1.2
    assert 0.8 < np.std(walked_a) / (cfg.accel_random_walk * np.sqrt(1.0)) < 1.2
    assert 0.8 < np.std(init_a) / cfg.initial_accel_bias_std < 1.2


def test_same_seed_identical_and_right_camera_leaves_imu_unchanged():
    rig = RigConfig(camera=SMALL_CAM)
    a = _swing(rig, {"imu", "left"}, seed=11, seconds=0.3, with_frames=True)
    b = _swing(rig, {"imu", "left"}, seed=11, seconds=0.3, with_frames=True)
    c = _swing(rig, {"imu", "left", "right", "depth"}, seed=11, seconds=0.3, with_frames=True)
    d = _swing(rig, {"imu", "left"}, seed=12, seconds=0.3)
    imu = lambda run: np.array([np.r_[s.t, s.gyro, s.accel] for s in run[2]])  # noqa: E731
    assert len(a[2]) == 60 and len(a[4]) == 4
    assert np.array_equal(imu(a), imu(b))
    assert np.array_equal(imu(a), imu(c))
    assert not np.array_equal(imu(a), imu(d))
    for (fa, _), (fb, _), (fc, _) in zip(a[4], b[4], c[4]):
        assert np.array_equal(fa.left, fb.left)
        assert np.array_equal(fa.left, fc.left)  # the left image's noise does not depend on the right
        assert fc.right is not None and fc.depth is not None and fa.right is None


def test_suite_refuses_bad_setup_with_a_reason():
    rig = RigConfig(camera=SMALL_CAM)
    model, data, mount = build_demo_rig(rig, head="fixed", n_boxes=0)
    with pytest.raises(ValueError, match="unknown streams"):
        SensorSuite(model, data, mount, rig, frozenset({"imu", "thermal"}), seed=0)
    model.opt.timestep = 0.002
    with pytest.raises(ValueError, match="timestep"):
        SensorSuite(model, data, mount, rig, frozenset({"imu"}), seed=0)
    model.opt.timestep = 1 / 600
    suite = SensorSuite(model, data, mount, rig, frozenset({"imu"}), seed=0)
    assert (suite.imu_every_steps, suite.camera_every_steps) == (3, 40)
    assert not suite.frame_due(40)  # no camera stream asked for: nothing rendered
    with pytest.raises(RuntimeError, match="no physics step"):
        suite.sample_imu(data)
