"""The small shared vocabulary between the harness, SLAM systems and navigators.

Everything here is plain numpy arrays and dataclasses: a SLAM system or a navigator written against
these types never sees a MuJoCo object, so it runs unchanged on a real robot's recorded data.

Frames and units (DESIGN.md): SI units, time in sim seconds (float64) from the episode start, world z up.
Camera poses are T_world_cam of the camera's *optical* frame (x right, y down, z forward).
Quaternions in this module are x, y, z, w (TUM order) unless a name says otherwise.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from harness.physics import GRAVITY_MPS2

# ----------------------------------------------------------------------------------------------
# Calibration, as a SLAM system is told it in reset(rig)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels; no distortion (the renderer is an ideal pinhole)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @staticmethod
    def from_fovy(width: int, height: int, fovy_deg: float) -> "CameraIntrinsics":
        """MuJoCo's camera model: square pixels, principal point at the image centre."""
        f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
        return CameraIntrinsics(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)


@dataclass(frozen=True)
class CameraCalib:
    """One camera: intrinsics and its pose in the IMU (body) frame, T_imu_cam (4x4, optical frame)."""

    name: str
    intrinsics: CameraIntrinsics
    T_imu_cam: np.ndarray


@dataclass(frozen=True)
class ImuNoise:
    """Continuous-time IMU noise in Kalibr / EuRoC units.

    gyro_noise_density rad/s/sqrt(Hz), gyro_random_walk rad/s^2/sqrt(Hz),
    accel_noise_density m/s^2/sqrt(Hz), accel_random_walk m/s^3/sqrt(Hz).
    Defaults: the EuRoC ADIS16448 figures.
    """

    gyro_noise_density: float = 1.6968e-4
    gyro_random_walk: float = 1.9393e-5
    accel_noise_density: float = 2.0e-3
    accel_random_walk: float = 3.0e-3


@dataclass(frozen=True)
class RigInfo:
    """What a SLAM system is told about the sensors in reset(rig).

    cameras: by name, "left" always; "right" for stereo. Depth, when present, is aligned with "left"
    (same intrinsics, same pose). These are the *nominal* calibration values: with calibration error
    on, they differ from the truth that the renderer used, as on a real robot.
    """

    cameras: dict[str, CameraCalib]
    camera_rate_hz: float
    imu_rate_hz: float
    imu_noise: ImuNoise
    has_depth: bool
    has_right: bool
    has_imu: bool
    gravity_mps2: float = GRAVITY_MPS2
    depth_range_m: tuple[float, float] = (0.2, 8.0)

    @property
    def baseline_m(self) -> float:
        if "right" not in self.cameras:
            return 0.0
        T_left_right = np.linalg.inv(self.cameras["left"].T_imu_cam) @ self.cameras["right"].T_imu_cam
        return float(np.linalg.norm(T_left_right[:3, 3]))


# ----------------------------------------------------------------------------------------------
# Sensor samples, as streamed into a SLAM system
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading in the IMU frame: angular rate (rad/s) and specific force (m/s^2, +g up at rest)."""

    t: float
    gyro: np.ndarray
    accel: np.ndarray


@dataclass(frozen=True)
class Frame:
    """One camera frame. Images are None when no consumer asked for that stream.

    left, right: HxWx3 uint8 RGB. depth: HxW float32 planar z-depth in metres, aligned with left,
    0 where the sensor has no return.
    """

    index: int
    t: float
    left: np.ndarray | None = None
    right: np.ndarray | None = None
    depth: np.ndarray | None = None


class TrackingStatus(str, enum.Enum):
    TRACKING = "tracking"
    LOST = "lost"
    RELOCALIZED = "relocalized"


@dataclass(frozen=True)
class Estimate:
    """A SLAM system's answer to one frame: T_world_cam (4x4, its own world = its first camera pose)."""

    T_world_cam: np.ndarray
    status: TrackingStatus = TrackingStatus.TRACKING


# Streams a consumer may ask for; the harness renders the union of what its consumers ask.
STREAM_LEFT = "left"
STREAM_RIGHT = "right"
STREAM_DEPTH = "depth"
STREAM_IMU = "imu"
ALL_STREAMS = frozenset({STREAM_LEFT, STREAM_RIGHT, STREAM_DEPTH, STREAM_IMU})


# ----------------------------------------------------------------------------------------------
# Trajectories
# ----------------------------------------------------------------------------------------------


@dataclass
class Trajectory:
    """Timed poses: t (N,) seconds, xyz (N,3) metres, quat_xyzw (N,4) unit quaternions (x,y,z,w)."""

    t: np.ndarray
    xyz: np.ndarray
    quat_xyzw: np.ndarray

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        self.xyz = np.asarray(self.xyz, dtype=np.float64).reshape(-1, 3)
        self.quat_xyzw = np.asarray(self.quat_xyzw, dtype=np.float64).reshape(-1, 4)
        if not (len(self.t) == len(self.xyz) == len(self.quat_xyzw)):
            raise ValueError(
                f"trajectory arrays differ in length: t {len(self.t)}, xyz {len(self.xyz)}, "
                f"quat {len(self.quat_xyzw)}"
            )

    def __len__(self) -> int:
        return len(self.t)

    @staticmethod
    def from_matrices(t: np.ndarray, T: np.ndarray) -> "Trajectory":
        """From (N,4,4) homogeneous poses."""
        from scipy.spatial.transform import Rotation

        T = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
        q = Rotation.from_matrix(T[:, :3, :3]).as_quat() if len(T) else np.zeros((0, 4))
        return Trajectory(t, T[:, :3, 3].copy(), q)

    def matrices(self) -> np.ndarray:
        """(N,4,4) homogeneous poses."""
        from scipy.spatial.transform import Rotation

        T = np.tile(np.eye(4), (len(self), 1, 1))
        if len(self):
            T[:, :3, :3] = Rotation.from_quat(self.quat_xyzw).as_matrix()
        T[:, :3, 3] = self.xyz
        return T


# ----------------------------------------------------------------------------------------------
# Navigation
# ----------------------------------------------------------------------------------------------


def wrap_angle(a: float) -> float:
    """An angle in radians wrapped to [-pi, pi), the range of Pose2D.yaw."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def in_lane_ahead(xy, yaw: float, points, ahead_m: float, half_width_m: float) -> bool:
    """True when any of points (K, 2) lies within ahead_m in front of an agent at xy heading yaw (rad)
    and within half_width_m of its line of travel: someone in its way (people and the tour follower)."""
    if points is None or len(points) == 0:
        return False
    rel = np.asarray(points, dtype=np.float64).reshape(-1, 2) - np.asarray(xy, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    ahead = rel[:, 0] * c + rel[:, 1] * s
    side = -rel[:, 0] * s + rel[:, 1] * c
    return bool(np.any((ahead > 0.0) & (ahead < ahead_m) & (np.abs(side) < half_width_m)))


@dataclass(frozen=True)
class Pose2D:
    """The robot base on the floor plane: x, y metres and yaw radians, in the start frame
    (x forward, y left at the start, as Habitat PointNav gives goals)."""

    x: float
    y: float
    yaw: float


@dataclass(frozen=True)
class WalkCommand:
    """Body-frame walking velocity: vx forward m/s, vy left m/s, yaw_rate rad/s (counter-clockwise).

    stop=True means "I have arrived" (Habitat's STOP): the task scores arrival at the current goal at
    this moment. event, reason: optional, a navigator's own happening at this step that the episode
    writes to events.jsonl as {"type": event, "reason": reason} (e.g. "wait", "someone in the way").
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    stop: bool = False
    event: str | None = None
    reason: str | None = None


@dataclass(frozen=True)
class NavTask:
    """What a navigator is told in reset(task): all K goals (K,2) in the start frame (metres, x forward,
    y left at the start), in the order begin_goal(index) will ask for them; no map unless an oracle mode.

    route: only for oracle route followers (`--nav tour`), the (M,2) waypoints to follow, start frame.
    """

    goals: np.ndarray
    success_radius_m: float = 0.5
    route: np.ndarray | None = None
    extras: dict = field(default_factory=dict)


@dataclass(frozen=True)
class NavGroundTruth:
    """What an oracle navigator is told before each step (OracleNavigator.set_ground_truth), and only an
    oracle: the true base pose and the true positions of moving people, (K,2), both in the start frame."""

    base: Pose2D
    people_xy: np.ndarray
