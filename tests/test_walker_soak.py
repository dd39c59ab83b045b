"""Long random-command soaks (slow: `make test-slow`); scripts/soak_walk.py runs the full 12-minute ones."""

import pytest

from robots.soak import random_commands, run_soak, stop_and_go_commands, tracking_errors, window_velocity


def test_random_commands_are_seeded_and_in_range():
    a, b = random_commands(5, 120.0), random_commands(5, 120.0)
    assert a == b and a != random_commands(6, 120.0)
    for seg in a[1:]:
        assert -0.2 <= seg.cmd[0] <= 0.6 and -0.1 <= seg.cmd[1] <= 0.1 and -0.6 <= seg.cmd[2] <= 0.6
        assert seg.t1 - seg.t0 <= 6.0


def test_window_velocity_and_tracking_scores_on_a_known_path():
    import numpy as np

    t = np.linspace(0.0, 4.0, 401)
    yaw = 0.3 * t  # turning 0.3 rad/s while moving 0.5 m/s forward along the heading
    xy = np.cumsum(np.stack([0.5 * np.cos(yaw), 0.5 * np.sin(yaw)], axis=1) * 0.01, axis=0)
    vx, vy, wz = window_velocity(t, xy, yaw)
    assert vx == pytest.approx(0.5, rel=0.01) and abs(vy) < 0.01 and wz == pytest.approx(0.3)
    s = tracking_errors([{"cmd": (0.5, 0.0, 0.3), "achieved": (vx, vy, wz)},
                         {"cmd": (0.2, 0.0, 0.0), "achieved": (0.3, 0.0, 0.15)}])
    assert s["windows_within_spec_frac"] == 0.5
    assert s["vx_track_err_frac_max"] == pytest.approx(0.5)
    assert s["yaw_track_err_rad_s_max"] == pytest.approx(0.15)


@pytest.mark.slow
@pytest.mark.parametrize("gait", ["steady", "human"])
def test_three_minute_soak_without_a_fall(gait):
    r = run_soak(3.0, seed=11, gait=gait)
    assert r["falls"] == 0, r["fall_reasons"]
    assert r["speed_track_err_frac"] < 0.2 and r["yaw_track_err_rad_s"] < 0.1


def test_stop_and_go_without_a_fall():
    """Stopping and stepping off again, as a navigator does: seed 1 fell at 31 s when a new walk began
    within 0.1 s of standing (before the walker stood at least _MIN_STAND_S)."""
    r = run_soak(0.75, seed=1, commands="stop-and-go")
    assert r["falls"] == 0, r["fall_reasons"]
    assert r["distance_m"] > 8.0


def test_stop_and_go_commands_alternate_walks_and_stops():
    segs = stop_and_go_commands(4, 60.0)
    assert segs == stop_and_go_commands(4, 60.0) and segs[0].cmd == (0.0, 0.0, 0.0)
    walks, stops = segs[1::2], segs[2::2]
    assert all(0.2 <= s.cmd[0] <= 0.5 and abs(s.cmd[2]) <= 0.5 for s in walks)
    assert all(s.cmd == (0.0, 0.0, 0.0) for s in stops) and segs[-1].t1 == 60.0


def test_full_range_commands_cover_the_accepted_range_ends_included():
    """The full-range profile reaches every end of the walker's accepted range, and full speed straight
    after walking backwards and turning (the order that fell at 0.7 m/s), all from the seed."""
    from robots.soak import full_range_commands
    from robots.walker import VX_RANGE_MPS, VY_RANGE_MPS, YAW_RATE_RANGE_RAD_S

    segs = full_range_commands(0, 720.0)
    assert segs == full_range_commands(0, 720.0) and segs != full_range_commands(1, 720.0)
    c = [s.cmd for s in segs[1:]]
    for i, (lo, hi) in enumerate((VX_RANGE_MPS, VY_RANGE_MPS, YAW_RATE_RANGE_RAD_S)):
        vals = [v[i] for v in c]
        assert min(vals) == lo and max(vals) == hi
    assert any(a[0] < 0 and a[2] != 0 and b[0] == VX_RANGE_MPS[1] for a, b in zip(c, c[1:]))


def test_walker_clips_commands_to_its_accepted_range():
    import mujoco

    import robots
    from robots.testing import flat_floor_spec
    from robots.walker import VX_RANGE_MPS, Walker

    spec = flat_floor_spec()
    handle = robots.get("hsb_humanoid").attach_to(spec, 0.0, 0.0, 0.0)
    m = spec.compile()
    w = Walker(m, mujoco.MjData(m), handle)
    w.set_command(0.9, -0.5, 1.2)
    assert w.command_target == (VX_RANGE_MPS[1], -0.1, 0.6)
    w.set_command(-1.0, 0.0, 0.0)
    assert w.command_target[0] == VX_RANGE_MPS[0]
