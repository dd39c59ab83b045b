"""Tours, goals, the free-space map's geodesics, and people-like moving obstacles."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

import scenes
from scenes.free_space import FreeSpaceMap
from scenes.tours import path_length, segments_free, turn_rates

FAMILIES = ["apartment", "corridor", "office", "warehouse"]


@pytest.fixture(scope="module")
def scene_by_family(tmp_path_factory):
    return {f: scenes.generate(f, 1, tmp_path_factory.mktemp(f)) for f in FAMILIES}


@pytest.mark.parametrize("fam", FAMILIES)
def test_tour_is_collision_free_smooth_and_closes_the_loop(scene_by_family, fam):
    sc = scene_by_family[fam]
    tour = sc.sample_tour(40.0, np.random.default_rng(5))
    assert tour.ndim == 2 and tour.shape[1] == 2
    assert np.allclose(tour[0], sc.start[:2]) and np.linalg.norm(tour[-1] - tour[0]) < 0.5
    assert 0.6 * 40 <= path_length(tour) <= 1.4 * 40
    steps = np.linalg.norm(np.diff(tour, axis=0), axis=1)
    assert steps.max() <= 0.5 and np.median(steps) >= 0.1
    assert segments_free(sc.free_map, tour, 0.45), "every segment keeps 0.45 m from walls and furniture"
    # A walker at 0.45 m/s turning at most ~0.6 rad/s follows most of it; no hairpin needs > 1.5 rad/s.
    rates = turn_rates(tour)
    assert np.percentile(rates, 80) <= 0.6 and rates.max() <= 1.5, (np.percentile(rates, 80), rates.max())


def test_tour_is_reproducible_and_seed_dependent(scene_by_family):
    sc = scene_by_family["office"]
    a = sc.sample_tour(30.0, np.random.default_rng(1))
    b = sc.sample_tour(30.0, np.random.default_rng(1))
    c = sc.sample_tour(30.0, np.random.default_rng(2))
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.allclose(a, c)


def test_tour_refuses_a_blocked_start(scene_by_family):
    sc = scene_by_family["apartment"]
    wall_xy = sc.free_map.origin_xy  # the grid corner lies outside the building
    from scenes.tours import sample_tour

    with pytest.raises(ValueError, match="not free"):
        sample_tour(sc.free_map, wall_xy, 20.0, np.random.default_rng(0))


@pytest.mark.parametrize("fam", FAMILIES)
def test_pointnav_goals_are_free_and_geodesically_apart(scene_by_family, fam):
    # the pointnav task's sampler (harness/tasks/pointnav.py) holds in every family
    from harness.tasks.pointnav import MIN_GEODESIC_RATIO, MIN_GOAL_GEODESIC_M, ROBOT_RADIUS_M, sample_goals

    sc = scene_by_family[fam]
    goals = sample_goals(sc.free_map, sc.start[:2], 3, np.random.default_rng(2))
    assert goals.shape == (3, 2)
    prev = np.array(sc.start[:2])
    for g in goals:
        assert sc.free_map.is_free(g, ROBOT_RADIUS_M)
        d = sc.free_map.geodesic_distance(prev, g, ROBOT_RADIUS_M)
        assert MIN_GOAL_GEODESIC_M <= d < np.inf
        assert d >= MIN_GEODESIC_RATIO * np.linalg.norm(g - prev) - 1e-9  # no goal in plain sight
        prev = g


def test_shortest_path_goes_round_a_wall():
    """A 4 x 3 m room split by a wall with a 1.2 m gap at one end: the path detours through the gap."""
    res = 0.05
    free = np.ones((60, 80), bool)
    free[[0, -1], :] = False
    free[:, [0, -1]] = False
    free[:36, 38:42] = False  # wall from the bottom up to y = 1.8 m, gap above it up to 2.95 m
    fm = FreeSpaceMap(res, np.array([0.0, 0.0]), free)
    a, b = np.array([1.0, 0.5]), np.array([3.0, 0.5])
    path = fm.shortest_path(a, b, 0.3)
    assert path is not None and np.allclose(path[0], a) and np.allclose(path[-1], b)
    assert fm.is_free(path, 0.3).all()
    assert path[:, 1].max() > 1.8  # it went over the wall's end
    d = fm.geodesic_distance(a, b, 0.3)
    assert d == pytest.approx(path_length(path), rel=0.02)
    assert d > 2 * (2.1 - 0.5)  # up to the gap and down again
    # A clearance wider than the gap allows closes the way.
    assert fm.geodesic_distance(a, b, 0.65) == np.inf and fm.shortest_path(a, b, 0.65) is None


def test_world_cell_round_trip_and_clearance():
    free = np.zeros((40, 50), bool)
    free[5:35, 5:45] = True
    fm = FreeSpaceMap(0.05, np.array([-1.0, 2.0]), free)
    xy = np.array([[0.0, 3.0], [0.5, 2.7]])
    r, c = fm.world_to_cell(xy)
    assert np.allclose(fm.cell_to_world(np.stack([r, c], -1)), xy)
    clr = fm.clearance_map()
    # Centre of the free block: 15 cells from the nearest obstacle cell, less half a cell.
    assert clr[20, 25] == pytest.approx((15 - 0.5) * 0.05)
    assert clr[0, 0] == 0.0 and not fm.is_free(fm.cell_to_world(np.array([0, 0])))


def test_people_walk_their_routes_without_changing_the_static_scene(tmp_path):
    still = scenes.generate("office", 4, tmp_path / "a")
    busy = scenes.generate("office", 4, tmp_path / "b", dynamic=2)
    assert np.array_equal(still.free_map.free, busy.free_map.free) and still.start == busy.start
    assert still.dynamic_body_names == [] and busy.dynamic_body_names == ["scene/person_0", "scene/person_1"]
    model = busy.spec.compile()
    data = mujoco.MjData(model)
    tracks = []
    for t in (0.0, 2.0, 4.0):
        busy.update_dynamic(model, data, t)
        tracks.append(data.mocap_pos.copy())
    tracks = np.array(tracks)
    step = np.linalg.norm(np.diff(tracks[:, :, :2], axis=0), axis=2)
    assert (step > 1.0).all() and (step < 2 * 1.2 + 1e-6).all()  # 0.7-1.2 m/s over 2 s
    assert busy.free_map.is_free(tracks[..., :2].reshape(-1, 2), 0.35).all()
    heads = [model.geom(f"scene/person_{k}/head") for k in range(2)]
    mujoco.mj_forward(model, data)
    assert all(1.5 < data.geom_xpos[h.id][2] < 1.75 for h in heads)
    still_model = still.spec.compile()
    still.update_dynamic(still_model, mujoco.MjData(still_model), 1.0)  # no people: a no-op


def test_people_give_way_to_an_agent_in_their_path_and_walk_on():
    from scenes.dynamic import YIELD_AHEAD_M, YIELD_PATIENCE_S, PersonRoute, Walkers, add_people_bodies

    route = PersonRoute("scene/person_0", np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]]), 1.0, 0.0)
    spec = mujoco.MjSpec()
    add_people_bodies(spec, [route], np.random.default_rng(0))
    model = spec.compile()
    data = mujoco.MjData(model)
    robot = np.array([[3.0, 0.1]])  # standing on the person's line, 3 m down the route
    stop_x = 3.0 - YIELD_AHEAD_M

    def walk(walkers, t0, t1, others):
        xs = []
        for k in range(int(round(t0 * 100)) + 1, int(round(t1 * 100)) + 1):
            walkers.update(model, data, k * 0.01, others)
            xs.append(data.mocap_pos[0, 0])
        return np.array(xs)

    # the way clears while they wait: they walk on from where they stood
    w = Walkers([route])
    xs = walk(w, 0.0, 3.0, robot)
    assert stop_x - 0.05 < xs[-1] < stop_x + 0.02 and xs[-1] == xs[-50]  # stopped short, standing
    walk(w, 3.0, 5.0, None)
    assert data.mocap_pos[0, 0] == pytest.approx(xs[-1] + 2.0, abs=0.02)
    # the way stays blocked: after YIELD_PATIENCE_S they turn round and walk their route backwards
    w = Walkers([route])
    xs = walk(w, 0.0, stop_x + YIELD_PATIENCE_S + 1.5, robot)
    assert xs[-1] == pytest.approx(stop_x - 1.5, abs=0.05) and xs.max() < stop_x + 0.02
    # off their line: no reason to stop
    w = Walkers([route])
    walk(w, 0.0, 5.0, np.array([[3.0, 1.0]]))
    assert data.mocap_pos[0, 0] == pytest.approx(5.0, abs=0.02)


def test_people_step_aside_for_an_agent_that_waits_and_never_walk_into_one():
    """A corridor 3 m wide; the robot stands on a person's route and does not move. The person stops,
    steps aside to the free side away from it, and after ASIDE_PATIENCE_S turns round; at no time is
    the person closer than CONTACT_M to the robot."""
    from scenes.dynamic import ASIDE_M, ASIDE_PATIENCE_S, CONTACT_M, YIELD_PATIENCE_S, PersonRoute, Walkers, add_people_bodies

    free = np.zeros((60, 240), dtype=bool)  # 5 cm cells: rows y in [-1.5, 1.5), cols x in [-1, 11)
    free[2:-2, 2:-2] = True
    fm = FreeSpaceMap(0.05, np.array([-1.0, -1.5]), free)
    route = PersonRoute("scene/person_0", np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]]), 1.0, 0.0)
    spec = mujoco.MjSpec()
    add_people_bodies(spec, [route], np.random.default_rng(0))
    model = spec.compile()
    data = mujoco.MjData(model)
    robot = np.array([[3.0, -0.2]])  # just right of the line: the person steps to their left
    w = Walkers([route], fm)
    xy = []
    for k in range(1, 1201):  # 12 s
        w.update(model, data, k * 0.01, robot)
        xy.append(data.mocap_pos[0, :2].copy())
    xy = np.array(xy)
    gap = np.linalg.norm(xy - robot[0], axis=1)
    assert gap.min() >= CONTACT_M - 1e-9
    assert xy[:, 1].max() == pytest.approx(ASIDE_M, abs=0.02)  # stepped aside, to the left
    t_aside = np.argmax(xy[:, 1] > 0.5) * 0.01
    assert 1.8 + YIELD_PATIENCE_S - 0.1 < t_aside < 1.8 + YIELD_PATIENCE_S + 1.0
    assert xy[950, 0] < 0.5  # turned round after ASIDE_PATIENCE_S and walked away (this route is out and back)
    # the robot walks off while they stand aside: they step back onto the route and walk on
    w = Walkers([route], fm)
    for k in range(1, 501):
        w.update(model, data, k * 0.01, robot)
    assert data.mocap_pos[0, 1] > 0.5
    for k in range(501, 1001):
        w.update(model, data, k * 0.01, None)
    assert abs(data.mocap_pos[0, 1]) < 1e-6 and data.mocap_pos[0, 0] > 5.0
