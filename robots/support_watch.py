"""Watch an episode for support the start-of-episode scan cannot see: forces applied from outside, a
model changed mid-run, and the robot resting on something other than its feet.

The scan (robots/scan.py) proves the compiled model clean before the first step; this watch runs at the
episode's contact-check tick (100 Hz) and at its end:

- `support_violation(d)`: `xfrc_applied` / `qfrc_applied` must stay zero and no MuJoCo callback
  (control, passive, actuator gain/bias/dynamics, contact filter) may be installed: each pushes the
  robot with no motor paying for it. Once a simulated second it also compares the model's physics
  digest with the start's.
- `contact_fall(d, t)`: contacts between the robot and anything but the floor are logged to the event
  log with their duration ("contact" at the start, "contact_end" with duration_s); a robot geom resting
  on something other than its feet for more than RESTING_LIMIT_S is a fall: a non-foot robot geom
  touching anything (the floor included), or any robot geom pressed against a non-floor object with more
  than LOAD_BEARING_N.
- `finish(t)`: closes open contacts and compares the digest of the model's physics arrays once more.
"""

from __future__ import annotations

import hashlib
from typing import Callable

import mujoco
import numpy as np

from robots.humanoid import RobotHandle
from robots.scan import robot_body_mask

RESTING_LIMIT_S = 0.5  # longer than a stumble's brush against a wall or a person, shorter than a lean
LOAD_BEARING_N = 20.0  # normal force (~3 % of the robot's weight) at which a touch carries load
DIGEST_EVERY_CALLS = 100  # at the 100 Hz tick: once a simulated second, 0.2-0.4 ms (under 1 % of a second's physics)

# MjModel arrays that decide the physics (the renderer may change lights and visuals, nothing else).
_PHYSICS_PREFIXES = ("body_", "jnt_", "dof_", "geom_", "site_", "actuator_", "eq_", "tendon_", "wrap_",
                     "pair_", "exclude_", "flex_", "hfield_", "mesh_vert", "qpos0", "qpos_spring")
_CALLBACKS = ("control", "passive", "act_gain", "act_bias", "act_dyn", "contactfilter")


def physics_digest(model: mujoco.MjModel) -> str:
    """SHA-1 hex digest of the model's physics: every array named by _PHYSICS_PREFIXES and every option."""
    h = hashlib.sha1()
    for name in _physics_array_names(model):
        arr = np.ascontiguousarray(getattr(model, name))
        h.update(name.encode())
        h.update(arr.tobytes())
    o = model.opt
    for name in sorted(o._float_fields + o._int_fields + o._floatarray_fields):
        h.update(name.encode())
        h.update(np.asarray(getattr(o, name), dtype=np.float64).tobytes())
    return h.hexdigest()


_ARRAY_NAMES: list[str] | None = None


def _physics_array_names(model: mujoco.MjModel) -> list[str]:
    global _ARRAY_NAMES
    if _ARRAY_NAMES is None:
        _ARRAY_NAMES = sorted(a for a in dir(model) if a.startswith(_PHYSICS_PREFIXES)
                              and isinstance(getattr(model, a), np.ndarray))
    return _ARRAY_NAMES


_CALLBACK_GETTERS = tuple((f"mjcb_{c}", getattr(mujoco, f"get_mjcb_{c}")) for c in _CALLBACKS)  # looked up once


def installed_callbacks() -> list[str]:
    """Names of the MuJoCo global callbacks that are set (mjcb_control, ...)."""
    return [name for name, get in _CALLBACK_GETTERS if get() is not None]


class SupportWatch:
    """The in-episode support check of one model. log(t, kind, **fields) writes an event."""

    def __init__(self, model: mujoco.MjModel, handle: RobotHandle, log: Callable[..., None]) -> None:
        self.model = model
        self.log = log
        self._digest = physics_digest(model)
        robot_body = robot_body_mask(model, model.body(handle.trunk_body).id)
        self._robot = robot_body[model.geom_bodyid]
        self._foot = np.zeros(model.ngeom, dtype=bool)
        for b in handle.foot_bodies.values():  # every geom of a foot body is a sole
            self._foot |= model.geom_bodyid == model.body(b).id
        self._floor = model.geom("floor").id
        # geom kinds for the fast path: 0 other, 1 floor, 2 robot sole, 3 robot elsewhere; a contact whose
        # kinds are (floor, sole) is ordinary walking and needs no further look
        kind = np.where(self._robot, np.where(self._foot, 2, 3), 0)
        kind[self._floor] = 1
        self._kind = kind.astype(np.int64)
        self._ordinary = np.zeros(16, dtype=bool)
        self._ordinary[[1 * 4 + 2, 2 * 4 + 1]] = True
        self._open: dict[tuple[int, int], float] = {}  # (robot geom, other geom) -> start of a logged contact
        self._resting: dict[tuple[int, int], float] = {}  # (robot body, other geom) -> since when it rests there
        self._force = np.zeros(6)
        self._calls = 0
        # after contact_fall: True when every contact was a sole on the floor (then the episode's
        # obstacle-contact test has nothing to find either)
        self.soles_on_floor_only = False

    def support_violation(self, d: mujoco.MjData) -> str:
        """'' while nothing pushes the robot from outside and the model is unchanged; otherwise the
        reason, naming what pushes."""
        if np.count_nonzero(d.xfrc_applied):  # count_nonzero: the cheapest test numpy has (~0.7 us)
            b = int(np.flatnonzero(np.any(d.xfrc_applied != 0, axis=1))[0])
            return f"xfrc_applied is non-zero on body {self.model.body(b).name!r}: {d.xfrc_applied[b].tolist()}"
        if np.count_nonzero(d.qfrc_applied):
            dof = int(np.flatnonzero(d.qfrc_applied)[0])
            joint = self.model.joint(int(self.model.dof_jntid[dof])).name
            return f"qfrc_applied is non-zero on dof {dof} (joint {joint!r}): {d.qfrc_applied[dof]:g}"
        cbs = installed_callbacks()
        if cbs:
            return f"MuJoCo callback(s) installed: {', '.join(cbs)}"
        self._calls += 1
        if self._calls % DIGEST_EVERY_CALLS == 0:
            return self._model_changed()
        return ""

    def contact_fall(self, d: mujoco.MjData, t: float) -> str:
        """Log contacts with non-floor things; '' or the reason the robot counts as fallen (resting on
        something other than its feet for more than RESTING_LIMIT_S)."""
        n = d.ncon
        k = self._kind[d.contact.geom[:n]]
        self.soles_on_floor_only = np.count_nonzero(self._ordinary[4 * k[:, 0] + k[:, 1]]) == n
        if self.soles_on_floor_only and not (self._open or self._resting):  # the common case: nothing to log
            return ""
        touching, resting = self._classify(d)
        for key in [k for k in self._open if k not in touching]:
            self._log_end(key, t)
        for key in touching:
            if key not in self._open:
                self._open[key] = t
                self.log(t, "contact", robot_geom=self._name(key[0]), other_geom=self._name(key[1]))
        self._resting = {k: self._resting.get(k, t) for k in resting}
        for (body, og), since in self._resting.items():
            if t - since > RESTING_LIMIT_S:
                return (f"robot body {self.model.body(body).name!r} rested on {self._name(og)!r} for "
                        f"{t - since:.2f} s (over {RESTING_LIMIT_S:g} s)")
        return ""

    def finish(self, t: float) -> str:
        """Close contacts still open at the end; '' or the reason the model's physics changed mid-episode."""
        for key in list(self._open):
            self._log_end(key, t)
        return self._model_changed()

    def _model_changed(self) -> str:
        if physics_digest(self.model) != self._digest:
            return "the model's physics parameters changed during the episode (digest of MjModel arrays)"
        return ""

    # ------------------------------------------------------------------------------------------
    def _classify(self, d: mujoco.MjData) -> tuple[set, set]:
        """(touching, resting) at this state: touching holds (robot geom, other geom) of contacts with
        anything but the floor; resting holds (robot body, other geom) of what rests on other than the feet
        (by body, so a load passed between two geoms of one body is one rest)."""
        n = d.ncon
        if n == 0:
            return set(), set()
        g = d.contact.geom[:n]
        g1, g2 = g[:, 0], g[:, 1]
        r1, r2 = self._robot[g1], self._robot[g2]
        rg = np.where(r1, g1, g2)
        og = np.where(r1, g2, g1)
        # a robot-other contact that is not a sole on the floor: rare, so the loop below seldom runs
        odd = np.flatnonzero((r1 != r2) & ~(self._foot[rg] & (og == self._floor)))
        touching, resting, load = set(), set(), {}
        for i in odd:
            geom, other = int(rg[i]), int(og[i])
            key = (int(self.model.geom_bodyid[geom]), other)
            if other != self._floor:
                touching.add((geom, other))
                mujoco.mj_contactForce(self.model, d, int(i), self._force)
                load[key] = load.get(key, 0.0) + abs(self._force[0])
            if not self._foot[geom]:
                resting.add(key)
        resting |= {k for k, f in load.items() if f > LOAD_BEARING_N}
        return touching, resting

    def _log_end(self, key: tuple[int, int], t: float) -> None:
        start = self._open.pop(key)
        self.log(t, "contact_end", robot_geom=self._name(key[0]), other_geom=self._name(key[1]),
                 duration_s=round(t - start, 6))

    def _name(self, g: int) -> str:
        return self.model.geom(g).name or f"geom #{g}"
