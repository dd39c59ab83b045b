"""Timing a checked 2-D path with Ruckig, under the limits the walker has proven.

Ruckig times per-axis profiles, not paths, so the path is parameterized by arc length s along each
straight run and by yaw at each corner, and Ruckig times one single-target profile per piece (the
community edition sends trajectories with intermediate waypoints to a cloud service, which fails
offline), chained with via velocities:
- MOVE: along a run of (near-)collinear segments, from a via speed at its start (0 after a stop) to
  the via speed at its end (a Ruckig profile from (s0, v_in, a=0) to (s1, v_out, a=0));
- CURVE: a corner taken while walking: at a constant via speed v_c the heading follows a rest-to-rest
  Ruckig yaw profile from one run's heading to the next (yaw rate and yaw acceleration 0 at both ends,
  jerk-limited), so the base traces a smooth symmetric curve from d before the corner vertex to d after
  it. The curve's size scales with v_c (its yaw profile does not depend on it), so v_c is the speed the
  turn angle allows: the curve cuts inside the vertex by at most `corner_deviation_m` (the planner
  keeps one cell, 0.05 m, more clearance than the inflation) and takes at most 45 % of either run.
  Shallow corners pass near full speed; where that speed would be below `corner_v_min`, instead
- TURN: stop at the vertex and turn in place from rest to rest to the next heading (the body frame
  sees only a yaw rate); also at the start, and at the end when a final yaw is asked for.
So the body-frame velocity is (ds/dt, 0) with the yaw along the direction of travel: vy is always 0,
vx is in [0, vx_max], and every piece starts on the previous piece's end state (speed, yaw rate and
their accelerations continuous at junctions). Ruckig does not wrap yaw: targets are unwrapped relative
to the current yaw (the shortest turn).

Limits default below the walker's accepted range (robots/walker: vx -0.2..0.6 m/s, vy +-0.1 m/s, yaw
rate +-0.6 rad/s), leaving the tracking controller headroom for its corrections; the issue asks for a
base yaw rate p95 under 0.6 rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from harness.metrics.navigation import path_length_m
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
    corner_deviation_m: float = 0.04  # a corner walked through cuts inside its vertex by at most this
    corner_v_min: float = 0.1  # a corner that allows less speed than this: stop and turn in place


@dataclass
class _Piece:
    kind: str  # "turn" | "move"
    t0: float  # s, trajectory time at the piece's start
    duration: float
    xy0: np.ndarray  # where the piece starts (m)
    heading: float  # rad: the move's direction, or the turn's start yaw
    profile: object  # ruckig.Trajectory, 1 DOF: s (move) or yaw (turn, curve)
    vertices: np.ndarray | None = None  # move: (M, 2) polyline it follows (collinear within tolerance)
    s0: float = 0.0  # move: arc length along vertices where the piece starts (after a curve), m
    speed: float = 0.0  # curve: its constant speed, m/s
    curve_t: np.ndarray | None = None  # curve: (K,) times, s, and ...
    curve_xy: np.ndarray | None = None  # ... (K, 2) points of the base, m, start frame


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
        if p.kind == "curve":
            x = np.interp(tau, p.curve_t, p.curve_xy[:, 0])
            y = np.interp(tau, p.curve_t, p.curve_xy[:, 1])
            return float(x), float(y), float(wrap_angle(p.heading + pos[0])), p.speed, 0.0, float(vel[0])
        xy = _point_along(p.vertices, p.s0 + pos[0])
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
            out.append([t, acc[0] if p.kind == "move" else 0.0, acc[0] if p.kind != "move" else 0.0])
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
    yaw_rate0: the yaw rate (rad/s) the first turn in place starts from (a replan during a turn).
    Corners are walked through at the speed their angle allows, or turned in place (module docstring)."""
    lim = limits or MotionLimits()
    path = _drop_repeats(np.asarray(path_xy, dtype=np.float64).reshape(-1, 2))
    runs = _collinear_runs(path, collinear_rad)
    corners = [_corner_plan(runs[k], runs[k + 1], lim) for k in range(len(runs) - 1)]
    while True:
        try:
            traj = _build(runs, corners, path, yaw0, lim, final_yaw, v0, keep_going_rad, yaw_rate0)
            break
        except _RunTooShort as exc:  # a via speed this run cannot reach or shed: stop at that corner instead
            if not any(c is not None for c in corners[max(exc.run - 1, 0):exc.run + 1]):
                raise TrajectoryError(str(exc)) from None
            k = exc.run if exc.run < len(corners) and corners[exc.run] is not None else exc.run - 1
            corners[k] = None
    return traj


class _RunTooShort(Exception):
    def __init__(self, run: int) -> None:
        super().__init__(f"run {run} is too short for its via speeds")
        self.run = run


@dataclass
class _Corner:
    """A corner walked through: speed m/s, trims d_in / d_out (m before / after the vertex), the yaw
    profile (from 0 to the turn angle, rad, rest to rest), and the curve at unit speed: (K,) times s,
    (K, 2) points in the incoming run's frame from the origin (m per m/s)."""

    speed: float
    d_in: float
    d_out: float
    profile: object
    t: np.ndarray
    xy_unit: np.ndarray


def _corner_plan(run_in: np.ndarray, run_out: np.ndarray, lim: MotionLimits) -> _Corner | None:
    """How the corner between two runs is walked through, or None (stop and turn in place there)."""
    h_in, h_out = _heading(run_in[-2], run_in[-1]), _heading(run_out[0], run_out[1])
    turn = float(wrap_angle(h_out - h_in))
    if abs(turn) < 1e-6 or abs(turn) > 0.5 * math.pi:
        return None
    prof = _profile(0.0, 0.0, turn, 0.0, lim.yaw_rate_max, lim.yaw_acc_max, lim.yaw_jerk_max)
    t = np.linspace(0.0, prof.duration, max(int(prof.duration / 0.01), 2) + 1)
    yaw = np.array([prof.at_time(tau)[0][0] for tau in t])
    # the base at unit speed: integrate the heading (trapezoids), in the incoming run's frame
    step = np.diff(t)[:, None] * 0.5 * (np.stack([np.cos(yaw[:-1]), np.sin(yaw[:-1])], axis=1)
                                        + np.stack([np.cos(yaw[1:]), np.sin(yaw[1:])], axis=1))
    xy = np.vstack([[0.0, 0.0], np.cumsum(step, axis=0)])
    dx, dy = xy[-1]
    # the vertex: where the incoming line (the x axis) meets the outgoing one through the curve's end
    d_out = dy / math.sin(turn)
    d_in = dx - d_out * math.cos(turn)
    cut = float(np.min(np.linalg.norm(xy - [d_in, 0.0], axis=1)))  # inside the vertex, per unit speed
    room = 0.45 * min(path_length_m(run_in), path_length_m(run_out))
    v = min(lim.v_max, lim.corner_deviation_m / max(cut, 1e-9), room / max(d_in, d_out, 1e-9))
    if v < lim.corner_v_min:
        return None
    return _Corner(v, v * d_in, v * d_out, prof, t, xy)


def _build(runs, corners, path, yaw0, lim, final_yaw, v0, keep_going_rad, yaw_rate0) -> PathTrajectory:
    traj = PathTrajectory()
    t, yaw = 0.0, float(yaw0)
    for k, run in enumerate(runs):
        heading = _heading(run[0], run[1])
        c_in = corners[k - 1] if k > 0 else None
        c_out = corners[k] if k < len(corners) else None
        s_start = c_in.d_out if c_in else 0.0
        s_end = path_length_m(run) - (c_out.d_in if c_out else 0.0)
        v_out = c_out.speed if c_out else 0.0
        if c_in is not None:
            v_start = c_in.speed  # the curve ended on this run's heading at its speed
        else:
            v_start = 0.0
            if k == 0 and v0 > 0.0 and abs(wrap_angle(heading - yaw)) <= keep_going_rad:
                yaw, v_start = heading, min(float(v0), lim.v_max)
            t, yaw = _add_turn(traj, t, run[0], yaw, heading, lim, yaw_rate0 if k == 0 and v_start == 0.0 else 0.0)
        try:
            prof = _profile(0.0, v_start, s_end - s_start, v_out, lim.v_max, lim.a_max, lim.j_max, forward=True)
        except TrajectoryError:
            if k == 0 and c_in is None and v_start > 0.0 and v_out == 0.0:
                # too short to stop from v0 without reversing: start this one at rest
                t, yaw = _add_turn(traj, t, run[0], float(yaw0), heading, lim)
                prof = _profile(0.0, 0.0, s_end - s_start, 0.0, lim.v_max, lim.a_max, lim.j_max, forward=True)
            elif c_in is None and c_out is None:
                raise
            else:
                raise _RunTooShort(k) from None
        if s_end - s_start <= 0.0:
            raise _RunTooShort(k)
        traj.pieces.append(_Piece("move", t, prof.duration, _point_along(run, s_start), heading, prof, run, s0=s_start))
        t += prof.duration
        yaw = heading
        if c_out is not None:
            t, yaw = _add_curve(traj, t, _point_along(run, s_end), heading, c_out)
    if final_yaw is not None:
        _add_turn(traj, t, path[-1], yaw, float(final_yaw), lim)
    if not traj.pieces:  # already there, facing the right way: a zero-length hold
        traj.pieces.append(_Piece("turn", 0.0, 0.0, path[-1].copy(), yaw, _profile(yaw, 0.0, yaw, 0.0, lim.yaw_rate_max,
                                                                                     lim.yaw_acc_max, lim.yaw_jerk_max)))
    return traj


def _add_curve(traj: PathTrajectory, t: float, xy: np.ndarray, heading: float, c: _Corner) -> tuple[float, float]:
    """Append corner c's curve, starting at xy on heading (rad) at c.speed; (end time, end yaw)."""
    cs, sn = math.cos(heading), math.sin(heading)
    R = np.array([[cs, -sn], [sn, cs]])
    pts = xy + c.speed * c.xy_unit @ R.T
    turn = float(c.profile.at_time(c.profile.duration)[0][0])
    traj.pieces.append(_Piece("curve", t, c.profile.duration, xy.copy(), heading, c.profile, speed=c.speed,
                              curve_t=c.t, curve_xy=pts))
    return t + c.profile.duration, heading + turn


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
    from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [p0], [v0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [p1], [v1], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_max], [a_max], [j_max]
    if forward:
        inp.min_velocity = [0.0]
    traj = Trajectory(1)
    try:
        result = Ruckig(1).calculate(inp, traj)
    except RuckigError as exc:  # no profile (e.g. a via speed it cannot shed in time)
        raise TrajectoryError(f"Ruckig refused a profile {p0:.3f}->{p1:.3f} (v {v0:.2f}->{v1:.2f}): {exc}") from None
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
