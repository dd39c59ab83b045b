"""Light fall-off baked into the scenes' textures (scenes/lighting.py): the light model, the bake, and what
MuJoCo draws from it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import scenes
from scenes import textures as tx
from scenes.build import build_spec
from scenes.families.common import add_flat_material, add_tinted_material
from scenes.layout import Plan, Solid
from scenes.lighting import Source, bake_light, irradiance, visible


def test_a_wall_blocks_light_and_a_doorway_lets_it_through():
    wall = np.array([[1.9, -5.0, 2.1, -0.6], [1.9, 0.6, 2.1, 5.0]])  # a wall at x = 2 with a 1.2 m gap at y = 0
    src = np.array([4.0, 0.0])
    pts = np.array([[0.0, 0.0], [0.0, 3.0], [3.0, 3.0], [0.0, -0.3]])
    assert visible(pts, src, wall).tolist() == [True, False, True, True]
    # a point at the end of the wall itself (inside its footprint) is not shadowed by that wall
    assert visible(np.array([[2.0, 2.0]]), np.array([4.0, 2.0]), wall).tolist() == [True]


def test_lamp_light_falls_off_with_distance_and_stops_at_a_wall():
    lamp = Source("lamp", np.array([0.0, 0.0, 2.6]), 1.0)
    xs = np.array([0.0, 1.0, 2.0, 4.0])
    floor = np.stack([xs, np.zeros(4), np.zeros(4)], axis=1)
    up = np.tile([0.0, 0.0, 1.0], (4, 1))
    e = irradiance(floor, up, [lamp], np.zeros((0, 4)))
    assert np.all(np.diff(e) < 0) and e[-1] < 0.3 * e[0], e
    blocked = irradiance(floor, up, [lamp], np.array([[2.9, -1.0, 3.1, 1.0]]))
    assert blocked[-1] == 0.0 and np.allclose(blocked[:3], e[:3])
    # a surface facing away from the lamp gets nothing
    assert irradiance(floor[:1] + [1.0, 0, 1.0], np.array([[1.0, 0.0, 0.0]]), [lamp], np.zeros((0, 4)))[0] == 0.0


def test_window_light_shines_into_the_room_only():
    win = Source("window", np.array([0.0, 0.0, 1.5]), 2.0, normal=np.array([1.0, 0.0, 0.0]), area_m2=1.5,
                 width_axis=np.array([0.0, 1.0, 0.0]), width_m=1.2)
    pts = np.array([[1.0, 0.0, 0.0], [3.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    e = irradiance(pts, np.tile([0.0, 0.0, 1.0], (3, 1)), [win], np.zeros((0, 4)))
    assert e[0] > e[1] > 0.0 and e[2] == 0.0


def _room_plan() -> Plan:
    """A 4 x 4 m painted room with one ceiling lamp near its north-east corner (x = y = 3.5)."""
    rng = np.random.default_rng(0)
    plan = Plan("lighttest", 0, (0.0, 0.0, 4.0, 4.0), wall_height_m=2.6)
    plan.textures["paint"] = tx.paint(rng, 1.0)
    add_tinted_material(plan, "wall", "paint", (0.9, 0.9, 0.9), 3.0, "paint")
    add_tinted_material(plan, "cover", "paint", (0.7, 0.7, 0.7), 3.0)
    add_flat_material(plan, "floor", (0.5, 0.5, 0.5))
    add_flat_material(plan, "ceiling", (0.9, 0.9, 0.9))
    add_flat_material(plan, "lamp", (1.0, 1.0, 1.0), emission=0.8)
    for name, a, b in (("outer_s", (-0.2, -0.2), (4.2, 0.0)), ("outer_n", (-0.2, 4.0), (4.2, 4.2)),
                       ("outer_w", (-0.2, 0.0), (0.0, 4.0)), ("outer_e", (4.0, 0.0), (4.2, 4.0))):
        plan.box(name, a, b, 0.0, 2.6, "wall")
    plan.box("floorcover_0", (0.0, 0.0), (4.0, 4.0), 0.0, 0.004, "cover")
    plan.add(Solid("lamp_0", (3.5, 3.5, 2.58), (0.2, 0.2, 0.02), "lamp"))
    return plan


def _render(plan: Plan, tmp_path, pos, xyaxes) -> np.ndarray:
    spec = build_spec(plan, tmp_path)
    spec.worldbody.add_camera(name="cam", pos=pos, xyaxes=xyaxes, fovy=60.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, 120, 160) as r:
        r.update_scene(data, camera="cam")
        return r.render().mean(axis=2)


# (camera position, xyaxes, image region nearer the lamp, region farther): the north wall (face 'y')
# seen looking +y (image right = +x), the east wall (face 'x') looking +x (image right = -y), the floor
# cover (face 'z') from above (image right = +x, image up = +y).
VIEWS = {
    "north_wall": ((2.0, 0.3, 1.3), (1, 0, 0, 0, 0, 1), (slice(45, 75), slice(110, 160)), (slice(45, 75), slice(0, 50))),
    "east_wall": ((0.3, 2.0, 1.3), (0, -1, 0, 0, 0, 1), (slice(45, 75), slice(0, 50)), (slice(45, 75), slice(110, 160))),
    "floor": ((2.0, 2.0, 2.2), (1, 0, 0, 0, 1, 0), (slice(0, 40), slice(110, 160)), (slice(80, 120), slice(0, 50))),
}


@pytest.mark.parametrize("view", sorted(VIEWS))
def test_rendered_surfaces_are_brighter_near_the_lamp(view, tmp_path):
    """Real MuJoCo renders: the baked light map lands the right way round on every kind of face (columns
    and rows of a 2-D texture on a box), and without it the same view is lit evenly."""
    pos, xyaxes, near, far = VIEWS[view]
    flat = _render(_room_plan(), tmp_path / "flat", pos, xyaxes)
    plan = _room_plan()
    bake_light(plan, np.random.default_rng(1))
    lit = _render(plan, tmp_path / "lit", pos, xyaxes)
    assert flat[near].mean() == pytest.approx(flat[far].mean(), rel=0.05)
    assert lit[near].mean() > 1.3 * lit[far].mean(), (lit[near].mean(), lit[far].mean())


def test_bake_is_seeded_and_replaces_the_tiled_finishes(tmp_path):
    a = scenes.generate("apartment", 0, tmp_path / "a").plan
    b = scenes.generate("apartment", 0, tmp_path / "b").plan
    c = scenes.generate("apartment", 1, tmp_path / "c").plan
    lit = sorted(k for k in a.textures if k.startswith("lit_"))
    assert len(lit) >= 20 and lit == sorted(k for k in b.textures if k.startswith("lit_"))
    assert all(np.array_equal(a.textures[k], b.textures[k]) for k in lit)
    assert a.light_figures == b.light_figures != c.light_figures
    # every wall piece up to the ceiling and every floor cover now wears its own light map ...
    walls = [s for s in a.solids if s.name.startswith("floorcover") or (
        s.name.startswith(("wall", "coat")) and s.center[2] + s.half[2] >= a.wall_height_m - 0.01)]
    assert walls and all(a.materials[s.material].baked for s in walls)
    # ... and the tiled textures nothing wears any more are gone (they would be written and uploaded)
    used = {a.materials[s.material].texture for s in a.solids} | {a.materials[a.floor_material].texture,
                                                                   a.materials[a.ceiling_material].texture}
    assert set(a.textures) == used - {None}
    g = a.light_figures
    assert 0.2 <= g["gain_p5"] < g["gain_p50"] < g["gain_p95"] <= 1.0, g


def test_texture_density_changes_detail_not_light(tmp_path):
    one = scenes.generate("office", 2, tmp_path / "one", texture_density=1.0).plan.light_figures
    two = scenes.generate("office", 2, tmp_path / "two", texture_density=2.0).plan.light_figures
    assert one == two
