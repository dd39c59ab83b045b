"""A plain flat-floor scene for the walker's tests, soak and benchmark (the real scenes live in scenes/)."""

from __future__ import annotations

import mujoco

from harness.spec import PHYSICS_RATE_HZ


def flat_floor_spec(size_m: float = 50.0) -> mujoco.MjSpec:
    """An MjSpec with a plane named "floor" (size_m half extent), a light, and the physics timestep 1/600 s."""
    spec = mujoco.MjSpec()
    spec.modelname = "flat_floor"
    spec.option.timestep = 1.0 / PHYSICS_RATE_HZ
    floor = spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[size_m, size_m, 0.1])
    floor.rgba = [0.6, 0.6, 0.6, 1]
    spec.worldbody.add_light(name="sun", pos=[0, 0, 5], dir=[0, 0, -1], castshadow=False)
    return spec
