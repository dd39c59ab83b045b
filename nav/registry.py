"""Navigators by name: "module:factory" strings imported only when asked (or a factory itself)."""

from __future__ import annotations

from importlib import import_module
from typing import Callable

_BUILTIN: dict[str, str | Callable] = {
    "tour": "nav.tour:TourFollower",
    "ompl": "nav.ompl_nav:OmplNavigator",
}


def names() -> list[str]:
    return sorted(_BUILTIN)


def factory(name: str) -> Callable:
    """The class (or factory) of a navigator by name, not instantiated; ValueError naming the valid ones."""
    if name not in _BUILTIN:
        raise ValueError(f"unknown navigator {name!r}; valid: {', '.join(names())}")
    target = _BUILTIN[name]
    if callable(target):
        return target
    module, attr = target.split(":")
    return getattr(import_module(module), attr)


def create(name: str, **options):
    """A new navigator by name; ValueError naming the valid ones otherwise."""
    return factory(name)(**options)


def check_options(name: str, options: dict) -> None:
    """ValueError naming the option that the navigator `name` does not take (its constructor decides)."""
    from harness.options import check_constructor_options

    check_constructor_options(factory(name), f"navigator {name!r}", options)
