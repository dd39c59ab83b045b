"""Ruckig timing of a planned path: every limit holds, at the junctions too and in the body frame, and
the sampled reference stays on free cells. Velocities are re-derived here from the sampled positions
(finite differences), not read back from the trajectory's own velocity output."""

import numpy as np

from harness.types import wrap_angle
from nav.planner import GridPlanner, seed_ompl
from nav.trajectory import MotionLimits, time_path
from robots.walker import COMMAND_RANGES

_WALKER = COMMAND_RANGES["steady"]  # the default gait's proven range (all gaits share it today)
VX_RANGE_MPS, VY_RANGE_MPS, YAW_RATE_RANGE_RAD_S = _WALKER.vx_mps, _WALKER.vy_mps, _WALKER.yaw_rate_rad_s
from tests.test_nav_plan import rooms_grid

DT = 0.005


def planned():
    seed_ompl(7)
    g = rooms_grid()
    res = GridPlanner().plan(g.inflated(), g.origin_xy, 0.05, [0.0, -1.0], [7.5, -0.5])
    assert res.path_xy is not None and len(res.path_xy) >= 3, res.reason  # at least one corner
    return g, res.path_xy


def test_sampled_trajectory_respects_every_limit_in_the_body_frame_and_at_junctions():
    g, path = planned()
    lim = MotionLimits()
    traj = time_path(path, yaw0=-2.0, limits=lim, final_yaw=1.0)
    s = traj.sample_grid(DT)
    t, x, y, yaw = s[:, 0], s[:, 1], s[:, 2], s[:, 3]
    assert np.allclose([x[0], y[0], yaw[0]], [path[0, 0], path[0, 1], wrap_angle(-2.0)], atol=1e-6)
    assert np.allclose([x[-1], y[-1]], path[-1], atol=1e-6) and abs(wrap_angle(yaw[-1] - 1.0)) < 1e-6
    dt = np.diff(t)
    keep = dt > 1e-9
    vx_w, vy_w = np.diff(x)[keep] / dt[keep], np.diff(y)[keep] / dt[keep]
    yaw_mid = yaw[:-1][keep] + 0.5 * np.array([wrap_angle(a) for a in np.diff(yaw)[keep]])
    c, sn = np.cos(yaw_mid), np.sin(yaw_mid)
    vx_b, vy_b = c * vx_w + sn * vy_w, -sn * vx_w + c * vy_w
    w = np.array([wrap_angle(a) for a in np.diff(yaw)[keep]]) / dt[keep]
    eps = 1e-3
    assert vx_b.max() <= lim.v_max + eps and vx_b.min() >= -eps  # never backwards along the path
    assert np.abs(vy_b).max() <= 1e-3  # no crabbing: turns happen in place
    assert np.abs(w).max() <= lim.yaw_rate_max + eps
    # inside what the walker accepts, too
    assert VX_RANGE_MPS[0] <= vx_b.min() and vx_b.max() <= VX_RANGE_MPS[1]
    assert np.abs(vy_b).max() <= VY_RANGE_MPS[1] and np.abs(w).max() <= YAW_RATE_RANGE_RAD_S[1]
    # accelerations from second differences, across every piece junction (no velocity jumps there)
    speed = np.hypot(vx_w, vy_w)
    tm = 0.5 * (t[:-1][keep] + t[1:][keep])
    acc = np.diff(speed) / np.diff(tm)
    yaw_acc = np.diff(w) / np.diff(tm)
    assert np.abs(acc).max() <= lim.a_max + 0.02
    assert np.abs(yaw_acc).max() <= lim.yaw_acc_max + 0.02
    junctions = [(p.t0, prev.kind, p.kind) for prev, p in zip(traj.pieces, traj.pieces[1:])]
    assert len(junctions) >= 3
    for tj, before, after in junctions:  # no jump in speed or yaw rate where one piece hands over
        i = int(np.argmin(np.abs(tm - tj)))
        assert abs(speed[i + 1] - speed[i - 1]) < 3 * lim.a_max * DT + 1e-3
        assert abs(w[i + 1] - w[i - 1]) < 3 * lim.yaw_acc_max * DT + 1e-3
        if "turn" in (before, after):  # a turn in place starts and ends at rest
            assert speed[i] < 0.01
    check_against_polyline(traj, path, x, y, tm, speed, w, lim)
    # the reference stays on free cells of the inflated grid
    assert not g.blocked_at(np.stack([x, y], axis=1)).any()


def check_against_polyline(traj, path, x, y, tm, speed, w, lim):
    """Turning while moving only on corner curves, and no farther off the polyline than the limit."""
    curves = [(p.t0, p.t0 + p.duration) for p in traj.pieces if p.kind == "curve"]
    both = (speed > 1e-3) & (np.abs(w) > 1e-3)
    on_curve = np.zeros_like(both)
    for a, b in curves:
        on_curve |= (tm >= a - DT) & (tm <= b + DT)
    assert np.all(~both | on_curve)
    pts = np.stack([x, y], axis=1)
    seg_a, seg_b = path[:-1], path[1:]
    ab = seg_b - seg_a
    f = np.clip(np.einsum("nkd,kd->nk", pts[:, None] - seg_a[None], ab) / np.einsum("kd,kd->k", ab, ab), 0, 1)
    dist = np.linalg.norm(pts[:, None] - (seg_a[None] + f[..., None] * ab[None]), axis=2).min(axis=1)
    assert dist.max() <= lim.corner_deviation_m + 1e-3


def test_shallow_corners_are_walked_through_and_a_right_angle_is_turned_in_place():
    lim = MotionLimits()
    path = np.array([[0.0, 0.0], [3.0, 0.0], [6.0, 0.8], [9.0, 0.8], [9.0, 4.0]])  # 0.26, 0.26, 1.57 rad
    traj = time_path(path, yaw0=0.0, limits=lim)
    kinds = [p.kind for p in traj.pieces]
    assert kinds == ["move", "curve", "move", "curve", "move", "turn", "move"]
    s = traj.sample_grid(DT)
    t, x, y, yaw = s[:, 0], s[:, 1], s[:, 2], s[:, 3]
    dt = np.diff(t)
    keep = dt > 1e-9
    speed = np.hypot(np.diff(x), np.diff(y))[keep] / dt[keep]
    w = np.array([wrap_angle(a) for a in np.diff(yaw)[keep]]) / dt[keep]
    tm = 0.5 * (t[:-1] + t[1:])[keep]
    # through the shallow corners near full speed (a via speed), never stopping before the right angle
    before_turn = tm < traj.pieces[5].t0 - 3.0
    assert speed[(tm > 3.0) & before_turn].min() > 0.35
    assert np.abs(w).max() <= lim.yaw_rate_max + 1e-3
    assert np.abs(np.diff(speed) / np.diff(tm)).max() <= lim.a_max + 0.02
    check_against_polyline(traj, path, x, y, tm, speed, w, lim)
    assert np.allclose([x[-1], y[-1]], path[-1], atol=1e-6)


def test_turn_takes_the_short_way_round_across_the_wrap():
    traj = time_path(np.array([[0.0, 0.0], [-1.0, -0.05]]), yaw0=3.0)  # heading ~ -3.09 rad: 0.19 rad away
    s = traj.sample_grid(0.01)
    assert traj.pieces[0].kind == "turn"
    assert traj.pieces[0].duration < 2.0
    assert np.all(np.abs(s[:, 6]) <= MotionLimits().yaw_rate_max + 1e-9)

