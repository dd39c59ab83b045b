"""The episode scoring API: slam.*, nav.* and compute.* dicts with the values worked out by hand."""

from __future__ import annotations

import json

import numpy as np
import pytest

from harness.metrics import synthetic as syn
from harness.metrics.compute import peak_rss_mb, percentile, score_compute
from harness.metrics.episode import SLAM_KEYS, is_monocular, score_slam, score_slam_of_system
from harness.metrics.errors import AssociationError
from harness.metrics.navigation import NAV_KEYS, no_navigation, score_navigation
from harness.types import Trajectory

COMPUTE_KEYS = ("wall_s", "rtf", "render_ms_p50", "slam_ms_p50", "slam_ms_p95", "slam_cpu_s_per_sim_s", "peak_rss_mb")


@pytest.fixture(scope="module")
def gt():
    return syn.walk(900, rate_hz=15.0, speed_mps=0.5, seed=40)  # 60 s, about 30 m


def exact_in_other_frame(gt, scale=1.0):
    return syn.perturb(gt, seed=41, noise_m=0.0, noise_deg=0.0, T_offset=syn.random_rigid(42), scale=scale)


def test_perfect_estimates_score_zero(gt):
    est = exact_in_other_frame(gt)
    m = score_slam(gt, est, est, ["tracking"] * len(gt))
    assert tuple(m) == SLAM_KEYS
    json.dumps(m)  # JSON-ready
    assert all(isinstance(m[k], (float, str, type(None))) for k in SLAM_KEYS)
    assert m["align"] == "se3" and m["scale"] == 1.0 and m["rpe_unit"] == "m" and m["rpe_delta"] == 1.0
    for k in ("ate_rmse_m", "ate_rot_rmse_deg", "ate_online_rmse_m", "rpe_trans_rmse_m", "rpe_rot_rmse_deg",
              "drift_pct", "kitti_t_err_pct", "kitti_r_err_deg_per_m"):
        assert m[k] == pytest.approx(0.0, abs=1e-8), k
    assert m["coverage"] == 1.0 and m["tracking_lost_frac"] == 0.0 and m["bad_frames_frac"] == 0.0


def test_monocular_uses_sim3_and_scales_the_online_estimate(gt):
    est = exact_in_other_frame(gt, scale=0.4)
    m = score_slam(gt, est, est, None, monocular=True)
    assert m["align"] == "sim3" and m["scale"] == pytest.approx(2.5, rel=1e-12)
    assert m["ate_rmse_m"] < 1e-9 and m["ate_online_rmse_m"] < 1e-9
    assert m["tracking_lost_frac"] is None


def test_lost_fraction_coverage_and_bad_frames_by_hand(gt):
    n = len(gt)
    final = syn.perturb(gt, seed=43, noise_m=0.0, noise_deg=0.0, drop_frac=0.1)  # 90 frames without a pose
    # Online estimate jumps 20 cm sideways at frame 300: the 1 s pairs (j - 15, j) that straddle the
    # jump are those with j = 300 ... 314: 15 bad frames among the n - 15 frames that have a pair.
    online_xyz = gt.xyz.copy()
    online_xyz[300:] += [0.0, 0.2, 0.0]
    online = Trajectory(gt.t, online_xyz, gt.quat_xyzw)
    statuses = ["tracking"] * n
    statuses[100:127] = ["lost"] * 27
    m = score_slam(gt, final, online, statuses)
    assert m["coverage"] == pytest.approx((n - 90) / n)
    assert m["final_filled_frac"] == pytest.approx(90 / n)
    assert m["tracking_lost_frac"] == pytest.approx(27 / n)
    assert m["bad_frames_frac"] == pytest.approx(15 / (n - 15))
    # the 90 frames finish() left out are scored with the online estimate, 20 cm off after frame 300
    assert m["ate_rmse_m"] > 0.01
    assert score_slam(gt, gt, online, statuses)["ate_rmse_m"] < 1e-9  # a complete exact answer is exact
    # drift: 0.2 m over the distance walked up to the jump (or 5 m, if that is more)
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(gt.xyz, axis=0), axis=1))])
    assert m["drift_pct"] == pytest.approx(100 * 0.2 / max(d[300], d[d >= 5.0][0]), rel=1e-9)


def drifting(gt, seed=45):
    """A VO-like estimate: a slow yaw drift and a scale error, so its error grows along the path."""
    from scipy.spatial.transform import Rotation

    k = np.arange(len(gt))
    yaw = np.deg2rad(0.01) * k  # 9 deg over 900 frames
    R_drift = Rotation.from_euler("z", yaw[:, None])
    xyz = R_drift.apply(gt.xyz * 1.02)
    q = (R_drift * Rotation.from_quat(gt.quat_xyzw)).as_quat()
    return Trajectory(gt.t, xyz, q)


def test_a_shorter_final_answer_never_scores_better(gt):
    """finish() answering only its first 120 poses, or none, is scored on every frame (the frames it
    left out with their online estimates): it cannot score better than the full answer."""
    est = drifting(gt)
    statuses = ["tracking"] * len(gt)
    statuses[500:530] = ["lost"] * 30
    full = score_slam(gt, est, est, statuses)
    assert full["ate_rmse_m"] > 0.2 and full["final_filled_frac"] == 0.0 and full["coverage"] == 1.0
    first_120 = Trajectory(est.t[:120], est.xyz[:120], est.quat_xyzw[:120])
    short = score_slam(gt, first_120, est, statuses)
    assert short["ate_rmse_m"] >= full["ate_rmse_m"] - 1e-12
    assert short["coverage"] == pytest.approx(120 / len(gt)) and short["final_filled_frac"] == pytest.approx(780 / len(gt))
    empty = Trajectory(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)))
    for scores in (score_slam(gt, empty, est, statuses), score_slam_of_system(gt, empty, est, statuses, {"left", "depth"})):
        assert scores["ate_rmse_m"] == pytest.approx(full["ate_rmse_m"], rel=1e-12)
        assert scores["coverage"] == 0.0 and scores["final_filled_frac"] == 1.0
        assert scores["tracking_lost_frac"] == pytest.approx(30 / len(gt))


def test_unscorable_run_still_reports_what_the_system_answered(gt):
    """Too short to score (2 frames): accuracy keys are null, but coverage and lost are not."""
    two = Trajectory(gt.t[:2], gt.xyz[:2], gt.quat_xyzw[:2])
    empty = Trajectory(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 4)))
    m = score_slam_of_system(two, empty, two, ["lost", "tracking"], {"left", "depth"})
    assert m["ate_rmse_m"] is None and "unscored_reason" in m
    assert m["tracking_lost_frac"] == 0.5 and m["coverage"] == 0.0 and m["final_filled_frac"] == 1.0


def test_rotation_error_on_a_planar_path_uses_an_orientation_fit():
    """A walk along a corridor: 30 m forward, 2 cm of sideways sway, 8 mm of head bob. The position
    fit's rotation about the walking direction rests on centimetres of spread, so 2 cm of position
    noise tilts it by tenths of a degree; the orientation-fitted error sees only the orientation noise the
    estimate really has (0.1 deg per axis: 0.17 deg RMS)."""
    from scipy.spatial.transform import Rotation

    t = np.arange(900) / 15.0
    xyz = np.stack([0.5 * t, 0.02 * np.sin(2 * np.pi * 1.0 * t), 1.5 + 0.008 * np.sin(2 * np.pi * 2.0 * t)], 1)
    q = Rotation.from_euler("zyx", np.stack([0.05 * np.sin(t), np.zeros_like(t), np.zeros_like(t)], 1)).as_quat()
    corridor = Trajectory(t, xyz, q)
    est = syn.perturb(corridor, seed=48, noise_m=0.02, noise_deg=0.1, T_offset=syn.random_rigid(49))
    m = score_slam(corridor, est, est, None)
    assert 0.1 < m["ate_rot_rotalign_rmse_deg"] < 0.25
    assert m["ate_rot_rmse_deg"] > 2.5 * m["ate_rot_rotalign_rmse_deg"]


def test_only_a_one_camera_system_is_monocular():
    assert is_monocular({"left"}) and is_monocular({"right"})
    for streams in ({"left", "imu"}, {"left", "depth"}, {"left", "right"}, {"left", "right", "imu"}):
        assert not is_monocular(streams), streams


def test_drift_is_none_under_five_metres(gt):
    short = Trajectory(gt.t[:100], gt.xyz[:100], gt.quat_xyzw[:100])  # 100 frames, about 3.3 m
    m = score_slam(short, short, short, None)
    assert m["drift_pct"] is None


def test_unscorable_final_trajectory_raises(gt):
    far = syn.perturb(gt, seed=44, time_shift_s=500.0)
    with pytest.raises(AssociationError):
        score_slam(gt, far, far, None)


def test_navigation_habitat_definitions_one_goal():
    # Shortest path 10 m, walked 12.5 m, stopped 0.3 m from the goal, radius 0.5.
    m = score_navigation([[10.0, 0.0]], [[9.7, 0.0]], [True], [12.5], [10.0], 0.5, collisions=2,
                         plan_ms=[1.0, 2.0, 3.0, 4.0, 5.0])
    assert tuple(m) == NAV_KEYS
    assert m["success"] == 1.0 and m["goals_reached"] == 1 and m["goals_total"] == 1
    assert m["spl"] == pytest.approx(10.0 / 12.5)
    assert m["soft_spl"] == pytest.approx((1 - 0.3 / 10.0) * 10.0 / 12.5)
    assert m["final_dist_to_goal_m"] == pytest.approx(0.3)
    assert m["path_length_m"] == 12.5 and m["shortest_path_m"] == 10.0 and m["collisions"] == 2
    assert m["plan_ms_p95"] == pytest.approx(4.8)
    # Not stopping is failure (Habitat needs STOP), but SoftSPL still counts the progress.
    m = score_navigation([[10.0, 0.0]], [[9.7, 0.0]], [False], [12.5], [10.0], 0.5, collisions=0)
    assert m["success"] == 0.0 and m["spl"] == 0.0 and m["soft_spl"] == pytest.approx(0.97 * 0.8)
    # Stopping outside the radius (geodesic distance given) is failure too.
    m = score_navigation([[10.0, 0.0]], [[9.7, 0.0]], [True], [9.0], [10.0], 0.5, collisions=0,
                         end_dist_to_goal_m=[0.6])
    assert m["success"] == 0.0 and m["soft_spl"] == pytest.approx(0.94)


def test_navigation_multi_goal_with_an_unstarted_leg():
    m = score_navigation(
        goals_xy=[[4.0, 0.0], [4.0, 3.0], [0.0, 3.0]],
        end_xy=[[4.1, 0.0], [4.0, 1.0], [np.nan, np.nan]],
        stopped=[True, False, False],
        path_m=[5.0, 2.0, 0.0],
        shortest_path_m=[4.0, 3.0, 4.0],
        success_radius_m=0.5,
        collisions=0,
    )
    assert m["success"] == 0.0 and m["goals_reached"] == 1 and m["goals_total"] == 3
    assert m["spl"] == pytest.approx((4.0 / 5.0 + 0.0 + 0.0) / 3)
    assert m["soft_spl"] == pytest.approx(((1 - 0.1 / 4.0) * 0.8 + (1 - 2.0 / 3.0) * 1.0 + 0.0) / 3)
    assert m["final_dist_to_goal_m"] == pytest.approx(2.0)
    assert m["path_length_m"] == 7.0 and m["plan_ms_p95"] is None
    assert no_navigation() == {k: None for k in NAV_KEYS}


def test_compute_metrics():
    m = score_compute(wall_s=20.0, sim_s=60.0, render_ms=np.arange(1, 101), slam_ms=[10.0] * 9 + [100.0],
                      slam_cpu_s=30.0, peak_rss=512.0)
    assert tuple(m) == COMPUTE_KEYS
    assert m["rtf"] == 3.0 and m["slam_cpu_s_per_sim_s"] == 0.5 and m["peak_rss_mb"] == 512.0
    assert m["render_ms_p50"] == 50.5 and m["slam_ms_p50"] == 10.0 and m["slam_ms_p95"] == pytest.approx(59.5)
    measured = score_compute(1.0, 1.0, None, None, None)
    assert measured["render_ms_p50"] is None and measured["slam_cpu_s_per_sim_s"] is None
    assert 1.0 < measured["peak_rss_mb"] < 1e5  # MiB: a Python process with numpy is tens of MiB
    assert measured["peak_rss_mb"] <= peak_rss_mb()  # a peak never goes down
    assert percentile([], 50) is None


def test_loop_closure_counts_come_from_the_system_and_are_null_without_them(gt):
    est = exact_in_other_frame(gt)
    with_stats = score_slam_of_system(gt, est, est, None, {"left", "depth"},
                                      {"loop_closures": 3, "loop_closures_rejected": 2, "keyframes": 40})
    assert with_stats["loop_closures"] == 3 and with_stats["loop_closures_rejected"] == 2
    without = score_slam_of_system(gt, est, est, None, {"left", "depth"})
    assert without["loop_closures"] is None and without["loop_closures_rejected"] is None
    assert tuple(without) == SLAM_KEYS
