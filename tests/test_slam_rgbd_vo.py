"""The seed RGB-D VO baseline on a recorded walk: real estimates, scored by the harness."""

from __future__ import annotations

import numpy as np
import pytest

from harness.episode import Episode
from harness.replay import replay
from harness.spec import EpisodeSpec
from harness.types import Frame, RigInfo, CameraCalib, CameraIntrinsics, ImuNoise
from slam.rgbd_vo import RgbdVO


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    ep = tmp_path_factory.mktemp("rec") / "ep"
    # warehouse: racks and cartons give ORB plenty; since scenes 0.2.0 the offices' plain walls do not
    Episode(EpisodeSpec(scene="warehouse", seed=1, duration_s=8.0, record=True), ep).run()
    return ep


def test_tracks_a_recorded_walk(recorded, tmp_path):
    m = replay(recorded, "rgbd_vo", tmp_path / "a")
    s = m["slam"]
    print({k: s[k] for k in ("ate_rmse_m", "rpe_trans_rmse_m", "drift_pct", "tracking_lost_frac")})
    assert m["episode"]["frames"] == 120 and s["coverage"] == 1.0
    assert s["tracking_lost_frac"] < 0.05
    assert 1e-4 < s["ate_rmse_m"] < 0.05  # an estimate, not ground truth, and a usable one
    # The rotation error the rotations determine: with the default realism (calibration error, blur as
    # long as the head's motion, auto-exposure) the position-only SE3 fit of this short, nearly straight
    # path tilts slam.ate_rot_rmse_deg to several degrees.
    assert s["ate_rot_rotalign_rmse_deg"] < 1.5
    again = replay(recorded, "rgbd_vo", tmp_path / "b")
    assert (tmp_path / "a" / "est_final.tum").read_bytes() == (tmp_path / "b" / "est_final.tum").read_bytes()
    assert again["slam"] == s


def test_says_lost_on_a_blank_frame_or_an_impossible_jump_and_relocalized_after():
    rig = RigInfo(cameras={"left": CameraCalib("left", CameraIntrinsics.from_fovy(320, 240, 60.0), np.eye(4))},
                  camera_rate_hz=15.0, imu_rate_hz=200.0, imu_noise=ImuNoise(), has_depth=True, has_right=False,
                  has_imu=False)
    rng = np.random.default_rng(0)
    img = (rng.random((240, 320, 3)) * 255).astype(np.uint8)
    img = np.repeat(np.repeat(img[::4, ::4], 4, axis=0), 4, axis=1)  # blocky texture: plenty of corners
    depth = np.full((240, 320), 2.0, np.float32)
    vo = RgbdVO()
    vo.reset(rig)
    statuses = [vo.on_frame(Frame(0, 0.0, img, None, depth)).status.value,
                vo.on_frame(Frame(1, 0.1, np.zeros_like(img), None, depth)).status.value,
                vo.on_frame(Frame(2, 0.2, img, None, depth)).status.value]
    # the same texture 96 px to the side: at 2 m that is a 0.7 m sidestep in 1/15 s, no walking head's
    shifted = np.roll(img, 96, axis=1)
    statuses.append(vo.on_frame(Frame(3, 0.3, shifted, None, depth)).status.value)
    assert statuses == ["tracking", "lost", "relocalized", "lost"]
    traj = vo.finish()
    assert len(traj.t) == 4 and np.allclose(traj.xyz, 0.0, atol=1e-6)  # same view, same pose; a jump refused
