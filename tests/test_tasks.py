"""Tasks: pointnav's goal sampling, legs, budgets and scores (on a small map and on a real episode), and
that the tour task is what runs for --nav tour."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import nav.registry
from harness.episode import Episode, planar_pose
from harness.spec import EpisodeSpec
from harness.tasks import make_task, to_start_frame, to_world_frame
from harness.tasks.pointnav import (
    MIN_GEODESIC_RATIO,
    MIN_GOAL_GEODESIC_M,
    ROBOT_RADIUS_M,
    PointNavTask,
    geodesic_m,
    leg_budget_s,
)
from harness.types import Pose2D, WalkCommand, wrap_angle
from nav.interface import QuietNavigator
from scenes.free_space import FreeSpaceMap

RES = 0.05


def walled_room() -> FreeSpaceMap:
    """10 x 6 m, a wall across x = 5 m from y = 0 to 4 m: the far half is reached round its end."""
    free = np.ones((120, 200), dtype=bool)
    free[[0, -1], :] = free[:, [0, -1]] = False
    free[:80, 98:102] = False
    return FreeSpaceMap(RES, np.zeros(2), free)


class Scripted(QuietNavigator):
    """A navigator that records what the task tells it and stops when told to by the test."""

    name, streams, oracle = "scripted", frozenset(), False

    def reset(self, task):
        self.task, self.begun = task, []

    def begin_goal(self, index):
        self.begun.append(index)

    def step(self, t, pose, status, frame):
        return WalkCommand(0.3, 0.0, 0.0)


def test_goals_are_far_enough_apart_geodesically_and_not_in_plain_sight():
    fm = walled_room()
    T = planar_pose(2.0, 1.0, 0.3)
    task = PointNavTask(fm, T, 4, 0.5, np.random.default_rng([7, 202]))
    again = PointNavTask(fm, T, 4, 0.5, np.random.default_rng([7, 202]))
    np.testing.assert_array_equal(task.nav_task.goals, again.nav_task.goals)  # seeded
    here = T[:2, 3]
    for g in task.goals_world:
        geo = geodesic_m(fm, here, g)
        assert geo >= MIN_GOAL_GEODESIC_M and geo / np.linalg.norm(g - here) >= MIN_GEODESIC_RATIO
        here = g
    # goals are handed over in the start frame: back in the world they are the sampled ones
    np.testing.assert_allclose(to_world_frame(T, task.nav_task.goals), task.goals_world, atol=1e-12)


def test_legs_run_in_order_end_on_stop_or_budget_and_are_scored():
    fm = walled_room()
    T = planar_pose(2.0, 1.0, 0.0)
    task = PointNavTask(fm, T, 2, 0.5, np.random.default_rng([3, 202]), nav_rate_hz=15.0)
    nav_ = Scripted()
    task.start(nav_)
    assert nav_.begun == [0] and nav_.task.goals.shape == (2, 2)
    goal0 = task.nav_task.goals[0]
    budget0 = leg_budget_s(task.shortest_m[0])
    assert budget0 == pytest.approx(3 * task.shortest_m[0] / 0.4 + 20.0)
    # leg 0: walk straight at goal 0 (the test ignores the wall), then stop 0.2 m short of it
    path = np.linspace([0.0, 0.0], goal0 - 0.2 * goal0 / np.linalg.norm(goal0), 60)
    for i, p in enumerate(path[:-1]):
        assert not task.after_step(0.1 * i, p, WalkCommand(0.3)).end
    d = task.after_step(6.0, path[-1], WalkCommand(stop=True))
    assert d.stand and not d.end and nav_.begun == [0, 1]
    assert d.events[0] == ("goal", {"index": 0, "stopped": True, "out_of_time": False,
                                    "dist_to_goal_m": task.end_dist_m[0], "path_m": task.path_m[0]})
    # leg 1 starts where the robot stands: its shortest path is measured from there
    here_world = to_world_frame(T, path[-1])[0]
    assert task.shortest_m[1] == pytest.approx(geodesic_m(fm, here_world, task.goals_world[1]))
    # leg 1: stand still until its budget runs out
    budget1 = leg_budget_s(task.shortest_m[1])
    assert not task.after_step(6.0 + budget1 - 0.1, path[-1], WalkCommand()).end
    d = task.after_step(6.0 + budget1, path[-1], WalkCommand())
    assert d.end and d.events[0][1]["out_of_time"] and not d.events[0][1]["stopped"]
    m = task.nav_metrics(collisions=2)
    assert m["goals_total"] == 2 and m["goals_reached"] == 1 and m["success"] == 0.0 and m["collisions"] == 2
    l0, p0 = task.shortest_m[0], task.path_m[0]
    assert p0 == pytest.approx(np.linalg.norm(path[-1]), rel=0.02)  # smoothed, nearly the straight walk
    assert m["spl"] == pytest.approx((l0 / max(p0, l0) + 0.0) / 2)
    assert m["final_dist_to_goal_m"] == pytest.approx(task.end_dist_m[1])


def test_geodesic_goes_round_the_wall_and_is_not_the_grid_staircase():
    fm = walled_room()
    a, b = np.array([4.0, 1.0]), np.array([6.0, 1.0])  # either side of the wall, which ends at y = 4 m
    # round the wall's end, at the robot's radius from it: about 2 x hypot(1.0, 3.1 + radius) + wall
    expected = 2 * math.hypot(1.0 - 0.1 - ROBOT_RADIUS_M, 3.0 + ROBOT_RADIUS_M) + 0.2 + 2 * ROBOT_RADIUS_M
    assert geodesic_m(fm, a, b) == pytest.approx(expected, rel=0.05)
    open_a, open_b = np.array([1.0, 5.0]), np.array([4.0, 1.0])  # in plain sight: the straight line
    assert geodesic_m(fm, open_a, open_b) == pytest.approx(5.0, rel=0.01)


def test_an_episode_that_ends_inside_a_leg_scores_it_as_a_failure():
    fm = walled_room()
    task = PointNavTask(fm, planar_pose(2.0, 1.0, 0.0), 2, 0.5, np.random.default_rng([3, 202]))
    task.start(Scripted())
    task.after_step(0.5, np.array([0.1, 0.0]), WalkCommand(0.3))
    task.finish(np.array([0.2, 0.0]))  # a fall, say
    m = task.nav_metrics(0)
    assert m["goals_reached"] == 0 and m["spl"] == 0.0 and m["path_length_m"] > 0
    assert np.isnan(task.end_xy[1]).all()  # never started


# --- a real episode: pointnav driven by a test-only navigator ---------------------------------------
class PathSeeker(QuietNavigator):
    """Test-only point-goal navigator: on begin_goal it plans the shortest path on the scene's free-space
    map (handed to it by the test, not by the harness) from its SLAM pose, then pure pursuit on the
    SLAM pose; stop within 0.3 m of the goal."""

    name, streams, oracle = "seeker", frozenset(), False

    def __init__(self, free_map, T_world_start):
        self.fm, self.T = free_map, T_world_start
        self.begun, self.pose = [], Pose2D(0.0, 0.0, 0.0)

    def reset(self, task):
        self.goals = np.asarray(task.goals)

    def begin_goal(self, index):
        self.begun.append(index)
        self.goal = self.goals[index]
        a = to_world_frame(self.T, np.array([self.pose.x, self.pose.y]))[0]
        b = to_world_frame(self.T, self.goal)[0]
        path = self.fm.shortest_path(a, b, 0.3) if self.fm.is_free(a, 0.3) else None
        self.path = to_start_frame(self.T, path) if path is not None else np.array([self.goal])

    def step(self, t, pose, status, frame):
        self.pose = pose
        p = np.array([pose.x, pose.y])
        if np.linalg.norm(self.goal - p) < 0.3:
            return WalkCommand(stop=True)
        ahead = np.flatnonzero(np.linalg.norm(self.path - p, axis=1) >= 0.6)
        near = int(np.argmin(np.linalg.norm(self.path - p, axis=1)))
        target = self.path[ahead[ahead > near][0]] if np.any(ahead > near) else self.goal
        err = wrap_angle(math.atan2(*(target - p)[::-1]) - pose.yaw)
        yaw_rate = float(np.clip(1.5 * err, -0.5, 0.5))
        if abs(err) > 1.0:
            return WalkCommand(0.0, 0.0, yaw_rate)
        return WalkCommand(0.4 * max(0.3, math.cos(err)), 0.0, yaw_rate)


@pytest.fixture(scope="module")
def pointnav_episode(tmp_path_factory):
    import scenes

    root = tmp_path_factory.mktemp("pointnav")
    scene = scenes.generate("apartment", 1, asset_dir=root / "assets")
    x, y, yaw = scene.start
    seekers = []

    def make():
        seekers.append(PathSeeker(scene.free_map, planar_pose(x, y, yaw)))
        return seekers[-1]

    mp = pytest.MonkeyPatch()
    mp.setitem(nav.registry._BUILTIN, "seeker", make)
    spec = EpisodeSpec(scene="apartment", seed=1, nav="seeker", goals=2, duration_s=120.0,
                       rig={"camera": {"width": 160, "height": 120}})
    ep = Episode(spec, root / "ep")
    metrics = ep.run()
    mp.undo()
    return ep, metrics, seekers[0]


def test_pointnav_episode_visits_the_goals_in_order_and_scores_them(pointnav_episode):
    ep, m, seeker = pointnav_episode
    assert ep.task.name == "pointnav" and seeker.begun == [0, 1]
    assert m["status"] == "ok" and m["episode"]["nav"] == "seeker" and m["episode"]["oracle_nav"] is False
    assert m["episode"]["goals"] == 2
    nav_m = m["nav"]
    assert nav_m["goals_total"] == 2 and nav_m["goals_reached"] == 2 and nav_m["success"] == 1.0, nav_m
    # both legs succeeded, so SoftSPL <= SPL; the walk is a little longer than the shortest path
    assert 0.6 < nav_m["spl"] < 1.0 and nav_m["soft_spl"] <= nav_m["spl"]
    assert nav_m["path_length_m"] > nav_m["shortest_path_m"]
    assert nav_m["final_dist_to_goal_m"] < 0.5
    events = [json.loads(line) for line in (ep.dir / "events.jsonl").read_text().splitlines()]
    goals = [e for e in events if e["type"] == "goal"]
    assert [g["index"] for g in goals] == [0, 1] and all(g["stopped"] for g in goals)


def test_the_tour_navigator_runs_the_tour_task():
    spec = EpisodeSpec(scene="apartment", seed=1)
    import scenes
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        scene = scenes.generate("apartment", 1, asset_dir=Path(tmp))
    task = make_task(spec, scene, planar_pose(*scene.start))
    assert task.name == "tour" and task.nav_task.route is not None
    np.testing.assert_allclose(task.nav_task.goals[0], task.nav_task.route[-1])
    assert task.nav_metrics(0)["success"] is None and ROBOT_RADIUS_M > 0
