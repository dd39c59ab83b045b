"""One benchmark episode, start to finish, as DESIGN.md walks it: the spec; the scene; the task (tour or
pointnav); the robot with its sensor rig, scanned for support; the sim loop (physics at 600 Hz, the
walker before every step, IMU and camera samples at rates that divide it, the SLAM system on every
sample, the navigator at the camera rate, ground truth and events); slam.finish(); the scores; the
episode folder.

`Episode.run()` reads as that story (KISS-ICP's pipeline is the model): each step is one short method.
The parts it composes: harness/tasks/ (sampling, termination, nav.*), harness/driver.py (the SLAM
system, shared with `hsb replay`), harness/base_pose.py (what a navigator is handed as its pose),
harness/results.py (metrics.json), harness/sim/sensors.py (the rig). Observers (on_imu, on_frame,
on_step, on_end) watch the loop without changing it: the sensor log is one, a rerun recorder can be one.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from harness.atomic import write_json_atomic, write_text_atomic
from harness.driver import frame_for_streams
from harness.metrics.so3 import yaw_of
from harness.metrics.walk import walked_distance
from harness.spec import PHYSICS_RATE_HZ, EpisodeSpec
from harness.tasks import Decision, to_start_frame
from harness.types import STREAM_IMU, Frame, NavGroundTruth, Pose2D, Trajectory, wrap_angle

# Random streams of an episode, each from the episode seed and its own fixed key, so adding a consumer
# never changes another stream's draws: the sensors own keys 101-106 (harness/sensor_models/), the
# tasks 201-202 (harness/tasks/), the scene and the walker their own.

CONTACT_CHECK_EVERY_STEPS = 6  # falls and collisions (and the base path) at 100 Hz
CONTACT_CHECK_PERIOD_S = CONTACT_CHECK_EVERY_STEPS / PHYSICS_RATE_HZ
# People move at 100 Hz, the rate of the contact checks and the walker's tick: a person at 1.2 m/s moves
# 12 mm per update; at 600 Hz their Python update cost more than physics and walker together.
PEOPLE_EVERY_STEPS = 6


class EpisodeError(RuntimeError):
    """An episode that crashed: its metrics.json says status error and events.jsonl has the traceback."""


class EventWriter:
    """events.jsonl: one JSON object a line, flushed as it happens so a crash loses nothing."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = open(path, "w", buffering=1)

    def write(self, t: float | None, kind: str, **fields) -> None:
        self._f.write(json.dumps({"t": t, "type": kind, **fields}, default=_json_default) + "\n")

    def close(self) -> None:
        self._f.close()


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


@dataclass
class _Trace:
    """What the sim loop accumulates for scoring and the episode files (the SLAM system's answers and
    timings are kept by its driver)."""

    gt_T_world_cam: list[np.ndarray] = field(default_factory=list)
    imu_rows: list[np.ndarray] = field(default_factory=list)
    head_t: list[float] = field(default_factory=list)
    head_p: list[np.ndarray] = field(default_factory=list)
    head_R: list[np.ndarray] = field(default_factory=list)
    base_xy: list[np.ndarray] = field(default_factory=list)
    render_ms: list[float] = field(default_factory=list)
    collisions: int = 0
    status: str = "ok"
    support_check: str = "ok"  # robot.support_check: "ok" or why something else held the robot up
    sim_time_s: float = 0.0
    loop_wall_s: float = 0.0
    loop_cpu_s: float = 0.0  # CPU seconds of this process (all threads, the renderer's included)


def planar_pose(x: float, y: float, yaw: float) -> np.ndarray:
    """4x4 pose of a frame at (x, y) m on the floor, heading yaw rad."""
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[:2, 3] = [x, y]
    return T


class Observer:
    """Watches an episode's loop without changing it; subclass and override what you need. Called with
    harness types (and `episode`, for tools that need the sim state: never hand it to a SLAM system or a
    navigator). on_step runs at the contact-check rate (100 Hz), not every physics step."""

    def on_start(self, episode: "Episode") -> None: ...

    def on_imu(self, sample, gt: dict) -> None: ...

    def on_frame(self, frame: Frame, gt: dict, T_est: np.ndarray, status: str) -> None: ...

    def on_step(self, episode: "Episode", t: float) -> None: ...

    def on_end(self, episode: "Episode", metrics: dict) -> None: ...

    def close(self) -> None: ...


class _SensorLogObserver(Observer):
    """--record: every IMU sample and frame, with its ground truth, into the sensor log."""

    def __init__(self, writer) -> None:
        self.writer = writer

    def on_imu(self, sample, gt: dict) -> None:
        self.writer.write_imu(sample, gt)

    def on_frame(self, frame: Frame, gt: dict, T_est: np.ndarray, status: str) -> None:
        self.writer.write_frame(frame, gt)

    def close(self) -> None:
        self.writer.close()


class _FrameHook(Observer):
    """A plain callable on every frame (after the SLAM system has seen it): benchmarks, tools."""

    def __init__(self, hook: Callable[[Frame], None]) -> None:
        self.hook = hook

    def on_frame(self, frame: Frame, gt: dict, T_est: np.ndarray, status: str) -> None:
        self.hook(frame)


class Episode:
    def __init__(
        self,
        spec: EpisodeSpec,
        episode_dir: Path,
        progress: Callable[[float, float], None] | None = None,
        extra_streams: frozenset[str] = frozenset(),
        frame_hook: Callable[[Frame], None] | None = None,
        observers: tuple[Observer, ...] = (),
        record_image_format: str = "jpg",
    ):
        """extra_streams: camera streams to render (and record) beyond what the consumers ask
        (benchmarks, tools); frame_hook: called with every frame after the SLAM system has seen it;
        observers: more watchers of the loop (see Observer); record_image_format: "jpg" or "png" for
        the recorded RGB (png is lossless: a replay then equals the live run byte for byte)."""
        self.spec = spec
        self.dir = Path(episode_dir)
        self.progress = progress
        self.extra_streams = frozenset(extra_streams)
        self.record_image_format = record_image_format
        self.observers: list[Observer] = list(observers) + ([_FrameHook(frame_hook)] if frame_hook else [])
        self.trace = _Trace()
        self._wall_start = time.perf_counter()

    # ------------------------------------------------------------------------------------------
    def run(self) -> dict:
        """Run the episode; return metrics (also written to metrics.json). Raises EpisodeError on a crash,
        after writing metrics.json with status error and the traceback in events.jsonl."""
        self.dir.mkdir(parents=True, exist_ok=True)
        self.events = EventWriter(self.dir / "events.jsonl")
        try:
            self._write_spec()
            self._build_world()        # scene, robot and rig, walker, support scan
            self._save_model()
            self._make_task()          # tour | pointnav: route or goals, termination, nav.*
            self._make_systems()       # SLAM driver, navigator, sensors, sensor log
            self._simulate()
            metrics = self._score()    # slam.finish() inside
            self._write_trajectories()
        except Exception as exc:  # noqa: BLE001 - any crash becomes a recorded error episode
            self.events.write(self.trace.sim_time_s, "error", error=f"{type(exc).__name__}: {exc}",
                            traceback=traceback.format_exc())
            write_json_atomic(self.dir / "metrics.json", self._error_metrics(exc))
            self.events.close()
            self._close()
            raise EpisodeError(f"episode {self.spec.episode_id} failed: {type(exc).__name__}: {exc}") from exc
        write_json_atomic(self.dir / "metrics.json", metrics)
        for obs in self.observers:
            obs.on_end(self, metrics)
        self.events.close()
        self._close()
        return metrics

    # ------------------------------------------------------------------------------------------
    def _write_spec(self) -> None:
        write_text_atomic(self.dir / "spec.yaml", self.spec.to_yaml())

    def _build_world(self) -> None:
        import mujoco

        import robots
        import scenes
        from harness.sim.rig import mount_rig
        from robots.walker import Walker

        spec = self.spec
        self.robot = robots.get(spec.robot)
        self.scene = scenes.generate(
            spec.scene, spec.seed, asset_dir=self.dir / "assets",
            texture_density=spec.texture_density, dynamic=spec.dynamic,
        )
        x0, y0, yaw0 = self.scene.start
        self.handle = self.robot.attach_to(self.scene.spec, x0, y0, yaw0)
        self.mount = mount_rig(self.scene.spec, self.handle.head_body, self.handle.head_mount_pos, spec.rig)
        self.scene.spec.option.timestep = 1.0 / PHYSICS_RATE_HZ
        self.model = self.scene.spec.compile()
        self.data = mujoco.MjData(self.model)

        self.walker = Walker(self.model, self.data, self.handle, gait=spec.gait)
        self.walker.reset(self.data)
        # The spec's sweep speed is the episode's, for every gait (0 = off): a gait's own default sweep
        # (aggressive: 90 deg/s) is a soak default only, so --look-around 0 means the same whatever the gait.
        self.walker.set_look_around(spec.look_around_dps)
        mujoco.mj_forward(self.model, self.data)
        self._scan_for_support()

        self.trunk_id = self.model.body(self.handle.trunk_body).id
        self.head_id = self.model.body(self.handle.head_body).id
        R0 = self.data.xmat[self.trunk_id].reshape(3, 3)
        p0 = self.data.xpos[self.trunk_id]
        self.T_world_start = planar_pose(p0[0], p0[1], yaw_of(R0))
        self._collision_geoms = _obstacle_geom_ids(self.model, self.handle)
        self.events.write(0.0, "start", scene=spec.scene, seed=spec.seed, start=list(self.scene.start))

    def _scan_for_support(self) -> None:
        """Refuse a model that anything but the robot's own motors could hold up; watch the run for the rest."""
        from robots.scan import SupportViolation, scan_model_for_support
        from robots.support_watch import SupportWatch

        violations = scan_model_for_support(self.model, self.handle)
        if violations:
            raise SupportViolation(violations)
        self.support_watch = SupportWatch(self.model, self.handle, self.events.write)

    def _save_model(self) -> None:
        """model.xml, reopenable in MuJoCo with the generated textures in assets/ beside it."""
        xml = self.scene.spec.to_xml()
        # The scene references textures by an absolute asset folder; make it relative to model.xml.
        xml = re.sub(r'texturedir="[^"]*"', 'texturedir="assets/"', xml)
        write_text_atomic(self.dir / "model.xml", xml)

    def _make_task(self) -> None:
        from harness.tasks import make_task

        self.task = make_task(self.spec, self.scene, self.T_world_start)

    def _make_systems(self) -> None:
        """The SLAM system (through its driver), the navigator, the sensors both need, the sensor log."""
        import nav.registry
        import slam.registry
        from harness.driver import SlamDriver
        from harness.sim.sensors import SensorSuite

        spec = self.spec
        slam.registry.check_options(spec.slam, spec.slam_constructor_options())
        nav.registry.check_options(spec.nav, spec.nav_constructor_options())
        self.slam = SlamDriver(slam.registry.create(spec.slam, **spec.slam_constructor_options()), spec.slam)
        self.nav = nav.registry.create(spec.nav, **spec.nav_constructor_options())
        self.nav_oracle = bool(self.nav.oracle)  # read once: only an oracle is told the truth
        self.nav_streams = frozenset(self.nav.streams)

        streams = set(self.slam.streams) | set(self.nav_streams) | set(self.extra_streams) | {STREAM_IMU}
        if spec.record:
            streams |= {"left", "depth"} | ({"right"} if self.slam.streams & {"right"} else set())
        if spec.rerun:  # episode.rrd shows the head camera's RGB and depth
            streams |= {"left", "depth"}
        self.streams = frozenset(streams)
        self.sensors = SensorSuite(self.model, self.data, self.mount, spec.rig, self.streams, spec.seed)
        self.slam.reset(self.sensors.rig_nominal, lambda i: self.trace.gt_T_world_cam[i])
        self.base_pose = self._base_pose_from_slam()
        self.task.start(self.nav, extras=self._what_the_robot_knows())
        if spec.record:
            from harness.record import SensorLogWriter

            writer = SensorLogWriter(self.dir, self.sensors.rig_true, self.sensors.rig_nominal, self.streams,
                                     image_format=self.record_image_format)
            self.observers.insert(0, _SensorLogObserver(writer))
        if spec.rerun:
            from harness.inspect.rerun_recorder import RerunObserver

            self.observers.append(RerunObserver(self.dir / "episode.rrd", recording_id=spec.episode_id))
        for obs in self.observers:
            obs.on_start(self)

    def _what_the_robot_knows(self) -> dict:
        """NavTask.extras: what a navigator may know of its own body, all nominal (no ground truth): the rig
        calibration, the left camera's height above the floor and its offset ahead of / left of the base
        at the start posture (m, base frame), and the episode seed (for a planner's own random draws)."""
        T_start_cam0 = self.base_pose.T_start_cam0
        return {"rig": self.sensors.rig_nominal, "camera_height_m": float(T_start_cam0[2, 3]),
                "camera_offset_xy_m": T_start_cam0[:2, 3].copy(), "seed": int(self.spec.seed)}

    def _base_pose_from_slam(self):
        """SLAM estimate -> base Pose2D in the start frame, through the nominal camera extrinsic."""
        from harness.base_pose import BasePoseFromSlam
        from harness.sim.rig import T_world_site

        T_world_trunk = np.eye(4)
        T_world_trunk[:3, :3] = self.data.xmat[self.trunk_id].reshape(3, 3)
        T_world_trunk[:3, 3] = self.data.xpos[self.trunk_id]
        # The robot's build at its start posture, not a measurement of the run: the IMU's mount on the base.
        T_base_imu = np.linalg.inv(T_world_trunk) @ T_world_site(self.model, self.data, self.mount.imu_site)
        T_base_cam = T_base_imu @ self.sensors.rig_nominal.cameras["left"].T_imu_cam
        return BasePoseFromSlam(np.linalg.inv(self.T_world_start) @ T_world_trunk, T_base_cam)

    # ------------------------------------------------------------------------------------------
    def _simulate(self) -> None:
        """The sim loop: physics, people, walker, sensors into the SLAM system, checks at 100 Hz, the
        navigator and the task at the camera rate. Sets log.status (ok | fell | timeout | error)."""
        import mujoco

        from robots.torque import TorqueMonitor

        m, d, tr = self.model, self.data, self.trace
        dt = m.opt.timestep
        max_steps = int(round(self.spec.duration_s * PHYSICS_RATE_HZ))
        cam_every = self.sensors.camera_every_steps
        has_dynamic = bool(self.scene.dynamic_body_names)
        frame_index = 0
        self._in_collision = False
        self.torque = TorqueMonitor(m, self.handle)  # |actuator + passive| per joint, every physics step
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for k in range(1, max_steps + 1):
            t = k * dt
            if has_dynamic and (k - 1) % PEOPLE_EVERY_STEPS == 0:  # people give way to the robot (its trunk)
                self.scene.update_dynamic(m, d, t, d.xpos[self.trunk_id][None, :2])
            self.walker.before_step(d)
            mujoco.mj_step(m, d)
            self.torque.sample(d)
            self.sensors.on_physics_step(d)

            if self.sensors.imu_due(k):
                self._on_imu(d)
            if k % CONTACT_CHECK_EVERY_STEPS == 0 and self._check_robot(d, t):
                break
            if k % cam_every == 0:  # a camera tick even when nothing is rendered (frame_due is render-only)
                decision = self._on_camera_tick(d, t, frame_index)
                frame_index += 1
                if decision.end:
                    break
                cmd = decision.command
                if decision.stand:  # a leg just ended: stand for this tick, the next leg's command follows
                    self.walker.set_command(0.0, 0.0, 0.0)
                else:
                    self.walker.set_command(cmd.vx, cmd.vy, cmd.yaw_rate)
                if self.progress and frame_index % 15 == 0:
                    self.progress(t, self.spec.duration_s)
        else:
            tr.status = "timeout"
            self.events.write(max_steps * dt, "timeout", duration_s=self.spec.duration_s)
        tr.sim_time_s = k * dt
        tr.loop_wall_s = time.perf_counter() - wall0
        tr.loop_cpu_s = time.process_time() - cpu0
        self._end_of_loop(d)

    def _on_imu(self, d) -> None:
        """An IMU sample to the SLAM system and the observers; the head's true motion for robot.head_*."""
        tr = self.trace
        sample, gt = self.sensors.sample_imu(d)  # stamped with the state's own time
        self.slam.on_imu(sample)
        for obs in self.observers:
            obs.on_imu(sample, gt)
        tr.imu_rows.append(np.concatenate([[sample.t], sample.gyro, sample.accel, gt["bg"], gt["ba"]]))
        tr.head_t.append(sample.t)  # d.xpos is the same state
        tr.head_p.append(d.xpos[self.head_id].copy())
        tr.head_R.append(d.xmat[self.head_id].reshape(3, 3).copy())

    def _check_robot(self, d, t: float) -> bool:
        """The 100 Hz checks: support (status error), falls (fell), collisions (counted). True = stop."""
        tr, m = self.trace, self.model
        tr.base_xy.append(d.xpos[self.trunk_id][:2].copy())
        for obs in self.observers:
            obs.on_step(self, t)
        pushed = self.support_watch.support_violation(d)
        if pushed:
            tr.status, tr.support_check = "error", pushed
            self.events.write(t, "support_violation", reason=pushed)
            return True
        fall = self.walker.fall_reason(d) or self.support_watch.contact_fall(d, t)
        if fall:
            tr.status = "fell"
            self.events.write(t, "fall", reason=fall, base_xy=d.xpos[self.trunk_id][:2].tolist())
            return True
        # soles on the floor only (the support watch just classified every contact): no obstacle
        contact = None if self.support_watch.soles_on_floor_only else _obstacle_contact(d, self._collision_geoms)
        if contact and not self._in_collision:
            tr.collisions += 1
            self.events.write(t, "collision", robot_geom=m.geom(contact[0]).name, obstacle_geom=m.geom(contact[1]).name)
        self._in_collision = contact is not None
        return False

    def _end_of_loop(self, d) -> None:
        """After the loop: the run's last support check, the task's open leg, the end event."""
        tr = self.trace
        changed = self.support_watch.finish(tr.sim_time_s)
        if changed:
            tr.status, tr.support_check = "error", changed
            self.events.write(tr.sim_time_s, "support_violation", reason=changed)
        self.task.finish(self._true_base_pose(d)[:2])
        self.events.write(tr.sim_time_s, "end", status=tr.status)

    def _on_camera_tick(self, d, t: float, index: int) -> Decision:
        """One frame: rendered, to the SLAM system and observers; then the navigator and the task."""
        # Rendering a frame behind physics (SLAM one camera tick late) was measured and dropped: on two
        # cores it was slower (apartment 15 s, left+depth: RTF 1.31/1.59 overlapped vs 1.91/2.51 not).
        r0 = time.perf_counter()
        frame, gt = self.sensors.capture_frame(d, index=index)
        self.trace.render_ms.append(1e3 * (time.perf_counter() - r0))
        self.trace.gt_T_world_cam.append(gt["T_world_cam"])
        T_est, status = self.slam.on_frame(frame)
        for obs in self.observers:
            obs.on_frame(frame, gt, T_est, status)
        return self._navigate(d, t, frame, T_est, status)

    def _navigate(self, d, t: float, frame: Frame, T_est: np.ndarray, status: str) -> Decision:
        """The navigator's step on the SLAM pose (an oracle is told the truth first), then the task's."""
        true_xy_yaw = self._true_base_pose(d)
        if self.nav_oracle:
            true_pose = Pose2D(*(float(v) for v in true_xy_yaw))
            people = to_start_frame(self.T_world_start, self.scene.people_xy())
            self.nav.set_ground_truth(NavGroundTruth(true_pose, people))
        nav_frame = frame_for_streams(frame, self.nav_streams) if self.nav_streams else None
        cmd = self.nav.step(t, self.base_pose.pose(T_est), status, nav_frame)
        if cmd.event:
            self.events.write(t, cmd.event, reason=cmd.reason)
        for ev in self.nav.drain_events():  # plans, replans, a goal given up and why
            fields = {k: v for k, v in ev.items() if k not in ("type", "t")}
            self.events.write(t, ev["type"], **fields)
        decision = self.task.after_step(t, true_xy_yaw[:2], cmd)
        for kind, fields in decision.events:
            self.events.write(t, kind, **fields)
        decision.command = cmd
        return decision

    def _true_base_pose(self, d) -> np.ndarray:
        """(x, y, yaw) of the base in the start frame, ground truth: for oracles and scoring only."""
        R = d.xmat[self.trunk_id].reshape(3, 3)
        p = to_start_frame(self.T_world_start, d.xpos[self.trunk_id][None, :2])[0]
        return np.array([p[0], p[1], wrap_angle(yaw_of(R) - yaw_of(self.T_world_start))])

    # ------------------------------------------------------------------------------------------
    def _score(self) -> dict:
        """metrics.json from its parts (harness/results.py); slam.finish() is called (and timed) here."""
        import scenes
        from harness.results import EpisodeInfo, compute_part, episode_result, slam_part
        from harness.versions import system_version, versions

        tr, spec = self.trace, self.spec
        self.gt = Trajectory.from_matrices(np.array(self.slam.frame_t),
                                           np.array(tr.gt_T_world_cam).reshape(-1, 4, 4))
        self.est_final = self.slam.finish()
        self.est_online = self.slam.online()
        slam_scores = slam_part(self.slam, self.gt, self.est_final)
        if "unscored_reason" in slam_scores:  # too short to score (a fall in the first metres, say)
            self.events.write(tr.sim_time_s, "unscored", reason=slam_scores["unscored_reason"])
        info = EpisodeInfo(id=spec.episode_id, scene=spec.scene, seed=spec.seed, robot=spec.robot, slam=spec.slam,
                           nav=spec.nav, duration_s=tr.sim_time_s, oracle_slam=self.slam.oracle,
                           oracle_nav=self.nav_oracle, frames=len(self.slam.frame_t))
        compute = compute_part(time.perf_counter() - self._wall_start, tr.sim_time_s, tr.render_ms, self.slam)
        own = {"slam": system_version(self.slam.system), "nav": system_version(self.nav)}
        return episode_result(tr.status, versions(scenes.SCENES_VERSION, self.robot.version, **own), info,
                              self.task.episode_fields(), slam_scores, self.task.nav_metrics(tr.collisions, self.nav.stats().get("plan_ms")),
                              self._robot_metrics(), compute)

    def _robot_metrics(self) -> dict:
        """robot.*: falls, collisions, distance, support check, head motion, joint torques."""
        from robots.head_stats import head_statistics

        tr = self.trace
        head = head_statistics(np.array(tr.head_t), np.array(tr.head_p), np.array(tr.head_R),
                               self.walker.touchdown_times)
        distance = walked_distance(np.array(tr.base_xy).reshape(-1, 2), 1.0 / CONTACT_CHECK_PERIOD_S)
        return {"falls": int(tr.status == "fell"), "collisions": tr.collisions, "distance_m": distance,
                "support_check": tr.support_check, **head, **self.torque.summary()}

    def _write_trajectories(self) -> None:
        from harness.formats.tum import write_tum

        write_tum(self.dir / "gt.tum", self.gt)
        write_tum(self.dir / "est_online.tum", self.est_online)
        write_tum(self.dir / "est_final.tum", self.est_final)
        header = "t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,true_bg_x,true_bg_y,true_bg_z,true_ba_x,true_ba_y,true_ba_z"
        rows = np.array(self.trace.imu_rows).reshape(-1, 13)
        lines = [header] + [",".join(f"{v:.9g}" for v in r) for r in rows]
        write_text_atomic(self.dir / "imu.csv", "\n".join(lines) + "\n")

    def _error_metrics(self, exc: BaseException) -> dict:
        from harness.results import error_result
        from robots.scan import SupportViolation

        spec = self.spec
        episode = {"id": spec.episode_id, "scene": spec.scene, "seed": spec.seed, "robot": spec.robot,
                   "slam": spec.slam, "nav": spec.nav, "duration_s": self.trace.sim_time_s}
        robot = {"support_check": "; ".join(exc.violations)} if isinstance(exc, SupportViolation) else None
        return error_result(exc, episode=episode, robot=robot)  # robot: refused before the first step

    def _close(self) -> None:
        for obs in self.observers:
            obs.close()
        self.observers = []
        if getattr(self, "sensors", None) is not None:
            self.sensors.close()
            self.sensors = None


def _obstacle_geom_ids(model, handle) -> tuple[np.ndarray, np.ndarray]:
    """(robot geom mask, obstacle geom mask): obstacles are every geom that is neither the robot's nor
    the floor, so furniture, walls and moving people count as collisions."""
    robot_root = model.body(handle.trunk_body).rootid
    is_robot = model.body_rootid[model.geom_bodyid] == robot_root
    is_obstacle = ~is_robot
    floor = model.geom("floor").id
    is_obstacle[floor] = False
    return is_robot, is_obstacle


def _obstacle_contact(d, masks: tuple[np.ndarray, np.ndarray]) -> tuple[int, int] | None:
    """(robot geom id, obstacle geom id) of a contact between the robot and an obstacle, or None."""
    if d.ncon == 0:
        return None
    is_robot, is_obstacle = masks
    g1 = d.contact.geom1[: d.ncon]
    g2 = d.contact.geom2[: d.ncon]
    hit = np.flatnonzero((is_robot[g1] & is_obstacle[g2]) | (is_robot[g2] & is_obstacle[g1]))
    if not len(hit):
        return None
    a, b = int(g1[hit[0]]), int(g2[hit[0]])
    return (a, b) if is_robot[a] else (b, a)


def new_run_dir(root: Path) -> Path:
    """results/runs/<timestamp>/ and the `latest` link beside it."""
    root = Path(root)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = root / stamp
    n = 1
    while run_dir.exists():
        n += 1
        run_dir = root / f"{stamp}-{n}"
    run_dir.mkdir(parents=True)
    latest = root / "latest"
    if latest.is_symlink() or latest.exists():
        if latest.is_dir() and not latest.is_symlink():
            shutil.rmtree(latest)
        else:
            latest.unlink()
    latest.symlink_to(run_dir.name)
    return run_dir
