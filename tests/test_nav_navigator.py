"""OmplNavigator's modes on a known map, with real OMPL and Ruckig: plan and follow, SLAM lost -> turn in
place, unreachable goal -> stop with the reason, stuck -> back off and replan."""

import numpy as np
import pytest

from harness.types import CameraCalib, CameraIntrinsics, ImuNoise, NavTask, Pose2D, RigInfo
from nav.follower import StuckDetector
from nav.ompl_nav import NavConfig, OmplNavigator
from robots.walker import COMMAND_RANGES

_WALKER = COMMAND_RANGES["steady"]  # the default gait's proven range (all gaits share it today)
VX_RANGE_MPS, VY_RANGE_MPS, YAW_RATE_RANGE_RAD_S = _WALKER.vx_mps, _WALKER.vy_mps, _WALKER.yaw_rate_rad_s
from tests.test_nav_plan import rooms_grid

RIG = RigInfo(cameras={"left": CameraCalib("left", CameraIntrinsics.from_fovy(640, 480, 60.0), np.eye(4))},
              camera_rate_hz=15.0, imu_rate_hz=200.0, imu_noise=ImuNoise(), has_depth=True, has_right=False,
              has_imu=False)


def navigator(goals, grid=None, scan=False, tuning=None) -> OmplNavigator:
    """The navigator on a known map: no look around before the first plan unless `scan`; `tuning`
    sets NavConfig / MotionLimits fields by name (OmplNavigator's tuning)."""
    if tuning is None:
        nav = OmplNavigator(seed=5, config=None if scan else NavConfig(scan_rad=0.0))
    else:
        nav = OmplNavigator(seed=5, tuning={**({} if scan else {"scan_rad": 0.0}), **tuning})
    nav.reset(NavTask(goals=np.asarray(goals, float), success_radius_m=0.36,
                      extras={"rig": RIG, "camera_height_m": 1.5, "seed": 5}))
    if grid is not None:
        nav.grid = grid
    nav.begin_goal(0)
    return nav


def in_walker_range(cmd) -> bool:
    return (VX_RANGE_MPS[0] <= cmd.vx <= VX_RANGE_MPS[1] and abs(cmd.vy) <= VY_RANGE_MPS[1]
            and abs(cmd.yaw_rate) <= YAW_RATE_RANGE_RAD_S[1])


def drive(nav, pose, status="tracking", steps=1, dt=1 / 15):
    """Integrate the commands as an ideal walker would (no lag), for a kinematic check of the loop."""
    cmds = []
    for k in range(steps):
        cmd = nav.step(nav._t, pose, status, None)
        nav._t += dt
        cmds.append(cmd)
        if cmd.stop:
            break
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        pose = Pose2D(pose.x + dt * (c * cmd.vx - s * cmd.vy), pose.y + dt * (s * cmd.vx + c * cmd.vy),
                      float(pose.yaw + dt * cmd.yaw_rate))
    return pose, cmds


def test_plans_through_the_door_and_arrives_with_commands_in_the_walker_range():
    nav = navigator([[7.5, -0.5]], rooms_grid())
    nav._t = 0.0
    pose, cmds = drive(nav, Pose2D(0.0, -1.0, 0.0), steps=15 * 90)
    assert cmds[-1].stop and nav.mode == "arrived"
    assert np.hypot(pose.x - 7.5, pose.y + 0.5) < 0.36
    assert all(in_walker_range(c) for c in cmds)
    assert not nav.grid.blocked_at(np.array([pose.x, pose.y]))
    assert nav.plan_ms and any(e["type"] == "nav_plan" for e in nav.drain_events())


def test_slam_lost_turns_in_place_then_replans_when_tracking_again():
    nav = navigator([[7.5, -0.5]], rooms_grid())
    nav._t = 0.0
    pose, _ = drive(nav, Pose2D(0.0, -1.0, 0.0), steps=30)
    _, lost = drive(nav, pose, status="lost", steps=10)
    assert all(c.vx == 0.0 and c.vy == 0.0 and c.yaw_rate > 0.0 for c in lost)
    assert nav.mode == "lost"
    drive(nav, pose, status="relocalized", steps=5)
    kinds = [e["type"] for e in nav.drain_events()]
    after = kinds[kinds.index("nav_lost"):]
    # relocalized: the estimate may have jumped (map decayed), then replanned once tracking again
    assert after[1:3] == ["nav_pose_jump", "nav_replan"] and "nav_plan" in after
    assert nav.mode == "follow"


def test_unreachable_goal_ends_as_failed_with_a_reason():
    g = rooms_grid()
    g.mark_occupied(np.array([[3.0, y] for y in np.arange(1.4, 2.6, 0.025)]))  # the door closed
    nav = navigator([[7.5, -0.5]], g)
    nav._t = 0.0
    _, cmds = drive(nav, Pose2D(0.0, -1.0, 0.0), steps=15 * 10)
    assert cmds[-1].stop and nav.mode == "failed"
    failed = [e for e in nav.drain_events() if e["type"] == "nav_goal_failed"]
    assert len(failed) == 1 and "no path" in failed[0]["reason"]


def test_a_door_closed_while_people_were_seen_is_waited_for_then_walked_through():
    g = rooms_grid()
    door = np.array([[3.0, y] for y in np.arange(1.4, 2.6, 0.025)])
    g.mark_occupied(door)  # someone stands in the door ...
    g.last_transient_t = 0.0  # ... and people were seen moving in (nav/grid.py's moved-in cells)
    nav = navigator([[7.5, -0.5]], g)
    nav._t = 0.0
    pose, cmds = drive(nav, Pose2D(0.0, -1.0, 0.0), steps=15 * 9)  # within people_recent_s (10 s)
    assert nav.mode == "plan" and not any(c.stop for c in cmds)  # waiting, not given up
    assert all(c.vx == 0.0 and c.vy == 0.0 for c in cmds)
    events = nav.drain_events()
    assert events[0]["type"] == "nav_clear_map"  # the first failure forgets the far sensed map (none here)
    waits = [e.get("waiting_for_people_s") for e in events if e["type"] == "nav_plan_failed"]
    assert waits[:4] == [1.0, 2.0, 2.0, 2.0]  # retried with a growing wait, no failure counted
    assert nav.failures == 0
    g.clear_around(np.array([3.0, 2.0]), 0.6)  # they walked on (their cells seen free again)
    pose, cmds = drive(nav, pose, steps=15 * 90)
    assert cmds[-1].stop and nav.mode == "arrived"
    assert np.hypot(pose.x - 7.5, pose.y + 0.5) < 0.36


def test_an_estimate_jump_decays_the_map_replans_and_slows_down():
    nav = navigator([[7.5, -0.5]], rooms_grid())
    nav._t = 0.0
    pose, cmds = drive(nav, Pose2D(0.0, -1.0, 0.0), steps=15 * 8)  # walking the first straight run
    assert nav.mode == "follow" and min(c.vx for c in cmds[-15:]) > 0.4
    nav.drain_events()
    seen = nav.grid.world_to_cell(np.array([8.5, 2.5]))  # a cell the depth camera marked (not the given map)
    nav.grid.logodds[seen] = 3.0
    jumped = Pose2D(pose.x + 0.25, pose.y, pose.yaw)  # a loop closure moves the estimate 0.25 m
    _, after = drive(nav, jumped, steps=15)
    kinds = [e["type"] for e in nav.drain_events()]
    assert kinds[0] == "nav_pose_jump" and kinds[1] == "nav_plan"
    assert abs(nav.grid.logodds[seen] - 3.0 * nav.cfg.jump_decay) < 1e-6  # the old sensed map is believed less
    assert nav.grid.occupied[nav.grid.world_to_cell(np.array([3.0, 0.0]))]  # the given map is kept
    slow = int(nav.cfg.jump_slow_s * 15)
    assert max(c.vx for c in after[:slow]) <= nav.cfg.jump_speed_scale * 0.5 + 1e-9  # below the 0.5 m/s cap a while


def test_arrives_near_the_goal_with_a_jittering_estimate_once_it_has_settled():
    nav = navigator([[1.0, -1.0]], rooms_grid())
    nav._t = 0.0
    rng = np.random.default_rng(0)
    pose, stopped_at = Pose2D(0.0, -1.0, 0.0), None
    for k in range(15 * 30):
        seen = Pose2D(pose.x + rng.normal(0, 0.03), pose.y + rng.normal(0, 0.03), pose.yaw)  # SLAM jitter
        cmd = nav.step(nav._t, seen, "tracking", None)
        if cmd.stop:
            stopped_at = nav._t
            break
        nav._t += 1 / 15
        c, s = np.cos(pose.yaw), np.sin(pose.yaw)
        pose = Pose2D(pose.x + (c * cmd.vx - s * cmd.vy) / 15, pose.y + (s * cmd.vx + c * cmd.vy) / 15,
                      pose.yaw + cmd.yaw_rate / 15)
    assert stopped_at is not None and stopped_at < 20.0 and nav.mode == "arrived"
    assert np.hypot(pose.x - 1.0, pose.y + 1.0) < 0.2  # near the centre, not at the 0.36 m edge


def test_stuck_detector_fires_only_on_commanded_motion_without_progress():
    from harness.types import WalkCommand

    det = StuckDetector(window_s=4.0, min_progress_m=0.15)
    walk, stand = WalkCommand(0.4, 0.0, 0.0), WalkCommand(0.0, 0.0, 0.3)
    assert not any(det.update(0.1 * k, Pose2D(0.0, 0.0, 0.0), stand) for k in range(100))
    assert not any(det.update(0.1 * k, Pose2D(0.04 * k, 0.0, 0.0), walk) for k in range(100))
    det.reset()
    fired = [det.update(0.1 * k, Pose2D(0.001 * k, 0.0, 0.0), walk) for k in range(60)]
    assert not any(fired[:38]) and fired[-1]


def test_missing_rig_is_a_clear_error():
    with pytest.raises(ValueError, match="rig"):
        OmplNavigator().reset(NavTask(goals=np.zeros((1, 2)), extras={"camera_height_m": 1.5}))


def test_first_goal_starts_with_one_look_around_in_place_then_plans():
    nav = navigator([[7.5, -0.5]], rooms_grid(), scan=True)
    nav._t = 0.0
    pose, cmds = drive(nav, Pose2D(0.0, -1.0, 0.0), steps=15 * 25)
    kinds = [e["type"] for e in nav.drain_events()]
    assert kinds[0] == "nav_scan" and "nav_plan" in kinds
    first_plan = next(i for i, c in enumerate(cmds) if abs(c.vx) > 0.1)  # walking starts after the scan
    turned = sum(c.yaw_rate for c in cmds[:first_plan]) / 15
    assert turned > 2 * np.pi - 0.3  # a full turn (counter-clockwise), then off along the plan
    assert all(in_walker_range(c) for c in cmds)


def test_a_goal_beyond_the_default_grid_grows_the_map_and_is_planned_to():
    from nav.grid import GridConfig, OccupancyGrid

    far = [[30.0, -26.0]]  # a warehouse goal can lie farther than the default grid's 24 m half-width
    nav = navigator(far)
    assert not nav.grid.blocked_at(np.array(far[0]) + [3.0, -3.0])  # inside, with room round it
    # the grown grid keeps the default grid's cell centres (whole cells more on every side)
    cells = (nav.grid.origin_xy - OccupancyGrid(GridConfig()).origin_xy) / GridConfig().resolution_m
    assert np.all(cells < -50) and np.allclose(cells, np.round(cells))
    nav._t = 0.0
    _, cmds = drive(nav, Pose2D(0.0, 0.0, 0.0), steps=30)
    assert nav.mode == "follow" and not any(c.stop for c in cmds)
    assert not any(e["type"] == "nav_plan_failed" for e in nav.drain_events())


def corridor_depth(cam: Pose2D, person_x: float | None, K, cam_h: float = 1.5, half_w: float = 0.6) -> np.ndarray:
    """Planar depth (m) seen by a level camera at cam (start frame) in a corridor along x with walls at
    y = +-half_w, and a 0.4 m square person (1.7 m tall) centred at (person_x, 0) when not None."""
    u = np.arange(K.width, dtype=np.float64)
    v = np.arange(K.height, dtype=np.float64)[:, None]
    lat = -(u - K.cx) / K.fx  # left per metre forward of each column's ray
    theta = cam.yaw + np.arctan(lat)
    dx, dy = np.cos(theta), np.sin(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        r_wall = np.where(np.abs(dy) > 1e-9, (np.sign(dy) * half_w - cam.y) / dy, np.inf)
        r_person = np.full_like(u, np.inf)
        if person_x is not None:  # ray / box slabs
            lo = np.stack([(person_x - 0.2 - cam.x) / dx, (-0.2 - cam.y) / dy])
            hi = np.stack([(person_x + 0.2 - cam.x) / dx, (0.2 - cam.y) / dy])
            t0, t1 = np.minimum(lo, hi).max(axis=0), np.maximum(lo, hi).min(axis=0)
            r_person = np.where((t1 >= t0) & (t0 > 0), t0, np.inf)
    z_wall, z_person = r_wall * np.cos(np.arctan(lat)), r_person * np.cos(np.arctan(lat))  # planar depth
    y_opt = (v - K.cy) / K.fy  # down per metre of depth
    z = np.where(v > K.cy, cam_h / np.maximum(y_opt, 1e-9), 50.0) * np.ones((1, K.width))  # floor or far
    for zz, top in ((z_wall, 2.5), (z_person, 1.7)):
        h = cam_h - y_opt * zz  # height of the hit
        z = np.where((h >= 0.0) & (h <= top) & (zz < z), zz * np.ones_like(z), z)
    return z.astype(np.float32)


def test_a_person_walking_ahead_in_a_narrow_corridor_is_followed_at_a_gap():
    # A 1.2 m corridor (faces 1.1 m apart at the inflation's edge) and someone walking along it ahead of the
    # robot, slower than it: near people block the map, so nothing goes round them. The navigator plans
    # through them and keeps behind at a gap, instead of failing plans (and waiting) until they are gone.
    from harness.types import CameraIntrinsics
    from nav.grid import GridConfig, OccupancyGrid

    K = CameraIntrinsics.from_fovy(160, 120, 60.0)  # the grid's 160 x 120 rays, rendered at that size
    g = OccupancyGrid(GridConfig(pixel_step=1))
    xs, ys = np.arange(-1.0, 12.0, 0.025), np.arange(-0.65, 0.66, 0.025)
    walls = [[x, s * w] for x in xs for s in (-1, 1) for w in (0.6, 0.65)] + [[x, y] for x in (-1.0, 12.0) for y in ys]
    g.mark_occupied(np.array(walls))  # closed at both ends: the only way to the goal is along it
    nav = navigator([[6.0, 0.0]], g)
    nav._t = 0.0
    pose, dt, gaps, cmds = Pose2D(0.0, 0.0, 0.0), 1 / 15, [], []
    for k in range(15 * 60):
        t = nav._t
        person_x = None if t < 0.5 else 2.6 + 0.25 * (t - 0.5)  # steps in where the floor was seen free
        g.integrate_depth(corridor_depth(pose, person_x, K), K, pose, 1.5, t=t)
        pose, cmd = drive(nav, pose, steps=1)
        cmds += cmd
        if person_x is not None:
            gaps.append(person_x - pose.x)
        if cmd[-1].stop:
            break
    events = nav.drain_events()
    kinds = [e["type"] for e in events]
    assert cmds[-1].stop and nav.mode == "arrived" and np.hypot(pose.x - 6.0, pose.y) < 0.2
    assert "nav_plan_failed" not in kinds and "nav_clear_map" not in kinds  # no plan failed for them
    # centre to centre: more than the person's 0.2 m + the robot's 0.28 m + room to stop, and less than
    # where the slowing starts (1.5 m + the 0.35 m inflation + 0.2 m): it did close up and follow them
    assert 1.0 < min(gaps) < 2.0
    assert any(e.get("through_people") for e in events if e["type"] == "nav_plan")
    assert all(in_walker_range(c) for c in cmds)


def test_unknown_tuning_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown tuning"):
        OmplNavigator(tuning={"no_such_field": 1})
    assert OmplNavigator(tuning={"yaw_rate_max": 0.3}).limits.yaw_rate_max == 0.3


def test_a_held_reference_stands_still_so_the_base_does_not_turn_on_the_spot_towards_a_curve():
    # Standing behind people (rate 0), the follower's reference must not run on into a curve ahead: on
    # apartment s2 --dynamic 3 it did, turned the standing base 0.75 rad and, released, cut inside the curve.
    from nav.follower import TrajectoryFollower
    from nav.trajectory import time_path

    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])  # a right angle 1 m ahead
    traj = time_path(path, 0.0)
    f = TrajectoryFollower(traj, 0.0)
    pose = Pose2D(0.0, 0.0, 0.0)
    cmds = [f.command(k / 15, pose, rate=0.0) for k in range(1, 15 * 10)]
    assert f.tau == 0.0
    assert max(abs(c.yaw_rate) for c in cmds) < 1e-9 and max(abs(c.vx) for c in cmds) < 1e-9
    moving = [f.command(10 + k / 15, pose) for k in range(1, 15)]  # released: the reference runs again
    assert f.tau > 0.5 and moving[-1].vx > 0.1


def test_snapshot_holds_the_map_the_plan_and_the_pose_it_steered_by(tmp_path):
    nav = navigator([[7.5, -0.5]], rooms_grid())
    nav._t = 0.0
    pose, _ = drive(nav, Pose2D(0.0, -1.0, 0.0), steps=30)
    np.savez_compressed(tmp_path / "nav_at_fall.npz", **nav.snapshot())  # as bench_nav writes it at a fall
    z = np.load(tmp_path / "nav_at_fall.npz")
    assert np.array_equal(z["path_xy"], nav.path) and str(z["mode"]) == "follow" and int(z["goal_index"]) == 0
    assert np.allclose(z["pose"][1:3], nav.poses[-1][1:3])
    c, r = np.rint((np.array([5.51, -0.49]) - z["origin_xy"]) / z["resolution_m"]).astype(int)
    assert z["logodds"][r, c] > z["occupied_logodds"] and z["blocked"][r, c]  # the box in room 2, in the crop
    assert z["logodds"].size < nav.grid.logodds.size / 4  # the known part only
