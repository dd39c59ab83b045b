"""Timing a checked 2-D path with Ruckig, under the limits the walker has proven.

Ruckig times per-axis profiles, not paths, so the path is parameterized by arc length s along each
straight segment and by yaw at each corner, and Ruckig times one single-target profile per piece
(the community edition sends trajectories with intermediate waypoints to a cloud service, which fails
offline), chained with via velocities:
- TURN: at the start and at every corner sharper than `collinear_rad`, turn in place from rest to rest
  to the next segment's heading (yaw profile; the body frame sees only a yaw rate);
- MOVE: along a run of (near-)collinear segments, s from 0 to the run's length, passing each inner
  vertex at a via velocity (Ruckig profiles from (v_in) to (v_out)), from rest and back to rest.
So the body-frame velocity is (ds/dt, 0) with yaw fixed while moving, and (0, 0) with a yaw rate while
turning: vy is always 0, vx is in [0, vx_max], every piece starts and ends on the previous piece's
state (velocity and acceleration continuous at junctions). Ruckig does not wrap yaw: targets are
unwrapped relative to the current yaw (the shortest turn).

Limits default below the walker's accepted range (robots/walker: vx -0.2..0.6 m/s, vy +-0.1 m/s, yaw
rate +-0.6 rad/s), leaving the tracking controller headroom for its corrections; the issue asks for a
base yaw rate p95 under 0.6 rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from harness.types import wrap_angle


@dataclass(frozen=True)
class MotionLimits:
    """Trajectory limits: forward speed m/s, accel m/s^2, jerk m/s^3; yaw rate rad/s, rad/s^2, rad/s^3."""

    v_max: float = 0.42
    a_max: float = 0.30
    j_max: float = 0.8
    yaw_rate_max: float = 0.40
    yaw_acc_max: float = 0.6
    yaw_jerk_max: float = 1.5


@dataclass
class _Piece:
    kind: str  # "turn" | "move"
    t0: float  # s, trajectory time at the piece's start
    duration: float
    xy0: np.ndarray  # where the piece starts (m)
    heading: float  # rad: the move's direction, or the turn's start yaw
    profile: object  # ruckig.Trajectory, 1 DOF
    vertices: np.ndarray | None = None  # move: (M, 2) polyline it follows (collinear within tolerance)


@dataclass
class PathTrajectory:
    """A timed path: sample(t) -> (x, y, yaw, vx_body, vy_body, yaw_rate), metres, radians, seconds."""

    pieces: list[_Piece] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return self.pieces[-1].t0 + self.pieces[-1].duration if self.pieces else 0.0

    def _piece_at(self, t: float) -> _Piece:
        for p in self.pieces:
            if t < p.t0 + p.duration:
                return p
        return self.pieces[-1]

    def sample(self, t: float) -> tuple[float, float, float, float, float, float]:
        """The reference at trajectory time t (clamped to [0, duration])."""
        p = self._piece_at(min(max(t, 0.0), self.duration))
        tau = min(max(t - p.t0, 0.0), p.duration)
        pos, vel, _acc = p.profile.at_time(tau)
        if p.kind == "turn":
            return float(p.xy0[0]), float(p.xy0[1]), float(wrap_angle(pos[0])), 0.0, 0.0, float(vel[0])
        xy = _point_along(p.vertices, pos[0])
        return float(xy[0]), float(xy[1]), float(p.heading), float(vel[0]), 0.0, 0.0

    def sample_grid(self, dt: float = 0.05) -> np.ndarray:
        """(N, 7) rows t, x, y, yaw, vx_body, vy_body, yaw_rate every dt seconds, the end included."""
        ts = np.append(np.arange(0.0, self.duration, dt), self.duration)
        return np.array([[t, *self.sample(t)] for t in ts])

    def accelerations(self, dt: float = 0.05) -> np.ndarray:
        """(N, 3) rows t, forward acceleration m/s^2, yaw acceleration rad/s^2, from Ruckig's profiles."""
        ts = np.append(np.arange(0.0, self.duration, dt), self.duration)
        out = []
        for t in ts:
            p = self._piece_at(t)
            _, _, acc = p.profile.at_time(min(max(t - p.t0, 0.0), p.duration))
            out.append([t, acc[0] if p.kind == "move" else 0.0, acc[0] if p.kind == "turn" else 0.0])
        return np.array(out)


class TrajectoryError(RuntimeError):
    """Ruckig refused a piece (it should not for rest-to-rest profiles within limits)."""


def time_path(path_xy: np.ndarray, yaw0: float, limits: MotionLimits | None = None,
              collinear_rad: float = 0.03, final_yaw: float | None = None, v0: float = 0.0,
              keep_going_rad: float = 0.0, yaw_rate0: float = 0.0) -> PathTrajectory:
    """Ruckig timing of the polyline path_xy (N, 2) m starting at heading yaw0 (rad), ending at rest.

    final_yaw: turn to this heading at the end (None: keep the last segment's heading).
    v0, keep_going_rad: a replanned path whose first segment lies within keep_going_rad of the current
    heading starts moving at v0 m/s without a turn in place (the follower's heading feedback takes up the
    small difference), so a replan while walking does not stop the walker; otherwise it starts at rest.
    yaw_rate0: the yaw rate (rad/s) the first turn in place starts from (a replan during a turn)."""
    lim = limits or MotionLimits()
    path = _drop_repeats(np.asarray(path_xy, dtype=np.float64).reshape(-1, 2))
    traj = PathTrajectory()
    t, yaw = 0.0, float(yaw0)
    runs = _collinear_runs(path, collinear_rad)
    for k, run in enumerate(runs):
        heading = _heading(run[0], run[1])
        v_start = 0.0
        if k == 0 and v0 > 0.0 and abs(wrap_angle(heading - yaw)) <= keep_going_rad:
            yaw, v_start = heading, min(float(v0), lim.v_max)
        t, yaw = _add_turn(traj, t, run[0], yaw, heading, lim, yaw_rate0 if k == 0 and v_start == 0.0 else 0.0)
        seg = np.linalg.norm(np.diff(run, axis=0), axis=1)
        try:
            prof = _profile(0.0, v_start, float(seg.sum()), 0.0, lim.v_max, lim.a_max, lim.j_max, forward=True)
        except TrajectoryError:  # too short to stop from v0 without reversing: start this one at rest
            if v_start == 0.0:
                raise
            t, yaw = _add_turn(traj, t, run[0], float(yaw0), heading, lim)
            prof = _profile(0.0, 0.0, float(seg.sum()), 0.0, lim.v_max, lim.a_max, lim.j_max, forward=True)
        traj.pieces.append(_Piece("move", t, prof.duration, run[0].copy(), heading, prof, run))
        t += prof.duration
    if final_yaw is not None:
        _add_turn(traj, t, path[-1], yaw, float(final_yaw), lim)
    if not traj.pieces:  # already there, facing the right way: a zero-length hold
        traj.pieces.append(_Piece("turn", 0.0, 0.0, path[-1].copy(), yaw, _profile(yaw, 0.0, yaw, 0.0, lim.yaw_rate_max,
                                                                                     lim.yaw_acc_max, lim.yaw_jerk_max)))
    return traj


def turn_in_place(xy: np.ndarray, yaw0: float, angle_rad: float, limits: MotionLimits | None = None) -> PathTrajectory:
    """A rest-to-rest turn in place at xy (m) from yaw0 by angle_rad (rad, counter-clockwise positive,
    not wrapped: 2 pi is a full look around) under the yaw limits."""
    lim = limits or MotionLimits()
    prof = _profile(float(yaw0), 0.0, float(yaw0) + float(angle_rad), 0.0, lim.yaw_rate_max, lim.yaw_acc_max,
                    lim.yaw_jerk_max)
    return PathTrajectory([_Piece("turn", 0.0, prof.duration, np.asarray(xy, dtype=np.float64).copy(), float(yaw0), prof)])


def _add_turn(traj: PathTrajectory, t: float, xy: np.ndarray, yaw: float, heading: float,
              lim: MotionLimits, w0: float = 0.0) -> tuple[float, float]:
    target = yaw + wrap_angle(heading - yaw)  # unwrapped: the shortest way round
    if abs(target - yaw) < 1e-6 and w0 == 0.0:
        return t, target
    w0 = float(np.clip(w0, -lim.yaw_rate_max, lim.yaw_rate_max))
    prof = _profile(yaw, w0, target, 0.0, lim.yaw_rate_max, lim.yaw_acc_max, lim.yaw_jerk_max)
    traj.pieces.append(_Piece("turn", t, prof.duration, xy.copy(), yaw, prof))
    return t + prof.duration, target


def _profile(p0: float, v0: float, p1: float, v1: float, v_max: float, a_max: float, j_max: float,
             forward: bool = False):
    """One-DOF Ruckig profile from (p0, v0, a=0) to (p1, v1, a=0), velocity in [0, v_max] when forward
    (never backwards along a path), else [-v_max, v_max]."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [p0], [v0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [p1], [v1], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_max], [a_max], [j_max]
    if forward:
        inp.min_velocity = [0.0]
    traj = Trajectory(1)
    result = Ruckig(1).calculate(inp, traj)
    if result != Result.Working:
        raise TrajectoryError(f"Ruckig refused a profile {p0:.3f}->{p1:.3f} (v {v0:.2f}->{v1:.2f}): {result}")
    return traj


def _heading(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(b[1] - a[1], b[0] - a[0])


def _drop_repeats(path: np.ndarray, eps: float = 1e-4) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > eps])
    return path[keep]


def _collinear_runs(path: np.ndarray, tol_rad: float) -> list[np.ndarray]:
    """Split the polyline at every vertex that turns by more than tol_rad: each run is walked without
    stopping, each split is a turn in place."""
    if len(path) < 2:
        return []
    runs, start = [], 0
    for i in range(1, len(path) - 1):
        turn = wrap_angle(_heading(path[i], path[i + 1]) - _heading(path[i - 1], path[i]))
        if abs(turn) > tol_rad:
            runs.append(path[start:i + 1])
            start = i
    runs.append(path[start:])
    return runs


def _point_along(vertices: np.ndarray, s: float) -> np.ndarray:
    """The point at arc length s (m) along the polyline vertices (M, 2), clamped to its ends."""
    seg = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    acc = np.concatenate([[0.0], np.cumsum(seg)])
    s = min(max(s, 0.0), acc[-1])
    i = min(int(np.searchsorted(acc, s, side="right")) - 1, len(seg) - 1)
    f = (s - acc[i]) / seg[i] if seg[i] > 0 else 0.0
    return vertices[i] + f * (vertices[i + 1] - vertices[i])
