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


@pytest.mark.slow
def test_aggressive_stop_and_go_without_a_fall():
    """The aggressive gait's doubled accelerations from a stand: seed 0 fell at 172 s (0.49 m/s and
    -0.31 rad/s 0.6 s after a stop, the trunk rocking 10 deg in pitch) with foot_flat_gain 0.8 and 0.85."""
    r = run_soak(3.0, seed=0, gait="aggressive", commands="stop-and-go")
    assert r["falls"] == 0, r["fall_reasons"]
    assert r["distance_m"] > 30.0


def test_stop_and_go_commands_alternate_walks_and_stops():
    segs = stop_and_go_commands(4, 60.0)
    assert segs == stop_and_go_commands(4, 60.0) and segs[0].cmd == (0.0, 0.0, 0.0)
    walks, stops = segs[1::2], segs[2::2]
    assert all(0.2 <= s.cmd[0] <= 0.5 and abs(s.cmd[2]) <= 0.5 for s in walks)
    assert all(s.cmd == (0.0, 0.0, 0.0) for s in stops) and segs[-1].t1 == 60.0


@pytest.mark.parametrize("gait", ["steady", "human", "aggressive"])
def test_full_range_commands_cover_the_gaits_accepted_range_ends_included(gait):
    """The full-range profile reaches every end of the gait's accepted range, and its full speed straight
    after walking backwards and turning (the order that fell at 0.7 m/s), all from the seed."""
    from robots.soak import full_range_commands
    from robots.walker import COMMAND_RANGES

    box = COMMAND_RANGES[gait]
    segs = full_range_commands(0, 720.0, box)
    assert segs == full_range_commands(0, 720.0, box) and segs != full_range_commands(1, 720.0, box)
    c = [s.cmd for s in segs[1:]]
    for i, (lo, hi) in enumerate(box.bounds):
        vals = [v[i] for v in c]
        assert min(vals) == lo and max(vals) == hi
    assert any(a[0] < 0 and a[2] != 0 and b[0] == box.vx_mps[1] for a, b in zip(c, c[1:]))


def test_random_and_stop_and_go_commands_stay_inside_a_smaller_range():
    from robots.soak import random_commands
    from robots.walker import CommandRange

    box = CommandRange(vx_mps=(-0.1, 0.3), vy_mps=(-0.05, 0.05), yaw_rate_rad_s=(-0.2, 0.2))
    for segs in (random_commands(2, 300.0, box), stop_and_go_commands(2, 300.0, box)):
        for seg in segs:
            assert all(lo <= v <= hi for v, (lo, hi) in zip(seg.cmd, box.bounds)), seg
    assert max(s.cmd[0] for s in random_commands(2, 300.0, box)) > 0.25  # drawn over it, not just clipped


def test_every_gait_has_a_command_range():
    from robots.walker import COMMAND_RANGES, GAITS

    assert set(COMMAND_RANGES) == set(GAITS)


def test_command_range_must_contain_standing():
    from robots.walker import CommandRange

    with pytest.raises(ValueError, match="vx_mps must contain 0"):
        CommandRange(vx_mps=(0.1, 0.5))


@pytest.mark.parametrize("gait", ["steady", "human", "aggressive"])
def test_walker_clips_commands_to_its_gaits_accepted_range(gait):
    import mujoco

    import robots
    from robots.testing import flat_floor_spec
    from robots.walker import COMMAND_RANGES, Walker

    spec = flat_floor_spec()
    handle = robots.get("hsb_humanoid").attach_to(spec, 0.0, 0.0, 0.0)
    m = spec.compile()
    w = Walker(m, mujoco.MjData(m), handle, gait=gait)
    box = COMMAND_RANGES[gait]
    assert w.command_range is box
    w.set_command(0.9, -0.5, 1.2)
    assert w.command_target == (box.vx_mps[1], box.vy_mps[0], box.yaw_rate_rad_s[1])
    w.set_command(-1.0, 0.3, -1.0)
    assert w.command_target == (box.vx_mps[0], box.vy_mps[1], box.yaw_rate_rad_s[0])
    w.set_command(0.1, 0.0, -0.1)  # inside: unchanged
    assert w.command_target == (0.1, 0.0, -0.1)
    with pytest.raises(ValueError, match="finite"):
        w.set_command(float("nan"), 0.0, 0.0)


def test_aggressive_full_range_turn_at_full_speed_without_a_fall():
    """Full-range seed 0 of the aggressive gait: 0.59 m/s while reversing a 0.6 rad/s turn rolled the trunk
    outward until it tipped at 115 s when the gait's foot_flat_gain was 0.8 (the steady gait's); at 0.9
    the same commands walk on, tracked, with no motor over its limit."""
    r = run_soak(2.0, seed=0, gait="aggressive", commands="full-range")
    assert r["falls"] == 0, r["fall_reasons"]
    assert r["speed_track_err_frac"] < 0.1 and r["yaw_track_err_rad_s"] < 0.05
    assert r["torque_over_limit_nm"] <= 1e-6
