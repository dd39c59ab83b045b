"""episode.rrd of a real short episode, read back with rerun's RrdReader: the trajectories equal the
episode's TUM files, the images and time series have the right counts and values, the scene geometry
is there, the blueprint is in the file, and `rerun rrd verify` accepts it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import mujoco
import numpy as np
import pytest

from harness.episode import Episode
from harness.formats.tum import read_tum
from harness.inspect import entities as E
from harness.inspect.rrd_read import column_array, entity_columns, store_entities
from harness.spec import EpisodeSpec

DURATION_S = 4.0  # > 1 m walked, so the episode is scored (RPE over 1 m)


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    d = tmp_path_factory.mktemp("rrd") / "ep"
    spec = EpisodeSpec(scene="apartment", seed=0, slam="rgbd", duration_s=DURATION_S, rerun=True)
    metrics = Episode(spec, d).run()
    return d, metrics


def _blob(row) -> np.ndarray:
    """One row's blob component (a list holding one list of bytes) as a uint8 buffer."""
    return np.asarray(row[0] if isinstance(row[0], list) else row, dtype=np.uint8)


def _assert_poses_equal(rrd: Path, entity: str, tum: Path) -> None:
    want = read_tum(tum)
    got = entity_columns(rrd, entity)
    assert len(got[E.TIMELINE]) == len(want) > 0
    np.testing.assert_allclose(got[E.TIMELINE], want.t, atol=2e-9)  # ns timeline
    # rerun stores translations and quaternions as float32
    np.testing.assert_allclose(column_array(got["Transform3D:translation"], 3), want.xyz, atol=2e-6, rtol=1e-6)
    q = column_array(got["Transform3D:quaternion"], 4)
    np.testing.assert_allclose(np.abs(np.sum(q * want.quat_xyzw, axis=1)), 1.0, atol=1e-6)


def test_trajectories_equal_the_episode_files(episode):
    d, _ = episode
    rrd = d / "episode.rrd"
    assert rrd.is_file() and not list(d.glob(".episode.rrd*"))  # renamed into place, no partial left
    _assert_poses_equal(rrd, E.CAMERA, d / "gt.tum")
    _assert_poses_equal(rrd, E.ONLINE, d / "est_online.tum")
    _assert_poses_equal(rrd, E.FINAL, d / "est_final.tum")
    path = entity_columns(rrd, E.GT_PATH, static=True)["LineStrips3D:strips"][0][0]
    np.testing.assert_allclose(np.array(path), read_tum(d / "gt.tum").xyz, atol=2e-6, rtol=1e-6)


def test_images_and_time_series(episode):
    d, metrics = episode
    rrd = d / "episode.rrd"
    n = metrics["episode"]["frames"]
    frame_t = read_tum(d / "gt.tum").t
    rgb = entity_columns(rrd, E.CAMERA_RGB)
    assert len(rgb["EncodedImage:blob"]) == n
    np.testing.assert_allclose(rgb[E.TIMELINE], frame_t, atol=2e-9)
    img = cv2.imdecode(_blob(rgb["EncodedImage:blob"][-1]), cv2.IMREAD_COLOR)
    assert img.shape == (480, 640, 3) and img.std() > 10  # a real, textured view
    depth = entity_columns(rrd, E.CAMERA_DEPTH)
    assert len(depth["EncodedDepthImage:blob"]) == len(range(0, n, 3))  # every 3rd frame
    assert depth["EncodedDepthImage:meter"][0] == [1000.0]
    z = cv2.imdecode(_blob(depth["EncodedDepthImage:blob"][0]), cv2.IMREAD_UNCHANGED)
    assert z.dtype == np.uint16 and z.shape == (480, 640)
    assert 300 < np.median(z[z > 0]) < 8000  # millimetres of an indoor view

    imu = np.loadtxt(d / "imu.csv", delimiter=",", skiprows=1)
    gyro = entity_columns(rrd, E.IMU_GYRO)
    accel = entity_columns(rrd, E.IMU_ACCEL)
    np.testing.assert_allclose(gyro[E.TIMELINE], imu[:, 0], atol=2e-9)
    np.testing.assert_allclose(column_array(gyro["Scalars:scalars"], 3), imu[:, 1:4], rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(column_array(accel["Scalars:scalars"], 3), imu[:, 4:7], rtol=1e-8, atol=1e-8)

    err = column_array(entity_columns(rrd, f"{E.ERROR}/online_position_m")["Scalars:scalars"], 1)[:, 0]
    assert len(err) == n and err[0] < 1e-9  # aligned at the first pose
    # its RMS is the online ATE that metrics.json reports (both align at the first pose)
    np.testing.assert_allclose(np.sqrt(np.mean(err ** 2)), metrics["slam"]["ate_online_rmse_m"], rtol=1e-3)
    status = column_array(entity_columns(rrd, E.STATUS)["Scalars:scalars"], 1)[:, 0]
    lost = metrics["slam"]["tracking_lost_frac"]
    assert len(status) == n and np.isclose(np.mean(status == 1.0), lost)


def test_scene_robot_map_and_metrics(episode):
    d, metrics = episode
    rrd = d / "episode.rrd"
    model = mujoco.MjModel.from_xml_path(str(d / "model.xml"))
    static_box = ((model.geom_type == mujoco.mjtGeom.mjGEOM_BOX) & (model.body_weldid[model.geom_bodyid] == 0)
                  & (model.geom_rgba[:, 3] > 0))
    ceiling = np.array(["ceiling" in model.geom(g).name for g in range(model.ngeom)])
    boxes = entity_columns(rrd, f"{E.SCENE}/box", static=True)["Boxes3D:half_sizes"][0]
    assert len(boxes) == int((static_box & ~ceiling).sum()) > 50  # walls and furniture
    roof = entity_columns(rrd, f"{E.CEILING}/box", static=True)["Boxes3D:half_sizes"][0]
    assert len(roof) == int((static_box & ceiling).sum()) >= 1  # apart, so the world view can leave it out
    trunk = entity_columns(rrd, f"{E.BODIES}/robot/trunk")
    assert abs(len(trunk[E.TIMELINE]) - 25 * DURATION_S) <= 1  # 25 Hz body poses
    z = column_array(trunk["Transform3D:translation"], 3)[:, 2]
    assert np.all((z > 0.6) & (z < 1.2))  # the trunk at standing height
    pts = entity_columns(rrd, E.MAP_POINTS, static=True)["Points3D:positions"][0]
    assert len(pts) > 100  # rgbd's live landmarks
    doc = entity_columns(rrd, E.METRICS, static=True)["TextDocument:text"][0][0]
    assert f"| slam.ate_rmse_m | {metrics['slam']['ate_rmse_m']:.4g} |" in doc


def test_blueprint_is_in_the_file_and_rerun_verifies_it(episode):
    d, _ = episode
    rrd = d / "episode.rrd"
    bp = store_entities(rrd, blueprint=True)
    assert any(p.startswith("/container/") for p in bp) and any(p.startswith("/view/") for p in bp), bp
    rerun_cli = Path(sys.executable).with_name("rerun")
    r = subprocess.run([str(rerun_cli), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "verified without error" in (r.stdout + r.stderr)


def test_series_are_written_as_the_episode_goes(episode):
    """The file holds the time series and poses in batches of about a second among the images (not all
    at the end), so a viewer still reading the file already plots what it has read."""
    from rerun.chunk import RrdReader

    d, _ = episode
    chunks = [(c.entity_path, c) for c in RrdReader(str(d / "episode.rrd")).stream().to_chunks() if not c.is_static]
    rgb_at = [i for i, (p, _) in enumerate(chunks) if p == "/" + E.CAMERA_RGB]
    for entity in (E.IMU_GYRO, f"{E.ERROR}/online_position_m", E.STATUS, E.CAMERA, E.ONLINE, f"{E.BODIES}/robot/trunk"):
        at = [i for i, (p, _) in enumerate(chunks) if p == "/" + entity]
        spans = []
        for i in at:
            rb = chunks[i][1].to_record_batch()
            t = [v.total_seconds() for v in rb.column(rb.schema.names.index(E.TIMELINE)).to_pylist()]
            spans.append((min(t), max(t)))
        assert len(at) >= DURATION_S, entity  # a batch a second of sim time
        assert all(a[1] < b[0] for a, b in zip(spans[:-1], spans[1:])), entity  # in time order, file order
        assert any(at[0] < i < at[-1] for i in rgb_at), entity  # interleaved with the camera images
