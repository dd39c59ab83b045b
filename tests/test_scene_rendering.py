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


@pytest.mark.parametrize("family", scenes.names())
def test_head_camera_sees_floor_walls_and_ceiling(family, tmp_path):
    sc = scenes.generate(family, 0, tmp_path)
    handle = robots.get("hsb_humanoid").attach_to(sc.spec, *sc.start)
    rig = RigConfig.model_validate({"camera": {"width": 160, "height": 120}})
    mount = mount_rig(sc.spec, handle.head_body, handle.head_mount_pos, rig)
    model = sc.spec.compile()
    data = mujoco.MjData(model)
    free = model.joint(handle.root_joint).qposadr[0]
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
