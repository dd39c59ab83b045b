"""Navigation metrics with Habitat's definitions (habitat-lab `Success`, `SPL`, `SoftSPL`).

Per goal (one leg of a multi-goal episode), with l the shortest (geodesic) path length from where the
leg started to the goal, p the length of the path walked on the leg and d the (geodesic) distance to
the goal when the leg ended:
  success   = 1 if the navigator called stop and d < radius, else 0       (Habitat: strict <)
  SPL       = success * l / max(p, l)
  SoftSPL   = max(0, 1 - d / l) * l / max(p, l)                          (no stop needed)
An episode's success is 1 only if every goal succeeded; its SPL and SoftSPL are the means over goals
(for one goal, exactly Habitat's per-episode values). Metres throughout.
"""

from __future__ import annotations

import numpy as np


def path_length_m(path_xy: np.ndarray) -> float:
    """Length of a walked path, (M,2) or (M,3) positions in metres: sum of straight steps."""
    path = np.asarray(path_xy, dtype=np.float64)
    if len(path) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))


def leg_metrics(stopped: bool, dist_to_goal_m: float, path_m: float, shortest_m: float,
                success_radius_m: float) -> tuple[float, float, float]:
    """(success, SPL, SoftSPL) of one goal, Habitat's formulas (see the module docstring)."""
    if not shortest_m > 0:
        raise ValueError(f"shortest path to a goal must be > 0 m (got {shortest_m}): a goal at the start has no SPL")
    if path_m < 0 or dist_to_goal_m < 0:
        raise ValueError(f"path length and distance to goal must be >= 0 m, got {path_m}, {dist_to_goal_m}")
    efficiency = shortest_m / max(path_m, shortest_m)
    success = 1.0 if (stopped and dist_to_goal_m < success_radius_m) else 0.0
    soft_success = max(0.0, 1.0 - dist_to_goal_m / shortest_m)
    return success, success * efficiency, soft_success * efficiency


# Long (63 lines, most of it the docstring and the key list): one dict of nav.* keys built in one place.
def score_navigation(
    goals_xy: np.ndarray,
    end_xy: np.ndarray,
    stopped: np.ndarray,
    path_m: np.ndarray,
    shortest_path_m: np.ndarray,
    success_radius_m: float,
    collisions: int,
    plan_ms: np.ndarray | None = None,
    end_dist_to_goal_m: np.ndarray | None = None,
) -> dict:
    """The nav.* metrics of metrics.json for an episode of K goals, in order.

    goals_xy (K,2): goals in the start frame, m. end_xy (K,2): where the robot was when each leg ended
    (it stopped, or the episode ended); a NaN row for a leg never started (scored as a failure with
    nothing walked). stopped (K,): whether the navigator called stop on that leg. path_m (K,): length
    walked on each leg, m (see path_length_m). shortest_path_m (K,): geodesic shortest path from the
    leg's start to its goal, m. end_dist_to_goal_m (K,), optional: geodesic distances at the end of
    each leg; by default the straight-line distance from end_xy to the goal.
    collisions: contacts counted by the episode. plan_ms: planning times, ms (p95 reported).
    Returns JSON-ready Python types: success, spl, soft_spl, goals_reached, goals_total,
    path_length_m, shortest_path_m, final_dist_to_goal_m, collisions, plan_ms_p95.
    """
    goals = np.asarray(goals_xy, dtype=np.float64).reshape(-1, 2)
    end = np.asarray(end_xy, dtype=np.float64).reshape(-1, 2)
    k = len(goals)
    stopped = np.asarray(stopped, dtype=bool).reshape(-1)
    path = np.asarray(path_m, dtype=np.float64).reshape(-1)
    shortest = np.asarray(shortest_path_m, dtype=np.float64).reshape(-1)
    if k == 0:
        raise ValueError("an episode with navigation needs at least one goal")
    for name, arr in (("end_xy", end), ("stopped", stopped), ("path_m", path), ("shortest_path_m", shortest)):
        if len(arr) != k:
            raise ValueError(f"{name} has {len(arr)} entries for {k} goals")
    started = np.all(np.isfinite(end), axis=1)
    if end_dist_to_goal_m is None:
        dist = np.linalg.norm(end - goals, axis=1)
    else:
        dist = np.asarray(end_dist_to_goal_m, dtype=np.float64).reshape(-1)
        if len(dist) != k:
            raise ValueError(f"end_dist_to_goal_m has {len(dist)} entries for {k} goals")
    succ, spl, soft = np.zeros(k), np.zeros(k), np.zeros(k)
    for g in range(k):
        if started[g]:
            succ[g], spl[g], soft[g] = leg_metrics(bool(stopped[g]), float(dist[g]), float(path[g]),
                                                   float(shortest[g]), success_radius_m)
        elif not shortest[g] > 0:
            raise ValueError(f"shortest path to goal {g} must be > 0 m, got {shortest[g]}")
    last = int(np.nonzero(started)[0][-1]) if np.any(started) else None
    from harness.metrics.compute import percentile

    return {
        "success": float(np.all(succ == 1.0)),
        "spl": float(np.mean(spl)),
        "soft_spl": float(np.mean(soft)),
        "goals_reached": int(np.sum(succ)),
        "goals_total": int(k),
        "path_length_m": float(np.sum(path[started])),
        "shortest_path_m": float(np.sum(shortest)),
        "final_dist_to_goal_m": float(dist[last]) if last is not None else None,
        "collisions": int(collisions),
        "plan_ms_p95": percentile(plan_ms, 95.0),
    }


NAV_KEYS = ("success", "spl", "soft_spl", "goals_reached", "goals_total", "path_length_m",
            "shortest_path_m", "final_dist_to_goal_m", "collisions", "plan_ms_p95")


def no_navigation() -> dict:
    """nav.* for runs without a navigator to score (`--nav tour`): every key, all None."""
    return {k: None for k in NAV_KEYS}
