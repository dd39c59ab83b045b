"""The navigator's own map and plan in episode.rrd: a short real `--nav ompl --goals 1 --slam oracle`
episode, read back with rerun's RrdReader. The grid and the plan are timed entities with several samples,
they equal what the navigator held, and drawn through the recording's start-frame transform they land
on the scene: the plan starts where the robot stood, the mapped obstacles lie on the scene's obstacles."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.episode import Episode
from harness.inspect import entities as E
from harness.inspect.rrd_read import column_array, entity_columns
from harness.spec import EpisodeSpec
from nav.interface import NavDisplay, QuietNavigator

DURATION_S = 5.0  # a few grid samples (1 Hz) and the first plans; the goal is not reached


# The episode runs in a child process: OMPL's random stream is seeded once per process (nav/planner.py
# seed_ompl), so planning here would change the plans of the tests that run after this one.
SCRIPT = """
import sys
sys.path.insert(0, sys.argv[3])
from pathlib import Path
import numpy as np
from harness.episode import Episode
from harness.spec import EpisodeSpec
d = Path(sys.argv[1])
spec = EpisodeSpec(scene="apartment", seed=0, slam="oracle", nav="ompl", goals=1, duration_s=float(sys.argv[2]),
                   rerun=True, nav_options={"scan_rad": 0.0})  # no look around first: plans within 5 s
ep = Episode(spec, d)
ep.run()
show = ep.nav.display_state()
np.savez(d / "nav_state.npz", path_xy=ep.nav.path, goals=ep.nav.goals, goals_world=ep.task.goals_world,
         occupancy=show.occupancy, origin_xy=show.origin_xy, resolution_m=show.resolution_m)
"""


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """(episode folder, what the navigator held at the end, the scene's free-space map)."""
    import scenes

    d = tmp_path_factory.mktemp("rrd_nav") / "ep"
    d.mkdir()
    repo = str(Path(__file__).resolve().parents[1])
    subprocess.run([sys.executable, "-c", SCRIPT, str(d), str(DURATION_S), repo], check=True, timeout=900)
    nav = dict(np.load(d / "nav_state.npz"))
    free_map = scenes.generate("apartment", 0, asset_dir=d.parent / "scene").free_map
    return d, nav, free_map


def _T_world_start(rrd) -> np.ndarray:
    nav = entity_columns(rrd, E.NAV, static=True)
    (x, y, z), = nav["Transform3D:translation"][0]
    rot = nav["Transform3D:rotation_axis_angle"][0][0]
    assert rot["axis"] == [0.0, 0.0, 1.0] and z == 0.0  # level: the navigator's world is the floor plane
    c, s = np.cos(rot["angle"]), np.sin(rot["angle"])
    return np.array([[c, -s, x], [s, c, y], [0, 0, 1.0]])


def _to_world(T: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return xy @ T[:2, :2].T + T[:2, 2]


def test_plan_is_timed_and_starts_where_the_robot_stood(episode):
    d, nav, _ = episode
    rrd = d / "episode.rrd"
    plan = entity_columns(rrd, E.NAV_PLAN)
    t = np.array(plan[E.TIMELINE])
    assert len(t) > 1 and np.all(np.diff(t) > 0)  # logged again when it changed (the replans)
    strips = [np.array(s[0])[:, :2] for s in plan["LineStrips3D:strips"]]
    assert not any(np.array_equal(a, b) for a, b in zip(strips[:-1], strips[1:]))  # only when it changed
    np.testing.assert_allclose(strips[-1], nav["path_xy"], atol=1e-5)  # the navigator's own last plan
    T = _T_world_start(rrd)
    trunk = entity_columns(rrd, f"{E.BODIES}/robot/trunk")
    tt, p = np.array(trunk[E.TIMELINE]), column_array(trunk["Transform3D:translation"], 3)
    for ti, xy in zip(t, strips):
        here = p[np.argmin(np.abs(tt - ti)), :2]  # the true trunk within 20 ms of the plan (25 Hz poses)
        # oracle SLAM: the plan's first point is the base's own estimate, drawn where the trunk stands
        assert np.linalg.norm(_to_world(T, xy[0]) - here) < 0.1


def test_grid_is_timed_and_its_obstacles_lie_on_the_scene(episode):
    d, nav, fm = episode
    rrd = d / "episode.rrd"
    grid = entity_columns(rrd, E.NAV_GRID)
    t = np.array(grid[E.TIMELINE])
    assert len(t) >= DURATION_S - 1 and np.allclose(np.diff(t)[:-1], 1.0, atol=0.011)  # 1 Hz, and once more at the end
    fmt = grid["Mesh3D:albedo_texture_format"][-1][0]
    w, h = fmt["width"], fmt["height"]
    tex = np.asarray(grid["Mesh3D:albedo_texture_buffer"][-1][0], dtype=np.uint8).reshape(h, w, 3)
    verts = np.array(grid["Mesh3D:vertex_positions"][-1])
    res = float(nav["resolution_m"])
    np.testing.assert_allclose(verts[2, :2] - verts[0, :2], [w * res, h * res], atol=1e-5)  # one texel a cell
    # the texture is the navigator's last grid, cropped: the occupied texels are its occupied cells
    occ_rc = np.argwhere(np.all(tex == (190, 30, 30), axis=2))
    centres = verts[0, :2] + res * (occ_rc[:, ::-1] + 0.5)  # texel (row, col) -> start-frame xy
    truth = nav["occupancy"]
    c, r = np.rint((centres - nav["origin_xy"]) / res).astype(int).T  # its cells: rows along y, columns along x
    assert len(occ_rc) > 50 and np.all(truth[r, c] == 100) and int((truth == 100).sum()) == len(occ_rc)
    # Drawn through the recorded start-frame transform they lie on the scene's surfaces: within a cell of
    # a blocked and 0.1 m of a free cell of the scene's free-space map (seen from where the robot walks).
    # The navigator's own mapping errors leave a share off them, so the check is that the recorded
    # placement fits better than the same grid mirrored, transposed, moved by 0.3 m or turned by 5 deg.
    T = _T_world_start(rrd)
    fit = _on_surface_share(fm, _to_world(T, centres))
    wrong = {"mirrored": _to_world(T, centres * [1, -1]), "transposed": _to_world(T, centres[:, ::-1])}
    for dx, dy, da in ((0.3, 0, 0), (-0.3, 0, 0), (0, 0.3, 0), (0, -0.3, 0), (0, 0, 0.087), (0, 0, -0.087)):
        c, s = np.cos(da), np.sin(da)
        wrong[f"moved {dx} {dy} {da}"] = _to_world(np.array([[c, -s, dx], [s, c, dy], [0, 0, 1.0]]) @ T, centres)
    for name, xy in wrong.items():
        assert fit > _on_surface_share(fm, xy) + 0.03, (name, fit, _on_surface_share(fm, xy))


def test_the_start_frame_is_placed_where_the_goals_are(episode):
    # the goal the navigator was given (start frame, m) lands on the task's goal in the world
    d, nav, _ = episode
    np.testing.assert_allclose(_to_world(_T_world_start(d / "episode.rrd"), nav["goals"]), nav["goals_world"],
                               atol=0.03)


def _on_surface_share(fm, world_xy: np.ndarray) -> float:
    """Share of points (world xy, m) within one 5 cm cell of a cell that the scene's free-space map
    blocks and within 0.1 m of a free one."""
    from scipy import ndimage

    to_blocked = ndimage.distance_transform_edt(fm.free) * fm.resolution_m
    to_free = ndimage.distance_transform_edt(~fm.free) * fm.resolution_m
    c, r = np.rint((world_xy - fm.origin_xy) / fm.resolution_m).astype(int).T
    r, c = np.clip(r, 0, fm.free.shape[0] - 1), np.clip(c, 0, fm.free.shape[1] - 1)
    return float(np.mean((to_blocked[r, c] <= fm.resolution_m) & (to_free[r, c] <= 0.1)))


def test_a_navigator_with_nothing_to_show_adds_no_nav_entities(tmp_path):
    assert QuietNavigator().display_state() is None and QuietNavigator().display_state(grid=False) is None
    assert NavDisplay().path_xy is None and NavDisplay().occupancy is None
    spec = EpisodeSpec(scene="apartment", seed=0, slam="oracle", nav="tour", duration_s=1.0, rerun=True)
    Episode(spec, tmp_path / "ep").run()
    rrd = tmp_path / "ep" / "episode.rrd"
    assert not entity_columns(rrd, E.NAV_GRID) and not entity_columns(rrd, E.NAV_PLAN)
    assert entity_columns(rrd, E.PLAN, static=True)  # the task's route is still drawn
