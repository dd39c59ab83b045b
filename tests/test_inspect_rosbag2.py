"""`hsb export --format rosbag2` of a real recorded stereo episode, read back with rosbags: the expected
topics, message counts, frame ids and stamps; camera_info equals the nominal calibration; images equal
the frames the live run saw; ground truth on its own topics, never on /tf; bad input gets one line."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

from harness.depth_grid import depth_to_mm_u16
from harness.episode import Episode
from harness.export_episode import export_episode
from harness.inspect import rosbag2 as rb
from harness.record import SensorLogReader, SensorLogWriter
from harness.spec import EpisodeSpec


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    root = tmp_path_factory.mktemp("bag")
    ep = root / "ep"
    Episode(EpisodeSpec(scene="apartment", seed=0, slam="stereo", duration_s=1.0, record=True), ep).run()
    export_episode(ep, "rosbag2", root / "bag")
    return ep, root / "bag"


def _read(bag):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    out: dict[str, list] = {}
    with Reader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, stamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append((stamp, ts.deserialize_cdr(raw, conn.msgtype)))
    return types, out


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def test_topics_counts_frames_and_stamps(exported):
    ep, bag = exported
    assert (bag / "metadata.yaml").is_file() and (bag / "bag.mcap").is_file()
    types, msgs = _read(bag)
    log = SensorLogReader(ep)
    assert types == {
        "/camera/left/image_raw": "sensor_msgs/msg/Image", "/camera/right/image_raw": "sensor_msgs/msg/Image",
        "/camera/depth/image_raw": "sensor_msgs/msg/Image", "/camera/left/camera_info": "sensor_msgs/msg/CameraInfo",
        "/camera/right/camera_info": "sensor_msgs/msg/CameraInfo", "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
        "/imu/data": "sensor_msgs/msg/Imu", "/tf_static": "tf2_msgs/msg/TFMessage",
        "/ground_truth/odom": "nav_msgs/msg/Odometry", "/ground_truth/camera_left": "nav_msgs/msg/Odometry",
    }
    n, n_imu = log.n_frames, log.n_imu
    assert n == 15 and n_imu == 200
    frame_ns = [int(round(f.t * 1e9)) for f, _ in log.frames(load_images=False)]
    imu_ns = [int(round(s.t * 1e9)) for s, _ in log.imu()]
    expect = {"/camera/left/image_raw": ("camera_left_optical_frame", frame_ns),
              "/camera/right/image_raw": ("camera_right_optical_frame", frame_ns),
              "/camera/depth/image_raw": ("camera_left_optical_frame", frame_ns),  # aligned with left
              "/camera/left/camera_info": ("camera_left_optical_frame", frame_ns),
              "/imu/data": ("imu_link", imu_ns),
              "/ground_truth/odom": ("gt_world", imu_ns), "/ground_truth/camera_left": ("gt_world", frame_ns)}
    for topic, (frame_id, stamps) in expect.items():
        got = msgs[topic]
        assert [m.header.frame_id for _, m in got] == [frame_id] * len(stamps), topic
        assert [_stamp_ns(m) for _, m in got] == stamps == [s for s, _ in got], topic  # header == bag time
    assert len(msgs["/tf_static"]) == 1
    assert msgs["/camera/depth/image_raw"][0][1].encoding == "16UC1"
    assert msgs["/camera/left/image_raw"][0][1].encoding == "rgb8"


def test_camera_info_and_tf_static_are_the_nominal_calibration(exported):
    ep, bag = exported
    _, msgs = _read(bag)
    rig = SensorLogReader(ep).rig_nominal
    for key, topic in (("left", "/camera/left/camera_info"), ("right", "/camera/right/camera_info")):
        K = rig.cameras[key].intrinsics
        info = msgs[topic][0][1]
        assert (info.width, info.height) == (K.width, K.height)
        np.testing.assert_array_equal(info.k.reshape(3, 3), K.K)
        assert info.distortion_model == "plumb_bob" and not np.any(info.d)
    fx = rig.cameras["right"].intrinsics.fx
    assert msgs["/camera/right/camera_info"][0][1].p[3] == pytest.approx(-fx * rig.baseline_m, rel=1e-12)
    from harness.metrics.so3 import quat_xyzw_to_matrix

    tfs = {t.child_frame_id: t for t in msgs["/tf_static"][0][1].transforms}
    assert set(tfs) == {"imu_link", "camera_left_optical_frame", "camera_right_optical_frame"}
    for child, key in (("camera_left_optical_frame", "left"), ("camera_right_optical_frame", "right")):
        t = tfs[child]
        assert t.header.frame_id == "base_link"
        tr, q = t.transform.translation, t.transform.rotation
        T = rig.cameras[key].T_imu_cam
        np.testing.assert_allclose([tr.x, tr.y, tr.z], T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(quat_xyzw_to_matrix(np.array([q.x, q.y, q.z, q.w]))[0], T[:3, :3], atol=1e-12)


def test_images_are_the_live_frames_and_ground_truth_stays_off_tf(exported):
    ep, bag = exported
    types, msgs = _read(bag)
    log = SensorLogReader(ep)
    frames = list(log.frames())
    for i in (0, len(frames) - 1):
        f, gt = frames[i]
        left = msgs["/camera/left/image_raw"][i][1]
        np.testing.assert_array_equal(left.data.reshape(left.height, left.width, 3), f.left)
        depth = msgs["/camera/depth/image_raw"][i][1]
        np.testing.assert_array_equal(depth.data.view(np.uint16).reshape(depth.height, depth.width), depth_to_mm_u16(f.depth))
        odom = msgs["/ground_truth/camera_left"][i][1]
        p = odom.pose.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], gt["T_world_left_optical"][:3, 3], atol=1e-12)
        assert odom.child_frame_id == "camera_left_optical_frame"
    assert "/tf" not in types  # the estimate's tree is the system's own; ground truth never enters it
    frames_on_tf = {t.header.frame_id for t in msgs["/tf_static"][0][1].transforms} | \
        {t.child_frame_id for t in msgs["/tf_static"][0][1].transforms}
    assert rb.GT_FRAME not in frames_on_tf


def test_export_of_a_log_without_images_names_the_missing_part(exported, tmp_path):
    ep, _ = exported
    bare = tmp_path / "imu-only"
    bare.mkdir()
    shutil.copy(ep / "spec.yaml", bare / "spec.yaml")
    log = SensorLogReader(ep)
    SensorLogWriter(bare, log.rig_true, log.rig_nominal, frozenset({"imu"})).close()
    r = subprocess.run([sys.executable, "-m", "harness.cli", "export", str(bare), "--format", "rosbag2",
                        "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no camera images" in lines[0] and "left RGB" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()
