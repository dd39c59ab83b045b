"""The Scene: what scenes.generate returns, the MjSpec plus everything sampled on its free-space map."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import tours
from .dynamic import PersonRoute, Walkers
from .free_space import FreeSpaceMap
from .layout import Plan


@dataclass
class Scene:
    """One generated scene (no robot). start = (x, y, yaw) in world metres / radians with >= 0.6 m
    clearance. Static geoms are named "scene/..." (the floor "floor"); people are mocap bodies named
    in dynamic_body_names, moved by update_dynamic."""

    family: str
    seed: int
    spec: mujoco.MjSpec
    free_map: FreeSpaceMap
    start: tuple[float, float, float]
    texture_density: float = 1.0
    plan: Plan | None = field(default=None, repr=False)
    people: list[PersonRoute] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self._walkers = Walkers(self.people, self.free_map)

    @property
    def dynamic_body_names(self) -> list[str]:
        return [p.body_name for p in self.people]

    def sample_tour(self, length_m: float, rng: np.random.Generator, clearance_m: float = 0.45) -> np.ndarray:
        """(M, 2) world waypoints every ~0.3 m from the start back to it, about length_m long,
        obstacle-free at clearance_m (walls and furniture), smoothed for a walker."""
        return tours.sample_tour(self.free_map, self.start[:2], length_m, rng, clearance_m)

    def update_dynamic(self, model: mujoco.MjModel, data: mujoco.MjData, t: float,
                       others_xy: np.ndarray | None = None) -> None:
        """Move the people-like mocap bodies on to sim time t (s); they give way to agents at others_xy
        ((K, 2) world metres, e.g. the robot) standing just ahead of them. No-op without people."""
        self._walkers.update(model, data, t, others_xy)

    def people_xy(self) -> np.ndarray:
        """(N, 2) world positions of the people as of the last update_dynamic ((0, 2) without people)."""
        return self._walkers.positions()
