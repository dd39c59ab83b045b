"""The navigator contract: goals relative to the start, a 2-D pose from SLAM, a walk command back."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from harness.types import Frame, NavTask, Pose2D, WalkCommand


@runtime_checkable
class Navigator(Protocol):
    name: str
    #: Camera streams it consumes (e.g. {"depth"} for occupancy mapping); empty for route followers.
    streams: frozenset[str]
    #: True for modes that steer on ground truth (`tour`): labelled oracle in every table.
    oracle: bool

    def reset(self, task: NavTask) -> None: ...

    def step(self, t: float, pose: Pose2D, frame: Frame | None) -> WalkCommand: ...
