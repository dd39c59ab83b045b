"""`--nav ompl`: map from depth, plan with OMPL, time with Ruckig, follow, recover. Not an oracle.

It sees what a robot sees: the SLAM online estimate as a 2-D pose in the start frame with its status,
and the depth camera's frames with the nominal calibration (task.extras["rig"], a RigInfo, and
task.extras["camera_height_m"], the nominal optical-centre height above the floor, and
task.extras["camera_offset_xy_m"], where it sits ahead of and left of the base).

Modes, one per camera tick:
- scan: at the first goal the map is empty: turn once in place (a full look around) before planning, so
  the first plan already knows the walls beside and behind the start instead of finding them one by
  one while walking into them (that first leg was the one that lost most of its SPL to replanning);
- plan: plan on the inflated grid from the current pose to the goal, time the path, follow it;
- follow: track the trajectory; replan when the map blocks the rest of the path (someone walked in,
  a wall came into view) or the robot strays from it; stop when within `arrive_radius_m` of the goal;
- lost: the SLAM status says lost: stop translating and turn in place slowly until it tracks again (a
  rotating camera re-finds mapped texture), then replan;
- backoff: stuck (no progress while commanded forward) or the pose inside an inflated obstacle: step
  back for a moment, forget the map near the robot (it may hold stale or wrong cells) and replan.
A failed plan is retried: the first failure of a goal forgets the sensed map beyond `clear_outside_m`
(costmap clearing: pose error may have smeared old walls across the way) and replans at once; then,
while people are on the map or were seen lately (cells seen free, then hit: nav/grid.py) it waits,
retrying after 1, 2, 2, ... s (a person in a door walks on or steps aside), and these tries do not
count until `people_wait_s` of waiting are spent (a goal off the map is not waited for). Before any of
that, with people on the map, a plan that treats every moved-in cell as free is tried: where people
close the only way (one walking along a 1.1 m corridor ahead), the robot follows behind them, slowing
as their cells come within `follow_gap_slow_m` along the path and standing at `follow_gap_stop_m`
(people stop for it, then step aside or turn round); after `follow_hold_s` of standing it backs off
(gives way) and replans. A goal that cannot be planned to after `max_plan_failures` counted tries ends
as failed: the navigator stops and records the reason in `events` (the episode writes them to
events.jsonl).

SLAM in the loop: a jump of the estimate (more than `jump_m` or `jump_rad` beyond what the last command
moved in one tick) walks at `jump_speed_scale` of the speed for `jump_slow_s`; a big one (`big_jump_m`,
`big_jump_rad`, or a relocalization: a loop closure's correction) also decays the map (it was built
where the old estimate put it: believed less, walls kept until seen through, nav/grid.py) and replans.
Arrival: the navigator stops when the estimate is within `arrive_centre_m` of the goal, or within
`arrive_radius_m` once `settle_s` have passed since it first came that close (so it stops near the
goal's centre, not on the edge of a radius, leaving the estimate's error the most room).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from harness.metrics.navigation import path_length_m
from harness.types import Frame, NavTask, Pose2D, WalkCommand, wrap_angle
from nav.follower import CommandLimits, StuckDetector, TrajectoryFollower
from nav.grid import GridConfig, OccupancyGrid
from nav.interface import NavDisplay
from nav.planner import GridPlanner, PlannerConfig, PlanningError, densify, seed_ompl
from nav.trajectory import MotionLimits, time_path, turn_in_place

LOST_STATUSES = frozenset({"lost"})


@dataclass(frozen=True)
class NavConfig:
    arrive_centre_m: float = 0.08  # stop this close (estimated) to the goal at once; success needs < 0.36 m
    arrive_radius_m: float = 0.2  # ... or this close, settle_s after it first came this close
    settle_s: float = 2.0
    stray_m: float = 0.6  # replan when the base is this far from the remaining path
    max_plan_failures: int = 6
    plan_retry_s: float = 1.0  # after a failed plan, the next try this much later (looking around meanwhile)
    lost_turn_rate: float = 0.3  # rad/s while re-acquiring tracking
    backoff_s: float = 2.0
    backoff_speed_mps: float = 0.12
    clear_radius_m: float = 1.0  # forgotten around the robot after getting stuck
    check_every_frames: int = 2  # the remaining path is re-checked against the map this often
    replan_near_m: float = 2.0  # a block this close ahead replans at once; farther ones ...
    replan_min_interval_s: float = 2.0  # ... at most this often (each replan costs a plan and a re-timing)
    keep_going_rad: float = 0.25  # a replan within this of the heading keeps walking (no turn in place)
    plan_margin_m: float = 3.0  # the planner samples the seen map's box plus this, start and goal included
    scan_rad: float = 2 * math.pi  # the look around before the first plan (0: none)
    people_near_m: float = 3.0  # people (moved-in cells) farther than this are planned through (nav/grid.py)
    people_recent_s: float = 10.0  # people seen this recently (or on the map now): a failed plan waits
    people_wait_s: float = 30.0  # waiting for people this long (per goal) before failures count
    people_retry_max_s: float = 2.0  # the wait between tries doubles from plan_retry_s up to this (people
    #                                  step aside after 2 s and turn round after 4 s more: scenes/dynamic.py)
    clear_outside_m: float = 2.5  # costmap clearing after a failed plan (once per goal)
    # Behind people: when people close the only way (a 1.1 m corridor), plan through them and keep a gap
    # instead: along the path, the walk slows from full speed where their inflated cells are this far
    # ahead (m) ...
    follow_gap_slow_m: float = 1.5
    # ... to a stop this far (the person's surface then ~0.85 m from the base's centre: people stop for
    # an agent 1.2 m ahead of them, step aside or turn round after 2 s: scenes/dynamic.py)
    follow_gap_stop_m: float = 0.5
    # held still behind people this long: back off (backoff_s), then replan. People stand still while a
    # move would bring them within 0.8 m of the robot (scenes/dynamic.py): one whose route passed the
    # robot at 0.7-0.8 m stood for 50 s facing it on apartment s2 while it waited for them
    follow_hold_s: float = 6.0
    # estimate jumps beyond the commanded motion of one tick: m ... (vio on apartment s2 stepped 0.08-0.09 m
    # more than the truth in single frames; a walker still slowing from 0.42 m/s moves 0.03 m a tick)
    jump_m: float = 0.06
    jump_rad: float = 0.10  # ... or rad (the trunk's gait wobble turns it ~0.03 rad a tick)
    big_jump_m: float = 0.2  # a jump this large (a loop closure's correction) also decays the map and replans
    big_jump_rad: float = 0.15
    jump_decay: float = 0.3  # the map's log-odds scaled by this after a big jump; occupied cells stay
    #                          occupied, one miss from clear (nav/grid.py decay)
    # Slower for a moment after a jump. Of 73 jumps with vio 5 on apartment + office s2-s4 (the lead's
    # session 9 runs) the estimate's error fell at 41 and rose at 22 (|change| > 1 cm): most are
    # corrections; these 3 s at half speed slowed 2-19 % of those episodes (1.5 s at 0.7 was measured
    # in session 10: not better).
    jump_slow_s: float = 3.0
    jump_speed_scale: float = 0.5


class OmplNavigator:
    name = "ompl"
    # recorded as versions.nav; runs before session 11 recorded none. 2.0: a decay after an estimate jump
    # keeps occupied cells occupied (nav/grid.py decayed_occupied_logodds). Bump when what it commands changes.
    version = "2.0"
    streams: frozenset[str] = frozenset({"depth"})
    oracle = False

    def __init__(self, planner: str = "rrtconnect", seed: int = 0, config: NavConfig | None = None,
                 grid: GridConfig | None = None, limits: MotionLimits | None = None,
                 command_limits: CommandLimits | None = None, scan_rad: float | None = None,
                 tuning: dict | None = None) -> None:
        """scan_rad: the look around before the first plan (rad; 0 none), overriding config's (so that a
        spec's nav_options can set it). tuning: NavConfig or MotionLimits fields by name, overriding
        config's and limits' (a spec's nav_options, for benchmarks); ValueError naming an unknown one."""
        self.cfg = config or NavConfig()
        if scan_rad is not None:
            self.cfg = replace(self.cfg, scan_rad=float(scan_rad))
        limits = limits or MotionLimits()
        tuning = dict(tuning or {})
        nav_keys = {k: tuning.pop(k) for k in list(tuning) if k in NavConfig.__dataclass_fields__}
        lim_keys = {k: tuning.pop(k) for k in list(tuning) if k in MotionLimits.__dataclass_fields__}
        if tuning:
            raise ValueError(f"ompl navigator: unknown tuning {sorted(tuning)}; NavConfig or MotionLimits fields only")
        self.cfg, limits = replace(self.cfg, **nav_keys), replace(limits, **lim_keys)
        self.planner = GridPlanner(PlannerConfig(name=planner))
        self.seed = int(seed)
        self.grid_cfg = grid or GridConfig()
        self.limits = limits
        self.command_limits = command_limits or CommandLimits()
        self.plan_ms: list[float] = []  # every planning call, ms
        self.events: list[dict] = []  # {t, type, ...}: the episode drains them into events.jsonl
        self.commands: list[tuple[float, float, float, float]] = []  # t, vx, vy, yaw_rate sent
        self.map_ms: list[float] = []  # per-frame grid update cost, ms
        self.poses: list[tuple[float, float, float, float, str]] = []  # t, x, y, yaw, status it was given

    # -- protocol -----------------------------------------------------------------------------
    def reset(self, task: NavTask) -> None:
        goals = np.asarray(task.goals, dtype=np.float64).reshape(-1, 2)
        if len(goals) == 0:
            raise ValueError("ompl navigation needs at least one goal in the task")
        rig = task.extras.get("rig")
        if rig is None or "left" not in rig.cameras:
            raise ValueError("ompl navigation needs the rig (task.extras['rig']) for the depth intrinsics")
        if "camera_height_m" not in task.extras:
            raise ValueError("ompl navigation needs task.extras['camera_height_m'] (nominal camera height, m)")
        seed_ompl(int(task.extras.get("seed", self.seed)))
        self.goals = goals
        self.K = rig.cameras["left"].intrinsics
        self.camera_height_m = float(task.extras["camera_height_m"])
        # where the camera sits ahead (x) and left (y) of the base, base frame, m (0 if not given)
        self.camera_offset_xy = np.asarray(task.extras.get("camera_offset_xy_m", (0.0, 0.0)), dtype=float).reshape(2)
        # The default grid (48 m centred on the start) missed a warehouse goal 29 m away: grow it to hold
        # every goal with room to plan round it.
        self.grid = OccupancyGrid(self.grid_cfg.holding(goals, self.cfg.plan_margin_m + 2.0))
        self.plan_ms.clear(), self.events.clear(), self.commands.clear(), self.map_ms.clear(), self.poses.clear()
        self.goal_index = -1
        self.mode = "idle"
        self._last_plan_t = -np.inf
        self._last_cmd = WalkCommand()
        self._last_pose: tuple[float, Pose2D] | None = None
        self._last_status = "tracking"
        self._slow_until = -np.inf

    def begin_goal(self, index: int) -> None:
        if not 0 <= index < len(self.goals):
            raise ValueError(f"goal index {index} out of range for {len(self.goals)} goals")
        self.goal_index = index
        self.goal = self.goals[index]
        self.mode = "scan" if index == 0 and self.cfg.scan_rad > 0 else "plan"
        self.failures = 0
        self.follower: TrajectoryFollower | None = None
        self.path: np.ndarray | None = None
        self.stuck = StuckDetector()
        self._frames = 0
        self._mode_since = None
        self._retry_at = -np.inf  # no planning before this sim time (after a failed try)
        self._waited_s = 0.0  # waiting for people on this goal, s
        self._wait_step_s = self.cfg.plan_retry_s
        self._cleared = False  # costmap clearing done on this goal
        self._through_people = False  # the path followed was planned through people (kept behind them)
        self._held_since: float | None = None  # held still behind people since (s)
        self._settle_since: float | None = None

    def step(self, t: float, pose: Pose2D, status: str, frame: Frame | None) -> WalkCommand:
        if self.goal_index < 0:
            raise RuntimeError("begin_goal(0) must be called before step()")
        lost = str(status) in LOST_STATUSES
        self.poses.append((t, pose.x, pose.y, pose.yaw, str(status)))
        self._here = np.array([pose.x, pose.y])
        jump = self._estimate_jump(t, pose, str(status)) if not lost else None
        self._last_status = str(status)
        if jump is not None:
            self._slow_until = t + self.cfg.jump_slow_s
        jumped = jump == "big"
        if jumped:
            before = int(self.grid.occupied.sum())
            self.grid.decay(self.cfg.jump_decay)
            self.events[-1]["occupied_cells"] = [before, int(self.grid.occupied.sum())]  # the jump's event: what the decay left
        if frame is not None and frame.depth is not None and not lost:
            import time

            t0 = time.perf_counter()
            self.grid.integrate_depth(frame.depth, self.K, self._camera_pose(pose), self.camera_height_m, t=t)
            self.map_ms.append(1e3 * (time.perf_counter() - t0))
        self._frames += 1
        if jumped and self.mode == "follow":
            self._set_mode("plan", t)  # the path was planned on the map and pose before the jump
        cmd = self._decide(t, pose, lost)
        if t < self._slow_until and not cmd.stop:
            cmd = WalkCommand(cmd.vx * self.cfg.jump_speed_scale, cmd.vy * self.cfg.jump_speed_scale, cmd.yaw_rate)
        self.commands.append((t, cmd.vx, cmd.vy, cmd.yaw_rate))
        self._last_cmd = cmd
        self._last_pose = (t, pose)
        return cmd

    def _estimate_jump(self, t: float, pose: Pose2D, status: str) -> str | None:
        """"small" or "big" (and an event) when the pose moved farther since the last tick than the last
        command could have moved it (big: by `big_jump_m` / `big_jump_rad` or SLAM says it relocalized),
        else None. A small jump (estimate jitter, a small correction) only slows the walker; a big one
        also decays the map and replans (decaying at every jitter would wipe the map)."""
        if self._last_pose is None:
            return None
        t0, p0 = self._last_pose
        dt = max(t - t0, 0.0)
        c = self._last_cmd
        moved = math.hypot(pose.x - p0.x, pose.y - p0.y) - dt * math.hypot(c.vx, c.vy)
        turned = abs(float(wrap_angle(pose.yaw - p0.yaw))) - dt * abs(c.yaw_rate)
        relocalized = status == "relocalized" and self._last_status != "relocalized"
        if moved <= self.cfg.jump_m and turned <= self.cfg.jump_rad and not relocalized:
            return None
        big = relocalized or moved > self.cfg.big_jump_m or turned > self.cfg.big_jump_rad
        self._event(t, "nav_pose_jump", moved_m=round(float(moved), 3), turned_rad=round(float(turned), 3),
                    reason="the estimate jumped: " + ("map decayed, replanning, " if big else "") + "walking slower")
        return "big" if big else "small"

    def _camera_pose(self, pose: Pose2D) -> Pose2D:
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        ox, oy = self.camera_offset_xy
        return Pose2D(pose.x + c * ox - s * oy, pose.y + s * ox + c * oy, pose.yaw)

    # -- modes --------------------------------------------------------------------------------
    def _decide(self, t: float, pose: Pose2D, lost: bool) -> WalkCommand:
        if self.mode in ("arrived", "failed"):
            return WalkCommand(stop=True)
        if lost:
            if self.mode != "lost":
                self._event(t, "nav_lost", reason="SLAM lost: turning in place to re-acquire")
                self._set_mode("lost", t)
            return WalkCommand(0.0, 0.0, self.cfg.lost_turn_rate)
        if self.mode == "lost":
            self._event(t, "nav_replan", reason="SLAM tracking again")
            self._set_mode("plan", t)
        here = np.array([pose.x, pose.y])
        if self._arrived(t, float(np.linalg.norm(self.goal - here))):
            self._set_mode("arrived", t)
            self._event(t, "nav_arrived", goal=self.goal_index)
            return WalkCommand(stop=True)
        if self.mode == "backoff":
            if t - self._mode_since < self.cfg.backoff_s:
                return WalkCommand(-self.cfg.backoff_speed_mps, 0.0, 0.0)
            self.grid.clear_around(here, self.cfg.clear_radius_m)
            self._set_mode("plan", t)
        if self.mode == "scan":
            if self.follower is None:
                self.follower = TrajectoryFollower(turn_in_place(here, pose.yaw, self.cfg.scan_rad, self.limits), t,
                                                   limits=self.command_limits)
                self._event(t, "nav_scan", reason="empty map: looking around once before the first plan")
            if not self.follower.finished:
                return self.follower.command(t, pose)
            self._set_mode("plan", t)
        if self.mode == "follow" and self._frames % self.cfg.check_every_frames == 0:
            why = self._path_invalid(here, t)
            if why:
                self._event(t, "nav_replan", reason=why)
                self._set_mode("plan", t)
        if self.mode == "plan" and t < self._retry_at:
            return self._waiting_command()  # after a failed plan
        if self.mode == "plan":
            out = self._plan(t, pose)
            if out is not None:
                return out
        if self._through_people and self.mode == "follow":
            cmd = self._keep_behind_people(t, here, pose)
        else:
            cmd = self.follower.command(t, pose)
        if self.follower.finished and np.linalg.norm(self.goal - here) >= self.cfg.arrive_radius_m:
            self._set_mode("plan", t)  # trajectory done but not there (tracking error): plan the rest
        if self.stuck.update(t, pose, cmd):
            self._event(t, "nav_stuck", reason="no progress while walking: backing off, clearing, replanning")
            self.stuck.reset()
            self._set_mode("backoff", t)
        return cmd

    def _arrived(self, t: float, dist_m: float) -> bool:
        """At the goal's centre, or near it for settle_s (the clock starts when the estimate first comes
        within arrive_radius_m and runs through replans and estimate jitter until it is twice as far
        again: in office s2 with rgbd a clock reset by every replan kept the walker 0.39 m off the goal
        until its time ran out)."""
        if dist_m < self.cfg.arrive_centre_m:
            return True
        if dist_m > 2.0 * self.cfg.arrive_radius_m:
            self._settle_since = None
            return False
        if self._settle_since is None:
            if dist_m >= self.cfg.arrive_radius_m:
                return False
            self._settle_since = t
        return t - self._settle_since >= self.cfg.settle_s and dist_m < self.cfg.arrive_radius_m

    def _people_about(self, t: float) -> bool:
        """People on the map now, or seen moving in lately (nav/grid.py's moved-in cells)."""
        return self.grid.people_on_map or t - self.grid.last_transient_t <= self.cfg.people_recent_s

    def _waiting_command(self) -> WalkCommand:
        """Between plan tries: stand and watch while people are on the map (they walk on or step aside:
        scenes/dynamic.py), else turn slowly to bring more of the map into view."""
        if self.grid.people_on_map:
            return WalkCommand(0.0, 0.0, 0.0)
        return WalkCommand(0.0, 0.0, self.cfg.lost_turn_rate)

    def _keep_behind_people(self, t: float, here: np.ndarray, pose: Pose2D) -> WalkCommand:
        """On a path planned through people: the follower's command with the reference slowed as their
        inflated cells come nearer along the path (follow_gap_slow_m .. follow_gap_stop_m), so the walker
        follows them at a gap or waits for them; held still follow_hold_s: back off, then replan. The
        reference clock slows with the walk (TrajectoryFollower's rate): a reference that ran on while the
        base stood behind people on apartment s2 --dynamic 3 turned it 0.75 rad on the spot towards a
        curve through a door, and released, the base cut inside the curve at 0.37 m/s and its left arm
        struck the door jamb (t = 216 s)."""
        cfg = self.cfg
        gap = self._people_gap_m(here)
        scale = float(np.clip((gap - cfg.follow_gap_stop_m) / (cfg.follow_gap_slow_m - cfg.follow_gap_stop_m), 0, 1))
        _x, _y, _yaw, vx_ref, _vy, _w = self.follower.reference()
        if scale * vx_ref < 0.05 and vx_ref > 0.05:  # a creep would only trip the stuck detector: stand
            scale = 0.0
        cmd = self.follower.command(t, pose, rate=scale if vx_ref > 0.05 else 1.0)
        if scale > 0.0 or vx_ref <= 0.05:
            self._held_since = None
            return cmd
        if self._held_since is None:
            self._held_since = t
            self._event(t, "nav_wait_people", gap_m=round(gap, 2), reason="people ahead on the path: standing behind them")
        elif t - self._held_since >= cfg.follow_hold_s:
            self._held_since = None
            self._event(t, "nav_backoff", reason=f"held behind people for {cfg.follow_hold_s:g} s: backing off to give way")
            self._set_mode("backoff", t)
        return cmd

    def _people_gap_m(self, here: np.ndarray) -> float:
        """Metres along the rest of the path to its first point within the inflation radius of a moved-in
        (people) cell; inf when none lies on the next follow_gap_slow_m + 1 m."""
        people = self.grid.transient_xy()
        if len(people) < self.grid.cfg.people_min_cells:
            return float("inf")
        pts = densify(_rest_of_path(self.path, here), self.grid_cfg.resolution_m)
        along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        near = along <= self.cfg.follow_gap_slow_m + 1.0
        pts, along = pts[near], along[near]
        d2 = ((pts[:, None, :] - people[None, :, :]) ** 2).sum(axis=2).min(axis=1)
        on = np.flatnonzero(d2 <= self.grid_cfg.inflation_m ** 2)
        return float(along[on[0]]) if len(on) else float("inf")

    def _plan(self, t: float, pose: Pose2D) -> WalkCommand | None:
        """Plan and start following; a WalkCommand when planning did not give a trajectory this tick.
        Near people block the map (the plan goes round them); where that finds no way and people are on
        the map (they close the only way: a 1.1 m corridor), the plan goes through them and the walk
        keeps behind them (_keep_behind_people) instead of waiting for the way to open."""
        here = np.array([pose.x, pose.y])
        out = self._plan_on(t, pose, self.grid.inflated_for_planning(here, self.cfg.people_near_m), False)
        if isinstance(out, tuple) and self.grid.people_on_map:
            if self._plan_on(t, pose, self.grid.inflated_for_planning(here, 0.0), True) is None:  # people free
                return None
        if isinstance(out, tuple):
            return self._plan_failed(t, *out)
        return out

    def _plan_on(self, t: float, pose: Pose2D, blocked: np.ndarray, through_people: bool):
        """One plan on `blocked`: None when it gave a trajectory to follow (mode follow); a WalkCommand
        to send (backing off a start inside an obstacle); or (reason, people_may_clear) of a failed plan,
        for _plan_failed."""
        here = np.array([pose.x, pose.y])
        start, goal, why = self._free_ends(here, blocked)
        if why == "start":
            self._event(t, "nav_backoff", reason="inside an inflated obstacle with no free cell near")
            self._set_mode("backoff", t)
            return WalkCommand(-self.cfg.backoff_speed_mps, 0.0, 0.0)
        if why == "goal":
            r, c = self.grid.world_to_cell(self.goal)
            if not self.grid.in_bounds(r, c):  # nothing that moves can change that: no waiting
                return "goal is off the map", False
            return "goal is off the map or inside a mapped obstacle", True
        try:
            res = self.planner.plan(blocked, self.grid.origin_xy, self.grid_cfg.resolution_m, start, goal,
                                    bounds_xy=self._plan_bounds())
        except PlanningError as exc:
            return str(exc), True
        self.plan_ms.append(res.plan_ms)
        if res.path_xy is None:
            return res.reason, True
        path = res.path_xy if start is here else np.vstack([here, res.path_xy])
        self._last_plan_t = t
        traj = time_path(path, pose.yaw, self.limits, v0=max(self._last_cmd.vx, 0.0), keep_going_rad=self.cfg.keep_going_rad,
                         yaw_rate0=self._last_cmd.yaw_rate if abs(self._last_cmd.vx) < 0.05 else 0.0)
        ref_xy = traj.sample_grid(0.1)[:, 1:3]
        on_free = ~self.grid.blocked_at(ref_xy, blocked)
        if not on_free[np.linalg.norm(ref_xy - here, axis=1) > 0.3].all():  # the sampled reference, re-checked
            return "sampled trajectory crosses a blocked cell", True
        self.path = path
        self.follower = TrajectoryFollower(traj, t, limits=self.command_limits)
        self.failures = 0
        self._through_people, self._held_since = through_people, None
        self._set_mode("follow", t)
        self._event(t, "nav_plan", plan_ms=round(res.plan_ms, 2), waypoints=len(path),
                    length_m=round(path_length_m(path), 3),
                    **({"through_people": True} if through_people else {}))
        return None

    def _free_ends(self, here: np.ndarray, blocked: np.ndarray):
        """(start, goal, None) to plan between on `blocked`: the pose and the goal, each moved to the
        nearest free cell when inside an obstacle; (.., .., "start" | "goal") when one has no free cell near."""
        start, goal = here, self.goal
        if _is_blocked(self.grid, blocked, here):
            start = self._nearest_free(here, blocked)
            if start is None:
                return None, None, "start"
        if _is_blocked(self.grid, blocked, goal):
            goal = self._nearest_free(goal, blocked, max_m=0.3)
            if goal is None:
                return start, None, "goal"
        return start, goal, None

    def _plan_failed(self, t: float, reason: str, people_may_clear: bool = True) -> WalkCommand:
        cfg = self.cfg
        if not self._cleared:  # costmap clearing, once a goal: replan at once on what is near
            self._cleared = True
            self.grid.clear_outside(self._here, cfg.clear_outside_m)
            self._event(t, "nav_clear_map", reason=f"{reason}: forgot the sensed map beyond {cfg.clear_outside_m:g} m")
            self._retry_at = t
            return self._waiting_command()
        if people_may_clear and self._people_about(t) and self._waited_s < cfg.people_wait_s:
            # People may be what closes the way (mapped where they stood): wait for them, longer each time.
            wait = self._wait_step_s
            self._waited_s += wait
            self._wait_step_s = min(2.0 * wait, cfg.people_retry_max_s)
            self._retry_at = t + wait
            self._event(t, "nav_plan_failed", reason=reason, waiting_for_people_s=wait)
            return self._waiting_command()
        self.failures += 1
        if self.failures >= cfg.max_plan_failures:
            self._set_mode("failed", t)
            self._event(t, "nav_goal_failed", goal=self.goal_index, reason=reason)
            return WalkCommand(stop=True)
        self._event(t, "nav_plan_failed", reason=reason, attempt=self.failures)
        # Look around while the map may still be wrong: a slow turn brings more of it into view, and the
        # next try waits a moment (six tries in six frames gave a goal up in 0.4 s).
        self._retry_at = t + cfg.plan_retry_s
        return self._waiting_command()

    def _plan_bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The box the planner samples in: the known part of the map plus plan_margin_m (metres)."""
        box = self.grid.known_box()
        if box is None:
            return None
        return box[0] - self.cfg.plan_margin_m, box[1] + self.cfg.plan_margin_m

    def _path_invalid(self, here: np.ndarray, t: float) -> str | None:
        x, y, *_ = self.follower.reference()
        ref = np.array([x, y])
        rest = _rest_of_path(self.path, ref)
        pts = densify(rest, 0.25 * self.grid_cfg.resolution_m)
        near_m = 0.0 if self._through_people else self.cfg.people_near_m  # through people: they are waited for
        hit = self.grid.blocked_at(pts, self.grid.inflated_for_planning(here, near_m))
        hit[: int(np.argmax(~hit))] = False  # a reference already inside a blocked cell: judge what follows
        if hit.any():
            ahead_m = float(np.sum(np.linalg.norm(np.diff(pts[: int(np.argmax(hit)) + 1], axis=0), axis=1)))
            if ahead_m < self.cfg.replan_near_m or t - self._last_plan_t >= self.cfg.replan_min_interval_s:
                return f"map blocks the path {ahead_m:.1f} m ahead"
        if _distance_to_polyline(here, rest) > self.cfg.stray_m:
            return "strayed from the path"
        return None

    def _nearest_free(self, xy: np.ndarray, blocked: np.ndarray, max_m: float = 0.8) -> np.ndarray | None:
        r, c = self.grid.world_to_cell(xy)
        k = int(math.ceil(max_m / self.grid_cfg.resolution_m))
        rr, cc = np.mgrid[r - k:r + k + 1, c - k:c + k + 1]
        ok = self.grid.in_bounds(rr, cc)
        ok[ok] = ~blocked[rr[ok], cc[ok]]
        if not ok.any():
            return None
        d2 = (rr - r) ** 2 + (cc - c) ** 2
        d2 = np.where(ok, d2, np.iinfo(np.int64).max)
        i = np.unravel_index(int(np.argmin(d2)), d2.shape)  # row-major first minimum: deterministic
        return self.grid.cell_to_world(rr[i], cc[i])

    def _set_mode(self, mode: str, t: float) -> None:
        self.mode = mode
        self._mode_since = t

    def _event(self, t: float, kind: str, **fields) -> None:
        self.events.append({"t": t, "type": kind, **fields})

    def drain_events(self) -> list[dict]:
        out, self.events = self.events, []
        return out

    def stats(self) -> dict:
        return {"plan_ms": list(self.plan_ms)}

    def snapshot(self) -> dict[str, np.ndarray]:
        """What it believes now, as arrays for np.savez (a fall's diagnosis: were the wall and the chair
        on the map, where did the plan go): the log-odds and the planner's blocked cells over the known
        box plus the inflation (start frame; cell (0, 0) of the crop at `origin_xy`, m), the path
        followed, the pose and goal it steered by, the mode; empty before reset()."""
        g = getattr(self, "grid", None)
        if g is None:
            return {}
        r0 = r1 = c0 = c1 = 0
        box = g.known_box()
        if box is not None:  # the known part and its inflation, with a cell to spare
            pad_m = g.cfg.inflation_m + 2 * g.cfg.resolution_m
            (r0, c0), (r1, c1) = g.world_to_cell(box[0] - pad_m), g.world_to_cell(box[1] + pad_m)
            r0, c0, r1, c1 = max(int(r0), 0), max(int(c0), 0), min(int(r1) + 1, g.shape[0]), min(int(c1) + 1, g.shape[1])
        t, x, y, yaw, status = self.poses[-1] if self.poses else (np.nan, np.nan, np.nan, np.nan, "")
        blocked = g.inflated_for_planning(np.array([x, y]) if self.poses else np.zeros(2), self.cfg.people_near_m)
        goal = getattr(self, "goal", None)
        return {"logodds": g.logodds[r0:r1, c0:c1].copy(), "blocked": blocked[r0:r1, c0:c1].copy(),
                "origin_xy": g.cell_to_world(r0, c0), "resolution_m": np.float64(g.cfg.resolution_m),
                "occupied_logodds": np.float64(g.cfg.occupied_logodds),
                "path_xy": np.zeros((0, 2)) if getattr(self, "path", None) is None else np.asarray(self.path, dtype=float),
                "pose": np.array([t, x, y, yaw]), "status": np.array(status),
                "goal_xy": np.full(2, np.nan) if goal is None else np.asarray(goal, dtype=float),
                "goal_index": np.int64(self.goal_index), "mode": np.array(self.mode)}

    def display_state(self, grid: bool = True) -> NavDisplay | None:
        """Its plan and (grid=True) its occupancy grid, start frame, for the recording (read only)."""
        g = getattr(self, "grid", None)
        if g is None:  # before reset()
            return None
        occ = None
        if grid:
            occ = np.where(g.logodds == 0, -1, np.where(g.occupied, 100, 0)).astype(np.int8)
        return NavDisplay(path_xy=getattr(self, "path", None), occupancy=occ, origin_xy=g.origin_xy.copy(),
                          resolution_m=g.cfg.resolution_m)


def _is_blocked(grid: OccupancyGrid, blocked: np.ndarray, xy: np.ndarray) -> bool:
    r, c = grid.world_to_cell(xy)
    return not grid.in_bounds(r, c) or bool(blocked[r, c])


def _rest_of_path(path: np.ndarray, ref_xy: np.ndarray) -> np.ndarray:
    """The polyline from the point nearest ref_xy to its end."""
    best, best_d, best_p = 0, np.inf, path[0]
    for i, (a, b) in enumerate(zip(path[:-1], path[1:])):
        p = _closest_on_segment(ref_xy, a, b)
        d = np.linalg.norm(p - ref_xy)
        if d < best_d:
            best, best_d, best_p = i, d, p
    return np.vstack([best_p, path[best + 1:]])


def _closest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    L2 = float(ab @ ab)
    f = 0.0 if L2 == 0 else float(np.clip((p - a) @ ab / L2, 0.0, 1.0))
    return a + f * ab


def _distance_to_polyline(p: np.ndarray, path: np.ndarray) -> float:
    if len(path) == 1:
        return float(np.linalg.norm(p - path[0]))
    return float(min(np.linalg.norm(p - _closest_on_segment(p, a, b)) for a, b in zip(path[:-1], path[1:])))

