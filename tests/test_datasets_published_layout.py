"""The EuRoC and TUM RGB-D readers on folders laid out exactly as the published datasets are.

The fixtures (tests/fixtures/) are hand-written text files in those datasets' own layout: EuRoC's mav0/
with cam0, cam1, imu0 and state_groundtruth_estimate0, their data.csv headers and sensor.yaml files
(cam0/cam1 with MH_01_easy's real, far from identity, T_BS and radial-tangential distortion); TUM's
rgb.txt, depth.txt and groundtruth.txt with their headers. The images are generated here (uniform
PNGs). Expected poses are computed by hand from the files' numbers, so a reader that composes T_BS the
wrong way round (or ignores it) fails.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from harness.datasets import EurocReader, TumRgbdReader

FIXTURES = Path(__file__).parent / "fixtures"

# MH_01_easy cam0 T_BS (mav0/cam0/sensor.yaml), copied by hand into the fixture
R_BS_CAM0 = np.array([[0.0148655429818, -0.999880929698, 0.00414029679422],
                      [0.999557249008, 0.0149672133247, 0.025715529948],
                      [-0.0257744366974, 0.00375618835797, 0.999660727178]])
P_BS_CAM0 = np.array([-0.0216401454975, -0.064676986768, 0.00981073058949])


@pytest.fixture
def euroc(tmp_path):
    root = tmp_path / "MH_01_easy"
    shutil.copytree(FIXTURES / "euroc_MH_01_easy_head", root)
    for cam in ("cam0", "cam1"):
        (root / "mav0" / cam / "data").mkdir()
        for line in (root / "mav0" / cam / "data.csv").read_text().splitlines()[1:]:
            cv2.imwrite(str(root / "mav0" / cam / "data" / line.split(",")[1]), np.full((480, 752), 120, np.uint8))
    return root


def test_euroc_layout_reads_with_its_calibration(euroc):
    r = EurocReader(euroc)
    assert r.streams == {"left", "right", "imu"}
    left, right = r.rig_nominal.cameras["left"], r.rig_nominal.cameras["right"]
    K = left.intrinsics
    assert (K.width, K.height, K.fx, K.fy, K.cx, K.cy) == (752, 480, 458.654, 457.296, 367.215, 248.375)
    assert right.intrinsics.fx == 457.587
    # imu0's T_BS is the identity, so T_imu_cam0 is cam0's T_BS as printed
    np.testing.assert_array_equal(left.T_imu_cam[:3, :3], R_BS_CAM0)
    np.testing.assert_array_equal(left.T_imu_cam[:3, 3], P_BS_CAM0)
    assert r.rig_nominal.camera_rate_hz == 20.0 and r.rig_nominal.imu_rate_hz == 200.0
    assert r.rig_nominal.imu_noise.gyro_noise_density == 1.6968e-04
    imu = [s for s, _ in r.imu()]
    assert len(imu) == 25 and imu[0].t == 0.0 and imu[1].t == pytest.approx(0.005, abs=1e-12)
    assert imu[0].gyro[2] == 0.0767944870877505 and imu[0].accel[0] == 9.0874956666666666
    frames = list(r.frames())
    assert len(frames) == 3
    # times from the first sample (the IMU's, 5.000192 ms before the first image), exact in integer ns
    assert [f.t for f, _ in frames] == pytest.approx([0.005000192, 0.055000064, 0.105000192], abs=1e-15)
    f, _ = frames[1]
    assert f.left.shape == (480, 752, 3) and f.right.shape == (480, 752, 3)
    assert f.left[240, 376, 0] == 120  # undistorted, the centre unchanged


def test_euroc_ground_truth_is_the_body_pose_times_cam0_T_BS(euroc):
    """Frame 1 (stamp 1403636579813555456) lies 64 ns after the ground-truth row at x = 1.11 m; the body
    is yawed 90 deg (q = 0.707107, 0, 0, 0.707107) at (x, 2, 3), moving at 2 m/s along x.
    T_world_cam0 = T_world_body * T_BS(cam0):
      p = (1.110000128, 2, 3) + Rz(90) p_BS = (1.110000128 + 0.064676986768, 2 - 0.0216401454975,
          3 + 0.00981073058949);  R = Rz(90) R_BS: rows (-row 2, row 1, row 3 of R_BS)."""
    _, gt = list(EurocReader(euroc).frames())[1]
    T = gt["T_world_left_optical"]
    np.testing.assert_allclose(T[:3, 3], [1.174677114768, 1.9783598545025, 3.00981073058949], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.array([-R_BS_CAM0[1], R_BS_CAM0[0], R_BS_CAM0[2]]), atol=1e-9)
    # the check's power: the inverted composition T_world_body * T_BS^-1 is 10 cm and 179 deg away
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    p_inverted = np.array([1.110000128, 2.0, 3.0]) + Rz @ (-R_BS_CAM0.T @ P_BS_CAM0)
    R_inverted = Rz @ R_BS_CAM0.T
    assert np.linalg.norm(p_inverted - T[:3, 3]) > 0.09
    assert np.degrees(np.arccos((np.trace(R_inverted.T @ T[:3, :3]) - 1) / 2)) > 170


def test_euroc_ground_truth_sensor_T_BS_is_composed_too(euroc):
    """A ground-truth sensor S that is not the body (its sensor.yaml T_BS = 10 cm along body x):
    T_world_cam0 = T_world_S * T_BS(S)^-1 * T_BS(cam0), so the camera sits Rz(90) (-0.1, 0, 0) further."""
    y = euroc / "mav0" / "state_groundtruth_estimate0" / "sensor.yaml"
    y.write_text(y.read_text().replace("data: [1.0, 0.0, 0.0, 0.0,", "data: [1.0, 0.0, 0.0, 0.1,"))
    _, gt = list(EurocReader(euroc).frames())[1]
    np.testing.assert_allclose(gt["T_world_left_optical"][:3, 3],
                               [1.174677114768, 1.9783598545025 - 0.1, 3.00981073058949], atol=1e-9)


@pytest.fixture
def tum(tmp_path):
    root = tmp_path / "rgbd_dataset_freiburg1_xyz"  # the name picks TUM's published fr1 calibration
    shutil.copytree(FIXTURES / "rgbd_dataset_freiburg1_xyz", root)
    (root / "rgb").mkdir()
    (root / "depth").mkdir()
    for name, img in (("rgb.txt", np.full((480, 640, 3), 90, np.uint8)), ("depth.txt", np.full((480, 640), 7500, np.uint16))):
        for line in (root / name).read_text().splitlines():
            if not line.startswith("#"):
                cv2.imwrite(str(root / line.split()[1]), img)
    return root


def test_tum_associates_one_to_one_like_associate_py(tum):
    """rgb .243211 is 19.675 ms from depth .262886, which rgb .275326 is closer to (12.44 ms): as TUM's
    associate.py (closest pairs first, each image used once), .243211 gets no depth map and is skipped;
    a nearest-depth-per-image rule would have used .262886 twice."""
    r = TumRgbdReader(tum)
    assert [p[1] for p in r._pairs] == ["rgb/1305031102.175304.png", "rgb/1305031102.211214.png",
                                        "rgb/1305031102.275326.png"]
    assert [p[2] for p in r._pairs] == ["depth/1305031102.160407.png", "depth/1305031102.194330.png",
                                        "depth/1305031102.262886.png"]
    frames = list(r.frames())
    assert [f.t for f, _ in frames] == pytest.approx([0.0, 0.03591, 0.100022], abs=1e-9)
    f, _ = frames[0]
    assert f.depth[240, 320] == pytest.approx(1.5) and f.left[240, 320, 0] == 90  # 7500 / 5000 m


def test_tum_ground_truth_is_the_colour_camera_interpolated(tum):
    """groundtruth.txt is the colour camera's optical frame itself (no T_BS): at rgb .211214 it is 11.214 %
    of the way from the row at .2100 (x 1.4113) to .2200 (x 1.4163): x = 1.3563 + 0.5 * 0.111214."""
    from scipy.spatial.transform import Rotation

    r = TumRgbdReader(tum)
    K = r.rig_nominal.cameras["left"].intrinsics
    assert (K.fx, K.fy, K.cx, K.cy) == (517.3, 516.5, 318.6, 255.3)
    np.testing.assert_array_equal(r.rig_nominal.cameras["left"].T_imu_cam, np.eye(4))
    _, gt = list(r.frames())[1]
    T = gt["T_world_left_optical"]
    np.testing.assert_allclose(T[:3, 3], [1.411907, 0.6305, 1.6380], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], Rotation.from_quat([0.6132, 0.5962, -0.3311, -0.3986]).as_matrix(), atol=1e-12)
