"""A sensor log as a ROS 2 bag (rosbag2, MCAP storage), with standard topics and messages, written by the
pure-Python `rosbags` library (no ROS installation needed), so a ROS 2 user can replay a sequence into
their own stack (Isaac ROS Visual SLAM, rtabmap, an ORB-SLAM3 port).

Topics (REP-105/REP-103 frame names; stamps = sim time, images at their camera-clock stamps):
  /camera/left/image_raw, /camera/right/image_raw   sensor_msgs/Image rgb8 (the noisy frames the live run saw)
  /camera/depth/image_raw                           sensor_msgs/Image 16UC1, millimetres, 0 = no return,
                                                    aligned with the left camera (its frame and intrinsics)
  /camera/{left,right,depth}/camera_info            sensor_msgs/CameraInfo: the *nominal* calibration
  /imu/data                                         sensor_msgs/Imu in imu_link (no orientation: covariance[0] = -1)
  /tf_static                                        base_link -> imu_link, camera_left_optical_frame,
                                                    camera_right_optical_frame (nominal extrinsics)
  /ground_truth/odom                                nav_msgs/Odometry of base_link in gt_world, at IMU times
  /ground_truth/camera_left                         nav_msgs/Odometry of camera_left_optical_frame in gt_world
                                                    at image stamps (the trajectory the scores use)
Ground truth is never on /tf, where it would leak into the system under test. base_link is the IMU
(body) frame, as EuRoC's body is its IMU.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from harness.depth_grid import depth_to_mm_u16
from harness.metrics.so3 import matrix_to_quat_xyzw
from harness.record import SensorLogReader, time_ordered

BASE_FRAME = "base_link"
IMU_FRAME = "imu_link"
LEFT_FRAME = "camera_left_optical_frame"
RIGHT_FRAME = "camera_right_optical_frame"
GT_FRAME = "gt_world"  # the simulator's world; named apart from map/odom so no estimate frame is confused with it

TOPIC_IMAGE = {"left": "/camera/left/image_raw", "right": "/camera/right/image_raw", "depth": "/camera/depth/image_raw"}
TOPIC_INFO = {"left": "/camera/left/camera_info", "right": "/camera/right/camera_info",
              "depth": "/camera/depth/camera_info"}
TOPIC_IMU = "/imu/data"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_GT_BODY = "/ground_truth/odom"
TOPIC_GT_CAMERA = "/ground_truth/camera_left"
STREAM_FRAME = {"left": LEFT_FRAME, "right": RIGHT_FRAME, "depth": LEFT_FRAME}

MSG_IMAGE, MSG_INFO, MSG_IMU = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "sensor_msgs/msg/Imu"
MSG_TF, MSG_ODOM = "tf2_msgs/msg/TFMessage", "nav_msgs/msg/Odometry"


def _q_xyzw(T: np.ndarray) -> np.ndarray:
    """x, y, z, w of a 4x4 pose's rotation."""
    return matrix_to_quat_xyzw(np.asarray(T)[:3, :3])[0]


def _ns(t: float) -> int:
    return int(round(float(t) * 1e9))


class _Msgs:
    """Message builders on one rosbags typestore (ROS 2 Humble definitions)."""

    def __init__(self):
        from rosbags.typesys import Stores, get_typestore

        self.ts = get_typestore(Stores.ROS2_HUMBLE)
        self.T = self.ts.types

    def header(self, t: float, frame: str):
        ns = _ns(t)
        return self.T["std_msgs/msg/Header"](stamp=self.T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                             frame_id=frame)

    def vec(self, v):
        return self.T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def quat(self, q_xyzw):
        return self.T["geometry_msgs/msg/Quaternion"](x=float(q_xyzw[0]), y=float(q_xyzw[1]), z=float(q_xyzw[2]),
                                                      w=float(q_xyzw[3]))

    def image(self, t: float, frame: str, img: np.ndarray, encoding: str):
        img = np.ascontiguousarray(img)
        h, w = img.shape[:2]
        return self.T[MSG_IMAGE](header=self.header(t, frame), height=h, width=w, encoding=encoding, is_bigendian=0,
                                 step=int(img.strides[0]), data=img.reshape(-1).view(np.uint8))

    def camera_info(self, t: float, frame: str, K, Tx: float = 0.0):
        """Pinhole, no distortion; P's fourth column -fx * baseline for the right camera (ROS's Tx)."""
        k = np.array([[K.fx, 0.0, K.cx], [0.0, K.fy, K.cy], [0.0, 0.0, 1.0]])
        P = np.hstack([k, np.array([[Tx], [0.0], [0.0]])])
        roi = self.T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
        return self.T[MSG_INFO](header=self.header(t, frame), height=K.height, width=K.width, distortion_model="plumb_bob",
                                d=np.zeros(5), k=k.reshape(-1), r=np.eye(3).reshape(-1), p=P.reshape(-1),
                                binning_x=0, binning_y=0, roi=roi)

    def transform(self, t: float, parent: str, child: str, T: np.ndarray):
        tf = self.T["geometry_msgs/msg/Transform"](translation=self.vec(T[:3, 3]), rotation=self.quat(_q_xyzw(T)))
        return self.T["geometry_msgs/msg/TransformStamped"](header=self.header(t, parent), child_frame_id=child, transform=tf)

    def odometry(self, t: float, child: str, p, q_xyzw, v_world=None):
        """Pose of child in GT_FRAME; twist (in the child frame, as nav_msgs/Odometry defines it) from a
        world velocity when given, else zero with covariance -1 (unknown)."""
        pose = self.T["geometry_msgs/msg/Pose"](position=self.T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
                                                orientation=self.quat(q_xyzw))
        twist_cov = np.zeros(36)
        lin = np.zeros(3)
        if v_world is None:
            twist_cov[0] = -1.0
        else:
            from harness.metrics.so3 import quat_xyzw_to_matrix

            lin = quat_xyzw_to_matrix(np.asarray(q_xyzw, dtype=float)).reshape(3, 3).T @ np.asarray(v_world, dtype=float)
        twist = self.T["geometry_msgs/msg/Twist"](linear=self.vec(lin), angular=self.vec(np.zeros(3)))
        return self.T[MSG_ODOM](
            header=self.header(t, GT_FRAME), child_frame_id=child,
            pose=self.T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=self.T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=twist_cov))

    def imu(self, t: float, gyro, accel, gyro_var: float, accel_var: float):
        cov = lambda var: np.diag([var] * 3).reshape(-1)  # noqa: E731
        orient_cov = np.zeros(9)
        orient_cov[0] = -1.0  # REP-145: no orientation estimate
        return self.T[MSG_IMU](header=self.header(t, IMU_FRAME), orientation=self.quat([0.0, 0.0, 0.0, 1.0]),
                               orientation_covariance=orient_cov, angular_velocity=self.vec(gyro),
                               angular_velocity_covariance=cov(gyro_var), linear_acceleration=self.vec(accel),
                               linear_acceleration_covariance=cov(accel_var))


def _tf_static_qos():
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(sec=0, nsec=0)
    # latched, as tf2's static broadcaster offers it, so a late subscriber still gets the rig
    return [Qos(history=QosHistory.KEEP_LAST, depth=1, reliability=QosReliability.RELIABLE,
                durability=QosDurability.TRANSIENT_LOCAL, deadline=never, lifespan=never,
                liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=never,
                avoid_ros_namespace_conventions=False)]


# Long (78 lines): the bag's topics declared and written in one pass over the log, topic by topic.
def write_rosbag2(log: SensorLogReader, out_dir: Path, progress=None) -> dict[str, int]:
    """Write the sensor log as a rosbag2 (MCAP) folder out_dir (it must not exist, or be empty);
    returns the message count per topic. Written under a temporary name and renamed into place."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    out_dir = Path(out_dir)
    if out_dir.exists():
        if not out_dir.is_dir() or any(out_dir.iterdir()):
            raise ValueError(f"{out_dir}: already exists and is not an empty folder; name a new one for the bag")
        out_dir.rmdir()
    # rosbag2 names its storage file after the bag folder: write <name>/ inside a hidden folder beside it
    partial_root = out_dir.with_name("." + out_dir.name + ".partial")
    if partial_root.exists():
        shutil.rmtree(partial_root)
    partial_root.mkdir(parents=True)
    partial = partial_root / out_dir.name
    msgs = _Msgs()
    rig = log.rig_nominal
    cams = [k for k in ("left", "right", "depth") if k in log.streams]
    counts: dict[str, int] = {}
    try:
        with Writer(partial, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
            conn = {}

            def add(topic: str, msgtype: str, **kw):
                conn[topic] = bag.add_connection(topic, msgtype, typestore=msgs.ts, **kw)

            def put(topic: str, t: float, msg, msgtype: str):
                bag.write(conn[topic], _ns(t), msgs.ts.serialize_cdr(msg, msgtype))
                counts[topic] = counts.get(topic, 0) + 1

            for k in cams:
                add(TOPIC_IMAGE[k], MSG_IMAGE)
                add(TOPIC_INFO[k], MSG_INFO)
            add(TOPIC_IMU, MSG_IMU)
            add(TOPIC_TF_STATIC, MSG_TF, offered_qos_profiles=_tf_static_qos())
            add(TOPIC_GT_BODY, MSG_ODOM)
            add(TOPIC_GT_CAMERA, MSG_ODOM)

            statics = [msgs.transform(0.0, BASE_FRAME, IMU_FRAME, np.eye(4)),
                       msgs.transform(0.0, BASE_FRAME, LEFT_FRAME, rig.cameras["left"].T_imu_cam)]
            if "right" in rig.cameras:
                statics.append(msgs.transform(0.0, BASE_FRAME, RIGHT_FRAME, rig.cameras["right"].T_imu_cam))
            put(TOPIC_TF_STATIC, 0.0, msgs.T[MSG_TF](transforms=statics), MSG_TF)

            K_left = rig.cameras["left"].intrinsics
            infos = {"left": (K_left, 0.0), "depth": (K_left, 0.0)}
            if "right" in rig.cameras:
                infos["right"] = (rig.cameras["right"].intrinsics, -rig.cameras["right"].intrinsics.fx * rig.baseline_m)
            n = rig.imu_noise
            gyro_var = n.gyro_noise_density ** 2 * rig.imu_rate_hz  # the discrete-time variance of one sample
            accel_var = n.accel_noise_density ** 2 * rig.imu_rate_hz
            for kind, item, gt in time_ordered(log.imu(), log.frames()):
                if kind == "imu":
                    put(TOPIC_IMU, item.t, msgs.imu(item.t, item.gyro, item.accel, gyro_var, accel_var), MSG_IMU)
                    w, x, y, z = gt["q_wxyz"]
                    put(TOPIC_GT_BODY, item.t, msgs.odometry(item.t, BASE_FRAME, gt["p"], [x, y, z, w], gt["v"]), MSG_ODOM)
                    continue
                t = item.t
                for k in cams:
                    img = getattr(item, k)
                    if img is None:
                        continue
                    msg = (msgs.image(t, STREAM_FRAME[k], depth_to_mm_u16(img), "16UC1") if k == "depth"
                           else msgs.image(t, STREAM_FRAME[k], img, "rgb8"))
                    put(TOPIC_IMAGE[k], t, msg, MSG_IMAGE)
                    K, Tx = infos[k]
                    put(TOPIC_INFO[k], t, msgs.camera_info(t, STREAM_FRAME[k], K, Tx), MSG_INFO)
                T = gt["T_world_left_optical"]
                put(TOPIC_GT_CAMERA, t, msgs.odometry(t, LEFT_FRAME, T[:3, 3], _q_xyzw(T)), MSG_ODOM)
                if progress and item.index % 150 == 0:
                    progress(item.index, log.n_frames)
    except BaseException:
        shutil.rmtree(partial_root, ignore_errors=True)
        raise
    os.replace(partial, out_dir)
    partial_root.rmdir()
    return counts


def export_rosbag2(episode_dir, out_dir) -> dict[str, int]:
    """`hsb export EPISODE --format rosbag2`: the episode's sensor log as a bag in out_dir. A log
    without camera images is refused with the missing part named (ValueError)."""
    log = SensorLogReader(episode_dir)
    if "left" not in log.streams or log.n_frames == 0:
        what = "no frames" if "left" in log.streams else f"no camera images (streams: {', '.join(sorted(log.streams))})"
        raise ValueError(f"{episode_dir}: the sensor log has {what}; a rosbag2 export needs the left RGB images")
    return write_rosbag2(log, out_dir)
