"""`hsb replay`: a recorded sensor log fed to a SLAM system gives the episode's own samples and scores."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import slam.registry
from harness.episode import Episode
from harness.replay import ReplayError, replay
from harness.spec import EpisodeSpec
from harness.types import Estimate, Trajectory, TrackingStatus

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    ep = tmp_path_factory.mktemp("rec") / "ep"
    # seed 1: it walks ~1 m in 4 s (scenes 0.2.0 turned seed 3 on the spot, too short a path for RPE)
    m = Episode(EpisodeSpec(scene="apartment", seed=1, duration_s=4.0, record=True), ep).run()
    return ep, m


class _Counting:
    """Guesses a walk at 0.4 m/s along the optical axis with a sway, and counts and checks what it is fed."""

    name = "counting"
    streams = frozenset({"left", "depth", "imu"})  # imu declared: only then is it fed IMU samples
    oracle = False

    def reset(self, rig):
        self.rig, self.n_imu, self.frames, self.t_last = rig, 0, [], -1.0

    def on_imu(self, s):
        assert s.t >= self.t_last
        self.t_last = s.t
        self.n_imu += 1

    def on_frame(self, f):
        assert f.t >= self.t_last and f.left.shape == (480, 640, 3)
        assert f.depth is None if "depth" not in self.streams else f.depth.dtype == np.float32
        self.t_last = f.t
        self.frames.append((f.index, f.t, float(f.left.mean()), None if f.depth is None else float(f.depth.mean())))
        return Estimate(self._guess(f.t), TrackingStatus.TRACKING)

    @staticmethod
    def _guess(t):
        T = np.eye(4)
        T[2, 3], T[0, 3] = 0.4 * t, 0.05 * np.sin(3.0 * t)  # not collinear: SE3 alignment is determined
        return T

    def finish(self):
        t = np.array([fr[1] for fr in self.frames])
        return Trajectory.from_matrices(t, np.array([self._guess(x) for x in t]))


def test_oracle_replay_scores_like_the_episode(recorded, tmp_path):
    ep, live = recorded
    m = replay(ep, "oracle", tmp_path / "r")
    assert m["status"] == "ok" and m["replay"]["source"] == str(ep)
    assert m["episode"]["frames"] == live["episode"]["frames"] == 60
    assert m["episode"]["scene"] == "apartment" and m["episode"]["seed"] == 1 and m["robot"] == live["robot"]
    assert m["slam"]["ate_rmse_m"] < 1e-9 and m["compute"]["render_ms_p50"] is None
    np.testing.assert_allclose(np.loadtxt(tmp_path / "r" / "gt.tum"), np.loadtxt(ep / "gt.tum"), atol=1e-9)
    again = replay(ep, "oracle", tmp_path / "r2")
    assert (tmp_path / "r" / "est_final.tum").read_bytes() == (tmp_path / "r2" / "est_final.tum").read_bytes()
    assert again["slam"] == m["slam"]


def test_a_system_gets_every_recorded_sample_in_time_order(recorded, tmp_path, monkeypatch):
    ep, live = recorded
    system = _Counting()
    monkeypatch.setattr(slam.registry, "names", lambda: ["counting", "oracle"])
    monkeypatch.setattr(slam.registry, "create", lambda name, **kw: system)
    m = replay(ep, "counting", tmp_path / "r")
    imu_rows = len((ep / "imu.csv").read_text().splitlines()) - 1
    assert system.n_imu == imu_rows == 800 and len(system.frames) == 60
    assert [f[0] for f in system.frames] == list(range(60))
    assert m["slam"]["ate_rmse_m"] > 0.01  # a guess, not an estimate: scored, and not well
    events = [json.loads(line) for line in (tmp_path / "r" / "events.jsonl").read_text().splitlines()]
    assert events[0]["type"] == "start" and events[-1]["type"] == "end"


def test_a_stream_the_log_lacks_is_refused(recorded, tmp_path, monkeypatch):
    ep, _ = recorded
    system = _Counting()
    system.streams = frozenset({"left", "right"})
    monkeypatch.setattr(slam.registry, "names", lambda: ["counting"])
    monkeypatch.setattr(slam.registry, "create", lambda name, **kw: system)
    with pytest.raises(ReplayError, match=r"needs streams \['right'\]"):
        replay(ep, "counting", tmp_path / "r")


@pytest.mark.parametrize("args, expected", [
    (["--slam", "nope"], "unknown SLAM system 'nope'; valid:"),
    (["--slam", "oracle", "--format", "kitti"], "replay format 'kitti' is not available yet; valid: hsb, tum-rgbd, euroc"),
    (["--slam", "oracle", "--format", "tum-rgbd"], "not a TUM RGB-D folder (no rgb.txt)"),
    (["--slam", "oracle", "--format", "euroc"], "not an EuRoC folder (no mav0/cam0)"),
])
def test_cli_bad_input_is_one_line_and_exit_2(recorded, args, expected, tmp_path):
    ep, _ = recorded
    r = subprocess.run([sys.executable, "-m", "harness.cli", "replay", str(ep), *args, "--out", str(tmp_path)],
                       cwd=ROOT, env=dict(os.environ, MUJOCO_GL="egl"), capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and expected in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())  # nothing made


def test_cli_replays_and_refuses_a_folder_without_a_log(recorded, tmp_path):
    ep, _ = recorded
    env = dict(os.environ, MUJOCO_GL="egl")
    r = subprocess.run([sys.executable, "-m", "harness.cli", "replay", str(ep), "--slam", "oracle", "--out", str(tmp_path)],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = next((tmp_path / "latest").iterdir())
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"
    bare = tmp_path / "bare"
    bare.mkdir()
    r = subprocess.run([sys.executable, "-m", "harness.cli", "replay", str(bare), "--slam", "oracle"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "has no finished sensor log" in r.stderr


def test_euroc_export_replays_with_the_same_samples(recorded, tmp_path, monkeypatch):
    """hsb export --format euroc, then replay that folder as EuRoC: the same frames (grey), IMU samples,
    times and ground truth as replaying the sensor log itself."""
    from harness.export_episode import export_episode

    ep, _ = recorded
    export_episode(ep, "euroc", tmp_path / "euroc")
    m = replay(tmp_path / "euroc", "oracle", tmp_path / "r", "euroc")
    assert m["slam"]["ate_rmse_m"] < 1e-6 and m["replay"]["frames_with_gt"] == 60
    hsb_gt = np.loadtxt(ep / "gt.tum")
    euroc_gt = np.loadtxt(tmp_path / "r" / "gt.tum")
    # times from the first sample; the optical frame rebuilt from the IMU pose and the nominal T_imu_cam
    np.testing.assert_allclose(euroc_gt[:, 0] - euroc_gt[0, 0], hsb_gt[:, 0] - hsb_gt[0, 0], atol=2e-9)
    fed = {}
    for fmt, src in (("hsb", ep), ("euroc", tmp_path / "euroc")):
        system = fed[fmt] = _Counting()
        system.streams = frozenset({"left", "imu"})
        monkeypatch.setattr(slam.registry, "names", lambda: ["counting"])
        monkeypatch.setattr(slam.registry, "create", lambda name, **kw: fed[fmt])
        replay(src, "counting", tmp_path / f"c-{fmt}", fmt)
    assert fed["euroc"].n_imu == fed["hsb"].n_imu == 800 and len(fed["euroc"].frames) == 60
    # EuRoC cameras are grey: the mean grey level of each frame is the RGB frame's luma
    assert np.allclose([f[2] for f in fed["euroc"].frames], [f[2] for f in fed["hsb"].frames], atol=6.0)


def test_tum_rgbd_export_replays_with_the_same_frames(recorded, tmp_path, monkeypatch):
    """hsb export --format tum-rgbd, then replay it as TUM RGB-D: the same RGB frames (PNG, lossless),
    depth within TUM's 0.2 mm steps, the ground truth at the same (shifted) times."""
    from harness.export_episode import export_episode

    ep, _ = recorded
    export_episode(ep, "tum-rgbd", tmp_path / "tum")
    m = replay(tmp_path / "tum", "oracle", tmp_path / "r", "tum-rgbd")
    assert m["slam"]["ate_rmse_m"] < 1e-6 and m["episode"]["frames"] == 60
    bare = tmp_path / "tum_no_cal"
    bare.mkdir()
    (bare / "rgb.txt").write_text("0.0 rgb/0.png\n")
    with pytest.raises(ReplayError, match="no camera.yaml and no freiburg1/2/3"):
        replay(bare, "oracle", tmp_path / "r3", "tum-rgbd")
    fed = {}
    for fmt, src in (("hsb", ep), ("tum-rgbd", tmp_path / "tum")):
        class Keep(_Counting):
            streams = frozenset({"left", "depth"})  # TUM RGB-D holds no IMU

            def on_frame(self, f, keep=fed.setdefault(fmt, [])):
                keep.append((f.left.copy(), f.depth.copy()))
                return super().on_frame(f)
        system = Keep()
        monkeypatch.setattr(slam.registry, "names", lambda: ["counting"])
        monkeypatch.setattr(slam.registry, "create", lambda name, **kw: system)
        replay(src, "counting", tmp_path / f"c-{fmt}", fmt)
    assert len(fed["tum-rgbd"]) == len(fed["hsb"]) == 60
    for (l1, d1), (l2, d2) in zip(fed["hsb"], fed["tum-rgbd"]):
        assert np.array_equal(l1, l2)
        near = (d1 > 0) & (d1 < 13.0)
        assert np.abs(d1[near] - d2[near]).max() <= 1.0 / 5000 + 1e-6


def test_tum_calibration_by_sequence_name_and_pose_interpolation(tmp_path):
    import cv2

    from harness.datasets import TumRgbdReader, interpolate_poses

    seq = tmp_path / "rgbd_dataset_freiburg1_xyz"
    (seq / "rgb").mkdir(parents=True)
    (seq / "depth").mkdir()
    for k in range(2):
        cv2.imwrite(str(seq / "rgb" / f"{k}.png"), np.full((480, 640, 3), 100, np.uint8))
        cv2.imwrite(str(seq / "depth" / f"{k}.png"), np.full((480, 640), 5000, np.uint16))
    (seq / "rgb.txt").write_text("# color images\n1305031102.175304 rgb/0.png\n1305031102.211214 rgb/1.png\n")
    (seq / "depth.txt").write_text("1305031102.160407 depth/0.png\n1305031102.194330 depth/1.png\n")
    (seq / "groundtruth.txt").write_text("1305031102.1 0 0 0 0 0 0 1\n1305031102.3 1 0 0 0 0 0.7071068 0.7071068\n")
    r = TumRgbdReader(seq)
    K = r.rig_nominal.cameras["left"].intrinsics
    assert (K.fx, K.fy, K.cx, K.cy) == (517.3, 516.5, 318.6, 255.3) and r.streams == {"left", "depth"}
    frames = list(r.frames())
    assert [f.t for f, _ in frames] == pytest.approx([0.0, 0.03591], abs=1e-6)
    f, gt = frames[0]
    assert f.depth[240, 320] == 1.0 and f.left.shape == (480, 640, 3)
    # the ground truth at t = 1305031102.175304 is 37.652 % of the way: x and the half-angle interpolated
    assert gt["T_world_left_optical"][0, 3] == pytest.approx(0.37652, abs=1e-4)
    T = interpolate_poses(np.array([0.0, 1.0]), np.stack([np.eye(4), np.diag([-1.0, -1.0, 1.0, 1.0])]),
                          np.array([-0.1, 0.5, 1.1]))
    assert T[0] is None and T[2] is None
    assert np.degrees(np.arctan2(T[1][1, 0], T[1][0, 0])) == pytest.approx(90.0)


# --- exports replay exactly: every realism knob on, strong enough that a wrong ground truth shows ---

# camera clock 20 ms ahead of the IMU, camera-IMU extrinsic off by 2 deg and 2 cm, stereo and
# intrinsics off too: a ground truth rebuilt through the nominal extrinsic or sampled at camera-clock
# stamps would be centimetres off.
STRONG_REALISM = {"calibration_error": {"camera_imu_time_offset_s": 0.02, "extrinsic_rot_error_deg": 2.0,
                                        "extrinsic_trans_error_m": 0.02, "stereo_rot_error_deg": 0.5,
                                        "stereo_trans_error_m": 0.002, "focal_error_frac": 0.01,
                                        "principal_point_error_px": 2.0}}


class _IndexGuess:
    """An 'estimate' that depends on the frame index only, so live, log and dataset replays all give it
    the same: any difference in their scores is a difference in the ground truth they score against."""

    name = "index_guess"
    streams = frozenset({"left"})
    oracle = False

    def reset(self, rig):
        self.t = []

    def on_imu(self, s):
        pass

    @staticmethod
    def _guess(i):
        from scipy.spatial.transform import Rotation

        T = np.eye(4)
        T[:3, :3] = Rotation.from_rotvec([0.0, 0.02 * i, 0.01 * np.sin(0.3 * i)]).as_matrix()
        T[:3, 3] = [0.05 * np.sin(0.2 * i), 0.01 * np.cos(0.5 * i), 0.4 * i / 15.0]
        return T

    def on_frame(self, f):
        self.t.append(f.t)
        return Estimate(self._guess(f.index), TrackingStatus.TRACKING)

    def finish(self):
        return Trajectory.from_matrices(np.array(self.t), np.array([self._guess(i) for i in range(len(self.t))]))


def _assert_same_slam_scores(a: dict, b: dict, what: str):
    assert a.keys() == b.keys(), what
    for k, va in a.items():
        vb = b[k]
        if isinstance(va, float) and isinstance(vb, float):
            assert vb == pytest.approx(va, rel=1e-9, abs=1e-12), f"{what}: slam.{k} live {va!r}, replayed {vb!r}"
        else:
            assert va == vb, f"{what}: slam.{k} live {va!r}, replayed {vb!r}"


def test_exports_replay_with_the_live_scores_with_every_realism_knob_on(tmp_path, monkeypatch):
    from harness.export_episode import export_episode

    monkeypatch.setitem(slam.registry._BUILTIN, "index_guess", _IndexGuess)
    spec = EpisodeSpec(scene="apartment", seed=1, duration_s=4.0, record=True, slam="index_guess", rig=STRONG_REALISM)
    ep = tmp_path / "ep"
    live = Episode(spec, ep, extra_streams=frozenset({"right"})).run()
    assert live["status"] == "timeout" and live["slam"]["ate_rmse_m"] > 0.01  # 4 s of a tour; scored, not trivially
    export_episode(ep, "tum-rgbd", tmp_path / "tum")
    export_episode(ep, "euroc", tmp_path / "euroc")
    live_gt = np.loadtxt(ep / "gt.tum")
    for fmt, src in (("hsb", ep), ("tum-rgbd", tmp_path / "tum"), ("euroc", tmp_path / "euroc")):
        m = replay(src, "index_guess", tmp_path / f"r-{fmt}", fmt)
        _assert_same_slam_scores(live["slam"], m["slam"], fmt)
        assert m["replay"]["frames_with_gt"] == len(live_gt) == 60
        # the scored camera's ground truth itself, pose for pose (times from each format's own origin)
        got = np.loadtxt(tmp_path / f"r-{fmt}" / "gt.tum")
        np.testing.assert_allclose(got[:, 1:4], live_gt[:, 1:4], atol=1e-12)
        np.testing.assert_allclose(np.abs(np.sum(got[:, 4:] * live_gt[:, 4:], axis=1)), 1.0, atol=1e-12)
        np.testing.assert_allclose(np.diff(got[:, 0]), np.diff(live_gt[:, 0]), atol=2e-6)
    # what the EuRoC layout says of calibration is the nominal rig, not the truth
    from harness.record import SensorLogReader

    log = SensorLogReader(ep)
    y = (tmp_path / "euroc" / "mav0" / "cam0" / "sensor.yaml").read_text()
    nominal = log.rig_nominal.cameras["left"].T_imu_cam
    assert repr(float(nominal[0, 3])) in y and repr(float(log.rig_true.cameras["left"].T_imu_cam[0, 3])) not in y


def test_rgbd_vo_scores_the_same_on_the_log_and_on_its_tum_rgbd_export(tmp_path):
    """A real image-based system: the TUM RGB-D export (lossless PNG RGB; depth on TUM's 0.2 mm steps,
    which hold the sensor's 1 mm grid exactly) replays into rgbd_vo with the scores of the sensor log it
    came from, with the default calibration error and +2 ms camera clock, image noise and blur on.
    Depth noise is off here only because TUM's 16-bit format rounds noisy depth to 0.2 mm (that moved
    ATE by 0.2 % on 4 s), which is the format's limit, not the export's."""
    from harness.export_episode import export_episode

    ep = tmp_path / "ep"
    rig = {"camera_noise": {"depth_noise_coeff": 0.0}}
    Episode(EpisodeSpec(scene="apartment", seed=1, duration_s=4.0, record=True, rig=rig), ep).run()
    export_episode(ep, "tum-rgbd", tmp_path / "tum")
    from_log = replay(ep, "rgbd_vo", tmp_path / "r-hsb")
    from_tum = replay(tmp_path / "tum", "rgbd_vo", tmp_path / "r-tum", "tum-rgbd")
    assert from_log["slam"]["ate_rmse_m"] > 1e-4  # an estimate, not the ground truth
    _assert_same_slam_scores(from_log["slam"], from_tum["slam"], "tum-rgbd export vs sensor log")
