"""OMPL planning on a known grid: collision-free, reproducible for a seed, clear failures."""

import json
import subprocess
import sys

import numpy as np
import pytest

from nav.grid import OccupancyGrid
from nav.planner import PLANNERS, GridPlanner, PlannerConfig, PlanningError, densify, path_is_free, seed_ompl


def rooms_grid() -> OccupancyGrid:
    """Two 6 m rooms side by side, a wall at x = 3 with a 1.1 m door at y = 2, and a box in room 2."""
    g = OccupancyGrid()
    pts = []
    for y in np.arange(-3.0, 3.0, 0.025):
        if abs(y - 2.0) > 0.55:
            pts.append([3.0, y])
    for x in np.arange(-3.0, 9.0, 0.025):
        pts += [[x, -3.0], [x, 3.0]]
    for y in np.arange(-3.0, 3.0, 0.025):
        pts += [[-3.0, y], [9.0, y]]
    for x in np.arange(5.0, 6.0, 0.025):
        for y in np.arange(-1.0, 0.5, 0.025):
            pts.append([x, y])
    g.mark_occupied(np.array(pts))
    return g


SCRIPT = """
import json, sys
import numpy as np
sys.path.insert(0, '.')
from tests.test_nav_plan import rooms_grid
from nav.planner import GridPlanner, PlannerConfig, seed_ompl
seed_ompl(int(sys.argv[1]))
g = rooms_grid()
cfg = PlannerConfig(name=sys.argv[2], optimal_iterations=4000)
res = GridPlanner(cfg).plan(g.inflated(), g.origin_xy, 0.05, [0.0, -1.0], [7.5, -0.5])
print(json.dumps(res.path_xy.tolist() if res.path_xy is not None else res.reason))
"""


DOOR_SCRIPT = """
import json, sys
sys.path.insert(0, '.')
from tests.test_nav_plan import rooms_grid
from nav.planner import GridPlanner, PlannerConfig, seed_ompl
seed_ompl(7)
g = rooms_grid()
res = GridPlanner(PlannerConfig(name=sys.argv[1])).plan(g.inflated(), g.origin_xy, 0.05, [0.0, -1.0], [7.5, -0.5])
print(json.dumps(res.path_xy.tolist() if res.path_xy is not None else res.reason))
"""


@pytest.mark.parametrize("name", ["rrtconnect", "informedrrtstar"])
def test_plan_through_the_door_is_collision_free(name):
    # In a fresh process seeded 7, so the plan is the seed's (in the suite's process the OMPL stream is
    # whatever the tests before left, and informedrrtstar's 1500 iterations then once ended with no path
    # that passed the re-check)
    out = subprocess.run([sys.executable, "-c", DOOR_SCRIPT, name], capture_output=True, text=True, check=True, cwd=".")
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert isinstance(got, list), got
    g = rooms_grid()
    path = np.array(got)
    assert np.allclose(path[0], [0.0, -1.0]) and np.allclose(path[-1], [7.5, -0.5])
    # every cell along it is free, checked independently of the planner at 1 cm
    pts = densify(path, 0.01)
    assert not g.blocked_at(pts).any()
    # it goes through the door (the only way): some point crosses x = 3 near y = 2
    crossing = pts[np.argmin(np.abs(pts[:, 0] - 3.0))]
    assert abs(crossing[1] - 2.0) < 0.55
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    assert length < 1.3 * (np.hypot(3.0, 3.0) + np.hypot(4.5, 2.5))  # simplified, not a random walk


@pytest.mark.parametrize("name", ["rrtconnect", "rrtstar"])
def test_same_seed_same_path_in_fresh_processes(name):
    def run(seed):
        out = subprocess.run([sys.executable, "-c", SCRIPT, str(seed), name], capture_output=True, text=True,
                             check=True, cwd=".")
        got = json.loads(out.stdout.strip().splitlines()[-1])
        assert isinstance(got, list), got  # a path, not a failure reason
        return np.array(got)

    a, b = run(3), run(3)
    assert a.shape == b.shape and np.array_equal(a, b)


def test_unreachable_goal_fails_with_a_reason_and_does_not_hang():
    seed_ompl(7)
    g = rooms_grid()
    # close the door: room 2 cannot be reached
    g.mark_occupied(np.array([[3.0, y] for y in np.arange(1.4, 2.6, 0.025)]))
    res = GridPlanner(PlannerConfig(name="rrtconnect", max_iterations=3000)).plan(
        g.inflated(), g.origin_xy, 0.05, [0.0, -1.0], [7.5, -0.5])
    assert res.path_xy is None
    assert "no path" in res.reason
    assert res.plan_ms < 30_000  # bounded by the iteration count (a generous bound, not a speed test)


def test_start_or_goal_inside_an_obstacle_is_a_clear_error():
    g = rooms_grid()
    planner = GridPlanner()
    with pytest.raises(PlanningError, match="start .* inside an obstacle"):
        planner.plan(g.inflated(), g.origin_xy, 0.05, [5.5, -0.5], [0.0, 0.0])
    with pytest.raises(PlanningError, match="goal .* inside an obstacle"):
        planner.plan(g.inflated(), g.origin_xy, 0.05, [0.0, 0.0], [3.0, 0.0])
    with pytest.raises(ValueError, match="unknown planner"):
        PlannerConfig(name="astar")
    assert "prmstar" in PLANNERS


def test_path_check_sees_a_corner_clip():
    blocked = np.zeros((20, 20), dtype=bool)
    blocked[10, 10] = True
    origin = np.zeros(2)
    # a diagonal through the blocked cell's centre and one that passes well clear of it
    assert not path_is_free(blocked, origin, 0.05, np.array([[0.3, 0.3], [0.7, 0.7]]))
    assert path_is_free(blocked, origin, 0.05, np.array([[0.1, 0.3], [0.3, 0.9]]))


def test_default_plan_is_nearly_the_shortest_way_round():
    seed_ompl(11)
    g = rooms_grid()
    blocked = g.inflated()

    def length(p):
        return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))

    # A lower bound of the shortest path, from the geometry: through the low edge of the door's free lane
    # (y = 2 - 0.55 + the inflation at x = 3) and round the box's inflated top-right
    # corner (6.35, 0.85): start -> (3, 1.8) -> (6.35, 0.85) -> goal.
    r = g.cfg.inflation_m
    via = np.array([[0.0, -1.0], [3.0, 2.0 - 0.55 + r], [6.0 + r, 0.5 + r], [7.5, -0.5]])
    bound_m = length(via)
    short = 0
    for _ in range(5):  # RRT-Connect's first solution takes a random way round; the default keeps the short one
        res = GridPlanner().plan(blocked, g.origin_xy, 0.05, [0.0, -1.0], [7.5, -0.5])
        assert res.path_xy is not None, res.reason
        assert length(res.path_xy) >= bound_m - 0.05  # (the bound is a bound)
        short += length(res.path_xy) < 1.10 * bound_m  # the short way: 9.4-9.9 m; the long way: 11.5 m
        assert not g.blocked_at(densify(res.path_xy, 0.01)).any()  # free, checked at 1 cm
    # one solve in four goes the long way round the box (below it: 11.5 m against 9.4 m); of the 4 tries
    # all four do so about once in 250 plans, so two such plans in five would be a broken planner (at
    # 1.05 x the bound the test was marginal: 2 % of short-way plans end at 9.83-9.9 m, and the OMPL
    # stream left by the tests run before it in the same process decided whether it passed)
    assert short >= 4


PRM_SCRIPT = """
import sys
import numpy as np
sys.path.insert(0, '.')
import scenes
from nav.grid import GridConfig
from nav.planner import GridPlanner, PlannerConfig, seed_ompl
seed_ompl(2)
fm = scenes.generate('apartment', 2, asset_dir=sys.argv[1]).free_map
blocked = ~fm.free | (fm.clearance_map() < GridConfig().inflation_m)
res = GridPlanner(PlannerConfig(name='prmstar')).plan(blocked, fm.origin_xy, fm.resolution_m, [6.275, 5.975], [10.375, 3.175])
print(res.reason)
"""


def test_prmstar_returns_on_a_scene_map(tmp_path):
    # PRM* checks its stop condition from a second thread; with a Python stop condition it waited for the
    # GIL there and never returned on this map. A child process, so a hang fails this test, not the suite.
    out = subprocess.run([sys.executable, "-c", PRM_SCRIPT, str(tmp_path)], capture_output=True, text=True,
                         timeout=120, cwd=".")
    assert out.returncode == 0, out.stderr[-2000:]
    reason = out.stdout.strip().splitlines()[-1]
    assert reason == "ok" or "no path found in 0.08 s (prmstar)" in reason


def test_goal_cut_off_by_the_map_fails_at_once_without_spending_the_budget():
    # free cells that do not join start and goal (the door closed) end the plan before any search: a
    # failing plan cost the whole iteration budget twice (grown cells, then the real grid), the plan
    # time tail in closed loop
    g = rooms_grid()
    g.mark_occupied(np.array([[3.0, y] for y in np.arange(1.4, 2.6, 0.025)]))
    seed_ompl(7)
    res = GridPlanner().plan(g.inflated(), g.origin_xy, 0.05, [0.0, -1.0], [7.5, -0.5])
    assert res.path_xy is None and "no free cells join the start to the goal" in res.reason
    # with the door open the cells join (the check does not refuse a plan that has a way)
    from nav.planner import _connected

    open_door = rooms_grid().inflated()
    lo, hi = np.array([-3.0, -3.0]), np.array([9.0, 3.0])
    assert _connected(open_door, 0, 0, g.origin_xy, 0.05, lo, hi, np.array([0.0, -1.0]), np.array([7.5, -0.5]))
