"""Humanoid models, their walking controller and the support scan.

    robots.names() -> ["hsb_humanoid"]
    robots.get("hsb_humanoid") -> RobotModel (build_spec, attach_to -> RobotHandle, handle(prefix))
    robots.walker.Walker(model, data, handle, gait="steady"|"human"|"aggressive")
        reset(data), set_command(vx, vy, yaw_rate), set_neck_target(yaw, pitch), set_look_around(dps),
        before_step(data) before every mj_step, fallen(data), fall_reason(data), touchdown_times
    robots.scan.scan_model_for_support(model, handle) -> [] when nothing holds the robot up
    robots.support_watch.SupportWatch(model, handle, log): support_violation(d), contact_fall(d, t), finish(t)
    robots.head_stats.head_statistics(t, p_world_head, R_world_head, touchdown_times) -> dict
    robots.soak.run_soak(minutes, seed, gait, look_around_dps) -> dict   (scripts/soak_walk.py)
    robots.bench.bench_walker(seconds) -> {"rtf_walker": ...}
    robots.testing.flat_floor_spec() -> MjSpec with a "floor" plane and the 1/600 s timestep
"""

from __future__ import annotations

from robots.humanoid import RobotHandle, RobotModel

_REGISTRY = {RobotModel.name: RobotModel}


def names() -> list[str]:
    """Names of the robots this package provides."""
    return sorted(_REGISTRY)


def get(name: str) -> RobotModel:
    """The robot model called `name`; ValueError listing the valid names if unknown."""
    try:
        return _REGISTRY[name]()
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; valid robots: {', '.join(names())}") from None


__all__ = ["names", "get", "RobotModel", "RobotHandle"]
