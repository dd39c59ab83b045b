"""Mounting the head sensor rig on a MuJoCo model, and the calibration it implies.

Frames: the head body frame (x forward, y left, z up); MuJoCo camera frames (look along -z, +y up); the
optical frames that SLAM sees (x right, y down, z forward): R_optical = R_mujoco_cam @ diag(1, -1, -1);
the IMU frame (the site "rig_imu", nominally x forward, y left, z up, with a small fixed tilt).
The truth is read back from the *compiled* model, so what the renderer uses and what true_rig_info
reports cannot disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from harness.spec import CalibrationErrorConfig, RigConfig
from harness.types import (
    STREAM_DEPTH,
    STREAM_IMU,
    STREAM_LEFT,
    STREAM_RIGHT,
    CameraCalib,
    CameraIntrinsics,
    ImuNoise,
    RigInfo,
)

# MuJoCo camera axes expressed in the head frame: camera -z looks along head +x, camera +y is head +z,
# camera +x is head -y (to the right). Columns are the camera axes.
R_HEAD_MJCAM = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
# MuJoCo camera -> optical (OpenCV/ROS) frame: flip y and z.
R_MJCAM_OPTICAL = np.diag([1.0, -1.0, -1.0])

# Where the IMU sits relative to the left camera, in the head frame (m): a few cm behind and below,
# centred between the two cameras; and a small fixed mounting tilt (deg, xyz Euler) as real boards have.
IMU_OFFSET_FROM_LEFT_HEAD = np.array([-0.03, 0.0, -0.025])  # y filled in with -baseline/2
IMU_TILT_EULER_XYZ_DEG = (0.8, -0.5, 1.2)

LEFT_CAM = "rig_left"
RIGHT_CAM = "rig_right"
IMU_SITE = "rig_imu"
GYRO = "rig_gyro"
ACCEL = "rig_accel"
CLOCK = "rig_clock"


@dataclass(frozen=True)
class RigMount:
    """Names of what mount_rig added to the model. clock_sensor reads the time of the state that the
    model's derived quantities (poses, sensors) describe: after mj_step that is data.time - timestep."""

    left_cam: str
    right_cam: str
    imu_site: str
    gyro_sensor: str
    accel_sensor: str
    head_body: str
    clock_sensor: str = CLOCK


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def mount_rig(spec: mujoco.MjSpec, head_body: str, mount_pos_head: tuple, rig: RigConfig) -> RigMount:
    """Add the stereo cameras, the IMU site and its gyro/accelerometer (and a clock) to `head_body`.

    mount_pos_head: the left camera's position in the head frame (m). The right camera sits at
    -baseline along head y. Both look along head +x. Also sets the offscreen buffer to at least the
    camera size, turns multisampling off and switches off shadows of every light already in the spec.
    """
    body = spec.body(head_body)
    if body is None:
        names = [b.name for b in spec.bodies if b.name]
        raise ValueError(f"mount_rig: no body named {head_body!r} in the spec (bodies: {names[:20]})")
    cam = rig.camera
    p_left = np.asarray(mount_pos_head, dtype=np.float64).reshape(3)
    p_right = p_left + np.array([0.0, -cam.stereo_baseline_m, 0.0])
    q_cam = _quat_wxyz(R_HEAD_MJCAM)
    body.add_camera(name=LEFT_CAM, pos=p_left, quat=q_cam, fovy=cam.fovy_deg)
    body.add_camera(name=RIGHT_CAM, pos=p_right, quat=q_cam, fovy=cam.fovy_deg)

    p_imu = p_left + IMU_OFFSET_FROM_LEFT_HEAD + np.array([0.0, -0.5 * cam.stereo_baseline_m, 0.0])
    R_head_imu = Rotation.from_euler("xyz", IMU_TILT_EULER_XYZ_DEG, degrees=True).as_matrix()
    body.add_site(name=IMU_SITE, pos=p_imu, quat=_quat_wxyz(R_head_imu), size=[0.005, 0.005, 0.005])
    site = mujoco.mjtObj.mjOBJ_SITE
    spec.add_sensor(name=GYRO, type=mujoco.mjtSensor.mjSENS_GYRO, objtype=site, objname=IMU_SITE)
    spec.add_sensor(name=ACCEL, type=mujoco.mjtSensor.mjSENS_ACCELEROMETER, objtype=site, objname=IMU_SITE)
    spec.add_sensor(name=CLOCK, type=mujoco.mjtSensor.mjSENS_CLOCK)

    g = spec.visual.global_
    g.offwidth = max(g.offwidth, cam.width)
    g.offheight = max(g.offheight, cam.height)
    spec.visual.quality.offsamples = 0  # multisampling costs ~30 % on llvmpipe (FACTS.md)
    for light in spec.lights:
        light.castshadow = False  # shadows cost a factor 5-7 on llvmpipe
    return RigMount(LEFT_CAM, RIGHT_CAM, IMU_SITE, GYRO, ACCEL, head_body, CLOCK)


def _obj_id(model: mujoco.MjModel, objtype: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise ValueError(f"the model has no {objtype.name[6:].lower()} named {name!r}: was mount_rig called?")
    return i


def intrinsics_of(model: mujoco.MjModel, camera_name: str, width: int, height: int) -> CameraIntrinsics:
    """Pinhole intrinsics (px) of a MuJoCo camera rendered at width x height."""
    cid = _obj_id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
    return CameraIntrinsics.from_fovy(width, height, float(model.cam_fovy[cid]))


def T_body_optical(model: mujoco.MjModel, camera_name: str) -> np.ndarray:
    """4x4 pose of a camera's optical frame in its parent body frame (compiled model)."""
    cid = _obj_id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.cam_quat[cid])
    return _pose(R.reshape(3, 3) @ R_MJCAM_OPTICAL, model.cam_pos[cid])


def T_body_site(model: mujoco.MjModel, site_name: str) -> np.ndarray:
    """4x4 pose of a site in its parent body frame (compiled model)."""
    sid = _obj_id(model, mujoco.mjtObj.mjOBJ_SITE, site_name)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, model.site_quat[sid])
    return _pose(R.reshape(3, 3), model.site_pos[sid])


def T_world_optical(model: mujoco.MjModel, data: mujoco.MjData, camera_name: str) -> np.ndarray:
    """4x4 T_world_optical of a camera in the state that data's kinematics describe (x right, y down,
    z forward; metres)."""
    cid = _obj_id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
    return _pose(data.cam_xmat[cid].reshape(3, 3) @ R_MJCAM_OPTICAL, data.cam_xpos[cid])


def T_world_site(model: mujoco.MjModel, data: mujoco.MjData, site_name: str) -> np.ndarray:
    """4x4 world pose of a site (e.g. the IMU) in the state data's kinematics describe."""
    sid = _obj_id(model, mujoco.mjtObj.mjOBJ_SITE, site_name)
    return _pose(data.site_xmat[sid].reshape(3, 3), data.site_xpos[sid])


def true_rig_info(model: mujoco.MjModel, mount: RigMount, rig: RigConfig, streams: frozenset[str]) -> RigInfo:
    """The rig as the renderer really has it: intrinsics from fovy, T_imu_cam from the compiled model."""
    sid = _obj_id(model, mujoco.mjtObj.mjOBJ_SITE, mount.imu_site)
    T_imu_body = np.linalg.inv(T_body_site(model, mount.imu_site))
    cams = {"left": mount.left_cam}
    if STREAM_RIGHT in streams:
        cams["right"] = mount.right_cam
    calibs = {}
    for key, name in cams.items():
        cid = _obj_id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        if model.cam_bodyid[cid] != model.site_bodyid[sid]:
            raise ValueError(f"camera {name!r} and IMU site {mount.imu_site!r} are on different bodies")
        K = intrinsics_of(model, name, rig.camera.width, rig.camera.height)
        calibs[key] = CameraCalib(key, K, T_imu_body @ T_body_optical(model, name))
    imu = rig.imu
    return RigInfo(
        cameras=calibs,
        camera_rate_hz=rig.camera.rate_hz,
        imu_rate_hz=imu.rate_hz,
        imu_noise=ImuNoise(
            imu.gyro_noise_density, imu.gyro_random_walk, imu.accel_noise_density, imu.accel_random_walk
        ),
        has_depth=STREAM_DEPTH in streams,
        has_right=STREAM_RIGHT in streams,
        has_imu=STREAM_IMU in streams,
        gravity_mps2=float(np.linalg.norm(model.opt.gravity)),
        depth_range_m=(rig.camera_noise.depth_min_m, rig.camera_noise.depth_max_m),
    )


def _random_unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def _perturbed(T: np.ndarray, rot_deg: float, trans_m: float, rng: np.random.Generator) -> np.ndarray:
    """T with its rotation turned by exactly rot_deg about a random axis (on the right, in T's own
    frame) and its translation moved by exactly trans_m in a random direction."""
    out = T.copy()
    dR = Rotation.from_rotvec(np.deg2rad(rot_deg) * _random_unit(rng)).as_matrix()
    out[:3, :3] = T[:3, :3] @ dR
    out[:3, 3] = T[:3, 3] + trans_m * _random_unit(rng)
    return out


def nominal_rig_info(true: RigInfo, err: CalibrationErrorConfig, rng: np.random.Generator) -> RigInfo:
    """The calibration a SLAM system is told: the truth perturbed by errors of exactly the configured
    size in a random direction (sign for focal length and principal point, axis for rotation, direction
    for translation). Intrinsics err independently per camera. The left camera's T_imu_cam errs by the
    camera-IMU extrinsic error; the right camera's is the nominal left one times the true left-to-right
    transform with the (smaller) stereo error on it, as a stereo head calibrated as a pair and then to
    its IMU is. Zero errors return values equal to the truth. The camera-IMU time offset is not part of
    RigInfo: it shifts frame timestamps instead."""
    cams = {}
    for key in sorted(true.cameras):  # sorted: a fixed draw order ("left" before "right")
        c = true.cameras[key]
        K = c.intrinsics
        sf = rng.choice([-1.0, 1.0], size=2)
        ang = rng.uniform(0.0, 2.0 * np.pi)
        pp = err.principal_point_error_px * np.array([np.cos(ang), np.sin(ang)])
        K_nom = CameraIntrinsics(
            K.width,
            K.height,
            K.fx * (1.0 + sf[0] * err.focal_error_frac),
            K.fy * (1.0 + sf[1] * err.focal_error_frac),
            K.cx + pp[0],
            K.cy + pp[1],
        )
        if key == "left":
            T_imu_cam = _perturbed(c.T_imu_cam, err.extrinsic_rot_error_deg, err.extrinsic_trans_error_m, rng)
        else:
            left_true, left_nom = true.cameras["left"].T_imu_cam, cams["left"].T_imu_cam
            T_left_cam = _perturbed(np.linalg.inv(left_true) @ c.T_imu_cam, err.stereo_rot_error_deg,
                                    err.stereo_trans_error_m, rng)
            T_imu_cam = left_nom @ T_left_cam
        cams[key] = CameraCalib(key, K_nom, T_imu_cam)
    return RigInfo(
        cameras=cams,
        camera_rate_hz=true.camera_rate_hz,
        imu_rate_hz=true.imu_rate_hz,
        imu_noise=true.imu_noise,
        has_depth=true.has_depth,
        has_right=true.has_right,
        has_imu=true.has_imu,
        gravity_mps2=true.gravity_mps2,
        depth_range_m=true.depth_range_m,
    )


# Every realism knob of the rig at zero: what `hsb run --ideal` records.
PERFECT_CALIBRATION = CalibrationErrorConfig(
    focal_error_frac=0.0, principal_point_error_px=0.0, extrinsic_rot_error_deg=0.0, extrinsic_trans_error_m=0.0,
    stereo_rot_error_deg=0.0, stereo_trans_error_m=0.0, camera_imu_time_offset_s=0.0,
)


def ideal_rig(rig: RigConfig) -> RigConfig:
    """rig with noise-free data: perfect calibration, no camera-IMU time offset, no image or depth
    noise, no motion blur, no auto-exposure or vignetting, no depth dropouts, no IMU noise or bias.
    Resolution, rates, field of view and the depth range stay as they are."""
    noise_off = {"pixel_noise_std": 0.0, "exposure_s": 0.0, "depth_noise_coeff": 0.0, "depth_dropout_frac": 0.0,
                 "auto_exposure_tau_s": 0.0, "vignetting": 0.0}
    imu_off = {k: 0.0 for k in ("gyro_noise_density", "gyro_random_walk", "accel_noise_density", "accel_random_walk",
                                "initial_gyro_bias_std", "initial_accel_bias_std")}
    return rig.model_copy(update={
        "calibration_error": PERFECT_CALIBRATION,
        "camera_noise": rig.camera_noise.model_copy(update=noise_off),
        "imu": rig.imu.model_copy(update=imu_off),
    })
