"""People-like moving obstacles: mocap bodies (capsule body, sphere head, 1.7 m tall) walking seeded
closed routes at their own pace. They are not in the free-space map (the map is the static scene).

The routes are pure data (`PersonRoute`; `pose_at_s` is a pure function of the distance walked);
`Walkers.update` moves each person and writes the poses into MuJoCo's mocap arrays, the only
MuJoCo-touching part. People are kinematic (nothing pushes them), so they give way to other agents
(the robot) the way people do, and never walk into one:
- a move that would bring a person's centre closer than CONTACT_M to an agent is not made, unless it
  takes them further away;
- a person stops while an agent stands in their way just ahead, and walks on once the way is clear;
- after YIELD_PATIENCE_S of waiting they step ASIDE_M to the free side away from the agent and stand
  there until no agent is within CLEAR_M, then step back and walk on;
- with no free side, or when the agent has not gone by after ASIDE_PATIENCE_S (it may be waiting for
  someone else), they turn round and walk their route the other way.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from harness.types import in_lane_ahead

from .free_space import FreeSpaceMap
from .tours import sample_tour

PERSON_HEIGHT_M = 1.7
PERSON_RADIUS_M = 0.22
# A person stops when an agent's centre is within this distance ahead along their heading and within
# YIELD_HALF_WIDTH_M of their line: room for a 0.35 m-radius robot and a step of margin.
YIELD_AHEAD_M = 1.2
YIELD_HALF_WIDTH_M = 0.7
YIELD_PATIENCE_S = 2.0
ASIDE_M = 0.95  # how far a person steps off their route to let an agent pass
ASIDE_SPEED_MPS = 0.6
CLEAR_M = 1.8  # a person who stepped aside steps back once no agent is this close
ASIDE_PATIENCE_S = 4.0  # standing aside this long with the agent still there: turn round
CONTACT_M = 0.8  # closest a person walks up to an agent's centre (robot ~0.35 m + person 0.22 m + margin)
# A person walking their route with no agent this close cannot be in anyone's way (the lane ahead reaches
# hypot(YIELD_AHEAD_M, YIELD_HALF_WIDTH_M)) nor step inside CONTACT_M of one: they take the plain walk,
# computed without the checks. The 0.1 m covers rounding; the step's own length is added per update.
PLAIN_WALK_CLEAR_M = max(float(np.hypot(YIELD_AHEAD_M, YIELD_HALF_WIDTH_M)), CONTACT_M) + 0.1


@dataclass(frozen=True)
class PersonRoute:
    """A closed route (M, 2) in world metres walked at speed_mps from arc length offset_m, looping."""

    body_name: str
    route_xy: np.ndarray
    speed_mps: float
    offset_m: float

    @cached_property
    def _arc(self) -> np.ndarray:
        seg = np.linalg.norm(np.diff(self.route_xy, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    def pose_at_s(self, s_m: float) -> tuple[np.ndarray, float]:
        """(xy (2,), yaw rad) after walking s_m metres along the route (from its first point)."""
        acc = self._arc
        s = s_m % acc[-1]
        i = min(max(int(np.searchsorted(acc, s, side="right")) - 1, 0), len(acc) - 2)  # np.clip: 4x slower here
        seg = acc[i + 1] - acc[i]
        f = (s - acc[i]) / max(seg, 1e-9)
        a, b = self.route_xy[i], self.route_xy[i + 1]
        d = b - a
        return a + f * d, float(np.arctan2(d[1], d[0]))

    def pose_at(self, t: float) -> tuple[np.ndarray, float]:
        """(xy (2,), yaw rad) at sim time t seconds if nothing was in the way."""
        return self.pose_at_s(self.offset_m + self.speed_mps * t)

    @cached_property
    def _tables(self) -> tuple[list[float], list[tuple[float, float]], list[float]]:
        """(arc lengths, route points, segment yaws) as Python floats, for plain_walk_at_s."""
        yaws = []
        for a, b in zip(self.route_xy[:-1], self.route_xy[1:]):
            d = b - a
            yaws.append(float(np.arctan2(d[1], d[0])))  # as pose_at_s computes it
        return self._arc.tolist(), [tuple(p) for p in self.route_xy.tolist()], yaws

    def plain_walk_at_s(self, s_m: float) -> tuple[float, float, int]:
        """(x, y, segment index) of pose_at_s(s_m), equal to it bit for bit (the same IEEE operations on
        Python floats, the segment's yaw from a table: about 10x cheaper than the numpy scalars)."""
        acc, pts, _ = self._tables
        s = s_m % acc[-1]
        i = min(max(bisect.bisect_right(acc, s) - 1, 0), len(acc) - 2)
        f = (s - acc[i]) / max(acc[i + 1] - acc[i], 1e-9)
        (ax, ay), (bx, by) = pts[i], pts[i + 1]
        return ax + f * (bx - ax), ay + f * (by - ay), i

    def segment_yaw(self, i: int) -> float:
        """Heading (rad) of segment i, as pose_at_s gives it."""
        return self._tables[2][i]


def in_the_way(xy: np.ndarray, yaw: float, others_xy: np.ndarray) -> bool:
    """True when any of others_xy (K, 2) stands within YIELD_AHEAD_M ahead of a person at xy facing yaw
    and within YIELD_HALF_WIDTH_M of their line of walking."""
    return in_lane_ahead(xy, yaw, others_xy, YIELD_AHEAD_M, YIELD_HALF_WIDTH_M)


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
    """Moves the people's mocap bodies along their routes; each remembers how far it has walked (and
    whether they stepped aside), so a person who stopped to give way walks on from where they stood.
    free_map: where a person may step aside to (None: they turn round instead). Caches mocap indices."""

    def __init__(self, routes: list[PersonRoute], free_map: FreeSpaceMap | None = None):
        self.routes = routes
        self.free_map = free_map
        self._max_speed = max((r.speed_mps for r in routes), default=0.0)
        self._ids: dict[int, list[int]] = {}
        self._rows: dict[int, slice | list[int]] = {}
        self.reset()

    def reset(self) -> None:
        n = len(self.routes)
        self._s = [r.offset_m for r in self.routes]
        self._dir = [1.0] * n  # +1 along the route, -1 after turning round
        self._waited = [0.0] * n
        self._aside = [np.zeros(2) for _ in range(n)]  # current offset from the route (m)
        self._aside_to = [None] * n  # target offset while standing aside, None when not
        self._aside_t = [0.0] * n  # how long they have stood aside
        self._aside_dir = [1.0] * n  # the direction they walked when they stepped aside
        self._xy = np.array([r.pose_at_s(s)[0] for r, s in zip(self.routes, self._s)], dtype=np.float64).reshape(n, 2)
        self._t = 0.0
        self._quat: list[dict] = [{} for _ in range(n)]  # (segment, direction) -> mocap quaternion
        self._pos3 = np.zeros((n, 3))  # the mocap positions written: z = 0, they walk on the floor
        self._written: tuple | None = None  # (data id, quaternions) last written: unchanged ones are not re-sent

    def positions(self) -> np.ndarray:
        """(N, 2) world xy of the people as of the last update (where they are drawn)."""
        return self._xy.copy()

    def _pose(self, k: int) -> tuple[np.ndarray, float]:
        xy, yaw = self.routes[k].pose_at_s(self._s[k])
        return xy, (yaw if self._dir[k] > 0 else yaw + np.pi)

    def _free_side(self, xy: np.ndarray, yaw: float, others_xy) -> np.ndarray | None:
        """Offset to a free spot ASIDE_M to the left or right, the side away from the nearest agent first."""
        if self.free_map is None:
            return None
        left = np.array([-np.sin(yaw), np.cos(yaw)])
        others = np.asarray(others_xy, dtype=np.float64).reshape(-1, 2)
        nearest = others[np.argmin(np.linalg.norm(others - xy, axis=1))]
        sides = (-left, left) if float((nearest - xy) @ left) > 0.0 else (left, -left)
        for side in sides:
            if self.free_map.is_free(xy + ASIDE_M * side, PERSON_RADIUS_M):
                return ASIDE_M * side
        return None

    @staticmethod
    def _allowed(old_xy: np.ndarray, new_xy: np.ndarray, others: np.ndarray | None) -> bool:
        """A move keeps CONTACT_M from every agent, or at least does not get closer to one inside it."""
        if others is None or len(others) == 0:
            return True
        # the distances written out: np.linalg.norm costs more than the rest of a person's step
        a, b = others - new_xy, others - old_xy
        d_new = np.sqrt(a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1])
        d_old = np.sqrt(b[:, 0] * b[:, 0] + b[:, 1] * b[:, 1])
        return bool(np.all((d_new >= CONTACT_M) | (d_new >= d_old)))

    def _step(self, k: int, dt: float, others: np.ndarray | None) -> tuple[np.ndarray, float]:
        r = self.routes[k]
        here = self._xy[k]
        on_route, yaw = self._pose(k)
        if self._aside_to[k] is not None:  # stepping aside, standing aside, or stepping back
            self._aside_t[k] += dt
            near = others is not None and len(others) > 0 and float(np.min(np.linalg.norm(others - here, axis=1))) < CLEAR_M
            if near and self._aside_t[k] >= ASIDE_PATIENCE_S and self._dir[k] == self._aside_dir[k]:
                self._dir[k] = -self._dir[k]  # it is not going by: walk the route the other way
                on_route, yaw = self._pose(k)
            if self._dir[k] != self._aside_dir[k]:  # turned round: walk away, drifting back onto the route
                s_new = self._s[k] + self._dir[k] * r.speed_mps * dt
                n_off = float(np.linalg.norm(self._aside[k]))
                off_new = self._aside[k] * max(0.0, 1.0 - ASIDE_SPEED_MPS * dt / max(n_off, 1e-9))
                if self._allowed(here, r.pose_at_s(s_new)[0] + off_new, others):
                    self._s[k], self._aside[k] = s_new, off_new
                if float(np.linalg.norm(self._aside[k])) < 1e-3:
                    self._aside[k], self._aside_to[k] = np.zeros(2), None
                xy, yaw = self._pose(k)
                return xy + self._aside[k], yaw
            goal = self._aside_to[k] if near else np.zeros(2)
            delta = goal - self._aside[k]
            dist = float(np.linalg.norm(delta))
            off = self._aside[k] + delta * (min(dist, ASIDE_SPEED_MPS * dt) / dist) if dist > 1e-9 else goal
            if self._allowed(here, on_route + off, others):
                self._aside[k] = off
            if not near and float(np.linalg.norm(self._aside[k])) < 1e-6:
                self._aside[k], self._aside_to[k] = np.zeros(2), None  # back on the route: walk on
            return on_route + self._aside[k], yaw
        if in_the_way(on_route, yaw, others):
            self._waited[k] += dt
            if self._waited[k] >= YIELD_PATIENCE_S:  # give up waiting: step aside, or turn round
                self._waited[k] = 0.0
                side = self._free_side(on_route, yaw, others)
                if side is not None:
                    self._aside_to[k], self._aside_t[k], self._aside_dir[k] = side, 0.0, self._dir[k]
                else:
                    self._dir[k] = -self._dir[k]
                    on_route, yaw = self._pose(k)
            return on_route, yaw
        self._waited[k] = 0.0
        s_new = self._s[k] + self._dir[k] * r.speed_mps * dt
        xy_new, yaw_new = r.pose_at_s(s_new)
        if not self._allowed(here, xy_new, others):
            return on_route, yaw
        self._s[k] = s_new
        return xy_new, (yaw_new if self._dir[k] > 0 else yaw_new + np.pi)

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, t: float, others_xy: np.ndarray | None = None) -> None:
        """Advance everyone to sim time t (s); others_xy: (K, 2) positions of other agents that people
        give way to (None: nobody). A time before the last update starts the walk again from t = 0."""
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
            # a slice when the people's mocap rows run in order (they do: add_people_bodies adds them so),
            # cheaper to write than an index list
            contiguous = ids == list(range(ids[0], ids[0] + len(ids)))
            self._rows = {key: slice(ids[0], ids[0] + len(ids)) if contiguous else ids}
        if t < self._t:
            self.reset()
        dt = t - self._t
        self._t = t
        others = None if others_xy is None else np.asarray(others_xy, dtype=np.float64).reshape(-1, 2)
        plain = self._plain_walkers(dt, others)
        quat = []
        for k in range(len(self.routes)):
            q = self._plain_step(k, dt) if plain[k] else None
            if q is None:
                xy, yaw = self._step(k, dt, others)
                self._xy[k] = xy
                q = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
            quat.append(q)
        rows = self._rows[key]
        self._pos3[:, :2] = self._xy
        data.mocap_pos[rows] = self._pos3  # one write for everyone
        # Headings change only at a route's corners (plain walkers reuse one cached tuple per segment, so
        # the comparison is mostly by identity): re-send them only when one did, or to another MjData.
        if self._written is None or self._written[0] != id(data) or self._written[1] != quat:
            data.mocap_quat[rows] = quat
            self._written = (id(data), quat)

    def _plain_walkers(self, dt: float, others: np.ndarray | None) -> list[bool]:
        """Who walks plainly on this update: on their route, not aside, and no agent within
        PLAIN_WALK_CLEAR_M plus their step. _step would take the same walk for them; _plain_step makes it
        without the checks. Plain Python floats: for a handful of people and agents that is several times
        cheaper than numpy's per-call cost (a numpy version of this test took 49 us for 4 people)."""
        walking = [a is None for a in self._aside_to]
        if others is None or len(others) == 0:
            return walking
        agents = others.tolist()
        step_m = self._max_speed * abs(dt)
        plain = []
        for k, (x, y) in enumerate(self._xy.tolist()):
            # the same max as per person, taken once when no one's step can reach past the fixed clearance
            clear = PLAIN_WALK_CLEAR_M if CONTACT_M + 0.1 + step_m <= PLAIN_WALK_CLEAR_M else \
                max(PLAIN_WALK_CLEAR_M, CONTACT_M + 0.1 + self.routes[k].speed_mps * abs(dt))
            c2 = clear * clear
            if len(agents) == 1:  # the robot alone (the episode's case): no generator
                ax, ay = agents[0]
                plain.append(walking[k] and (x - ax) ** 2 + (y - ay) ** 2 > c2)
            else:
                plain.append(walking[k] and all((x - ax) ** 2 + (y - ay) ** 2 > c2 for ax, ay in agents))
        return plain

    def _plain_step(self, k: int, dt: float) -> tuple | None:
        """The walk on of a person with nobody near (what _step does then: waited reset, s advanced,
        self._xy[k] moved); returns their mocap quaternion, cached per segment and direction. None, with
        nothing changed, when the move is longer than the walk (a route that does not close jumps at its
        end): the clearance no longer proves it allowed, so _step decides."""
        r = self.routes[k]
        s_new = self._s[k] + self._dir[k] * r.speed_mps * dt
        x, y, seg = r.plain_walk_at_s(s_new)
        here = self._xy[k]
        if (x - here[0]) ** 2 + (y - here[1]) ** 2 > (r.speed_mps * abs(dt) + 0.05) ** 2:
            return None
        self._waited[k] = 0.0
        self._s[k] = s_new
        here[0], here[1] = x, y  # here is self._xy's row k
        q = self._quat[k].get((seg, self._dir[k]))
        if q is None:
            yaw = r.segment_yaw(seg)
            yaw = yaw if self._dir[k] > 0 else yaw + np.pi
            q = self._quat[k][(seg, self._dir[k])] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        return q
