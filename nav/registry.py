"""Navigators by name."""

from __future__ import annotations

from importlib import import_module

_BUILTIN: dict[str, str] = {
    "tour": "nav.tour:TourFollower",
    "ompl": "nav.ompl_nav:OmplNavigator",
}


def names() -> list[str]:
    return sorted(_BUILTIN)


def create(name: str, **options):
    if name not in _BUILTIN:
        raise ValueError(f"unknown navigator {name!r}; valid: {', '.join(names())}")
    module, attr = _BUILTIN[name].split(":")
    return getattr(import_module(module), attr)(**options)
