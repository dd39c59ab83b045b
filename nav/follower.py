"""Tracking a timed path with walker commands, and the detectors that trigger recovery.

`TrajectoryFollower.command` is a feedback law on the reference of a PathTrajectory (nav/trajectory.py):
body-frame position error (e_x ahead, e_y left) and heading error e_yaw, all from the online pose:
    vx       = vx_ref cos(e_yaw) + k_x e_x
    vy       = k_y e_y                                   (the walker's small sideways range)
    yaw_rate = yaw_rate_ref + k_yaw e_yaw + k_lat e_y    (k_lat only while moving forward)
each clipped to `CommandLimits`, inside the walker's accepted range (robots/walker: vx -0.2..0.6 m/s,
vy +-0.1 m/s, yaw rate +-0.6 rad/s). The reference clock runs slower when the robot lags (the walker
answers a command change within about a step), and stops when the error exceeds `hold_error_m`, so
the reference never runs away from a robot that is behind.

`StuckDetector`: no progress of the base over a window while commanded to move. Recovery sequences
(turn in place to re-acquire tracking, back off) live in nav/ompl_nav.py, which owns the modes.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from harness.types import Pose2D, WalkCommand, wrap_angle
from nav.trajectory import PathTrajectory


@dataclass(frozen=True)
class CommandLimits:
    """What the follower may command: inside the walker's soak-proven range, with margin."""

    vx_min: float = -0.15
    vx_max: float = 0.5
    vy_max: float = 0.08
    yaw_rate_max: float = 0.5

    def clip(self, vx: float, vy: float, yaw_rate: float) -> WalkCommand:
        return WalkCommand(float(np.clip(vx, self.vx_min, self.vx_max)), float(np.clip(vy, -self.vy_max, self.vy_max)),
                           float(np.clip(yaw_rate, -self.yaw_rate_max, self.yaw_rate_max)))


@dataclass(frozen=True)
class FollowerGains:
    k_x: float = 0.8  # 1/s
    k_y: float = 0.6  # 1/s
    k_yaw: float = 1.2  # 1/s
    k_lat: float = 1.0  # rad/s per m of sideways error while moving
    slow_error_m: float = 0.12  # the reference clock slows beyond this error ...
    hold_error_m: float = 0.35  # ... and stops beyond this one
    hold_yaw_rad: float = 0.35  # likewise for the heading error in turns


class TrajectoryFollower:
    """Follows one PathTrajectory; `command(t, pose)` each camera tick, `finished` when it is done."""

    def __init__(self, traj: PathTrajectory, t_start: float, gains: FollowerGains | None = None,
                 limits: CommandLimits | None = None) -> None:
        self.traj = traj
        self.gains = gains or FollowerGains()
        self.limits = limits or CommandLimits()
        self.tau = 0.0  # trajectory time reached by the reference clock, s
        self._t_last = t_start

    @property
    def finished(self) -> bool:
        return self.tau >= self.traj.duration

    def reference(self) -> tuple[float, float, float, float, float, float]:
        return self.traj.sample(self.tau)

    def command(self, t: float, pose: Pose2D, rate: float = 1.0) -> WalkCommand:
        """The command at sim time t (s) for the estimated pose. rate in [0, 1]: the reference runs at this
        share of the trajectory's speed (0: it stands where it is, and the base holds on it)."""
        g = self.gains
        dt = max(0.0, t - self._t_last)
        self._t_last = t
        x, y, yaw, vx_ref, _vy_ref, w_ref = self.traj.sample(self.tau)
        vx_ref, w_ref = rate * vx_ref, rate * w_ref
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        dx, dy = x - pose.x, y - pose.y
        e_x, e_y = c * dx + s * dy, -s * dx + c * dy
        e_yaw = wrap_angle(yaw - pose.yaw)
        err = math.hypot(e_x, e_y)
        # Reference clock: full speed when on track, slower as the robot lags, held beyond the limits.
        scale = float(np.clip((g.hold_error_m - err) / (g.hold_error_m - g.slow_error_m), 0.0, 1.0))
        if abs(e_yaw) > g.hold_yaw_rad:
            scale = 0.0
        self.tau = min(self.tau + rate * scale * dt, self.traj.duration)
        moving = vx_ref > 0.05
        vx = vx_ref * max(0.0, math.cos(e_yaw)) + g.k_x * e_x
        if not moving:  # turning in place: hold position, do not creep
            vx = float(np.clip(g.k_x * e_x, -0.08, 0.08))
        w = w_ref + g.k_yaw * e_yaw + (g.k_lat * e_y if moving else 0.0)
        return self.limits.clip(vx, g.k_y * e_y, w)


class StuckDetector:
    """True when the base moved less than min_progress_m over the last window_s seconds of commanded
    motion (turns in place and standing still do not count as commanded motion)."""

    def __init__(self, window_s: float = 8.0, min_progress_m: float = 0.15) -> None:
        self.window_s = window_s
        self.min_progress_m = min_progress_m
        self._hist: deque[tuple[float, float, float]] = deque()

    def reset(self) -> None:
        self._hist.clear()

    def update(self, t: float, pose: Pose2D, cmd: WalkCommand) -> bool:
        if abs(cmd.vx) < 0.05 and abs(cmd.vy) < 0.03:
            self._hist.clear()  # not trying to translate: nothing to judge
            return False
        self._hist.append((t, pose.x, pose.y))
        while self._hist and t - self._hist[0][0] > self.window_s:
            self._hist.popleft()
        if t - self._hist[0][0] < 0.95 * self.window_s:
            return False
        xy = np.array([(h[1], h[2]) for h in self._hist])
        return bool(np.max(np.linalg.norm(xy - xy[-1], axis=1)) < self.min_progress_m)
