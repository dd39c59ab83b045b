"""The point-goal task (`--nav NAME --goals K` for any navigator but the tour follower).

K goals relative to the start, sampled from the episode seed on the scene's free-space map: each at
least MIN_GOAL_GEODESIC_M (geodesic) from the one before it (the start for the first) with geodesic /
Euclidean >= MIN_GEODESIC_RATIO (no goal in plain sight down a corridor: a plan is needed). Legs run in
order: leg i begins where the robot stands when leg i-1 ends, with begin_goal(i); it ends when the
navigator says stop or its budget runs out, budget = BUDGET_FACTOR x shortest path / BUDGET_SPEED_MPS +
BUDGET_SLACK_S. The episode ends after the last leg (status ok; the scores say how it went).

Scoring (harness/metrics/navigation.py, Habitat's success / SPL / SoftSPL): geodesic distances on the
free-space map inflated by the robot's radius only; the path walked on a leg is the true base path at
the navigation rate, smoothed over about one stride (the trunk's sway is not distance walked).
"""

from __future__ import annotations

import numpy as np

from harness.metrics.navigation import score_navigation
from harness.tasks import Decision, to_start_frame, to_world_frame
from harness.types import NavTask, WalkCommand

ROBOT_RADIUS_M = 0.30  # the torso's bounding radius, 0.29 m (robots/scan.py): the widest part of the robot
GOAL_MARGIN_M = 0.10  # goals keep this much more room than the robot needs (not pinned to a wall)
MIN_GOAL_GEODESIC_M = 3.0
MIN_GEODESIC_RATIO = 1.1
BUDGET_FACTOR = 3.0
BUDGET_SPEED_MPS = 0.4
BUDGET_SLACK_S = 20.0
SNAP_M = 0.5  # an end point off the inflated map (brushing a wall) is scored from the nearest cell this close


def leg_budget_s(shortest_m: float) -> float:
    """Sim seconds a leg may take: 3 x its shortest path at 0.4 m/s, plus 20 s."""
    return BUDGET_FACTOR * shortest_m / BUDGET_SPEED_MPS + BUDGET_SLACK_S


def sample_goals(fm, start_xy, k: int, rng: np.random.Generator) -> np.ndarray:
    """(k, 2) world goals (see the module docstring); ValueError naming the goal the scene cannot hold."""
    if k < 1:
        raise ValueError(f"--goals must be >= 1, got {k}")
    reach = fm.reachable_mask(start_xy, ROBOT_RADIUS_M)
    pool = np.argwhere(reach & (fm.clearance_map() >= ROBOT_RADIUS_M + GOAL_MARGIN_M))
    pool_xy = fm.cell_to_world(pool)
    here, goals = np.asarray(start_xy, dtype=np.float64)[:2], []
    for g in range(k):
        geo = fm.distance_field(here, ROBOT_RADIUS_M)[pool[:, 0], pool[:, 1]]
        euclid = np.maximum(np.linalg.norm(pool_xy - here, axis=1), 1e-9)
        ok = np.flatnonzero(np.isfinite(geo) & (geo >= MIN_GOAL_GEODESIC_M) & (geo / euclid >= MIN_GEODESIC_RATIO))
        if len(ok) == 0:
            raise ValueError(f"goal {g}: no free cell {MIN_GOAL_GEODESIC_M:g} m (geodesic) from {here.round(2)} "
                             f"with geodesic/Euclidean >= {MIN_GEODESIC_RATIO:g} in this scene")
        here = pool_xy[ok[int(rng.integers(len(ok)))]]
        goals.append(here)
    return np.array(goals)


def geodesic_m(fm, a_xy, b_xy) -> float:
    """Geodesic distance (m) from a to b on the map inflated by the robot radius: the grid's shortest
    path, string-pulled (the 8-connected grid alone overstates a diagonal by up to 8 %, which a walker
    cutting corners beats: SPL 1 for a walk longer than the true shortest path). An end off the
    inflated map (brushing a wall) is joined to the nearest traversable cell within SNAP_M by a
    straight step; inf beyond that or when b is unreachable."""
    trav = fm.traversable(ROBOT_RADIUS_M)
    ends, gaps = [], 0.0
    for p in (a_xy, b_xy):
        snapped, gap = _snap(fm, trav, np.asarray(p, dtype=float))
        if snapped is None:
            return float("inf")
        ends.append(snapped)
        gaps += gap
    path = fm.shortest_path(ends[0], ends[1], ROBOT_RADIUS_M)
    return float("inf") if path is None else gaps + _pulled_length(fm, trav, path)


def scored_shortest_m(fm, a_xy, b_xy) -> float:
    """The leg's shortest path (m) for its budget and SPL: the geodesic, or the straight line where the
    goal cannot be reached on the map at all (never for a sampled goal; a goal put inside an obstacle),
    so that such a leg still has a finite budget and scores as a failure, not as NaN."""
    geo = geodesic_m(fm, a_xy, b_xy)
    return geo if np.isfinite(geo) else float(np.linalg.norm(np.asarray(b_xy, float)[:2] - np.asarray(a_xy, float)[:2]))


def _snap(fm, trav: np.ndarray, p: np.ndarray) -> tuple[np.ndarray | None, float]:
    """(p, 0) when p's cell is traversable, else (the nearest traversable cell centre within SNAP_M, its
    distance), else (None, inf)."""
    r, c = fm.world_to_cell(p)
    if fm.in_bounds(r, c) and trav[r, c]:
        return p, 0.0
    cells = np.argwhere(trav)
    if len(cells) == 0:
        return None, float("inf")
    xy = fm.cell_to_world(cells)
    gap = np.linalg.norm(xy - p, axis=1)
    i = int(np.argmin(gap))
    return (xy[i], float(gap[i])) if gap[i] <= SNAP_M else (None, float("inf"))


def _pulled_length(fm, trav: np.ndarray, path: np.ndarray) -> float:
    """Length (m) of path after greedy string pulling: from each kept point, the farthest point on
    from it reached by a straight traversable segment (sampled every half cell)."""

    def clear(p, q) -> bool:
        n = int(np.ceil(np.linalg.norm(q - p) / (0.5 * fm.resolution_m))) + 1
        r, c = fm.world_to_cell(np.linspace(p, q, n))
        ok = fm.in_bounds(r, c)
        return bool(np.all(ok) and np.all(trav[r, c]))

    total, i = 0.0, 0
    while i < len(path) - 1:
        j = i + 1
        while j + 1 < len(path) and clear(path[i], path[j + 1]):
            j += 1
        total += float(np.linalg.norm(path[j] - path[i]))
        i = j
    return total


class PointNavTask:
    name = "pointnav"

    def __init__(self, free_map, T_world_start: np.ndarray, k: int, success_radius_m: float,
                 rng: np.random.Generator, nav_rate_hz: float = 15.0) -> None:
        self.fm, self.T_world_start = free_map, np.asarray(T_world_start, dtype=float)
        self.success_radius_m = success_radius_m
        self.nav_rate_hz = nav_rate_hz
        start_xy = self.T_world_start[:2, 3]
        r, c = free_map.world_to_cell(start_xy)
        if not (free_map.in_bounds(r, c) and free_map.free[r, c]):
            raise ValueError(f"the start {np.round(start_xy, 2).tolist()} m (world) is inside an obstacle or off "
                             f"the scene's free-space map: no goal can be sampled or reached from it")
        self.goals_world = sample_goals(free_map, start_xy, k, rng)
        self.nav_task = NavTask(goals=to_start_frame(self.T_world_start, self.goals_world),
                                success_radius_m=success_radius_m)
        k = len(self.goals_world)
        self.end_xy = np.full((k, 2), np.nan)  # start frame; NaN for a leg never started
        self.stopped = np.zeros(k, dtype=bool)
        self.path_m = np.zeros(k)
        self.shortest_m = np.array([scored_shortest_m(free_map, a, b) for a, b in
                                    zip([start_xy, *self.goals_world[:-1]], self.goals_world)])
        self.end_dist_m = np.full(k, np.nan)
        self.leg = -1

    def start(self, navigator, extras: dict | None = None) -> None:
        self.nav_task.extras.update(extras or {})
        self._navigator = navigator
        navigator.reset(self.nav_task)
        self._begin_leg(0, t=0.0, base_xy=np.zeros(2))

    def _begin_leg(self, index: int, t: float, base_xy: np.ndarray) -> None:
        """Leg `index` starts at base_xy (start frame): its shortest path and budget from there."""
        self.leg, self._leg_t0, self._leg_path = index, t, [np.asarray(base_xy, dtype=float)]
        here = to_world_frame(self.T_world_start, base_xy)[0]
        self.shortest_m[index] = scored_shortest_m(self.fm, here, self.goals_world[index])
        self._budget_s = leg_budget_s(self.shortest_m[index])
        self._navigator.begin_goal(index)

    def after_step(self, t: float, base_xy: np.ndarray, command: WalkCommand) -> Decision:
        """base_xy: the true base position (start frame) at this step; command: the navigator's."""
        self._leg_path.append(np.asarray(base_xy, dtype=float))
        out_of_time = t - self._leg_t0 >= self._budget_s
        if not (command.stop or out_of_time):
            return Decision()
        i = self.leg
        self._end_leg(i, base_xy, stopped=bool(command.stop))
        events = [("goal", {"index": i, "stopped": bool(command.stop), "out_of_time": bool(out_of_time and not command.stop),
                            "dist_to_goal_m": self.end_dist_m[i], "path_m": self.path_m[i]})]
        if i + 1 == len(self.goals_world):
            return Decision(end=True, events=events + [("stop", {"reason": "last goal's leg ended"})])
        self._begin_leg(i + 1, t, base_xy)
        return Decision(stand=True, events=events)

    def _end_leg(self, i: int, base_xy: np.ndarray, stopped: bool) -> None:
        from harness.metrics.walk import walked_distance

        self.end_xy[i], self.stopped[i] = base_xy, stopped
        self.path_m[i] = walked_distance(np.array(self._leg_path), self.nav_rate_hz, keep_ends=True)
        here = to_world_frame(self.T_world_start, base_xy)[0]
        self.end_dist_m[i] = geodesic_m(self.fm, here, self.goals_world[i])

    def finish(self, base_xy: np.ndarray) -> None:
        """The episode ended inside a leg (a fall, the duration cap): end it where the robot stands."""
        if 0 <= self.leg < len(self.goals_world) and np.isnan(self.end_xy[self.leg, 0]):
            self._end_leg(self.leg, base_xy, stopped=False)

    def nav_metrics(self, collisions: int, plan_ms=None) -> dict:
        dist = np.where(np.isfinite(self.end_dist_m), self.end_dist_m,
                        np.linalg.norm(self.end_xy - self.nav_task.goals, axis=1))
        return score_navigation(self.nav_task.goals, self.end_xy, self.stopped, self.path_m, self.shortest_m,
                                self.success_radius_m, collisions, plan_ms=plan_ms, end_dist_to_goal_m=dist)

    def route_world_xy(self) -> np.ndarray:
        """(K+1,2) world xy of what the robot is asked to walk (for inspection): start, then the goals."""
        return np.vstack([self.T_world_start[:2, 3], self.goals_world])

    def episode_fields(self) -> dict:
        return {"goals": int(len(self.goals_world))}
