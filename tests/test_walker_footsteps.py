"""Footstep planning (pure maths): step lengths, turning, and the reach / clearance limits."""

import math

import numpy as np
import pytest

from robots.walker.footsteps import LEFT, RIGHT, clamp_step, foot_from_body, plan_steps

LIMITS = dict(min_width_m=0.13, max_width_m=0.36, max_forward_m=0.36, max_backward_m=0.24,
              max_splay_rad=0.45, max_toe_in_rad=0.35)


def test_straight_steps_advance_by_speed_times_period_and_alternate_feet():
    stance = foot_from_body(np.zeros(3), RIGHT, 0.1)
    steps = plan_steps(stance, RIGHT, (0.4, 0.0, 0.0), 4, 0.45, 0.1, **LIMITS)
    assert [s for _, s in steps] == [LEFT, RIGHT, LEFT, RIGHT]
    xs = [f[0] for f, _ in steps]
    np.testing.assert_allclose(np.diff(xs), 0.18, atol=1e-12)
    for f, side in steps:
        assert f[1] == pytest.approx(0.1 if side == LEFT else -0.1)


def test_turning_in_place_turns_yaw_rate_times_period_per_step():
    stance = foot_from_body(np.zeros(3), RIGHT, 0.1)
    steps = plan_steps(stance, RIGHT, (0.0, 0.0, 0.6), 6, 0.45, 0.1, **LIMITS)
    yaws = np.unwrap([stance[2]] + [f[2] for f, _ in steps])
    np.testing.assert_allclose(np.diff(yaws), 0.27, atol=1e-9)
    # the body turns about its centre: every foot stays 0.1 m from the start point
    for f, _ in steps:
        assert math.hypot(f[0], f[1]) == pytest.approx(0.1, abs=1e-9)


def test_clamp_keeps_the_swing_foot_clear_and_in_reach():
    stance = np.array([0.0, -0.1, 0.0])  # right foot
    crossing = clamp_step(stance, RIGHT, np.array([0.6, -0.15, 1.0]), **LIMITS)
    assert crossing[0] == pytest.approx(0.36)  # forward reach
    assert crossing[1] - stance[1] == pytest.approx(0.13)  # no closer than min width, on the left
    assert crossing[2] == pytest.approx(0.45)  # splay limit (toes apart for a left foot turning left)
    toe_in = clamp_step(stance, RIGHT, np.array([0.0, 0.1, -1.0]), **LIMITS)
    assert toe_in[2] == pytest.approx(-0.35)
