"""Humanoid models, their walking controller and the support scan.

    robots.names() -> ["hsb_humanoid"]
    robots.get("hsb_humanoid") -> RobotModel (build_spec, attach_to -> RobotHandle)
    robots.walker.Walker(model, data, handle, gait="steady", seed=0)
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
