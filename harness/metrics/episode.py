"""Scoring one episode: arrays in, the slam.*, nav.* and compute.* dicts of metrics.json out.

Pure functions; the episode runner reads its files and writes metrics.json. Trajectories are
T_world_cam of the left camera's optical frame, one pose per frame, times in sim seconds.
"""

from __future__ import annotations

import numpy as np

from harness.metrics import alignment, trajectory
from harness.metrics.association import associate
from harness.metrics.compute import score_compute  # noqa: F401  (part of this module's API)
from harness.metrics.errors import AssociationError
from harness.metrics.evaluate import EvalOptions, Poses, evaluate
from harness.metrics.navigation import no_navigation, score_navigation  # noqa: F401
from harness.types import Trajectory

SLAM_KEYS = (
    "ate_rmse_m", "ate_rot_rmse_deg", "align", "scale", "ate_online_rmse_m", "rpe_trans_rmse_m",
    "rpe_rot_rmse_deg", "rpe_delta", "rpe_unit", "drift_pct", "kitti_t_err_pct", "kitti_r_err_deg_per_m",
    "coverage", "tracking_lost_frac", "bad_frames_frac",
)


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
    final = evaluate(
        ref,
        Poses.from_trajectory(est_final),
        EvalOptions(align=align, t_max_diff_s=t_max_diff_s, rpe_delta=rpe_delta, rpe_unit=rpe_unit,
                    kitti_lengths_m=tuple(kitti_lengths_m), drift_min_distance_m=drift_min_distance_m),
    )
    online = _score_online(ref, Poses.from_trajectory(est_online), final.similarity.scale if monocular else 1.0,
                           t_max_diff_s, drift_min_distance_m, bad_window_s, bad_trans_m, bad_rot_deg)
    lost = None
    if statuses is not None:
        lost = trajectory.fraction(np.array([str(getattr(s, "value", s)) == "lost" for s in statuses]))
    return {
        "ate_rmse_m": float(np.sqrt(np.mean(final.ate_m**2))),
        "ate_rot_rmse_deg": float(np.sqrt(np.mean(final.ate_rot_deg**2))),
        "align": align,
        "scale": float(final.similarity.scale),
        "ate_online_rmse_m": online["ate_online_rmse_m"],
        "rpe_trans_rmse_m": float(np.sqrt(np.mean(final.rpe_trans_m**2))),
        "rpe_rot_rmse_deg": float(np.sqrt(np.mean(final.rpe_rot_deg**2))),
        "rpe_delta": float(rpe_delta),
        "rpe_unit": rpe_unit,
        "drift_pct": online["drift_pct"],
        "kitti_t_err_pct": final.kitti_t_err_pct,
        "kitti_r_err_deg_per_m": final.kitti_r_err_deg_per_m,
        "coverage": float(final.coverage),
        "tracking_lost_frac": lost,
        "bad_frames_frac": online["bad_frames_frac"],
    }


def _score_online(ref: Poses, online: Poses, scale: float, t_max_diff_s: float, drift_min_m: float,
                  window_s: float, bad_trans_m: float, bad_rot_deg: float) -> dict:
    """ATE, drift and bad-frame share of the online estimate, aligned at its first matched pose."""
    try:
        i_ref, i_est = associate(ref.t, online.t, t_max_diff_s)
    except AssociationError:
        return {"ate_online_rmse_m": None, "drift_pct": None, "bad_frames_frac": None}
    r, e = ref.take(i_ref), online.take(i_est)
    p_e = e.p * scale
    start = alignment.origin(r.R[0], r.p[0], e.R[0], p_e[0])
    R_al, p_al = start.apply(e.R, p_e)
    ate = trajectory.ape_translation(r.p, p_al)
    i, j = trajectory.pairs_by_time(r.t, window_s)
    bad = None
    if len(i):
        t_err, r_err = trajectory.relative_errors(r.R, r.p, R_al, p_al, i, j)
        bad = trajectory.fraction((t_err > bad_trans_m) | (r_err > bad_rot_deg))
    return {
        "ate_online_rmse_m": float(np.sqrt(np.mean(ate**2))),
        "drift_pct": trajectory.drift_pct(r.p, p_al, drift_min_m),
        "bad_frames_frac": bad,
    }


def score_slam_of_system(gt: Trajectory, est_final: Trajectory, est_online: Trajectory, statuses,
                         system_streams) -> dict:
    """score_slam for a system that consumed `system_streams` (Sim3 alignment for monocular ones), or,
    when the run cannot be scored (too short, say), every SLAM key null and `unscored_reason` set."""
    from harness.metrics.errors import ScoringError

    streams = frozenset(system_streams)
    monocular = bool(streams & {"left"}) and not streams & {"depth", "right"}
    try:
        return score_slam(gt, est_final, est_online, statuses, monocular=monocular)
    except ScoringError as exc:
        scores = {k: None for k in SLAM_KEYS}
        scores["unscored_reason"] = str(exc)
        return scores

