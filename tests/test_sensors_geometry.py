"""Rig geometry with real rendering: poses, intrinsics, depth and stereo agree with each other."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display; before mujoco loads

import cv2
import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from harness.sim.demo_scene import build_demo_rig, run_suite
from harness.sim.render import RigRenderer
from harness.sim.rig import T_world_optical, true_rig_info
from harness.spec import RigConfig

W, H = 320, 240
NOISE_OFF = {"pixel_noise_std": 0.0, "exposure_s": 0.0, "depth_noise_coeff": 0.0, "depth_dropout_frac": 0.0}


@pytest.fixture(scope="module")
def world():
    rig = RigConfig(camera={"width": W, "height": H}, camera_noise=NOISE_OFF)
    model, data, mount = build_demo_rig(rig, head="mocap", seed=3)
    r = RigRenderer(model, mount, rig, frozenset({"left", "right", "depth"}))
    yield rig, model, data, mount, r
    r.close()


def _set_head(model, data, p_world, euler_zyx_deg):
    data.mocap_pos[0] = p_world
    data.mocap_quat[0] = Rotation.from_euler("ZYX", euler_zyx_deg, degrees=True).as_quat(scalar_first=True)
    mujoco.mj_forward(model, data)


def _corners(gray, n=300):
    pts = cv2.goodFeaturesToTrack(gray, n, 0.01, 7, blockSize=7)
    return pts.reshape(-1, 2).astype(np.float32)


def _track(g0, g1, pts):
    """LK with a forward-backward check; returns (pts0, pts1) of good tracks."""
    lk = dict(winSize=(21, 21), maxLevel=3, criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-3))
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(g0, g1, pts, None, **lk)
    p0b, st2, _ = cv2.calcOpticalFlowPyrLK(g1, g0, p1, None, **lk)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1) & (np.linalg.norm(p0b - pts, axis=1) < 0.1)
    return pts[ok], p1[ok]


def test_mount_and_optical_frame_conventions(world):
    rig, model, data, mount, _ = world
    _set_head(model, data, [0.0, 0.0, 1.5], [30.0, 0.0, 0.0])
    T = T_world_optical(model, data, mount.left_cam)
    R_world_head = Rotation.from_euler("ZYX", [30.0, 0.0, 0.0], degrees=True).as_matrix()
    # optical z = head forward (+x), optical x = head right (-y), optical y = head down (-z)
    np.testing.assert_allclose(T[:3, 2], R_world_head[:, 0], atol=1e-12)
    np.testing.assert_allclose(T[:3, 0], -R_world_head[:, 1], atol=1e-12)
    np.testing.assert_allclose(T[:3, 1], -R_world_head[:, 2], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0, 0, 1.5] + R_world_head @ [0.05, 0.04, 0.0], atol=1e-12)
    info = true_rig_info(model, mount, rig, frozenset({"left", "right", "depth", "imu"}))
    assert info.baseline_m == pytest.approx(rig.camera.stereo_baseline_m, abs=1e-12)
    T_left_right = np.linalg.inv(info.cameras["left"].T_imu_cam) @ info.cameras["right"].T_imu_cam
    np.testing.assert_allclose(T_left_right[:3, 3], [rig.camera.stereo_baseline_m, 0, 0], atol=1e-12)  # right is +x
    K = info.cameras["left"].intrinsics
    assert K.fy == pytest.approx(0.5 * H / np.tan(np.deg2rad(rig.camera.fovy_deg) / 2))
    # the IMU sits a few cm behind and below the cameras
    T_imu_left = info.cameras["left"].T_imu_cam
    assert 0.02 < np.linalg.norm(T_imu_left[:3, 3]) < 0.1
    assert model.vis.quality.offsamples == 0 and not model.light_castshadow.any()


def test_point_reprojects_within_1px_in_later_frame(world):
    """Back-project frame A's corners with A's depth and true pose, project into frame B with B's true
    pose; compare with where the rendered image B shows them (LK tracking)."""
    rig, model, data, mount, r = world
    K = true_rig_info(model, mount, rig, frozenset({"left"})).cameras["left"].intrinsics.K
    _set_head(model, data, [0.0, 0.0, 1.5], [20.0, 3.0, 0.0])
    a = r.render(data)
    T_wa = T_world_optical(model, data, mount.left_cam)
    _set_head(model, data, [0.12, 0.05, 1.46], [26.0, 5.0, 4.0])  # move and turn the head
    b = r.render(data)
    T_wb = T_world_optical(model, data, mount.left_cam)
    ga, gb = (cv2.cvtColor(x["left"], cv2.COLOR_RGB2GRAY) for x in (a, b))
    pa, pb = _track(ga, gb, _corners(ga))
    u, v = np.rint(pa).astype(int).T
    z = a["depth"][v, u]
    keep = z > 0
    pa, pb, z = pa[keep], pb[keep], z[keep]
    # the rounded pixel's depth belongs to the pixel centre: back-project that centre, compare offsets
    ctr = np.rint(pa)
    X_a = z[:, None] * (np.linalg.inv(K) @ np.c_[ctr, np.ones(len(ctr))].T).T
    X_b = (np.linalg.inv(T_wb) @ T_wa @ np.c_[X_a, np.ones(len(X_a))].T).T[:, :3]
    proj = (K @ X_b.T).T
    uv_b = proj[:, :2] / proj[:, 2:3]
    # LK tracked the sub-pixel corner, not the pixel centre: carry the sub-pixel offset along
    err = np.linalg.norm(uv_b + (pa - ctr) - pb, axis=1)
    assert len(err) > 80
    med, p90 = np.median(err), np.percentile(err, 90)
    print(f"reprojection: {len(err)} points, median {med:.3f} px, p90 {p90:.3f} px")
    assert med < 0.5 and p90 < 1.0
    # a wrong axis convention would be tens of pixels off: make sure the motion was large
    assert np.median(np.linalg.norm(pb - pa, axis=1)) > 10.0


def test_stereo_disparity_matches_depth(world):
    """Disparity of tracked left->right corners equals fx * baseline / z from the depth image."""
    rig, model, data, mount, r = world
    info = true_rig_info(model, mount, rig, frozenset({"left", "right"}))
    fx = info.cameras["left"].intrinsics.fx
    _set_head(model, data, [0.0, 0.0, 1.5], [-35.0, 2.0, 0.0])
    img = r.render(data)
    gl, gr = (cv2.cvtColor(img[k], cv2.COLOR_RGB2GRAY) for k in ("left", "right"))
    pl, pr = _track(gl, gr, _corners(gl))
    u, v = np.rint(pl).astype(int).T
    z = img["depth"][v, u]
    keep = z > 0
    d_meas = (pl[:, 0] - pr[:, 0])[keep]
    d_depth = fx * info.baseline_m / z[keep]
    err = np.abs(d_meas - d_depth)
    print(f"stereo: {len(err)} points, disparity {d_depth.min():.1f}-{d_depth.max():.1f} px, "
          f"median error {np.median(err):.3f} px")
    assert len(err) > 80
    assert np.median(err) < 0.3 and np.percentile(err, 90) < 1.0
    dv = np.abs(pl[keep, 1] - pr[keep, 1])  # rectified: same rows
    assert np.median(dv) < 0.1 and np.percentile(dv, 95) < 0.5


def test_depth_is_planar_metres_and_far_plane_masked(world):
    rig, model, data, mount, r = world
    # look straight at the +x wall (inner face at x = 5.0) from 1 m height, level
    _set_head(model, data, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    depth = r.render(data)["depth"]
    T = T_world_optical(model, data, mount.left_cam)
    centre = depth[H // 2 - 2:H // 2 + 2, W // 2 - 2:W // 2 + 2]
    # planar depth to a plane facing the camera is the same across it unless a box is in the way
    assert np.isclose(np.median(centre), 5.0 - T[0, 3], atol=2e-3) or centre.min() < 5.0 - T[0, 3]
    # looking up through the open ceiling is impossible (closed room), so look at nothing: move outside
    _set_head(model, data, [0.0, 0.0, 20.0], [0.0, -60.0, 0.0])  # above the room, looking up at the sky
    sky = r.render(data)["depth"]
    assert (sky == 0).mean() > 0.95


def test_nominal_calibration_errors_have_the_configured_size(world):
    from harness.sim.rig import PERFECT_CALIBRATION, nominal_rig_info
    from harness.spec import CalibrationErrorConfig

    rig, model, data, mount, _ = world
    true = true_rig_info(model, mount, rig, frozenset({"left", "right", "depth", "imu"}))
    same = nominal_rig_info(true, PERFECT_CALIBRATION, np.random.default_rng(0))
    for key in ("left", "right"):
        assert same.cameras[key].intrinsics == true.cameras[key].intrinsics
        np.testing.assert_allclose(same.cameras[key].T_imu_cam, true.cameras[key].T_imu_cam, atol=1e-15)
    err = CalibrationErrorConfig(focal_error_frac=0.02, principal_point_error_px=3.0,
                                 extrinsic_rot_error_deg=0.5, extrinsic_trans_error_m=0.004,
                                 stereo_rot_error_deg=0.1, stereo_trans_error_m=0.001)
    nom = nominal_rig_info(true, err, np.random.default_rng(1))

    def angle_deg(Ta, Tb):
        return np.rad2deg(Rotation.from_matrix(Ta[:3, :3].T @ Tb[:3, :3]).magnitude())

    for key in ("left", "right"):
        Kt, Kn = true.cameras[key].intrinsics, nom.cameras[key].intrinsics
        assert abs(Kn.fx / Kt.fx - 1) == pytest.approx(0.02) and abs(Kn.fy / Kt.fy - 1) == pytest.approx(0.02)
        assert np.hypot(Kn.cx - Kt.cx, Kn.cy - Kt.cy) == pytest.approx(3.0)
    Tt, Tn = true.cameras["left"].T_imu_cam, nom.cameras["left"].T_imu_cam
    assert angle_deg(Tt, Tn) == pytest.approx(0.5) and np.linalg.norm(Tn[:3, 3] - Tt[:3, 3]) == pytest.approx(0.004)
    # the stereo pair errs against itself by the stereo error only, not by two camera-IMU errors
    inv = np.linalg.inv
    L_R_true = inv(true.cameras["left"].T_imu_cam) @ true.cameras["right"].T_imu_cam
    L_R_nom = inv(nom.cameras["left"].T_imu_cam) @ nom.cameras["right"].T_imu_cam
    assert angle_deg(L_R_true, L_R_nom) == pytest.approx(0.1)
    assert np.linalg.norm(L_R_nom[:3, 3] - L_R_true[:3, 3]) == pytest.approx(0.001)


def test_default_calibration_is_a_factory_calibrated_head_and_ideal_turns_it_off():
    """The defaults are on (README "Sensor realism" gives their sources); ideal_rig zeroes every knob."""
    from harness.sim.rig import PERFECT_CALIBRATION, ideal_rig

    default = RigConfig()
    err = default.calibration_error
    assert 0.001 <= err.focal_error_frac <= 0.003 and 0.5 <= err.principal_point_error_px <= 1.0
    assert 0.05 <= err.extrinsic_rot_error_deg <= 0.1 and err.extrinsic_trans_error_m == pytest.approx(0.001)
    assert 0.02 <= err.stereo_rot_error_deg <= 0.05 and 1e-4 <= err.stereo_trans_error_m <= 3e-4
    assert 0.001 <= err.camera_imu_time_offset_s <= 0.003
    ideal = ideal_rig(default)
    assert ideal.calibration_error == PERFECT_CALIBRATION
    assert ideal.camera_noise.pixel_noise_std == ideal.camera_noise.exposure_s == 0.0
    assert ideal.camera_noise.auto_exposure_tau_s == ideal.camera_noise.vignetting == 0.0
    assert ideal.camera_noise.depth_noise_coeff == ideal.camera_noise.depth_dropout_frac == 0.0
    assert ideal.imu.gyro_noise_density == ideal.imu.accel_random_walk == ideal.imu.initial_accel_bias_std == 0.0
    assert ideal.camera == default.camera  # resolution, rate, fov untouched
    assert RigConfig.model_validate(ideal.model_dump()) == ideal  # writes to spec.yaml and reads back


def test_suite_frames_and_their_ground_truth_come_from_one_state():
    """Under real physics (a swinging, spinning head), consecutive SensorSuite frames reproject with
    the ground truth capture_frame returns: rendering and poses describe the same instant."""
    import mujoco as mj

    from harness.sim.sensors import SensorSuite

    rig = RigConfig(camera={"width": W, "height": H, "rate_hz": 30.0}, camera_noise=NOISE_OFF)
    model, data, mount = build_demo_rig(rig, head="ball", seed=3)
    data.qpos[:4] = Rotation.from_rotvec([0.25, 0.1, 0.0]).as_quat(scalar_first=True)
    data.qvel[:3] = [0.0, 0.4, 2.0]
    mj.mj_forward(model, data)
    suite = SensorSuite(model, data, mount, rig, frozenset({"left", "depth"}), seed=0)
    K = suite.rig_true.cameras["left"].intrinsics.K
    _, frames = run_suite(model, data, suite, 40)
    suite.close()
    (fa, ga), (fb, gb) = frames[0], frames[1]
    assert gb["t_true"] - ga["t_true"] == pytest.approx(1 / 30.0, abs=1e-9)
    # the true extrinsics tie the IMU and camera ground truth together at every frame
    for _, g in frames:
        np.testing.assert_allclose(g["T_world_imu"] @ suite.rig_true.cameras["left"].T_imu_cam,
                                   g["T_world_left_optical"], atol=1e-12)
    g0, g1 = (cv2.cvtColor(f.left, cv2.COLOR_RGB2GRAY) for f in (fa, fb))
    pa, pb = _track(g0, g1, _corners(g0))
    ctr = np.rint(pa)
    u, v = ctr.astype(int).T
    z = fa.depth[v, u]
    keep = z > 0
    X_a = z[keep, None] * (np.linalg.inv(K) @ np.c_[ctr[keep], np.ones(keep.sum())].T).T
    T_ba = np.linalg.inv(gb["T_world_left_optical"]) @ ga["T_world_left_optical"]
    X_b = (T_ba @ np.c_[X_a, np.ones(len(X_a))].T).T[:, :3]
    proj = (K @ X_b.T).T
    err = np.linalg.norm(proj[:, :2] / proj[:, 2:3] + (pa[keep] - ctr[keep]) - pb[keep], axis=1)
    print(f"suite frames: {len(err)} points, median {np.median(err):.3f} px, p90 {np.percentile(err, 90):.3f} px, "
          f"motion {np.median(np.linalg.norm(pb - pa, axis=1)):.1f} px")
    assert len(err) > 50 and np.median(err) < 0.5 and np.percentile(err, 90) < 1.0
