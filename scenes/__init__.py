"""Procedural indoor scenes: apartment, office, warehouse, corridor.

    scene = scenes.generate("apartment", seed=0, asset_dir=Path("assets"))
    model = scene.spec.compile()

Everything random comes from the seed: the same (family, seed, texture_density, dynamic) gives the
same spec XML, textures and free-space map bit for bit.
"""

from __future__ import annotations

import pathlib

import numpy as np

from .build import build_free_map, build_spec
from .dynamic import add_people_bodies, plan_people
from .families import apartment, corridor, office, warehouse
from .free_space import FreeSpaceMap
from .layout import Streams
from .lighting import bake_light
from .scene import Scene
from .tours import choose_start

# Bump on any change that alters generated scenes (layouts, textures, lights, maps, tours).
SCENES_VERSION = "0.3.0"

_FAMILIES = {"apartment": apartment, "corridor": corridor, "office": office, "warehouse": warehouse}
_FAMILY_STREAM = {"apartment": 1, "corridor": 2, "office": 3, "warehouse": 4}

__all__ = ["SCENES_VERSION", "FreeSpaceMap", "Scene", "generate", "names"]


def names() -> list[str]:
    """The scene families, sorted."""
    return sorted(_FAMILIES)


def generate(family: str, seed: int, asset_dir: pathlib.Path, texture_density: float = 1.0, dynamic: int = 0) -> Scene:
    """Generate one scene. Writes its textures as PNG files into asset_dir (referenced by bare file
    name, spec.compiler.texturedir = asset_dir). texture_density in [0, 4] scales surface detail and
    poster count (1 = default); dynamic = number of people walking their own routes."""
    if family not in _FAMILIES:
        raise ValueError(f"unknown scene family {family!r}; valid families: {', '.join(names())}")
    if not (0.0 <= float(texture_density) <= 4.0):
        raise ValueError(f"texture_density must be in [0, 4], got {texture_density}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if int(dynamic) != dynamic or dynamic < 0:
        raise ValueError(f"dynamic must be a non-negative integer number of people, got {dynamic!r}")
    stream = _FAMILY_STREAM[family]
    streams = Streams.for_scene(stream, int(seed))
    plan = _FAMILIES[family].generate(streams, int(seed), float(texture_density))
    plan.light_figures = bake_light(plan, streams.light)  # after the plan is whole: lamps and windows are in it
    free_map = build_free_map(plan)
    start = choose_start(free_map, np.random.default_rng([stream, int(seed), 1]))
    spec = build_spec(plan, pathlib.Path(asset_dir))
    people = []
    if dynamic:
        # Their own stream: adding people changes nothing else in the scene.
        prng = np.random.default_rng([stream, int(seed), 2])
        people = plan_people(free_map, int(dynamic), prng, start[:2])
        add_people_bodies(spec, people, prng)
    return Scene(family=family, seed=int(seed), spec=spec, free_map=free_map, start=start,
                 texture_density=float(texture_density), plan=plan, people=people)
