"""`--nav tour`: an oracle route follower. It steers on ground truth along a seeded route, so every SLAM
system sees the same sensor data for the same seed. Labelled oracle in every table.

Pure pursuit with a look-ahead point on the route, yaw-rate limited for the walker; turns in place when
the heading error is large; says stop after the last waypoint. It steers on the true base pose and the
true positions of people that the harness gives it before every step (set_ground_truth: it is an
oracle), not on the SLAM pose that step() is handed. It stands and waits while a
person is just ahead on its way, as people in the scene do for it; after waiting `backoff_after_s` it
steps back for `backoff_s` to give them room (again while it waits, never beyond `backoff_max_m`) (a person never walks closer than 0.8 m to it, so one it
came close to can be hemmed in until it does).
"""

from __future__ import annotations

import math

import numpy as np

from harness.types import Frame, NavGroundTruth, NavTask, Pose2D, WalkCommand, in_lane_ahead, wrap_angle
from nav.interface import QuietNavigator


_WAIT_REASON = "someone in the way"


class TourFollower(QuietNavigator):  # its waits go out with the command (WalkCommand.event); it plans nothing
    name = "tour"
    streams: frozenset[str] = frozenset()
    oracle = True
    version = "1.0"  # recorded as versions.slam / versions.nav: bump when what it answers changes

    def __init__(
        self,
        speed_mps: float = 0.45,
        max_yaw_rate: float = 0.5,
        lookahead_m: float = 0.6,
        arrive_radius_m: float = 0.3,
        turn_in_place_rad: float = 1.0,
        wait_ahead_m: float = 1.4,
        wait_half_width_m: float = 0.7,
        backoff_after_s: float = 6.0,
        backoff_s: float = 4.0,
        backoff_speed_mps: float = 0.2,
        backoff_max_m: float = 1.2,
    ) -> None:
        self.speed_mps = speed_mps
        self.max_yaw_rate = max_yaw_rate
        self.lookahead_m = lookahead_m
        self.arrive_radius_m = arrive_radius_m
        self.turn_in_place_rad = turn_in_place_rad
        self._route = np.zeros((0, 2))
        self.wait_ahead_m = wait_ahead_m
        self.wait_half_width_m = wait_half_width_m
        self.backoff_after_s, self.backoff_s, self.backoff_speed_mps = backoff_after_s, backoff_s, backoff_speed_mps
        self.backoff_max_m = backoff_max_m
        self._wait_at = np.zeros(2)  # where the current wait began
        self._wait_since = None  # sim time the current wait began
        self._progress = 0  # index of the route segment we are on: the route is followed in order
        self._truth: NavGroundTruth | None = None  # set before every step by the harness
        self.waits = 0  # times it stopped for someone in its way
        self._waiting = False

    def set_ground_truth(self, truth: NavGroundTruth) -> None:
        """Oracle: the true base pose and people (K, 2), start frame, for the next step."""
        self._truth = truth

    def _someone_in_the_way(self, p: np.ndarray, yaw: float) -> bool:
        return in_lane_ahead(p, yaw, self._truth.people_xy, self.wait_ahead_m, self.wait_half_width_m)

    def reset(self, task: NavTask) -> None:
        if task.route is None or len(task.route) < 2:
            raise ValueError("tour navigation needs a route of at least 2 waypoints in the task")
        self._route = np.asarray(task.route, dtype=float)
        self._progress = 0
        self.waits = 0
        self._waiting = False

    def begin_goal(self, index: int) -> None:
        """The tour has one goal, the route's end (the start again): nothing to switch."""

    def _advance(self, p: np.ndarray) -> None:
        # Move the progress index forward past waypoints we are already near or beyond; never back.
        r = self._route
        window = min(len(r), self._progress + 12)
        d = np.linalg.norm(r[self._progress:window] - p, axis=1)
        self._progress += int(np.argmin(d))

    def _lookahead_point(self, p: np.ndarray) -> np.ndarray:
        r = self._route
        for i in range(self._progress, len(r)):
            if np.linalg.norm(r[i] - p) >= self.lookahead_m:
                return r[i]
        return r[-1]

    def step(self, t: float, pose: Pose2D, status: str, frame: Frame | None) -> WalkCommand:
        """pose, status: the SLAM estimate's, unused (this follower steers on set_ground_truth's pose)."""
        if self._truth is None:
            raise RuntimeError("the tour follower is an oracle: set_ground_truth() must come before step()")
        pose = self._truth.base
        p = np.array([pose.x, pose.y])
        self._advance(p)
        if self._progress >= len(self._route) - 3 and np.linalg.norm(self._route[-1] - p) < self.arrive_radius_m:
            return WalkCommand(stop=True)
        blocked = self._someone_in_the_way(p, pose.yaw)
        if blocked:
            event = None
            if not self._waiting:
                self.waits += 1
                self._wait_since, self._wait_at = t, p.copy()
                event = "wait"
            self._waiting = True
            waited = t - self._wait_since
            # Back along the way it came (free: it just walked it) to give them room, again every
            # backoff_after_s + backoff_s while it waits, but never more than backoff_max_m from where the
            # wait began: backing off without a bound walked it into a wall (apartment seed 0, --dynamic 3).
            if waited >= self.backoff_after_s + self.backoff_s:
                self._wait_since, waited = t, 0.0
            room = np.linalg.norm(p - self._wait_at) < self.backoff_max_m
            if room and self.backoff_after_s <= waited < self.backoff_after_s + self.backoff_s:
                return WalkCommand(-self.backoff_speed_mps, 0.0, 0.0, event=event, reason=_WAIT_REASON)
            return WalkCommand(0.0, 0.0, 0.0, event=event, reason=_WAIT_REASON)
        self._waiting = False
        target = self._lookahead_point(p)
        dx, dy = target - p
        heading_err = wrap_angle(math.atan2(dy, dx) - pose.yaw)
        yaw_rate = float(np.clip(1.5 * heading_err, -self.max_yaw_rate, self.max_yaw_rate))
        if abs(heading_err) > self.turn_in_place_rad:
            return WalkCommand(0.0, 0.0, yaw_rate)
        # Slow down in turns so the walker's path stays on the route.
        vx = self.speed_mps * max(0.3, math.cos(heading_err)) * (1.0 - 0.5 * abs(yaw_rate) / self.max_yaw_rate)
        return WalkCommand(vx, 0.0, yaw_rate)
