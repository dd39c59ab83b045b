"""The navigator contract: goals relative to the start, a 2-D pose from SLAM, a walk command back.

The task (harness/tasks/) calls reset(task) once with all K goals, then begin_goal(index) at the start
of each leg (0 first); the navigator heads for task.goals[index] and says WalkCommand(stop=True) when it
believes it has arrived. step() gets the SLAM system's online estimate turned into the base's 2-D pose
in the start frame (through the rig's nominal extrinsics) and that estimate's status ("tracking",
"lost", "relocalized": harness.types.TrackingStatus; "lost" for a step with no estimate). Ground truth
reaches only a navigator whose `oracle` is True, through OracleNavigator.set_ground_truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from harness.types import Frame, NavGroundTruth, NavTask, Pose2D, WalkCommand


@dataclass(frozen=True)
class NavDisplay:
    """What a navigator believes, for inspection only (the rerun recording draws it; nothing steers on it).

    Start frame (x forward, y left at the start, metres), like the goals and poses it is given.
    path_xy: (N, 2) the plan it is following now, None when it has none.
    occupancy: (H, W) int8 in nav_msgs/OccupancyGrid's convention (-1 unknown, 0 free .. 100 occupied),
    rows along y, columns along x; cell (0, 0) has its centre at origin_xy (m); resolution_m metres a
    cell. None when not asked for (display_state(grid=False)) or when it keeps no map."""

    path_xy: np.ndarray | None = None
    occupancy: np.ndarray | None = None
    origin_xy: np.ndarray | None = None
    resolution_m: float | None = None


@runtime_checkable
class Navigator(Protocol):
    name: str
    #: Camera streams it consumes (e.g. {"depth"} for occupancy mapping); empty for route followers.
    streams: frozenset[str]
    #: True for modes that steer on ground truth (`tour`): labelled oracle in every table.
    oracle: bool

    def reset(self, task: NavTask) -> None: ...

    def begin_goal(self, index: int) -> None: ...

    def step(self, t: float, pose: "Pose2D", status: str, frame: Frame | None) -> WalkCommand: ...

    def drain_events(self) -> list[dict]:
        """Its own happenings since the last call ({"type": ..., "reason": ..., more fields}), which the
        episode writes to events.jsonl (a plan, a replan, a goal given up and why); [] if none."""
        ...

    def stats(self) -> dict:
        """Figures for metrics.json: {"plan_ms": [every planning call, ms]} for nav.plan_ms_p95; {} if none."""
        ...

    def display_state(self, grid: bool = True) -> NavDisplay | None:
        """Its own map and plan as they are now, for the recording (read only; None: nothing to show).
        grid=False: the plan only (cheap: the recorder looks for a new plan often and the grid once a second)."""
        ...


@runtime_checkable
class OracleNavigator(Navigator, Protocol):
    """A navigator with oracle = True: before every step the harness tells it the truth."""

    def set_ground_truth(self, truth: NavGroundTruth) -> None: ...


class QuietNavigator:
    """Defaults for a navigator with nothing of its own to report: no events, no figures, no map or plan
    to show. Subclass it (the tour follower and the tests' navigators do) instead of writing the empty
    methods again."""

    def drain_events(self) -> list[dict]:
        return []

    def stats(self) -> dict:
        return {}

    def display_state(self, grid: bool = True) -> NavDisplay | None:
        return None
