"""The SLAM driver and what each system and navigator is given: declared streams only (live as in
replay), ground truth only to oracles, the navigator's pose from the SLAM estimate, replay without MuJoCo."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import nav.registry
import slam.registry
from harness.episode import Episode
from harness.replay import replay
from nav.interface import QuietNavigator
from harness.spec import EpisodeSpec
from harness.types import Estimate, TrackingStatus, Trajectory, WalkCommand

ROOT = Path(__file__).resolve().parents[1]
SMALL_RIG = {"camera": {"width": 160, "height": 120}}


class LeftOnly:
    """A system that declares the left camera alone and writes down everything it is given."""

    name, streams, oracle = "leftonly", frozenset({"left"}), False

    def reset(self, rig):
        self.rig, self.n_imu, self.frames, self.truth = rig, 0, [], None

    def attach_ground_truth(self, lookup):  # not an oracle: the driver must never call this
        self.truth = lookup

    def on_imu(self, sample):
        self.n_imu += 1

    def on_frame(self, f):
        self.frames.append((f.index, f.left is not None, f.depth is None, f.right is None))
        return Estimate(np.eye(4), TrackingStatus.TRACKING)

    def finish(self):
        return Trajectory(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)))


class Drifting:
    """A system that sees nothing and reports its camera moving 0.2 m/s along its optical axis,
    tracking for 2 s, then lost: an estimate no ground truth agrees with."""

    name, streams, oracle = "drifting", frozenset(), False

    def reset(self, rig):
        self.t, self.T = [], []

    def on_imu(self, sample):
        raise AssertionError("a system that did not declare imu was fed IMU samples")

    def on_frame(self, f):
        T = np.eye(4)
        T[2, 3] = 0.2 * f.t
        self.t.append(f.t)
        self.T.append(T)
        return Estimate(T, TrackingStatus.TRACKING if f.t < 2.0 else TrackingStatus.LOST)

    def finish(self):
        return Trajectory.from_matrices(np.array(self.t), np.array(self.T))


class Recording(QuietNavigator):
    """A navigator (not an oracle) that walks forward turning left and writes down what it is handed."""

    name, streams, oracle = "recording", frozenset(), False

    def __init__(self):
        self.given, self.truth_calls, self.begun = [], [], []

    def reset(self, task):
        self.task = task

    def begin_goal(self, index):
        self.begun.append(index)

    def set_ground_truth(self, truth):  # not an oracle: the harness must never call this
        self.truth_calls.append(truth)

    def step(self, t, pose, status, frame):
        self.given.append((t, pose, status, frame))
        return WalkCommand(0.3, 0.0, 0.3)


@pytest.fixture
def systems(monkeypatch):
    made = {}

    def register(registry, name, cls):
        def factory(**kw):
            made[name] = cls(**kw)
            return made[name]

        monkeypatch.setitem(registry._BUILTIN, name, factory)

    register(slam.registry, "leftonly", LeftOnly)
    register(slam.registry, "drifting", Drifting)
    register(nav.registry, "recording", Recording)
    return made


def test_a_navigator_that_is_no_oracle_gets_the_slam_estimate_never_the_truth(systems, tmp_path):
    spec = EpisodeSpec(scene="apartment", seed=1, slam="drifting", nav="recording", duration_s=5.0, rig=SMALL_RIG)
    ep = Episode(spec, tmp_path / "ep")
    ep.run()
    navigator = systems["recording"]
    assert navigator.truth_calls == [] and navigator.begun == [0]
    assert len(navigator.given) == len(ep.slam.est_T) == 75
    for (t, pose, status, frame), T, st in zip(navigator.given, ep.slam.est_T, ep.slam.statuses):
        assert pose == ep.base_pose.pose(T) and status == st and frame is None
    assert {g[2] for g in navigator.given} == {"tracking", "lost"}
    # what it was handed follows the estimate (straight on at 0.2 m/s), not the walk (turning left)
    t = np.array([g[0] for g in navigator.given])
    x = np.array([g[1].x for g in navigator.given])
    yaw = np.array([g[1].yaw for g in navigator.given])
    np.testing.assert_allclose(np.diff(x), 0.2 * np.diff(t), atol=1e-3)
    assert np.ptp(yaw) < 1e-9
    gt = np.loadtxt(ep.dir / "gt.tum")
    assert np.linalg.norm(gt[-1, 1:3] - gt[0, 1:3]) > 0.3  # the robot did walk
    # the pose of a SLAM estimate at the first frame is the base's start, within the first tick's motion
    p0 = navigator.given[0][1]
    assert abs(p0.x) < 0.05 and abs(p0.y) < 0.05 and abs(p0.yaw) < 0.05


def test_a_system_gets_only_its_streams_live_with_record_and_in_replay(systems, tmp_path):
    spec = EpisodeSpec(scene="apartment", seed=1, slam="leftonly", duration_s=2.0, record=True, rig=SMALL_RIG)
    Episode(spec, tmp_path / "ep").run()
    live = systems["leftonly"]
    replay(tmp_path / "ep", "leftonly", tmp_path / "replay")
    again = systems["leftonly"]
    assert again is not live
    for s in (live, again):
        assert s.truth is None and s.n_imu == 0
        assert not s.rig.has_depth and not s.rig.has_right and not s.rig.has_imu and set(s.rig.cameras) == {"left"}
        assert len(s.frames) == 30 and all(left and no_depth and no_right for _, left, no_depth, no_right in s.frames)
    assert live.rig.cameras["left"].intrinsics == again.rig.cameras["left"].intrinsics
    np.testing.assert_array_equal(live.rig.cameras["left"].T_imu_cam, again.rig.cameras["left"].T_imu_cam)
    # the log itself holds depth (--record writes left and depth): only the system's view is narrowed
    assert (tmp_path / "ep" / "sensors" / "depth").is_dir()


def test_replaying_a_sensor_log_does_not_import_mujoco(tmp_path):
    spec = EpisodeSpec(scene="apartment", seed=1, duration_s=2.0, record=True, rig=SMALL_RIG)
    Episode(spec, tmp_path / "ep").run()
    code = ("import sys; from harness.cli import main; "
            f"rc = main(['replay', {str(tmp_path / 'ep')!r}, '--slam', 'rgbd_vo', '--out', {str(tmp_path / 'out')!r}]); "
            "print('RC', rc, 'MUJOCO', 'mujoco' in sys.modules, 'DM', 'dm_control' in sys.modules)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert "RC 0 MUJOCO False DM False" in out.stdout, out.stdout[-2000:] + out.stderr[-2000:]
    assert any((tmp_path / "out").glob("*/*-replay-rgbd_vo/est_final.tum"))
