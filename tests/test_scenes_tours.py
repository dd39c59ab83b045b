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
def test_goals_are_free_and_geodesically_apart(scene_by_family, fam):
    sc = scene_by_family[fam]
    goals = sc.sample_goals(3, np.random.default_rng(2), min_geodesic_m=4.0)
    assert goals.shape == (3, 2)
    prev = np.array(sc.start[:2])
    for g in goals:
        assert sc.free_map.is_free(g, 0.45)
        d = sc.free_map.geodesic_distance(prev, g, 0.45)
        assert 4.0 <= d < np.inf
        assert d >= np.linalg.norm(g - prev) - 1e-9  # a geodesic is never shorter than the straight line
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
