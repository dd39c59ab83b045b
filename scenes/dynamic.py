"""People-like moving obstacles: mocap bodies (capsule body, sphere head, 1.7 m tall) walking seeded
closed routes at their own pace. They are not in the free-space map (the map is the static scene).

The routes are pure data (`PersonRoute`); `pose_at` is a pure function of time; `Walkers.update`
writes the poses into MuJoCo's mocap arrays, the only MuJoCo-touching part.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .free_space import FreeSpaceMap
from .tours import sample_tour

PERSON_HEIGHT_M = 1.7
PERSON_RADIUS_M = 0.22


@dataclass(frozen=True)
class PersonRoute:
    """A closed route (M, 2) in world metres walked at speed_mps from arc length offset_m, looping."""

    body_name: str
    route_xy: np.ndarray
    speed_mps: float
    offset_m: float

    def pose_at(self, t: float) -> tuple[np.ndarray, float]:
        """(xy (2,), yaw rad) at sim time t seconds."""
        seg = np.linalg.norm(np.diff(self.route_xy, axis=0), axis=1)
        acc = np.concatenate([[0.0], np.cumsum(seg)])
        s = (self.offset_m + self.speed_mps * t) % acc[-1]
        i = int(np.clip(np.searchsorted(acc, s, side="right") - 1, 0, len(seg) - 1))
        f = (s - acc[i]) / max(seg[i], 1e-9)
        a, b = self.route_xy[i], self.route_xy[i + 1]
        d = b - a
        return a + f * d, float(np.arctan2(d[1], d[0]))


def plan_people(fm: FreeSpaceMap, n: int, rng: np.random.Generator, avoid_xy, avoid_radius_m: float = 2.0) -> list[PersonRoute]:
    """n routes, each a 15-40 m closed tour from its own random start at least avoid_radius_m from
    avoid_xy (the robot's start), walked at 0.7-1.2 m/s."""
    routes = []
    avoid = np.asarray(avoid_xy, dtype=np.float64)[:2]
    reach = fm.reachable_mask(avoid, 0.45)
    cells = np.argwhere(reach & (fm.clearance_map() >= 0.5))
    far = cells[np.linalg.norm(fm.cell_to_world(cells) - avoid, axis=1) >= avoid_radius_m]
    if len(far) == 0:
        raise ValueError("no room for dynamic obstacles: no free cell 2 m from the start")
    for k in range(n):
        home = fm.cell_to_world(far[int(rng.integers(len(far)))])
        route = sample_tour(fm, home, float(rng.uniform(15.0, 40.0)), rng, clearance_m=0.4)
        if len(route) < 3:
            route = np.array([home, home + 1e-3, home])
        routes.append(PersonRoute(f"scene/person_{k}", route, float(rng.uniform(0.7, 1.2)), 0.0))
    return routes


def add_people_bodies(spec: mujoco.MjSpec, routes: list[PersonRoute], rng: np.random.Generator) -> None:
    """A mocap body per route, placed at its t = 0 pose. Their geoms collide like the static scene."""
    for k, r in enumerate(routes):
        xy, yaw = r.pose_at(0.0)
        cloth = spec.add_material(name=f"person_cloth_{k}")
        cloth.rgba = [float(v) for v in rng.uniform(0.1, 0.9, size=3)] + [1.0]
        skin = spec.add_material(name=f"person_skin_{k}")
        tone = rng.uniform(0.35, 0.9)
        skin.rgba = [tone, tone * 0.75, tone * 0.6, 1.0]
        body = spec.worldbody.add_body(name=r.body_name, mocap=True, pos=[xy[0], xy[1], 0.0],
                                       quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        torso_half = (PERSON_HEIGHT_M - 0.24 - 2 * PERSON_RADIUS_M) / 2
        body.add_geom(name=f"{r.body_name}/body", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[PERSON_RADIUS_M, torso_half, 0],
                      pos=[0, 0, PERSON_RADIUS_M + torso_half], material=cloth.name)
        body.add_geom(name=f"{r.body_name}/head", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.12, 0, 0],
                      pos=[0, 0, PERSON_HEIGHT_M - 0.12], material=skin.name)


class Walkers:
    """Moves the people's mocap bodies; caches mocap indices per compiled model."""

    def __init__(self, routes: list[PersonRoute]):
        self.routes = routes
        self._ids: dict[int, list[int]] = {}

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> None:
        if not self.routes:
            return
        key = id(model)
        if key not in self._ids:
            ids = []
            for r in self.routes:
                b = model.body(r.body_name)
                if b.mocapid[0] < 0:
                    raise ValueError(f"body {r.body_name} is not a mocap body in this model")
                ids.append(int(b.mocapid[0]))
            self._ids = {key: ids}
        for mid, r in zip(self._ids[key], self.routes):
            xy, yaw = r.pose_at(t)
            data.mocap_pos[mid] = (xy[0], xy[1], 0.0)
            data.mocap_quat[mid] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
