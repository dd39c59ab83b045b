"""The navigator contract: goals relative to the start, a 2-D pose from SLAM, a walk command back.

The task (harness/tasks/) calls reset(task) once with all K goals, then begin_goal(index) at the start
of each leg (0 first); the navigator heads for task.goals[index] and says WalkCommand(stop=True) when it
believes it has arrived. step() gets the SLAM system's online estimate turned into the base's 2-D pose
in the start frame (through the rig's nominal extrinsics) and that estimate's status ("tracking",
"lost", "relocalized": harness.types.TrackingStatus; "lost" for a step with no estimate). Ground truth
reaches only a navigator whose `oracle` is True, through OracleNavigator.set_ground_truth.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from harness.types import Frame, NavGroundTruth, NavTask, Pose2D, WalkCommand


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


@runtime_checkable
class OracleNavigator(Navigator, Protocol):
    """A navigator with oracle = True: before every step the harness tells it the truth."""

    def set_ground_truth(self, truth: NavGroundTruth) -> None: ...


class QuietNavigator:
    """Defaults for a navigator with nothing of its own to report: no events, no figures. Subclass it
    (the tour follower and the tests' navigators do) instead of writing the two empty methods again."""

    def drain_events(self) -> list[dict]:
        return []

    def stats(self) -> dict:
        return {}
