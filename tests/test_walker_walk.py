"""The walking controller in real MuJoCo physics: standing, walking, turning, tracking, determinism."""

import math

import mujoco
import numpy as np
import pytest

import robots
from robots.soak import window_velocity
from robots.testing import flat_floor_spec
from robots.walker import Walker


def _sim(gait="steady", seed=0):
    spec = flat_floor_spec()
    handle = robots.get("hsb_humanoid").attach_to(spec, 0.0, 0.0, 0.0)
    m = spec.compile()
    d = mujoco.MjData(m)
    w = Walker(m, d, handle, gait=gait)
    w.reset(d)
    return m, d, w, handle


def _run(m, d, w, seconds, sample_every=6):
    """Step `seconds`; return (t, trunk xy, trunk yaw) sampled at 100 Hz, asserting no fall."""
    trunk = m.body(w.handle.trunk_body).id
    t, xy, yaw = [], [], []
    for i in range(int(round(seconds * 600))):
        w.before_step(d)
        mujoco.mj_step(m, d)
        if i % sample_every == 0:
            assert not w.fallen(d), f"fell at {d.time:.2f} s: {w.fall_reason(d)}"
            t.append(d.time)
            xy.append(d.xpos[trunk, :2].copy())
            R = d.xmat[trunk]
            yaw.append(math.atan2(R[3], R[0]))
    return np.array(t), np.array(xy), np.unwrap(np.array(yaw))


def test_stands_10_s_without_a_step():
    m, d, w, h = _sim()
    feet0 = [d.xpos[m.body(h.foot_bodies[s]).id].copy() for s in ("left", "right")]
    _run(m, d, w, 10.0)
    assert w.touchdown_times == []
    for s, p0 in zip(("left", "right"), feet0):
        assert np.linalg.norm(d.xpos[m.body(h.foot_bodies[s]).id] - p0) < 0.005
    assert abs(d.xpos[m.body(h.trunk_body).id, 2] - h.standing_height_m) < 0.03


def test_walks_forward_20_s_and_tracks_the_speed():
    m, d, w, _ = _sim()
    w.set_command(0.4, 0.0, 0.0)
    t, xy, yaw = _run(m, d, w, 20.0)
    sel = t > 5.0  # after the start (1 s double support) and the 1 s ramp
    vx, vy, wz = window_velocity(t[sel], xy[sel], yaw[sel])
    assert vx == pytest.approx(0.4, rel=0.2)
    assert abs(vy) < 0.08 and abs(wz) < 0.1
    steps = np.diff(w.touchdown_times)
    assert len(steps) > 30 and 1.6 < 1.0 / np.median(steps) < 2.4


def test_walks_20_s_with_turns_sideways_backwards_and_stops():
    m, d, w, _ = _sim()
    script = [(4.0, (0.3, 0.0, 0.5)), (4.0, (0.5, 0.05, -0.5)), (3.0, (0.0, 0.0, 0.6)), (3.0, (-0.2, 0.0, 0.0)),
              (3.0, (0.0, 0.1, 0.0)), (3.0, (0.0, 0.0, 0.0))]
    for dur, cmd in script:
        w.set_command(*cmd)
        _run(m, d, w, dur)
    n_before = len(w.touchdown_times)
    _run(m, d, w, 2.0)  # the zero command has been held 3 s: it stands still now
    assert len(w.touchdown_times) == n_before


def test_tracks_a_turn_in_place_rate():
    m, d, w, _ = _sim()
    w.set_command(0.0, 0.0, 0.5)
    t, xy, yaw = _run(m, d, w, 8.0)
    sel = t > 3.0
    vx, vy, wz = window_velocity(t[sel], xy[sel], yaw[sel])
    assert abs(wz - 0.5) < 0.1
    assert math.hypot(vx, vy) < 0.1


def test_same_seed_same_joint_trajectory_bit_for_bit():
    def trajectory():
        m, d, w, _ = _sim(gait="human", seed=7)
        w.set_command(0.4, 0.05, 0.3)
        w.set_look_around(60.0)
        out = []
        for i in range(1800):
            w.before_step(d)
            mujoco.mj_step(m, d)
            if i % 30 == 0:
                out.append(d.qpos.copy())
        return np.array(out)

    a, b = trajectory(), trajectory()
    assert np.array_equal(a, b)
    assert np.ptp(a[:, 0]) > 0.1  # it did walk


def test_fall_detection_sees_a_body_on_the_floor():
    m, d, w, h = _sim()
    assert not w.fallen(d)
    # lay the robot on its side (a test may write qpos; the walker never does after reset)
    a = m.jnt_qposadr[m.joint(h.root_joint).id]
    d.qpos[a + 2] = 0.2
    d.qpos[a + 3:a + 7] = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]
    mujoco.mj_forward(m, d)
    assert w.fallen(d) and w.fall_reason(d)
