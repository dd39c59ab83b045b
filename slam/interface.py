"""The SLAM system contract: small and stable, like Gymnasium's Env.

A system is told the rig once, then receives IMU samples and frames in time order, answers every frame
with an estimate, and at the end returns its final (globally optimized) trajectory, one pose per frame.
It receives only the streams it declares (no on_imu calls without "imu"; a frame's undeclared images
are None) and its RigInfo describes those streams only (harness/driver.py). Ground truth reaches only a
system whose `oracle` is True, through OracleSlamSystem.attach_ground_truth, before reset().
"""

from __future__ import annotations

from typing import Callable, Protocol, runtime_checkable

import numpy as np

from harness.types import Estimate, Frame, ImuSample, RigInfo, Trajectory


@runtime_checkable
class SlamSystem(Protocol):
    #: Registry name, written into metrics.json as episode.slam.
    name: str
    #: The streams this system consumes (a subset of harness.types.ALL_STREAMS); only these are rendered.
    streams: frozenset[str]
    #: True for a system that answers from ground truth (`oracle`): labelled oracle in every table.
    oracle: bool

    def reset(self, rig: RigInfo) -> None: ...

    def on_imu(self, sample: ImuSample) -> None: ...

    def on_frame(self, frame: Frame) -> Estimate: ...

    def finish(self) -> Trajectory: ...

    # Optional, read by the harness when present: `has_loop_closure` (class attribute: the constructor
    # takes loop_closure=False, which --no-loop-closure passes) and `stats` (a dict whose
    # "loop_closures" and "loop_closures_rejected" counts become slam.loop_closures[_rejected]).


@runtime_checkable
class OracleSlamSystem(SlamSystem, Protocol):
    """A system with oracle = True: the harness hands it a ground-truth lookup before reset()."""

    def attach_ground_truth(self, T_world_cam_of_frame: Callable[[int], np.ndarray]) -> None: ...
