"""Whole episodes through the real stack: scene, walker, rig, oracle SLAM, tour, scoring, files."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from harness.episode import Episode, EpisodeError, EventWriter
from harness.spec import EpisodeSpec

SMALL_RIG = {"camera": {"width": 160, "height": 120}}


def small_spec(**kw) -> EpisodeSpec:
    base = dict(scene="apartment", seed=3, tour_length_m=6.0, duration_s=30.0, rig=SMALL_RIG)  # scenes 0.2.0: this tour takes 26.4 s
    base.update(kw)
    return EpisodeSpec.model_validate(base)


@pytest.fixture(scope="module")
def oracle_episode(tmp_path_factory) -> tuple[Path, dict]:
    d = tmp_path_factory.mktemp("ep") / "ep"
    metrics = Episode(small_spec(), d).run()
    return d, metrics


def test_episode_folder_holds_what_design_lists(oracle_episode):
    d, metrics = oracle_episode
    for name in ("spec.yaml", "model.xml", "gt.tum", "est_online.tum", "est_final.tum", "imu.csv",
                 "events.jsonl", "metrics.json"):
        assert (d / name).is_file(), name
    on_disk = json.loads((d / "metrics.json").read_text())
    assert on_disk == json.loads(json.dumps(metrics))
    assert metrics["status"] == "ok", metrics["status"]
    for key in ("project", "scenes", "walker", "sensors", "packages"):
        assert metrics["versions"][key]
    ep = metrics["episode"]
    assert ep["oracle_slam"] and ep["oracle_nav"] and ep["frames"] > 100
    # The oracle is ground truth through the interface: its scores are zero, which proves the plumbing.
    assert metrics["slam"]["ate_rmse_m"] < 1e-9
    assert metrics["slam"]["coverage"] == 1.0
    assert metrics["robot"]["falls"] == 0 and metrics["robot"]["collisions"] == 0
    assert metrics["robot"]["distance_m"] > 4.0
    for key in ("wall_s", "rtf", "render_ms_p50", "slam_ms_p50", "slam_ms_p95", "slam_cpu_s_per_sim_s", "peak_rss_mb"):
        assert key in metrics["compute"]
    assert all(v is None for v in metrics["nav"].values())
    # DESIGN.md's names are a contract that users' scripts read: every one is present.
    from harness.metrics.episode import SLAM_KEYS
    from harness.metrics.navigation import NAV_KEYS

    assert set(SLAM_KEYS) <= set(metrics["slam"]) and set(NAV_KEYS) <= set(metrics["nav"])
    for key in ("falls", "distance_m", "head_bob_p2p_m", "head_pitch_rate_p95_dps", "head_yaw_rate_p95_dps",
                "head_vert_acc_p95_g", "step_freq_hz"):
        assert metrics["robot"][key] is not None, key
    for key in ("id", "scene", "seed", "robot", "slam", "nav", "duration_s"):
        assert key in ep, key


def test_gt_is_the_left_optical_frame_at_the_head(oracle_episode):
    d, _ = oracle_episode
    rows = np.loadtxt(d / "gt.tum")
    z = rows[:, 3]
    assert 1.2 < np.median(z) < 1.9  # a head camera, not the base
    # Optical frame: the camera's +z (forward) is roughly horizontal, its +y (down) points down.
    from scipy.spatial.transform import Rotation

    R = Rotation.from_quat(rows[:, 4:8]).as_matrix()
    assert np.all(np.abs(R[:, 2, 2]) < 0.5)  # optical z nearly horizontal
    assert np.all(R[:, 2, 1] < -0.8)  # optical y points down in the world


def test_model_xml_reopens_with_textures_and_nothing_holds_the_robot(oracle_episode):
    d, _ = oracle_episode
    model = mujoco.MjModel.from_xml_path(str(d / "model.xml"))
    assert model.ntex > 0
    import robots
    from robots.scan import scan_model_for_support

    spec = EpisodeSpec.from_yaml_file(d / "spec.yaml")
    robot = robots.get(spec.robot)
    handle = robot.handle("robot/")  # the names the episode attached it under
    assert scan_model_for_support(model, handle) == []


def test_same_seed_twice_is_byte_identical(oracle_episode, tmp_path):
    d, metrics = oracle_episode
    again = Episode(small_spec(), tmp_path / "again").run()
    for name in ("gt.tum", "imu.csv", "est_final.tum"):
        assert (d / name).read_bytes() == (tmp_path / "again" / name).read_bytes(), name
    strip = lambda m: {k: v for k, v in m.items() if k != "compute"}  # timings differ, nothing else may
    assert json.dumps(strip(metrics)) == json.dumps(strip(again))


def test_adding_the_right_camera_leaves_the_imu_unchanged(tmp_path):
    spec = small_spec(duration_s=3.0)
    Episode(spec, tmp_path / "left", extra_streams=frozenset({"left", "depth"})).run()
    Episode(spec, tmp_path / "stereo", extra_streams=frozenset({"left", "depth", "right"})).run()
    assert (tmp_path / "left" / "imu.csv").read_bytes() == (tmp_path / "stereo" / "imu.csv").read_bytes()


class _CrashingSlam:
    name = "crasher"
    streams = frozenset()
    oracle = False

    def reset(self, rig):
        self.n = 0

    def on_imu(self, sample):
        pass

    def on_frame(self, frame):
        self.n += 1
        if self.n == 5:
            raise RuntimeError("synthetic failure at frame 5")
        from harness.types import Estimate

        return Estimate(np.eye(4))

    def finish(self):
        raise AssertionError("not reached")


def test_a_crash_leaves_error_metrics_and_the_traceback(tmp_path, monkeypatch):
    import slam.registry

    monkeypatch.setitem(slam.registry._BUILTIN, "crasher", f"{__name__}:_CrashingSlam")
    spec = small_spec(slam="crasher", duration_s=5.0)
    with pytest.raises(EpisodeError, match="synthetic failure"):
        Episode(spec, tmp_path / "ep").run()
    metrics = json.loads((tmp_path / "ep" / "metrics.json").read_text())
    assert metrics["status"] == "error" and "synthetic failure" in metrics["error"]
    events = [json.loads(l) for l in (tmp_path / "ep" / "events.jsonl").read_text().splitlines()]
    errors = [e for e in events if e["type"] == "error"]
    assert errors and "Traceback" in errors[0]["traceback"] and "on_frame" in errors[0]["traceback"]


def test_export_without_a_log_re_simulates_the_same_episode(oracle_episode, tmp_path):
    """An episode run without --record still exports: the spec re-simulates it, and the exported ground
    truth is the episode's own gt.tum (same seed, same walk)."""
    from harness.export_episode import export_episode

    d, metrics = oracle_episode
    assert not (d / "sensors").exists()
    export_episode(d, "tum-rgbd", tmp_path / "tum")
    exported = np.loadtxt(tmp_path / "tum" / "groundtruth.txt")
    gt = np.loadtxt(d / "gt.tum")
    assert exported.shape == gt.shape == (metrics["episode"]["frames"], 8)
    np.testing.assert_allclose(exported[:, 1:4], gt[:, 1:4], atol=1e-6)
    assert len(list((tmp_path / "tum" / "rgb").iterdir())) == metrics["episode"]["frames"]


def test_people_and_the_robot_give_way_to_each_other(tmp_path):
    """office seed 5 with 4 people: the oracle follower waits for people in its way and people never walk
    into the robot (before people gave way, office seed 0 of scenes 0.1.3 fell at 8.6 s after 8
    collisions; in scenes 0.2.0 its robot meets nobody in 30 s, seed 5 waits 3 times)."""
    spec = EpisodeSpec(scene="office", seed=5, dynamic=4, duration_s=30.0)
    m = Episode(spec, tmp_path / "ep").run()
    events = [json.loads(line) for line in (tmp_path / "ep" / "events.jsonl").read_text().splitlines()]
    assert sum(e["type"] == "wait" for e in events) >= 2
    assert m["robot"]["collisions"] == 0 and m["robot"]["falls"] == 0 and m["status"] == "timeout"


@pytest.mark.parametrize("gait", ["steady", "aggressive"])
def test_look_around_zero_means_off_for_every_gait(gait, tmp_path):
    # issue 9 part 6: the meaning of --look-around 0 may not depend on the gait's name
    for dps in (0.0, 60.0):
        ep = Episode(small_spec(gait=gait, look_around_dps=dps), tmp_path / f"{gait}-{dps}")
        ep.dir.mkdir(parents=True)
        ep.events = EventWriter(ep.dir / "events.jsonl")
        ep._build_world()
        assert ep.walker.look_around_dps == dps
        ep.events.close()
        ep._close()
