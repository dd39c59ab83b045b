"""Metrics evo lacks (posyaw, KITTI segments, drift) against answers worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from harness.metrics import alignment, synthetic as syn, trajectory
from harness.metrics.errors import AlignmentError, AssociationError, PairingError
from harness.metrics.evaluate import EvalOptions, Poses, evaluate
from harness.metrics.so3 import exp_so3, matrix_to_quat_xyzw, quat_xyzw_to_matrix, rot_z, rotation_angle
from harness.types import Trajectory


def straight_line(n: int, step_m: float = 0.25) -> Poses:
    """Poses along +x, step_m apart (exact binary fractions), identity rotations, 1 s apart."""
    p = np.column_stack([np.arange(n) * step_m, np.zeros(n), np.zeros(n)])
    return Poses(np.arange(n, dtype=float), np.tile(np.eye(3), (n, 1, 1)), p)


def test_so3_round_trip_and_angle():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(200, 3))
    v[:5] = [[np.pi, 0, 0], [0, np.pi - 1e-9, 0], [1e-9, 0, 0], [0, 0, 0], [0, 0, -3.0]]
    R = exp_so3(v)
    q = matrix_to_quat_xyzw(R)
    np.testing.assert_allclose(quat_xyzw_to_matrix(q), R, atol=1e-14)
    angle = np.linalg.norm(v, axis=1)
    angle = np.where(angle > np.pi, 2 * np.pi - angle, angle)
    np.testing.assert_allclose(rotation_angle(R), angle, rtol=1e-9, atol=1e-15)


def test_posyaw_recovers_a_known_yaw_and_translation():
    gt = syn.walk(600, seed=5)
    yaw, t = np.deg2rad(37.0), np.array([3.0, -2.0, 0.5])
    R_off = rot_z(yaw)
    est = syn.perturb(gt, seed=6, noise_m=0.0, noise_deg=0.0, T_offset=(R_off, t))
    res = evaluate(Poses.from_trajectory(gt), Poses.from_trajectory(est), EvalOptions(align="posyaw"))
    # The alignment undoes the offset: R_a = Rz(-37 deg), t_a = -R_a t.
    np.testing.assert_allclose(res.similarity.R, rot_z(-yaw), atol=1e-12)
    np.testing.assert_allclose(res.similarity.t, -rot_z(-yaw) @ t, atol=1e-10)
    assert res.similarity.scale == 1.0
    assert res.summary()["ate"]["max"] < 1e-10
    assert res.summary()["ate_rot_deg"]["max"] < 1e-9


def test_posyaw_leaves_roll_and_pitch_errors_that_se3_removes():
    gt = syn.walk(600, seed=7)
    tilt = exp_so3(np.array([[np.deg2rad(5.0), 0.0, 0.0]]))[0]  # a 5 deg roll of the estimate's world
    est = syn.perturb(gt, seed=8, noise_m=0.0, noise_deg=0.0, T_offset=(tilt @ rot_z(1.0), np.zeros(3)))
    ref_p, est_p = Poses.from_trajectory(gt), Poses.from_trajectory(est)
    se3 = evaluate(ref_p, est_p, EvalOptions(align="se3")).summary()
    py = evaluate(ref_p, est_p, EvalOptions(align="posyaw")).summary()
    assert se3["ate_rot_deg"]["max"] < 1e-9
    # posyaw cannot undo the roll: every pose keeps at least the 5 deg (a yaw on top of a roll
    # only adds), and about exactly that since the fitted yaw is right to a few 1e-5 rad
    assert py["ate_rot_deg"]["min"] >= 5.0 - 1e-9
    assert py["ate_rot_deg"]["max"] == pytest.approx(5.0, abs=0.01)
    assert py["ate"]["rmse"] > 0.01 > se3["ate"]["rmse"]


@pytest.mark.parametrize("length,expected_factor", [(2.0, 2.25 / 2.0), (4.0, 4.25 / 4.0)])
def test_kitti_translation_error_of_a_constant_scale_drift(length, expected_factor):
    # Estimate travels (1 + eps) metres per metre: over a segment of L (which ends at the first pose
    # more than L along, L + 0.25 m here) the error is eps (L + 0.25) m.
    gt = straight_line(200)
    eps = 0.03
    est = Poses(gt.t, gt.R, gt.p * (1 + eps))
    t_err, r_err = trajectory.kitti_segment_errors(gt.R, gt.p, est.R, est.p, (length,))
    assert t_err == pytest.approx(100 * eps * expected_factor, rel=1e-12)
    assert r_err == pytest.approx(0.0, abs=1e-12)


def test_kitti_rotation_error_of_a_constant_yaw_drift():
    # Heading drifts alpha per frame: a 2 m segment spans 9 frames (2.25 m), so 9 alpha over 2 m.
    gt = straight_line(200)
    alpha = np.deg2rad(0.2)
    est = Poses(gt.t, rot_z(alpha * np.arange(200)), gt.p)
    _, r_err = trajectory.kitti_segment_errors(gt.R, gt.p, est.R, est.p, (2.0,))
    assert r_err == pytest.approx(np.rad2deg(9 * alpha) / 2.0, rel=1e-10)


def test_kitti_segments_none_when_path_too_short():
    gt = straight_line(8)  # 1.75 m of path
    assert trajectory.kitti_segment_errors(gt.R, gt.p, gt.R, gt.p, (2.0,)) == (None, None)


def test_drift_of_an_error_growing_with_distance():
    # Error = 3 cm per metre walked, sideways: drift is 3 % from the first pose on.
    gt = syn.walk(900, seed=9)
    p = gt.xyz
    d = trajectory.path_distances(p)
    est_p = p + 0.03 * d[:, None] * np.array([0.0, 0.0, 1.0])
    assert trajectory.drift_pct(p, est_p) == pytest.approx(3.0, rel=1e-12)
    assert trajectory.drift_pct(p[:20], est_p[:20]) is None  # under 5 m walked


def test_rpe_pairs_in_frames_and_metres_by_hand():
    line = straight_line(11, step_m=0.25).p
    i, j = trajectory.rpe_pairs(line, 3, "frames")
    assert list(zip(i, j)) == [(0, 3), (3, 6), (6, 9)]
    i, j = trajectory.rpe_pairs(line, 3, "frames", all_pairs=True)
    assert list(zip(i, j)) == [(k, k + 3) for k in range(8)]
    i, j = trajectory.rpe_pairs(line, 1.0, "m")  # a cut every 4 steps of 0.25 m
    assert list(zip(i, j)) == [(0, 4), (4, 8)]
    with pytest.raises(PairingError, match="no pose pairs"):  # nearest is 0.5 m, outside 10 % of 0.6
        trajectory.rpe_pairs(line, 0.6, "m", all_pairs=True)


def test_association_rule_by_hand():
    from harness.metrics.association import associate

    t_ref = np.array([0.0, 1.0, 2.0, 3.0])
    t_est = np.array([0.004, 1.5, 2.006, 2.995, 9.0])
    i_ref, i_est = associate(t_ref, t_est, 0.01)
    # ref is shorter: each ref pose takes its nearest est stamp within 10 ms
    assert list(zip(i_ref, i_est)) == [(0, 0), (2, 2), (3, 3)]
    i_ref, i_est = associate(t_ref, t_est, 0.01, offset_s=-0.5)
    assert list(zip(i_ref, i_est)) == [(1, 1)]
    with pytest.raises(AssociationError, match="4 poses over"):
        associate(t_ref, t_est + 100.0, 0.01)


def test_umeyama_rejects_collinear_and_coincident_points():
    line = straight_line(50).p
    with pytest.raises(AlignmentError, match="collinear"):
        alignment.umeyama(line, line, with_scale=True)
    with pytest.raises(AlignmentError, match="coincide"):
        alignment.umeyama(np.ones((10, 3)), np.ones((10, 3)), with_scale=False)


def test_sim3_recovers_a_known_similarity():
    gt = syn.walk(500, seed=10)
    R_off, t_off = syn.random_rigid(11)
    est = syn.perturb(gt, seed=12, noise_m=0.0, noise_deg=0.0, T_offset=(R_off, t_off), scale=0.25)
    res = evaluate(Poses.from_trajectory(gt), Poses.from_trajectory(est), EvalOptions(align="sim3"))
    assert res.similarity.scale == pytest.approx(4.0, rel=1e-12)
    np.testing.assert_allclose(res.similarity.R, R_off.T, atol=1e-12)
    assert res.summary()["ate"]["max"] < 1e-10


def test_trajectory_quaternion_convention_matches_types():
    # harness.types.Trajectory.matrices() (scipy) and our numpy conversion agree.
    gt = syn.walk(50, seed=13)
    np.testing.assert_allclose(quat_xyzw_to_matrix(gt.quat_xyzw), gt.matrices()[:, :3, :3], atol=1e-14)
    back = Trajectory.from_matrices(gt.t, gt.matrices())
    np.testing.assert_allclose(np.abs(np.sum(back.quat_xyzw * gt.quat_xyzw, axis=1)), 1.0, atol=1e-14)
