"""The head camera sees a closed, lit building in every family: no undrawn (black, no-depth) regions.

Guards against render-speed tricks that silently drop geometry: a floor or ceiling that is not drawn
reads as black pixels with no depth return (seen once when the geom order was changed)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import robots
import scenes
from harness.sim.rig import mount_rig
from harness.sim.render import RigRenderer
from harness.spec import RigConfig


def _robot_in_scene(family, tmp_path):
    """(model, data, mount, rig, qpos address of the free joint) of the robot at a scene's start, 160x120."""
    sc = scenes.generate(family, 0, tmp_path)
    handle = robots.get("hsb_humanoid").attach_to(sc.spec, *sc.start)
    rig = RigConfig.model_validate({"camera": {"width": 160, "height": 120}})
    mount = mount_rig(sc.spec, handle.head_body, handle.head_mount_pos, rig)
    model = sc.spec.compile()
    data = mujoco.MjData(model)
    return model, data, mount, rig, model.joint(handle.root_joint).qposadr[0]


@pytest.mark.parametrize("family", scenes.names())
def test_head_camera_sees_floor_walls_and_ceiling(family, tmp_path):
    model, data, mount, rig, free = _robot_in_scene(family, tmp_path)
    with RigRenderer(model, mount, rig, frozenset({"left", "depth"})) as renderer:
        for yaw in np.linspace(0.0, 2.0 * np.pi, 4, endpoint=False):
            data.qpos[free + 3:free + 7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
            mujoco.mj_forward(model, data)
            img = renderer.render(data)
            no_return = np.mean(img["depth"] <= 0.0)
            black = np.mean(img["left"].astype(int).sum(axis=2) < 15)
            assert no_return < 0.01, f"{family} yaw {yaw:.2f}: {no_return:.1%} of pixels have no depth return"
            assert black < 0.05, f"{family} yaw {yaw:.2f}: {black:.1%} of pixels are black"
            # the camera looks at a room: both the floor (below the horizon) and something above it
            z = img["depth"][img["depth"] > 0]
            assert 0.2 < np.median(z) < 30.0


@pytest.mark.parametrize("family", ["apartment", "warehouse"])
def test_culling_and_ordering_change_nothing_visible(family, tmp_path):
    """Geoms culled outside the view and drawn near to far give the image MuJoCo's own order gives, in
    both cameras (the right one is culled with the left frustum grown by the baseline)."""
    model, data, mount, rig, free = _robot_in_scene(family, tmp_path)
    streams = frozenset({"left", "right", "depth"})
    with RigRenderer(model, mount, rig, streams) as fast, RigRenderer(model, mount, rig, streams) as plain:
        assert fast._geoms.ok, "the mjvGeom layout check failed: culling is off (slower, still correct)"
        plain._geoms.ok = False  # MuJoCo's order, nothing culled
        drawn = []
        for yaw in np.linspace(0.0, 2.0 * np.pi, 6, endpoint=False):
            data.qpos[free + 3:free + 7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
            mujoco.mj_forward(model, data)
            a, b = fast.render(data), plain.render(data)
            drawn.append(fast.geoms_drawn / plain.geoms_drawn)
            for key in ("left", "right"):
                differ = np.abs(a[key].astype(int) - b[key].astype(int)).max(axis=2) > 8
                # only where two coplanar faces meet may the other one win the depth test
                assert differ.mean() < 0.005, f"{family} yaw {yaw:.2f} {key}: {differ.mean():.2%} of pixels differ"
            depth_differ = np.abs(a["depth"] - b["depth"]) > 0.01
            assert depth_differ.mean() < 0.005
    assert np.mean(drawn) < 0.7  # culling does drop what is out of view


def test_a_submitted_frame_shows_its_own_state_while_physics_steps_on(tmp_path):
    """submit() captures the state it is given: stepping data on before collect() changes nothing in
    the images (left, depth and the right pass drawn in collect), and they equal a plain render."""
    model, data, mount, rig, free = _robot_in_scene("apartment", tmp_path)
    streams = frozenset({"left", "right", "depth"})
    with RigRenderer(model, mount, rig, streams) as r:
        mujoco.mj_forward(model, data)
        expected = r.render(data)
        r.submit(data)
        data.qpos[free + 3:free + 7] = [np.cos(0.5), 0.0, 0.0, np.sin(0.5)]  # turned by 1 rad meanwhile
        mujoco.mj_forward(model, data)
        seen = []
        got = r.collect(between=lambda part: seen.append(sorted(part)))
        assert seen == [["depth", "left"]]  # the left pass is read before the right one is drawn
        for key in streams:
            assert np.array_equal(got[key], expected[key]), key
        assert not np.array_equal(r.render(data)["left"], expected["left"])  # the turn is visible
        with pytest.raises(RuntimeError, match="no frame submitted"):
            r.collect()
