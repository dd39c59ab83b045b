"""Tasks: what the episode is for (dm_control's robot / arena / task split). A task owns its sampling
(the tour's route, pointnav's goals), what it hands the navigator (reset(NavTask), begin_goal), when the
episode ends, and the nav.* metrics. The episode loop asks the task, never the navigator's name.

    task = make_task(spec, scene, T_world_start)
    task.start(navigator, extras)                 # reset(task.nav_task + extras), begin_goal(0)
    each navigation step: decision = task.after_step(t, base_xy_true, command)
        decision.end: the episode is over (events to log in decision.events)
        decision.stand: a leg just ended; the walker stands for this step
    task.finish(base_xy_true) when the episode ends otherwise (fall, duration cap)
    task.nav_metrics(collisions), task.episode_fields()  ->  metrics.json
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from harness.types import NavTask, WalkCommand

# Random streams of the tasks, each from the episode seed and its own fixed key (harness/episode.py
# lists every stream's key): the tour's route and pointnav's goals.
RNG_TOUR = 201
RNG_GOALS = 202


@dataclass
class Decision:
    """What the task says after a navigation step: end the episode, stand (a leg just ended), and the
    events to write to events.jsonl as (type, fields); command: the navigator's, which the episode
    gives the walker unless the task ended the episode or the leg."""

    end: bool = False
    stand: bool = False
    events: list[tuple[str, dict]] = field(default_factory=list)
    command: WalkCommand | None = None


class Task(Protocol):
    name: str
    nav_task: NavTask

    def start(self, navigator, extras: dict | None = None) -> None:
        """extras: what the robot knows of its own body (rig, camera height, ...), put into
        nav_task.extras before the navigator's reset."""
        ...

    def after_step(self, t: float, base_xy: np.ndarray, command: WalkCommand) -> Decision: ...

    def finish(self, base_xy: np.ndarray) -> None: ...

    def nav_metrics(self, collisions: int, plan_ms=None) -> dict: ...

    def route_world_xy(self) -> np.ndarray: ...

    def episode_fields(self) -> dict: ...


TASKS = ("tour", "pointnav")


def task_name_for(nav: str) -> str:
    """The tour follower drives the tour; any other navigator does point-goal navigation."""
    return "tour" if nav == "tour" else "pointnav"


def make_task(spec, scene, T_world_start: np.ndarray) -> Task:
    """The task of an EpisodeSpec on a generated scene; T_world_start: the start frame (4x4)."""
    if task_name_for(spec.nav) == "tour":
        from harness.tasks.tour import TourTask

        return TourTask(scene, T_world_start, spec.tour_length_m, spec.success_radius_m,
                        np.random.default_rng([spec.seed, RNG_TOUR]))
    from harness.tasks.pointnav import PointNavTask

    return PointNavTask(scene.free_map, T_world_start, spec.goals, spec.success_radius_m,
                        np.random.default_rng([spec.seed, RNG_GOALS]), nav_rate_hz=spec.rig.camera.rate_hz)


def to_start_frame(T_world_start: np.ndarray, xy_world: np.ndarray) -> np.ndarray:
    """World xy points (N,2) into the start frame (x forward, y left at the start)."""
    c, s = T_world_start[0, 0], T_world_start[1, 0]
    d = np.asarray(xy_world, dtype=float) - T_world_start[:2, 3]
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def to_world_frame(T_world_start: np.ndarray, xy_start: np.ndarray) -> np.ndarray:
    """Start-frame xy points (N,2) into the world frame (the inverse of to_start_frame)."""
    c, s = T_world_start[0, 0], T_world_start[1, 0]
    p = np.asarray(xy_start, dtype=float).reshape(-1, 2)
    return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=1) + T_world_start[:2, 3]
