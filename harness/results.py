"""metrics.json, assembled in one place from typed parts: what episodes, replays, error episodes and
the CLI table all use. A new metric is added here (or in the harness/metrics/ function whose dict a part
takes), nowhere else.

Parts: status, versions, episode (who ran what), slam (harness.metrics.episode.score_slam_of_system),
nav (the task's), robot (the walk), compute (timings; compute.slam_finish_s from the SLAM driver).
"""

from __future__ import annotations

from dataclasses import dataclass

from harness.driver import SlamDriver
from harness.types import Trajectory


@dataclass(frozen=True)
class EpisodeInfo:
    """episode.* of metrics.json: which episode, and who drove it (oracle_* label the tables)."""

    id: str
    scene: str
    seed: int
    robot: str
    slam: str
    nav: str
    duration_s: float
    oracle_slam: bool
    oracle_nav: bool
    frames: int

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def slam_part(driver: SlamDriver, gt: Trajectory, final: Trajectory) -> dict:
    """slam.* of a driven system: its final and online trajectories against gt (null accuracy keys and
    `unscored_reason` when the run cannot be scored)."""
    from harness.metrics.episode import score_slam_of_system

    return score_slam_of_system(gt, final, driver.online(), driver.statuses, driver.streams, driver.stats)


def compute_part(wall_s: float, sim_s: float, render_ms: list[float] | None, driver: SlamDriver) -> dict:
    """compute.* of metrics.json: harness.metrics.compute.score_compute plus slam_finish_s (wall
    seconds of finish(): loop closure and global optimization at the end)."""
    from harness.metrics.compute import score_compute

    out = score_compute(wall_s=wall_s, sim_s=sim_s, render_ms=render_ms, slam_ms=driver.slam_ms,
                        slam_cpu_s=driver.cpu_s)
    out["slam_finish_s"] = driver.finish_s
    return out


def episode_result(status: str, versions: dict, episode: EpisodeInfo, episode_extra: dict, slam: dict,
                   nav: dict, robot: dict, compute: dict) -> dict:
    """metrics.json of a simulated episode. episode_extra: the task's own episode.* keys
    (tour_length_m, goals)."""
    return {"status": status, "versions": versions, "episode": {**episode.to_dict(), **episode_extra},
            "slam": slam, "nav": nav, "robot": robot, "compute": compute}


def replay_result(source: dict, slam_name: str, oracle_slam: bool, replay: dict, slam: dict, nav: dict,
                  compute: dict) -> dict:
    """metrics.json of a replay: the recorded episode's versions, episode.* and robot.* (source: its
    metrics.json, {} when it has none) with the replayed system's slam.* and compute.*; replay: where
    the samples came from."""
    episode = dict(source.get("episode", {}))
    episode.update({"slam": slam_name, "oracle_slam": oracle_slam, "frames": replay.pop("frames")})
    return {"status": "ok", "versions": source.get("versions"), "episode": episode, "replay": replay,
            "slam": slam, "nav": nav, "robot": source.get("robot") or {}, "compute": compute}


def error_result(exc: BaseException, episode: dict | None = None, robot: dict | None = None,
                 replay: dict | None = None) -> dict:
    """metrics.json of a run that crashed: status error, the error in one line, and what is known."""
    out: dict = {"status": "error", "error": f"{type(exc).__name__}: {exc}"}
    for key, part in (("episode", episode), ("replay", replay), ("robot", robot)):
        if part is not None:
            out[key] = part
    return out


# The CLI table: accuracy never stands alone; coverage, filled, lost and bad-frame shares sit beside it.
TABLE_ROWS = (
    "slam.ate_rmse_m", "slam.ate_rot_rotalign_rmse_deg", "slam.ate_online_rmse_m", "slam.rpe_trans_rmse_m",
    "slam.rpe_rot_rmse_deg", "slam.rpe_online_trans_rmse_m", "slam.drift_pct", "slam.coverage",
    "slam.final_filled_frac", "slam.tracking_lost_frac", "slam.bad_frames_frac",
    "nav.success", "nav.spl", "nav.soft_spl", "nav.goals_reached",
    "robot.falls", "robot.collisions", "robot.support_check", "robot.joint_torque_max_nm",
    "robot.torque_saturation_frac", "robot.distance_m", "robot.step_freq_hz", "robot.head_vert_acc_p95_g",
    "episode.duration_s", "compute.wall_s", "compute.rtf", "compute.slam_finish_s", "compute.peak_rss_mb",
)
NAV_ROWS_ONLY_WHEN_SCORED = ("nav.success", "nav.spl", "nav.soft_spl", "nav.goals_reached")


def table_rows(metrics: dict) -> list[tuple[str, object]]:
    """(dotted name, value) rows of the CLI table; nav rows only when navigation was scored."""
    scored_nav = (metrics.get("nav") or {}).get("goals_total") is not None
    rows = []
    for name in TABLE_ROWS:
        if name in NAV_ROWS_ONLY_WHEN_SCORED and not scored_nav:
            continue
        block, key = name.split(".", 1)
        rows.append((name, (metrics.get(block) or {}).get(key)))
    return rows


def labels(metrics: dict) -> tuple[str, str]:
    """('slam name', 'nav name'), each with ' (oracle)' when it ran on ground truth."""
    ep = metrics.get("episode", {})
    return (ep.get("slam", "?") + (" (oracle)" if ep.get("oracle_slam") else ""),
            ep.get("nav", "?") + (" (oracle)" if ep.get("oracle_nav") else ""))
