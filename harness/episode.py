"""One benchmark episode, start to finish: build the world, simulate, score, write the episode folder.

`Episode.run()` reads as the story of the job (KISS-ICP's pipeline is the model): each step is one short
method. The sim loop is the only hot path: physics at 600 Hz, IMU and camera samples at rates that divide
it, the walker's controller before every physics step, navigation at the camera rate.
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
from harness.spec import PHYSICS_RATE_HZ, EpisodeSpec
from harness.types import STREAM_IMU, Frame, NavTask, Pose2D, Trajectory, WalkCommand, wrap_angle

# Random streams of an episode, each from the episode seed and its own fixed key, so adding a consumer
# never changes another stream's draws. The sensors own keys 101-105 (harness/sim/sensors.py).
RNG_TOUR = 201

CONTACT_CHECK_EVERY_STEPS = 6  # falls and collisions (and the base path) at 100 Hz
CONTACT_CHECK_PERIOD_S = CONTACT_CHECK_EVERY_STEPS / PHYSICS_RATE_HZ
# People move at 100 Hz, the rate of the contact checks and the walker's tick: a person at 1.2 m/s moves
# 12 mm per update; at 600 Hz their Python update cost more than physics and walker together.
PEOPLE_EVERY_STEPS = 6


class EpisodeError(RuntimeError):
    """An episode that crashed: its metrics.json says status error and events.jsonl has the traceback."""


class EventLog:
    """events.jsonl: one JSON object a line, flushed as it happens so a crash loses nothing."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = open(path, "w", buffering=1)

    def log(self, t: float | None, kind: str, **fields) -> None:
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
class _Log:
    """What the sim loop accumulates for scoring and the episode files."""

    frame_t: list[float] = field(default_factory=list)  # the stamps the SLAM system saw
    gt_T_world_cam: list[np.ndarray] = field(default_factory=list)
    est_T: list[np.ndarray] = field(default_factory=list)
    est_status: list[str] = field(default_factory=list)
    imu_rows: list[np.ndarray] = field(default_factory=list)
    head_t: list[float] = field(default_factory=list)
    head_p: list[np.ndarray] = field(default_factory=list)
    head_R: list[np.ndarray] = field(default_factory=list)
    base_xy: list[np.ndarray] = field(default_factory=list)
    render_ms: list[float] = field(default_factory=list)
    slam_ms: list[float] = field(default_factory=list)
    slam_cpu_s: float = 0.0
    collisions: int = 0
    status: str = "ok"
    support_check: str = "ok"  # robot.support_check: "ok" or why something else held the robot up
    sim_time_s: float = 0.0
    loop_wall_s: float = 0.0
    loop_cpu_s: float = 0.0  # CPU seconds of this process (all threads, the renderer's included)


def checked_estimate(est, system: str, index: int) -> tuple[np.ndarray, str]:
    """(T_world_cam 4x4, status string) of a SLAM estimate; ValueError naming the system and frame if
    the pose is not a finite 4x4 matrix."""
    T = np.asarray(est.T_world_cam, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"SLAM system {system!r} returned a non-finite or non-4x4 pose at frame {index}")
    return T, str(getattr(est.status, "value", est.status))


def yaw_of(R: np.ndarray) -> float:
    """Heading of a body whose +x points forward: atan2 of its x axis in the world's xy plane."""
    return math.atan2(R[1, 0], R[0, 0])


def to_start_frame(T_world_start: np.ndarray, xy_world: np.ndarray) -> np.ndarray:
    """World xy points (N,2) into the start frame (x forward, y left at the start)."""
    c, s = T_world_start[0, 0], T_world_start[1, 0]
    d = np.asarray(xy_world, dtype=float) - T_world_start[:2, 3]
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def planar_pose(x: float, y: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T[:2, 3] = [x, y]
    return T


class Episode:
    def __init__(
        self,
        spec: EpisodeSpec,
        episode_dir: Path,
        progress: Callable[[float, float], None] | None = None,
        extra_streams: frozenset[str] = frozenset(),
        frame_hook: Callable[[Frame], None] | None = None,
    ):
        """extra_streams: camera streams to render beyond what the consumers ask (benchmarks, tools);
        frame_hook: called with every frame after the SLAM system has seen it."""
        self.spec = spec
        self.dir = Path(episode_dir)
        self.progress = progress
        self.extra_streams = frozenset(extra_streams)
        self.frame_hook = frame_hook
        self.log = _Log()
        self._wall_start = time.perf_counter()

    # ------------------------------------------------------------------------------------------
    def run(self) -> dict:
        """Run the episode; return metrics (also written to metrics.json). Raises EpisodeError on a crash,
        after writing metrics.json with status error and the traceback in events.jsonl."""
        self.dir.mkdir(parents=True, exist_ok=True)
        self.events = EventLog(self.dir / "events.jsonl")
        try:
            self._write_spec()
            self._build_world()
            self._save_model()
            self._make_consumers()
            self._simulate()
            metrics = self._score()
            self._write_trajectories()
            if self.rerun:
                self.rerun.end(self.gt, self.est_online, self.est_final, np.array(self.log.imu_rows), metrics,
                               self.slam, self.dir / "events.jsonl")
        except Exception as exc:  # noqa: BLE001 - any crash becomes a recorded error episode
            self.events.log(self.log.sim_time_s, "error", error=f"{type(exc).__name__}: {exc}",
                            traceback=traceback.format_exc())
            metrics = self._error_metrics(exc)
            write_json_atomic(self.dir / "metrics.json", metrics)
            self.events.close()
            self._close()
            raise EpisodeError(f"episode {self.spec.episode_id} failed: {type(exc).__name__}: {exc}") from exc
        write_json_atomic(self.dir / "metrics.json", metrics)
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

        from robots.walker import Walker

        self.walker = Walker(self.model, self.data, self.handle, gait=spec.gait, seed=spec.seed)
        self.walker.reset(self.data)
        if spec.look_around_dps > 0 or spec.gait != "aggressive":  # aggressive sweeps by its own default
            self.walker.set_look_around(spec.look_around_dps)
        mujoco.mj_forward(self.model, self.data)
        self._scan_for_support()

        self.trunk_id = self.model.body(self.handle.trunk_body).id
        self.head_id = self.model.body(self.handle.head_body).id
        R0 = self.data.xmat[self.trunk_id].reshape(3, 3)
        p0 = self.data.xpos[self.trunk_id]
        self.T_world_start = planar_pose(p0[0], p0[1], yaw_of(R0))
        self._collision_geoms = _obstacle_geom_ids(self.model, self.handle)
        self.events.log(0.0, "start", scene=spec.scene, seed=spec.seed, start=list(self.scene.start))

    def _scan_for_support(self) -> None:
        """Refuse a model that anything but the robot's own motors could hold up; watch the run for the rest."""
        from robots.scan import SupportViolation, scan_model_for_support
        from robots.support_watch import SupportWatch

        violations = scan_model_for_support(self.model, self.handle)
        if violations:
            raise SupportViolation(violations)
        self.support_watch = SupportWatch(self.model, self.handle, self.events.log)

    def _save_model(self) -> None:
        """model.xml, reopenable in MuJoCo with the generated textures in assets/ beside it."""
        xml = self.scene.spec.to_xml()
        # The scene references textures by an absolute asset folder; make it relative to model.xml.
        xml = re.sub(r'texturedir="[^"]*"', 'texturedir="assets/"', xml)
        write_text_atomic(self.dir / "model.xml", xml)

    def _make_consumers(self) -> None:
        import nav.registry
        import slam.registry
        from harness.sim.sensors import SensorSuite

        spec = self.spec
        self.slam = slam.registry.create(spec.slam, **spec.slam_options())
        if spec.nav != "tour":
            raise ValueError(f"navigator {spec.nav!r} is not available yet; valid: tour")
        self.nav = nav.registry.create(spec.nav)

        streams = set(self.slam.streams) | set(self.nav.streams) | set(self.extra_streams) | {STREAM_IMU}
        if spec.record:
            streams |= {"left", "depth"} | ({"right"} if self.slam.streams & {"right"} else set())
        if spec.rerun:  # episode.rrd shows the head camera's RGB and depth
            streams |= {"left", "depth"}
        self.streams = frozenset(streams)
        self.sensors = SensorSuite(self.model, self.data, self.mount, spec.rig, self.streams, spec.seed)
        self.camera_streams = self.streams - {STREAM_IMU}

        if getattr(self.slam, "oracle", False):
            # Ground truth through the SLAM interface: the oracle is given the true pose of each frame.
            self.slam.attach_ground_truth(lambda i: self.log.gt_T_world_cam[i])
        self.slam.reset(self.sensors.rig_nominal)

        if getattr(self.nav, "oracle", False) and hasattr(self.nav, "attach_ground_truth_obstacles") \
                and self.scene.dynamic_body_names:
            # The oracle route follower waits for people in its way; it is told where they truly are.
            self.nav.attach_ground_truth_obstacles(lambda: to_start_frame(self.T_world_start, self.scene.people_xy()))
        tour_rng = np.random.default_rng([spec.seed, RNG_TOUR])
        self.route_world = self.scene.sample_tour(spec.tour_length_m, tour_rng)
        route_start = to_start_frame(self.T_world_start, self.route_world)
        self.nav.reset(NavTask(goals=route_start[-1:], success_radius_m=spec.success_radius_m, route=route_start))
        self.recorder = None
        if spec.record:
            from harness.record import SensorLogWriter

            self.recorder = SensorLogWriter(self.dir, self.sensors.rig_true, self.sensors.rig_nominal, self.streams)
        self.rerun = None
        if spec.rerun:
            from harness.inspect.rerun_recorder import RerunRecorder

            self.rerun = RerunRecorder(self.dir / "episode.rrd", recording_id=spec.episode_id)
            self.rerun.begin(self.model, self.data, self.sensors.rig_true, self.scene.free_map, self.route_world)

    # ------------------------------------------------------------------------------------------
    def _simulate(self) -> None:
        import mujoco

        m, d, lg = self.model, self.data, self.log
        dt = m.opt.timestep
        max_steps = int(round(self.spec.duration_s * PHYSICS_RATE_HZ))
        cam_every = self.sensors.camera_every_steps
        has_dynamic = bool(getattr(self.scene, "dynamic_body_names", None))
        in_collision = False
        frame_index = 0
        from robots.torque import TorqueMonitor

        self.torque = TorqueMonitor(m, self.handle)  # |actuator + passive| per joint, every physics step
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for k in range(1, max_steps + 1):
            t = k * dt
            if has_dynamic and (k - 1) % PEOPLE_EVERY_STEPS == 0:  # people give way to the robot (its trunk)
                self.scene.update_dynamic(m, d, t, d.xpos[self.trunk_id][None, :2])
            self.walker.before_step(d)
            mujoco.mj_step(m, d)
            self.torque.sample(d)
            if self.rerun:
                self.rerun.on_step(k, t, d)
            self.sensors.on_physics_step(d)

            if self.sensors.imu_due(k):
                sample, gt = self.sensors.sample_imu(d)  # stamped with the state's own time
                self._deliver_imu(sample, gt)
                lg.imu_rows.append(np.concatenate([[sample.t], sample.gyro, sample.accel, gt["bg"], gt["ba"]]))
                lg.head_t.append(sample.t)  # d.xpos is the same state
                lg.head_p.append(d.xpos[self.head_id].copy())
                lg.head_R.append(d.xmat[self.head_id].reshape(3, 3).copy())

            if k % CONTACT_CHECK_EVERY_STEPS == 0:
                lg.base_xy.append(d.xpos[self.trunk_id][:2].copy())
                pushed = self.support_watch.support_violation(d)
                if pushed:
                    lg.status, lg.support_check = "error", pushed
                    self.events.log(t, "support_violation", reason=pushed)
                    break
                fall = self.walker.fall_reason(d) or self.support_watch.contact_fall(d, t)
                if fall:
                    lg.status = "fell"
                    self.events.log(t, "fall", reason=fall, base_xy=d.xpos[self.trunk_id][:2].tolist())
                    break
                contact = _obstacle_contact(d, self._collision_geoms)
                if contact and not in_collision:
                    lg.collisions += 1
                    self.events.log(t, "collision", robot_geom=m.geom(contact[0]).name,
                                    obstacle_geom=m.geom(contact[1]).name)
                in_collision = contact is not None

            if k % cam_every == 0:  # a camera tick even when nothing is rendered (frame_due is render-only)
                cmd = self._on_camera_tick(d, t, frame_index)
                frame_index += 1
                if cmd.stop:
                    self.events.log(t, "stop", reason="navigator arrived")
                    break
                self.walker.set_command(cmd.vx, cmd.vy, cmd.yaw_rate)
                if self.progress and frame_index % 15 == 0:
                    self.progress(t, self.spec.duration_s)
        else:
            lg.status = "timeout"
            self.events.log(max_steps * dt, "timeout", duration_s=self.spec.duration_s)
        lg.sim_time_s = k * dt
        changed = self.support_watch.finish(lg.sim_time_s)
        if changed:
            lg.status, lg.support_check = "error", changed
            self.events.log(lg.sim_time_s, "support_violation", reason=changed)
        lg.loop_wall_s = time.perf_counter() - wall0
        lg.loop_cpu_s = time.process_time() - cpu0
        self.events.log(lg.sim_time_s, "end", status=lg.status)

    def _deliver_imu(self, sample, gt) -> None:
        """An IMU sample to the SLAM system and the recorder."""
        self.slam.on_imu(sample)
        if self.recorder:
            self.recorder.write_imu(sample, gt)

    def _on_camera_tick(self, d, t: float, index: int) -> WalkCommand:
        # Rendering a frame behind physics (SLAM one camera tick late) was measured and dropped: on two
        # cores it was slower (apartment 15 s, left+depth: RTF 1.31/1.59 overlapped vs 1.91/2.51 not).
        r0 = time.perf_counter()
        frame, gt = self.sensors.capture_frame(d, index=index)
        self._consume_frame(frame, gt, time.perf_counter() - r0)
        return self._navigate(d, t, frame if self.nav.streams else None)

    def _consume_frame(self, frame: Frame, gt: dict, render_s: float) -> None:
        """A finished frame to the log, the recorder, the SLAM system and the frame hook."""
        lg = self.log
        index = frame.index
        lg.render_ms.append(1e3 * render_s)
        lg.gt_T_world_cam.append(gt["T_world_cam"])
        lg.frame_t.append(frame.t)
        if self.recorder:
            self.recorder.write_frame(frame, gt)

        c0, w0 = time.process_time(), time.perf_counter()
        est = self.slam.on_frame(frame)
        lg.slam_ms.append(1e3 * (time.perf_counter() - w0))
        lg.slam_cpu_s += time.process_time() - c0
        T, status = checked_estimate(est, self.spec.slam, index)
        lg.est_T.append(T)
        lg.est_status.append(status)
        if self.rerun:
            self.rerun.on_frame(frame, gt, T, status)
        if self.frame_hook:
            self.frame_hook(frame)

    def _navigate(self, d, t: float, frame: Frame | None) -> WalkCommand:
        # The tour follower is an oracle: it steers on the true base pose in the start frame.
        R = d.xmat[self.trunk_id].reshape(3, 3)
        p = to_start_frame(self.T_world_start, d.xpos[self.trunk_id][None, :2])[0]
        pose = Pose2D(float(p[0]), float(p[1]), float(wrap_angle(yaw_of(R) - yaw_of(self.T_world_start))))
        waits = getattr(self.nav, "waits", 0)
        cmd = self.nav.step(t, pose, frame)
        if getattr(self.nav, "waits", 0) > waits:
            self.events.log(t, "wait", reason="someone in the way")
        return cmd

    # ------------------------------------------------------------------------------------------
    def _trajectories(self) -> tuple[Trajectory, Trajectory, Trajectory]:
        lg = self.log
        t = np.array(lg.frame_t)
        gt = Trajectory.from_matrices(t, np.array(lg.gt_T_world_cam).reshape(-1, 4, 4))
        online = Trajectory.from_matrices(t, np.array(lg.est_T).reshape(-1, 4, 4))
        final = self.slam.finish()
        return gt, online, final

    def _score(self) -> dict:
        from harness.metrics.episode import score_compute, score_slam_of_system
        from harness.metrics.navigation import no_navigation
        from robots.head_stats import head_statistics

        lg, spec = self.log, self.spec
        self.gt, self.est_online, self.est_final = self._trajectories()
        slam_scores = score_slam_of_system(self.gt, self.est_final, self.est_online, lg.est_status, self.slam.streams,
                                           getattr(self.slam, "stats", None))
        if "unscored_reason" in slam_scores:  # too short to score (a fall in the first metres, say)
            self.events.log(lg.sim_time_s, "unscored", reason=slam_scores["unscored_reason"])
        head = head_statistics(np.array(lg.head_t), np.array(lg.head_p), np.array(lg.head_R),
                               self.walker.touchdown_times)
        distance = walked_distance(np.array(lg.base_xy).reshape(-1, 2), 1.0 / CONTACT_CHECK_PERIOD_S)
        compute = score_compute(
            wall_s=time.perf_counter() - self._wall_start, sim_s=lg.sim_time_s,
            render_ms=lg.render_ms, slam_ms=lg.slam_ms, slam_cpu_s=lg.slam_cpu_s,
        )
        import scenes

        from harness.versions import versions

        return {
            "status": lg.status,
            "versions": versions(scenes.SCENES_VERSION, self.robot.version),
            "episode": {
                "id": spec.episode_id, "scene": spec.scene, "seed": spec.seed, "robot": spec.robot,
                "slam": spec.slam, "nav": spec.nav, "duration_s": lg.sim_time_s,
                "oracle_slam": bool(getattr(self.slam, "oracle", False)),
                "oracle_nav": bool(getattr(self.nav, "oracle", False)),
                "frames": len(lg.frame_t), "tour_length_m": _path_length(self.route_world),
            },
            "slam": slam_scores,
            "nav": no_navigation(),  # --nav tour is an oracle route follower: nothing to score
            "robot": {"falls": int(lg.status == "fell"), "collisions": lg.collisions, "distance_m": distance,
                      "support_check": lg.support_check, **head, **self.torque.summary()},
            "compute": compute,
        }

    def _write_trajectories(self) -> None:
        from harness.formats.tum import write_tum

        write_tum(self.dir / "gt.tum", self.gt)
        write_tum(self.dir / "est_online.tum", self.est_online)
        write_tum(self.dir / "est_final.tum", self.est_final)
        header = "t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,true_bg_x,true_bg_y,true_bg_z,true_ba_x,true_ba_y,true_ba_z"
        rows = np.array(self.log.imu_rows).reshape(-1, 13)
        lines = [header] + [",".join(f"{v:.9g}" for v in r) for r in rows]
        write_text_atomic(self.dir / "imu.csv", "\n".join(lines) + "\n")

    def _error_metrics(self, exc: BaseException) -> dict:
        from robots.scan import SupportViolation

        metrics = {
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}",
            "episode": {"id": self.spec.episode_id, "scene": self.spec.scene, "seed": self.spec.seed,
                        "robot": self.spec.robot, "slam": self.spec.slam, "nav": self.spec.nav,
                        "duration_s": self.log.sim_time_s},
        }
        if isinstance(exc, SupportViolation):  # refused before the first step
            metrics["robot"] = {"support_check": "; ".join(exc.violations)}
        return metrics

    def _close(self) -> None:
        for name in ("recorder", "rerun", "sensors"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.close()
                setattr(self, name, None)


def walked_distance(base_xy: np.ndarray, rate_hz: float, window_s: float = 1.0) -> float:
    """Path length of the base (m), after a moving average over about one stride: the trunk's sideways
    sway with every step is not distance walked (it would add some 20 % at 0.45 m/s)."""
    n = max(1, int(round(window_s * rate_hz)))
    if len(base_xy) <= n:
        return _path_length(base_xy) if len(base_xy) > 1 else 0.0
    kernel = np.ones(n) / n
    smooth = np.stack([np.convolve(base_xy[:, i], kernel, mode="valid") for i in range(2)], axis=1)
    return _path_length(smooth)


def _path_length(xy: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(np.asarray(xy), axis=0), axis=1)))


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
