"""Sensor log round trip and the TUM RGB-D / EuRoC exporters, on a real rendered swing."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display; before mujoco loads

import csv

import cv2
import mujoco
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from harness.export import TUM_DEPTH_SCALE, export_euroc, export_tum_rgbd
from harness.record import SensorLogReader, SensorLogWriter
from harness.sim.demo_scene import build_demo_rig, run_suite
from harness.depth_grid import depth_on_mm_grid
from harness.sim.sensors import SensorSuite
from harness.spec import CameraNoiseConfig, RigConfig

STREAMS = frozenset({"left", "right", "depth", "imu"})


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """0.5 s of a swinging head at 80x60, 30 Hz camera, with a camera-IMU offset: logged and kept."""
    ep = tmp_path_factory.mktemp("episode")
    rig = RigConfig(camera={"width": 80, "height": 60, "rate_hz": 30.0},
                    calibration_error={"camera_imu_time_offset_s": 0.004, "focal_error_frac": 0.01})
    model, data, mount = build_demo_rig(rig, head="ball", n_boxes=10)
    data.qpos[:4] = Rotation.from_rotvec([0.3, 0.1, 0.0]).as_quat(scalar_first=True)
    data.qvel[:3] = [0.0, 0.5, 2.0]
    mujoco.mj_forward(model, data)
    suite = SensorSuite(model, data, mount, rig, STREAMS, seed=2)
    writer = SensorLogWriter(ep, suite.rig_true, suite.rig_nominal, STREAMS)
    live_imu, live_frames = [], []
    for k in range(1, 301):
        mujoco.mj_step(model, data)
        suite.on_physics_step(data)
        if suite.imu_due(k):
            s, g = suite.sample_imu(data)
            writer.write_imu(s, g)
            live_imu.append((s, g))
        if suite.frame_due(k):
            f, g = suite.capture_frame(data, index=len(live_frames))
            writer.write_frame(f, g)
            live_frames.append((f, g))
    suite.close()
    assert not (ep / "sensors" / "rig.json").exists()  # not finished before close
    writer.close()
    return ep, suite, live_imu, live_frames


def test_log_round_trip_is_exact(recorded):
    ep, suite, live_imu, live_frames = recorded
    log = SensorLogReader(ep)
    assert log.rig_true.cameras["left"].intrinsics == suite.rig_true.cameras["left"].intrinsics
    assert log.rig_nominal.cameras["left"].intrinsics.fx != log.rig_true.cameras["left"].intrinsics.fx
    np.testing.assert_array_equal(log.rig_true.cameras["right"].T_imu_cam, suite.rig_true.cameras["right"].T_imu_cam)
    imu = list(log.imu())
    assert len(imu) == len(live_imu) == 100
    for (s, g), (ls, lg) in zip(imu, live_imu):
        assert s.t == ls.t and np.array_equal(s.gyro, ls.gyro) and np.array_equal(s.accel, ls.accel)
        assert np.array_equal(g["bg"], lg["bg"]) and np.array_equal(g["q_wxyz"], lg["q_wxyz"])
    frames = list(log.frames())
    assert len(frames) == len(live_frames) == 15
    for (f, g), (lf, lg) in zip(frames, live_frames):
        assert f.t == lf.t and f.t == pytest.approx(lg["t_true"] + 0.004, abs=1e-12)
        # JPEG q95: about the read noise, times the auto-exposure gain re-applied to the stored render
        for img, live in ((f.left, lf.left), (f.right, lf.right)):
            assert img.shape == live.shape
            assert np.sqrt(np.mean((img.astype(float) - live) ** 2)) < 4.0 * lg["exposure_gain"]
        assert np.array_equal(f.depth, lf.depth)  # noise-free depth stored losslessly, noise re-created
        np.testing.assert_allclose(g["T_world_left_optical"], lg["T_world_left_optical"], atol=1e-12)
    ev = list(log.events())
    assert len(ev) == 115
    times = [x.t for _, x in ev]
    assert times == sorted(times) and ev[0][0] == "imu"


def test_png_log_is_lossless(tmp_path):
    rig = RigConfig(camera={"width": 80, "height": 60})
    model, data, mount = build_demo_rig(rig, head="ball", n_boxes=10)
    data.qvel[:3] = [0.0, 0.5, 3.0]  # turning: the re-created noise includes motion blur
    mujoco.mj_forward(model, data)
    suite = SensorSuite(model, data, mount, rig, frozenset({"left", "right", "depth"}), seed=0)
    with SensorLogWriter(tmp_path, suite.rig_true, suite.rig_nominal, suite.streams, image_format="png") as w:
        _, live = run_suite(model, data, suite, 80)
        for frame, gt in live:
            w.write_frame(frame, gt)
    suite.close()
    log = SensorLogReader(tmp_path)
    back = list(log.frames())
    assert len(back) == len(live) == 2
    assert suite.noise.blur_extent_px(live[1][1]["omega_cam"]) > 0.5
    for (f, _), (lf, _) in zip(back, live):  # replay equals the live run bit for bit
        assert np.array_equal(f.left, lf.left) and np.array_equal(f.right, lf.right)
        assert np.array_equal(f.depth, lf.depth)
    for (f, _), (_, lg) in zip(log.frames(noise=False), live):  # the noise-free renders
        assert np.array_equal(f.left, lg["clean"]["left"])
        assert np.array_equal(f.depth, depth_on_mm_grid(lg["clean"]["depth"]))
    quiet = CameraNoiseConfig(pixel_noise_std=0.0, exposure_s=0.0, depth_noise_coeff=0.0, depth_dropout_frac=0.0,
                              auto_exposure_tau_s=0.0, vignetting=0.0)
    f0, _ = next(log.frames(camera_noise=quiet))  # the same render replayed with other noise settings
    assert np.array_equal(f0.right, live[0][1]["clean"]["right"])


def test_tum_rgbd_export_round_trip(recorded, tmp_path):
    ep, _, _, live_frames = recorded
    export_tum_rgbd(ep, tmp_path)
    rows = [ln.split() for ln in (tmp_path / "depth.txt").read_text().splitlines() if not ln.startswith("#")]
    assert len(rows) == 15
    log_frames = list(SensorLogReader(ep).frames())
    for (stamp, name), (f, _) in zip(rows, log_frames):
        assert float(stamp) == pytest.approx(f.t, abs=1e-6)
        d = cv2.imread(str(tmp_path / name), cv2.IMREAD_UNCHANGED)
        assert d.dtype == np.uint16
        z = d.astype(np.float64) / TUM_DEPTH_SCALE
        assert np.abs(z - f.depth).max() <= 0.5 / TUM_DEPTH_SCALE + 1e-6
        assert ((d == 0) == (f.depth == 0)).all()
    rgb_rows = [ln.split() for ln in (tmp_path / "rgb.txt").read_text().splitlines() if not ln.startswith("#")]
    img = cv2.cvtColor(cv2.imread(str(tmp_path / rgb_rows[3][1])), cv2.COLOR_BGR2RGB)
    assert np.array_equal(img, log_frames[3][0].left)
    gt = np.loadtxt(tmp_path / "groundtruth.txt")
    assert gt.shape == (15, 8)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(gt[5, 4:8]).as_matrix()
    T[:3, 3] = gt[5, 1:4]
    np.testing.assert_allclose(T, live_frames[5][1]["T_world_left_optical"], atol=1e-8)
    acc = np.loadtxt(tmp_path / "accelerometer.txt")
    gyro = np.loadtxt(tmp_path / "gyro.txt")
    assert acc.shape == gyro.shape == (100, 4)
    cam = yaml.safe_load((tmp_path / "camera.yaml").read_text())
    # the nominal baseline a system is told: the true 8 cm off by the stereo calibration error
    log = SensorLogReader(ep)
    assert cam["depth_scale"] == 5000.0 and cam["width"] == 80 and cam["baseline_m"] == log.rig_nominal.baseline_m
    err_m = RigConfig().calibration_error.stereo_trans_error_m
    assert 0 < abs(cam["baseline_m"] - log.rig_true.baseline_m) <= err_m + 1e-12
    # ground truth stamped like the images (camera clock, 4 ms ahead of t_true here), so a reader that
    # samples it at the image stamps gets the pose of that image
    gt_stamps = [ln.split()[0] for ln in (tmp_path / "groundtruth.txt").read_text().splitlines() if not ln.startswith("#")]
    assert gt_stamps == [r[0] for r in rgb_rows]


def test_euroc_export_parses(recorded, tmp_path):
    ep, suite, live_imu, live_frames = recorded
    export_euroc(ep, tmp_path)
    mav = tmp_path / "mav0"
    imu = np.loadtxt(mav / "imu0" / "data.csv", delimiter=",", comments="#")
    assert imu.shape == (100, 7)
    np.testing.assert_allclose(imu[:, 1:4], [s.gyro for s, _ in live_imu], rtol=0, atol=0)
    gt = np.loadtxt(mav / "state_groundtruth_estimate0" / "data.csv", delimiter=",", comments="#")
    assert gt.shape == (100, 17)
    np.testing.assert_allclose(gt[:, 4:8], [g["q_wxyz"] for _, g in live_imu])  # w, x, y, z
    np.testing.assert_allclose(gt[:, 14:17], [g["ba"] for _, g in live_imu])
    header = (mav / "state_groundtruth_estimate0" / "data.csv").read_text().splitlines()[0]
    assert header.startswith("#timestamp, p_RS_R_x [m]") and "b_a_RS_S_z" in header
    for cam, key in (("cam0", "left"), ("cam1", "right")):
        with open(mav / cam / "data.csv") as f:
            rows = [r for r in csv.reader(f) if not r[0].startswith("#")]
        assert len(rows) == 15
        img = cv2.imread(str(mav / cam / "data" / rows[0][1]), cv2.IMREAD_UNCHANGED)
        assert img.shape == (60, 80) and img.dtype == np.uint8
        assert int(rows[0][0]) == round(live_frames[0][0].t * 1e9)
        y = yaml.safe_load((mav / cam / "sensor.yaml").read_text())
        T_BS = np.array(y["T_BS"]["data"]).reshape(4, 4)
        np.testing.assert_array_equal(T_BS, suite.rig_nominal.cameras[key].T_imu_cam)
        assert y["resolution"] == [80, 60] and len(y["intrinsics"]) == 4
    y = yaml.safe_load((mav / "imu0" / "sensor.yaml").read_text())
    assert y["gyroscope_noise_density"] == suite.rig_nominal.imu_noise.gyro_noise_density
    assert y["rate_hz"] == 200


def test_export_without_log_names_the_problem(tmp_path):
    with pytest.raises(FileNotFoundError, match="no sensor log"):
        export_tum_rgbd(tmp_path, tmp_path / "out")
    with pytest.raises(FileNotFoundError, match="--record"):
        SensorLogReader(tmp_path)


def test_depth_grid_float32_quotient_equals_float64_rounding():
    """depth_from_mm divides in float32; for every uint16 value that equals the float64 quotient
    rounded to float32 (what earlier logs and the TUM/EuRoC tools compute)."""
    from harness.depth_grid import depth_from_mm

    mm = np.arange(65536, dtype=np.uint16)
    assert np.array_equal(depth_from_mm(mm), (mm.astype(np.float64) / 1000.0).astype(np.float32))


def test_reading_some_streams_leaves_their_noise_unchanged(recorded):
    """Each stream has its own noise generator: reading only the left camera gives the same left frames."""
    ep = recorded[0]
    log = SensorLogReader(ep)
    every = [f for f, _ in log.frames()]
    left_only = [f for f, _ in log.frames(streams=frozenset({"left"}))]
    assert all(f.right is None and f.depth is None for f in left_only)
    assert all(np.array_equal(a.left, b.left) for a, b in zip(every, left_only)) and len(every) == len(left_only)
