"""The neck: gaze stabilization against the trunk's yaw wobble, and the look-around sweep."""

import math

import mujoco
import numpy as np
import pytest

import robots
from robots.testing import flat_floor_spec
from robots.walker import Walker


def _walk(look_dps, seconds=8.0, cmd=(0.4, 0.0, 0.0)):
    spec = flat_floor_spec()
    h = robots.get("hsb_humanoid").attach_to(spec, 0.0, 0.0, 0.0)
    m = spec.compile()
    d = mujoco.MjData(m)
    w = Walker(m, d, h)
    w.reset(d)
    w.set_command(*cmd)
    w.set_look_around(look_dps)
    head, trunk = m.body(h.head_body).id, m.body(h.trunk_body).id
    t, yaw_head, yaw_trunk = [], [], []
    for i in range(int(seconds * 600)):
        w.before_step(d)
        mujoco.mj_step(m, d)
        if i % 6 == 0 and d.time > 4.0:
            assert not w.fallen(d)
            t.append(d.time)
            yaw_head.append(math.atan2(d.xmat[head, 3], d.xmat[head, 0]))
            yaw_trunk.append(math.atan2(d.xmat[trunk, 3], d.xmat[trunk, 0]))
    return np.array(t), np.unwrap(yaw_head), np.unwrap(yaw_trunk)


def test_gaze_stabilization_steadies_the_head_against_trunk_yaw_wobble():
    t, yh, yt = _walk(0.0)
    # walking straight: the trunk wobbles with the steps, the head holds the walking heading
    rate_head = np.abs(np.diff(yh) / np.diff(t))
    rate_trunk = np.abs(np.diff(yt) / np.diff(t))
    assert np.percentile(rate_head, 95) < 0.7 * np.percentile(rate_trunk, 95)
    assert np.ptp(yh) < np.ptp(yt)


def test_look_around_sweeps_at_the_set_speed():
    t, yh, yt = _walk(60.0)
    rel = np.degrees(yh - yt)
    rate = np.abs(np.diff(rel) / np.diff(t))
    assert np.ptp(rel) > 60.0  # +-50 deg sweep
    assert np.percentile(rate, 50) == pytest.approx(60.0, rel=0.25)
    assert rate.max() < 120.0
    with pytest.raises(ValueError, match="0, 90"):
        Walker.set_look_around(Walker.__new__(Walker), 120.0)
