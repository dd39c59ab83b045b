"""Scoring one episode: arrays in, the slam.*, nav.* and compute.* dicts of metrics.json out.

Pure functions; the episode runner reads its files and writes metrics.json. Trajectories are
T_world_cam of the left camera's optical frame, one pose per frame, times in sim seconds.
"""

from __future__ import annotations

import numpy as np

from harness.metrics import alignment, trajectory
from harness.metrics.association import associate
from harness.metrics.compute import score_compute  # noqa: F401  (part of this module's API)
from harness.metrics.errors import AssociationError, PairingError
from harness.metrics.evaluate import EvalOptions, Poses, evaluate
from harness.metrics.navigation import no_navigation, score_navigation  # noqa: F401
from harness.types import Trajectory

SLAM_KEYS = (
    "ate_rmse_m", "ate_rot_rmse_deg", "ate_rot_rotalign_rmse_deg", "align", "scale", "ate_online_rmse_m",
    "rpe_trans_rmse_m", "rpe_rot_rmse_deg", "rpe_online_trans_rmse_m", "rpe_online_rot_rmse_deg",
    "rpe_delta", "rpe_unit", "drift_pct", "kitti_t_err_pct", "kitti_r_err_deg_per_m",
    "coverage", "final_filled_frac", "tracking_lost_frac", "bad_frames_frac",
    "loop_closures", "loop_closures_rejected", "imu_rejected",
)
# Counts a system reports itself, through an optional `stats` dict attribute (null when it has none).
SYSTEM_STAT_KEYS = ("loop_closures", "loop_closures_rejected", "imu_rejected")  # imu_rejected: slam/vio.py
def fill_final_with_online(gt: Trajectory, est_final: Trajectory, est_online: Trajectory,
                           t_max_diff_s: float) -> tuple[Trajectory, float, float]:
    """The trajectory that is scored as final: one pose per ground-truth frame.

    A frame that finish() answered keeps its final pose; a frame it left out is scored with that frame's
    online estimate (both are in the system's own world frame), so a shorter answer is never a better
    one. Returns (scored trajectory, coverage = frames finish() answered / frames, filled fraction =
    frames taken from the online estimate / frames). Frames with neither answer stay out (and lower
    the scored trajectory's own coverage).
    """
    n = len(gt)
    from_final = _matched_rows(gt.t, est_final, t_max_diff_s)
    from_online = _matched_rows(gt.t, est_online, t_max_diff_s)
    use_online = (from_final < 0) & (from_online >= 0)
    keep = (from_final >= 0) | use_online
    xyz = np.zeros((n, 3))
    quat = np.zeros((n, 4))
    quat[:, 3] = 1.0
    f = from_final >= 0
    xyz[f], quat[f] = est_final.xyz[from_final[f]], est_final.quat_xyzw[from_final[f]]
    xyz[use_online], quat[use_online] = est_online.xyz[from_online[use_online]], \
        est_online.quat_xyzw[from_online[use_online]]
    scored = Trajectory(gt.t[keep], xyz[keep], quat[keep])
    return scored, trajectory.fraction(f), trajectory.fraction(use_online)


def _matched_rows(t_frames: np.ndarray, est: Trajectory, t_max_diff_s: float) -> np.ndarray:
    """For each frame time, the row of `est` matched to it (evo's nearest-time rule), or -1."""
    rows = np.full(len(t_frames), -1, dtype=np.intp)
    if len(est) == 0 or len(t_frames) == 0:
        return rows
    try:
        i_frame, i_est = associate(t_frames, est.t, t_max_diff_s)
    except AssociationError:
        return rows
    rows[i_frame] = i_est
    return rows


# Long (66 lines, a third docstring): every slam.* key assembled in one place, so a new metric is one line.
def score_slam(
    gt: Trajectory,
    est_final: Trajectory,
    est_online: Trajectory,
    statuses: list[str] | None,
    monocular: bool = False,
    rpe_delta: float = 1.0,
    rpe_unit: str = "m",
    t_max_diff_s: float = 0.01,
    kitti_lengths_m: tuple[float, ...] = trajectory.DEFAULT_KITTI_LENGTHS_M,
    drift_min_distance_m: float = 5.0,
    bad_window_s: float = 1.0,
    bad_trans_m: float = 0.10,
    bad_rot_deg: float = 5.0,
) -> dict:
    """The slam.* metrics of metrics.json (keys SLAM_KEYS, without the "slam." prefix).

    gt: ground truth, one pose per frame. est_final: slam.finish()'s trajectory; est_online: the
    per-frame on_frame estimates that navigation used; statuses: the per-frame status strings
    ("tracking" | "lost" | "relocalized"), or None if not recorded.
    monocular: align Sim3 (scale free) instead of SE3; the online estimate is then scaled by the final
    alignment's scale before it is aligned at its first pose.
    Defaults, for a camera walking at about 0.5 m/s at 15 Hz: RPE over 1 m of path (about 30 frames,
    so a frame-rate change does not change the metric; evo's 1-frame default mostly measures noise);
    matching within 0.01 s (poses share the frame stamps); KITTI segments 2, 4, 8, 16 m; drift once
    5 m walked; a frame is bad when its 1 s online RPE exceeds 10 cm or 5 deg (frames of the first
    second, which have no pair, are not counted either way).
    Raises ScoringError subclasses when the final trajectory cannot be scored (e.g. < 3 matches).
    """
    ref = Poses.from_trajectory(gt)
    align = "sim3" if monocular else "se3"
    scored_final, coverage, filled = fill_final_with_online(gt, est_final, est_online, t_max_diff_s)
    final = evaluate(
        ref,
        Poses.from_trajectory(scored_final),
        EvalOptions(align=align, t_max_diff_s=t_max_diff_s, rpe_delta=rpe_delta, rpe_unit=rpe_unit,
                    kitti_lengths_m=tuple(kitti_lengths_m), drift_min_distance_m=drift_min_distance_m),
    )
    online = _score_online(ref, Poses.from_trajectory(est_online), final.similarity.scale if monocular else 1.0,
                           t_max_diff_s, drift_min_distance_m, bad_window_s, bad_trans_m, bad_rot_deg,
                           rpe_delta, rpe_unit)
    rot_aligned = trajectory.ape_rotation_deg(final.ref.R, alignment.rotation_fit(final.ref.R, final.est_aligned.R)
                                              @ final.est_aligned.R)
    return {
        "ate_rmse_m": float(np.sqrt(np.mean(final.ate_m**2))),
        "ate_rot_rmse_deg": float(np.sqrt(np.mean(final.ate_rot_deg**2))),
        "ate_rot_rotalign_rmse_deg": _rms(rot_aligned),
        "align": align,
        "scale": float(final.similarity.scale),
        "ate_online_rmse_m": online["ate_online_rmse_m"],
        "rpe_trans_rmse_m": float(np.sqrt(np.mean(final.rpe_trans_m**2))),
        "rpe_rot_rmse_deg": float(np.sqrt(np.mean(final.rpe_rot_deg**2))),
        "rpe_online_trans_rmse_m": online["rpe_online_trans_rmse_m"],
        "rpe_online_rot_rmse_deg": online["rpe_online_rot_rmse_deg"],
        "rpe_delta": float(rpe_delta),
        "rpe_unit": rpe_unit,
        "drift_pct": online["drift_pct"],
        "kitti_t_err_pct": final.kitti_t_err_pct,
        "kitti_r_err_deg_per_m": final.kitti_r_err_deg_per_m,
        "coverage": coverage,
        "final_filled_frac": filled,
        "tracking_lost_frac": lost_fraction(statuses),
        "bad_frames_frac": online["bad_frames_frac"],
        "loop_closures": None,  # the system's own counts: score_slam_of_system reads them
        "loop_closures_rejected": None,
        "imu_rejected": None,
    }


def _score_online(ref: Poses, online: Poses, scale: float, t_max_diff_s: float, drift_min_m: float,
                  window_s: float, bad_trans_m: float, bad_rot_deg: float, rpe_delta: float,
                  rpe_unit: str) -> dict:
    """ATE, RPE, drift and bad-frame share of the online estimate, aligned at its first matched pose."""
    keys = ("ate_online_rmse_m", "rpe_online_trans_rmse_m", "rpe_online_rot_rmse_deg", "drift_pct",
            "bad_frames_frac")
    try:
        i_ref, i_est = associate(ref.t, online.t, t_max_diff_s)
    except AssociationError:
        return dict.fromkeys(keys)
    r, e = ref.take(i_ref), online.take(i_est)
    p_e = e.p * scale
    start = alignment.origin(r.R[0], r.p[0], e.R[0], p_e[0])
    R_al, p_al = start.apply(e.R, p_e)
    ate = trajectory.ape_translation(r.p, p_al)
    rpe_t = rpe_r = None
    try:
        pi, pj = trajectory.rpe_pairs(p_al, rpe_delta, rpe_unit)
        t_err, r_err = trajectory.relative_errors(r.R, r.p, R_al, p_al, pi, pj)
        rpe_t, rpe_r = _rms(t_err), _rms(r_err)
    except PairingError:  # the online path is shorter than one RPE step: nothing to pair
        pass
    i, j = trajectory.pairs_by_time(r.t, window_s)
    bad = None
    if len(i):
        t_err, r_err = trajectory.relative_errors(r.R, r.p, R_al, p_al, i, j)
        bad = trajectory.fraction((t_err > bad_trans_m) | (r_err > bad_rot_deg))
    return dict(zip(keys, (_rms(ate), rpe_t, rpe_r, trajectory.drift_pct(r.p, p_al, drift_min_m), bad)))


def lost_fraction(statuses) -> float | None:
    """Frames reported lost / frames, or None when no statuses were recorded."""
    if statuses is None:
        return None
    return trajectory.fraction(np.array([str(getattr(s, "value", s)) == "lost" for s in statuses]))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def is_monocular(system_streams) -> bool:
    """Scored with Sim3 only if the system takes the images of one camera and nothing else: a system
    that also takes IMU, depth or the second camera has metric scale and is scored SE3."""
    return frozenset(system_streams) in (frozenset({"left"}), frozenset({"right"}))


def score_slam_of_system(gt: Trajectory, est_final: Trajectory, est_online: Trajectory, statuses,
                         system_streams, system_stats: dict | None = None) -> dict:
    """score_slam for a system that consumed `system_streams` (Sim3 alignment for monocular ones), or,
    when the run cannot be scored (too short, say), every accuracy key null and `unscored_reason` set;
    coverage, the filled fraction and the lost fraction are reported either way. system_stats: the
    system's own `stats` dict, if it has one: loop closures accepted and rejected are read from it."""
    from harness.metrics.errors import ScoringError

    try:
        scores = score_slam(gt, est_final, est_online, statuses, monocular=is_monocular(system_streams))
    except ScoringError as exc:
        scores = {k: None for k in SLAM_KEYS}
        scores["unscored_reason"] = str(exc)
        if len(gt):
            _, scores["coverage"], scores["final_filled_frac"] = fill_final_with_online(gt, est_final, est_online, 0.01)
        scores["tracking_lost_frac"] = lost_fraction(statuses)
    for key in SYSTEM_STAT_KEYS:
        value = (system_stats or {}).get(key)
        scores[key] = None if value is None else int(value)
    return scores
