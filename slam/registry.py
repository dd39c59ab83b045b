"""SLAM systems by name: built-in ones, and third-party ones through the `hsb.slam` entry point group."""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points
from typing import Callable

# name -> "module:factory" (or a factory itself); imported lazily so listing names costs nothing.
_BUILTIN: dict[str, str | Callable] = {
    "oracle": "slam.oracle:OracleSlam",
    "rgbd_vo": "slam.rgbd_vo:RgbdVO",
    "seed-vo": "slam.seed_vo:SeedVO",
    "rgbd": "slam.rgbd:RgbdSlam",
    "stereo": "slam.stereo:StereoSlam",
    "vio": "slam.vio:VioSlam",
    "mono": "slam.mono:MonoSlam",
}


def _entry_point_systems() -> dict[str, object]:
    return {ep.name: ep for ep in entry_points(group="hsb.slam")}


def names() -> list[str]:
    return sorted(set(_BUILTIN) | set(_entry_point_systems()))


def factory(name: str) -> Callable:
    """The class (or factory) of a system by registry name, not instantiated; ValueError naming the
    valid ones otherwise."""
    if name in _BUILTIN:
        if callable(_BUILTIN[name]):
            return _BUILTIN[name]
        module, attr = _BUILTIN[name].split(":")
        return getattr(import_module(module), attr)
    eps = _entry_point_systems()
    if name in eps:
        return eps[name].load()
    raise ValueError(f"unknown SLAM system {name!r}; valid: {', '.join(names())}")


def has_loop_closure(name: str) -> bool:
    """Whether the system declares loop closure that `loop_closure=False` turns off (class attribute
    `has_loop_closure`, False when absent)."""
    return bool(getattr(factory(name), "has_loop_closure", False))


def create(name: str, **options):
    """A new system instance by registry name; ValueError naming the valid ones otherwise."""
    return factory(name)(**options)


def check_options(name: str, options: dict) -> None:
    """ValueError naming the option that the SLAM system `name` does not take (its constructor decides)."""
    from harness.options import check_constructor_options

    check_constructor_options(factory(name), f"SLAM system {name!r}", options)
