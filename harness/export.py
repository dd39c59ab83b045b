"""Exporters from an episode's sensor log to the public dataset layouts TUM RGB-D and EuRoC (ASL).

Both read <episode_dir>/sensors/ (harness.record). What a SLAM system is told about calibration is the
*nominal* rig (as with a real dataset's calibration files); the ground truth is the truth. The scored
camera's ground truth is exported exactly: the left optical frame's true pose at each frame, stamped
with that frame's image stamp (camera clock), in full precision, so that a replay of the export scores
what the live episode scored however large the calibration errors and the camera-IMU time offset are.
(Rebuilding it from the IMU ground truth through the nominal T_imu_cam, sampled at camera-clock
stamps, would put the calibration error and the time offset into the ground truth.)
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml

from harness.datasets import CAM_GROUND_TRUTH, CAM_GROUND_TRUTH_HEADER
from harness.record import SensorLogReader, has_sensor_log, pose_to_tum

TUM_DEPTH_SCALE = 5000.0  # TUM RGB-D: depth PNG value / 5000 = metres


def _open_log(episode_dir) -> SensorLogReader:
    if not has_sensor_log(episode_dir):
        raise FileNotFoundError(
            f"{episode_dir}: no sensor log (sensors/rig.json): run the episode with --record to export it"
        )
    return SensorLogReader(episode_dir)


def depth_m_to_tum_u16(depth_m: np.ndarray) -> np.ndarray:
    """Float metres -> uint16 at TUM scale 5000; 0 where no return or beyond 65535/5000 = 13.107 m."""
    v = np.rint(np.asarray(depth_m, dtype=np.float64) * TUM_DEPTH_SCALE)
    return np.where((v > 0) & (v <= 65535), v, 0).astype(np.uint16)


def _stamp(t: float) -> str:
    return f"{t:.6f}"


def _exact(values) -> str:
    """Floats as repr (17 significant digits): they read back bit for bit."""
    return " ".join(repr(float(v)) for v in values)


def export_tum_rgbd(episode_dir, out_dir) -> None:
    """Write the TUM RGB-D layout: rgb/, depth/ (16-bit PNG, scale 5000), rgb.txt, depth.txt,
    groundtruth.txt (the left optical frame's true pose at each frame, stamped like its RGB image, full
    precision), accelerometer.txt, gyro.txt (IMU frame,
    TUM's 'timestamp ax ay az' style) and camera.yaml (nominal left intrinsics, depth_scale, baseline_m).
    Image timestamps are the camera clock (true time + the camera-IMU offset knob)."""
    log = _open_log(episode_dir)
    if "left" not in log.streams:
        raise ValueError(f"{episode_dir}: the sensor log has no left RGB stream, which TUM RGB-D needs")
    out = Path(out_dir)
    (out / "rgb").mkdir(parents=True, exist_ok=True)
    if "depth" in log.streams:
        (out / "depth").mkdir(exist_ok=True)
    rgb_lines, depth_lines, gt_lines = [], [], []
    for frame, gt in log.frames():  # the noisy frames, as the live run saw them
        stamp = _stamp(frame.t)
        name = f"rgb/{stamp}.png"
        cv2.imwrite(str(out / name), cv2.cvtColor(frame.left, cv2.COLOR_RGB2BGR))
        rgb_lines.append(f"{stamp} {name}")
        if frame.depth is not None:
            dname = f"depth/{stamp}.png"
            cv2.imwrite(str(out / dname), depth_m_to_tum_u16(frame.depth))
            depth_lines.append(f"{stamp} {dname}")
        # stamped with the image's stamp, not t_true: the pose when this image was taken
        gt_lines.append(stamp + " " + _exact(pose_to_tum(gt["T_world_left_optical"])))
    src_name = str(Path(episode_dir).name)
    head = lambda what, cols: [f"# {what}", f"# file: '{src_name}'", f"# {cols}"]  # noqa: E731
    (out / "rgb.txt").write_text("\n".join(head("color images", "timestamp filename") + rgb_lines) + "\n")
    if depth_lines:
        (out / "depth.txt").write_text("\n".join(head("depth maps", "timestamp filename") + depth_lines) + "\n")
    (out / "groundtruth.txt").write_text(
        "\n".join(head("ground truth trajectory", "timestamp tx ty tz qx qy qz qw") + gt_lines) + "\n"
    )
    acc_lines, gyro_lines = [], []
    for s, _ in log.imu():
        acc_lines.append(_stamp(s.t) + " " + " ".join(f"{v:.9f}" for v in s.accel))
        gyro_lines.append(_stamp(s.t) + " " + " ".join(f"{v:.9f}" for v in s.gyro))
    if acc_lines:
        (out / "accelerometer.txt").write_text("\n".join(head("accelerometer data", "timestamp ax ay az") + acc_lines) + "\n")
        (out / "gyro.txt").write_text("\n".join(head("gyroscope data", "timestamp gx gy gz") + gyro_lines) + "\n")
    K = log.rig_nominal.cameras["left"].intrinsics
    cam = {"fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy, "width": K.width, "height": K.height,
           "depth_scale": TUM_DEPTH_SCALE, "baseline_m": log.rig_nominal.baseline_m}
    (out / "camera.yaml").write_text(yaml.safe_dump(cam, sort_keys=False))


# ------------------------------------------------------------------------------------------------
# EuRoC / ASL
# ------------------------------------------------------------------------------------------------
def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _T_BS_yaml(T: np.ndarray) -> str:
    rows = [", ".join(repr(float(x)) for x in r) for r in np.asarray(T)]
    return "T_BS:\n  cols: 4\n  rows: 4\n  data: [" + ",\n         ".join(rows) + "]\n"


# Long (74 lines) on purpose: EuRoC's folder layout written top to bottom, one block per file, reads
# like the published format description; split, the order of the files would be lost.
def export_euroc(episode_dir, out_dir, grayscale: bool = True) -> None:
    """Write the EuRoC/ASL layout under out_dir/mav0: cam0 (left), cam1 (right, if recorded), each
    data.csv + data/<ns>.png (8-bit grey like EuRoC's cameras unless grayscale=False); imu0/data.csv;
    state_groundtruth_estimate0/data.csv (IMU = body frame: p, q w,x,y,z, v, gyro and accel biases, at the
    IMU's true times); a sensor.yaml per sensor (T_BS = nominal T_imu_cam, pinhole intrinsics, Kalibr
    noise figures); and, beyond EuRoC's layout, cam0/CAM_GROUND_TRUTH: the left optical frame's true
    pose at each frame, stamped like its image (what the scores are computed on; the EuRoC reader
    prefers it to composing the body ground truth with T_BS)."""
    log = _open_log(episode_dir)
    mav = Path(out_dir) / "mav0"
    rig = log.rig_nominal
    cams = [("cam0", "left")] + ([("cam1", "right")] if "right" in log.streams else [])
    rows: dict[str, list[str]] = {c: [] for c, _ in cams}
    cam_gt_rows: list[str] = []
    for c, _ in cams:
        (mav / c / "data").mkdir(parents=True, exist_ok=True)
    for frame, gt in log.frames():  # the noisy frames, as the live run saw them
        ns = _ns(frame.t)
        tx, ty, tz, qx, qy, qz, qw = pose_to_tum(gt["T_world_left_optical"])
        cam_gt_rows.append(",".join([str(ns)] + [repr(v) for v in (tx, ty, tz, qw, qx, qy, qz)]))
        for c, key in cams:
            img = getattr(frame, key)
            if img is None:
                continue
            img = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY if grayscale else cv2.COLOR_RGB2BGR)
            cv2.imwrite(str(mav / c / "data" / f"{ns}.png"), img)
            rows[c].append(f"{ns},{ns}.png")
    (mav / "cam0" / CAM_GROUND_TRUTH).write_text(CAM_GROUND_TRUTH_HEADER + "\n" + "\n".join(cam_gt_rows) + "\n")
    for c, key in cams:
        (mav / c / "data.csv").write_text("#timestamp [ns],filename\n" + "\n".join(rows[c]) + "\n")
        calib = rig.cameras[key]
        K = calib.intrinsics
        (mav / c / "sensor.yaml").write_text(
            "# General sensor definitions.\nsensor_type: camera\n"
            f"comment: hsb head camera {key} (ideal pinhole, rendered)\n\n"
            "# Sensor extrinsics wrt. the body-frame.\n" + _T_BS_yaml(calib.T_imu_cam) + "\n"
            "# Camera specific definitions.\n"
            f"rate_hz: {rig.camera_rate_hz:g}\nresolution: [{K.width}, {K.height}]\ncamera_model: pinhole\n"
            f"intrinsics: [{K.fx!r}, {K.fy!r}, {K.cx!r}, {K.cy!r}] #fu, fv, cu, cv\n"
            "distortion_model: radial-tangential\ndistortion_coefficients: [0.0, 0.0, 0.0, 0.0]\n"
        )

    (mav / "imu0").mkdir(parents=True, exist_ok=True)
    (mav / "state_groundtruth_estimate0").mkdir(parents=True, exist_ok=True)
    imu_rows, gt_rows = [], []
    for s, gt in log.imu():
        ns = _ns(s.t)
        imu_rows.append(",".join([str(ns)] + [repr(float(v)) for v in (*s.gyro, *s.accel)]))
        gt_rows.append(",".join([str(ns)] + [repr(float(v)) for v in (*gt["p"], *gt["q_wxyz"], *gt["v"], *gt["bg"], *gt["ba"])]))
    (mav / "imu0" / "data.csv").write_text(
        "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
        "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n" + "\n".join(imu_rows) + "\n"
    )
    (mav / "state_groundtruth_estimate0" / "data.csv").write_text(
        "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
        "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], "
        "b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n"
        + "\n".join(gt_rows) + "\n"
    )
    n = rig.imu_noise
    (mav / "imu0" / "sensor.yaml").write_text(
        "#Default imu sensor yaml file\nsensor_type: imu\ncomment: hsb head IMU (simulated, Kalibr noise model)\n\n"
        "# Sensor extrinsics wrt. the body-frame.\n" + _T_BS_yaml(np.eye(4)) + f"rate_hz: {rig.imu_rate_hz:g}\n\n"
        "# inertial sensor noise model parameters (static)\n"
        f"gyroscope_noise_density: {n.gyro_noise_density!r}     # [ rad / s / sqrt(Hz) ]   ( gyro \"white noise\" )\n"
        f"gyroscope_random_walk: {n.gyro_random_walk!r}       # [ rad / s^2 / sqrt(Hz) ] ( gyro bias diffusion )\n"
        f"accelerometer_noise_density: {n.accel_noise_density!r}  # [ m / s^2 / sqrt(Hz) ]   ( accel \"white noise\" )\n"
        f"accelerometer_random_walk: {n.accel_random_walk!r}    # [ m / s^3 / sqrt(Hz) ].  ( accel bias diffusion )\n"
    )
    (mav / "state_groundtruth_estimate0" / "sensor.yaml").write_text(
        "# Sensor extrinsics wrt. the body-frame.\n" + _T_BS_yaml(np.eye(4))
        + "sensor_type: visual-inertial\ncomment: ground truth of the IMU (body) frame, from the simulator\n"
    )
    (mav / "body.yaml").write_text("comment: 'the body frame is the IMU frame (imu0)'\n")
