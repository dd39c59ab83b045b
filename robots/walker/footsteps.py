"""Footstep planning from a body-frame velocity command (pure maths).

A foot pose is (x, y, yaw) of the sole point under the ankle, world frame, m and rad. The body pose
that a stance foot implies is the foot moved half the stance width towards the body's centre line.
Each step advances the body by the command integrated over one step period; the stepping foot lands
half the stance width to its side of the new body pose.
"""

from __future__ import annotations

import math

import numpy as np

LEFT, RIGHT = 0, 1


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def side_sign(side: int) -> float:
    """+1 for the left foot (body +y), -1 for the right."""
    return 1.0 if side == LEFT else -1.0


def body_from_foot(foot: np.ndarray, side: int, half_width_m: float) -> np.ndarray:
    """Body pose (x, y, yaw) implied by a foot of `side` at `foot` (x, y, yaw)."""
    c, s = math.cos(foot[2]), math.sin(foot[2])
    off = -side_sign(side) * half_width_m
    return np.array([foot[0] - s * off, foot[1] + c * off, foot[2]])


def foot_from_body(body: np.ndarray, side: int, half_width_m: float) -> np.ndarray:
    c, s = math.cos(body[2]), math.sin(body[2])
    off = side_sign(side) * half_width_m
    return np.array([body[0] - s * off, body[1] + c * off, body[2]])


def advance_body(body: np.ndarray, vx: float, vy: float, dyaw: float, period_s: float) -> np.ndarray:
    """Body pose after one step period at body-frame velocity (vx, vy) m/s and yaw change dyaw rad."""
    yaw_mid = body[2] + 0.5 * dyaw
    c, s = math.cos(yaw_mid), math.sin(yaw_mid)
    dx, dy = vx * period_s, vy * period_s
    return np.array([body[0] + c * dx - s * dy, body[1] + s * dx + c * dy, wrap(body[2] + dyaw)])


def clamp_step(stance: np.ndarray, stance_side: int, target: np.ndarray, min_width_m: float,
               max_width_m: float, max_forward_m: float, max_backward_m: float, max_splay_rad: float,
               max_toe_in_rad: float) -> np.ndarray:
    """Keep the swing foot's landing pose reachable and clear of the stance foot.

    Limits, in the stance foot's frame: lateral distance in [min_width, max_width] on the swing side,
    forward/backward reach, and the yaw difference between the feet: up to max_splay_rad with the toes
    apart, up to max_toe_in_rad with the toes turned towards each other.
    """
    c, s = math.cos(stance[2]), math.sin(stance[2])
    dx, dy = target[0] - stance[0], target[1] - stance[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    sgn = -side_sign(stance_side)  # the swing foot is on the other side
    ly_side = min(max(sgn * ly, min_width_m), max_width_m)
    lx = min(max(lx, -max_backward_m), max_forward_m)
    ly = sgn * ly_side
    dyaw = wrap(target[2] - stance[2])
    # Turning away from the stance foot opens the feet; turning towards it brings the toes together.
    lim_open, lim_close = max_splay_rad, max_toe_in_rad
    if sgn > 0:  # swing foot is the left one: positive yaw opens
        dyaw = min(max(dyaw, -lim_close), lim_open)
    else:
        dyaw = min(max(dyaw, -lim_open), lim_close)
    return np.array([stance[0] + c * lx - s * ly, stance[1] + s * lx + c * ly, wrap(stance[2] + dyaw)])


def plan_steps(stance: np.ndarray, stance_side: int, cmd: tuple[float, float, float], n: int,
               period_s: float, half_width_m: float, heading_err_rad: float = 0.0,
               heading_gain: float = 0.5, **limits) -> list[tuple[np.ndarray, int]]:
    """The next `n` footsteps [(pose, side), ...] from a stance foot, for command (vx, vy, yaw_rate).

    heading_err_rad (reference heading minus the stance foot's heading) is fed back into the first
    step's yaw change (gain heading_gain, at most 0.1 rad a step; the caller bounds the error it keeps)
    so that the walked heading follows the integrated yaw-rate command.
    """
    vx, vy, wz = cmd
    steps = []
    foot, side = np.asarray(stance, dtype=float), stance_side
    for k in range(n):
        body = body_from_foot(foot, side, half_width_m)
        dyaw = wz * period_s + (max(-0.1, min(0.1, heading_gain * heading_err_rad)) if k == 0 else 0.0)
        nxt_side = 1 - side
        target = foot_from_body(advance_body(body, vx, vy, dyaw, period_s), nxt_side, half_width_m)
        if limits:
            target = clamp_step(foot, side, target, **limits)
        steps.append((target, nxt_side))
        foot, side = target, nxt_side
    return steps
