"""episode.rrd: a rerun recording of one episode, written by the episode through these calls.

    rec = RerunRecorder(episode_dir / "episode.rrd", recording_id=episode_id)
    rec.begin(model, data, rig, free_map=..., plan_world=..., T_start_cam0=...)  # static scene, camera
    rec.on_imu(t, gyro, accel)       # every IMU sample
    rec.on_step(k, t, data)          # physics step k; body poses kept at BODY_RATE_HZ
    rec.on_frame(frame, gt, T_world_cam_est, status)   # every camera frame
    rec.log_nav(t, display)          # the navigator's own plan (when it changes) and grid (nav/interface.py)
    rec.flush()                      # about every SERIES_EVERY_S of sim time: the buffered series go out
    rec.end(gt, online, final, metrics, slam=system, events_path=...)
    rec.close()                      # also after a crash: what was recorded is kept

Cheap on the hot path: poses, errors, statuses and IMU samples are buffered and sent as columns once a
second of sim time (one rerun call per entity and batch instead of one per sample), so the file holds
them in time order beside the images and a viewer still reading it already plots what it has read;
images go out per frame, RGB as JPEG and depth as 16-bit PNG millimetres, every `image_every`-th frame.
The file is written under a temporary name and renamed to episode.rrd when closed, so a reader never
sees half a recording. Entity paths: harness/inspect/entities.py. Units: metres, radians (plots in
degrees where named).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import cv2
import numpy as np
import rerun as rr

from harness.depth_grid import depth_to_mm_u16
from harness.inspect import entities as E
from harness.inspect.blueprint import episode_blueprint, eye_behind
from harness.inspect.scene_geometry import body_geoms, geom_rgba, mesh_arrays, moving_bodies, static_geoms
from harness.types import RigInfo, Trajectory

BODY_RATE_HZ = 25.0       # robot and people poses: smooth to the eye, 24x fewer than physics steps (a
                          # multiple of the episode's 100 Hz observer step, so every 4th of its calls)
SERIES_EVERY_S = 1.0      # buffered series go out in batches of this much sim time
NAV_GRID_EVERY_S = 1.0    # the navigator's grid: a 48 m grid changes little in a second of walking
JPEG_QUALITY = 80        # 25-30 KB a 640x480 frame
DEPTH_EVERY = 3          # depth at 5 Hz of 15: even noise-free it is 2x the JPEG (RGB goes at full rate)
DEPTH_PNG = [cv2.IMWRITE_PNG_COMPRESSION, 1]  # level 1: noise-free depth still 5-60 KB, fastest
STATUS_CODE = {"tracking": 0.0, "lost": 1.0, "relocalized": 2.0}
# The navigator's grid as a texture: unknown, free and occupied cells (nav_msgs/OccupancyGrid -1, 0, 100)
NAV_GRID_RGB = {"unknown": (120, 120, 120), "free": (190, 215, 245), "occupied": (190, 30, 30)}
NAV_GRID_PAD_CELLS = 4    # known cells' bounding box plus this: the quad covers only what was seen


def _quat_xyzw(T: np.ndarray) -> np.ndarray:
    from harness.metrics.so3 import matrix_to_quat_xyzw

    return matrix_to_quat_xyzw(np.asarray(T)[:3, :3])[0]


def _color(rgba) -> np.ndarray:
    return np.asarray(rgba, dtype=np.uint8).reshape(-1, 4)


def log_geom_sets(rec: rr.RecordingStream, root: str, sets: dict, model) -> None:
    """Static rerun primitives for harness.inspect.scene_geometry GeomSets under root/<kind>."""
    for kind, s in sets.items():
        c, q = np.array(s.center).reshape(-1, 3), np.array(s.quat_xyzw).reshape(-1, 4)
        size, col = np.array(s.size).reshape(-1, 3), _color(s.rgba)
        path = f"{root}/{kind}"
        if kind in ("box", "plane"):
            half = size.copy()
            if kind == "plane":
                half[:, 2] = 0.001  # a plane as a 2 mm slab
            arch = rr.Boxes3D(half_sizes=half, centers=c, quaternions=q, colors=col, fill_mode="solid")
        elif kind in ("sphere", "ellipsoid"):
            half = size if kind == "ellipsoid" else np.repeat(size[:, :1], 3, axis=1)
            arch = rr.Ellipsoids3D(half_sizes=half, centers=c, quaternions=q, colors=col, fill_mode="solid")
        elif kind == "cylinder":
            arch = rr.Cylinders3D(lengths=2 * size[:, 1], radii=size[:, 0], centers=c, quaternions=q, colors=col,
                                  fill_mode="solid")
        elif kind == "capsule":
            # MuJoCo's capsule is centred on its axis (z); rerun's starts at the origin and runs along +z.
            from scipy.spatial.transform import Rotation

            axis = Rotation.from_quat(q).apply(np.array([0.0, 0.0, 1.0]))
            base = c - axis * size[:, 1:2]
            arch = rr.Capsules3D(lengths=2 * size[:, 1], radii=size[:, 0], translations=base, quaternions=q,
                                 colors=col, fill_mode="solid")
        elif kind == "mesh":
            for i, mesh in enumerate(s.mesh_id):
                v, f = mesh_arrays(model, mesh)
                rec.log(f"{path}/{i}", rr.Transform3D(translation=c[i], quaternion=rr.Quaternion(xyzw=q[i])),
                        rr.Mesh3D(vertex_positions=v, triangle_indices=f, albedo_factor=col[i]), static=True)
            continue
        else:
            continue
        rec.log(path, arch, static=True)


class RerunRecorder:
    """Writes one episode's rerun recording to `path` (renamed into place by close()).

    image_every, depth_every: log the RGB of every n-th camera frame, the depth of every m-th
    (trajectories and status are logged for every frame); body_rate_hz: rate of the body poses."""

    def __init__(self, path: Path, recording_id: str, image_every: int = 1, depth_every: int = DEPTH_EVERY,
                 body_rate_hz: float = BODY_RATE_HZ):
        if image_every < 1 or depth_every < 1:
            raise ValueError(f"image_every and depth_every must be >= 1, got {image_every}, {depth_every}")
        self.depth_every = int(depth_every)
        self.path = Path(path)
        self._partial = self.path.with_name("." + self.path.name + ".partial")
        self.image_every = int(image_every)
        self.body_rate_hz = float(body_rate_hz)
        self.rec = rr.RecordingStream("hsb", recording_id=recording_id, send_properties=False)
        self.rec.save(self._partial, default_blueprint=episode_blueprint())
        self._closed = False
        self._body_ids: list[int] = []
        self._T_start_cam0: np.ndarray | None = None
        self._T_world_slam: np.ndarray | None = None
        self._last_status = "tracking"
        self._plan_xy: np.ndarray | None = None
        self._series_named = self._imu_named = False
        self._clear_buffers()

    def _clear_buffers(self) -> None:
        self._body_t: list[float] = []
        self._body_p: list[np.ndarray] = []
        self._body_q: list[np.ndarray] = []
        self._frame_t: list[float] = []
        self._gt_T: list[np.ndarray] = []   # T_world_cam, ground truth, per frame
        self._est_T: list[np.ndarray] = []  # T_slam_cam, the online estimate, per frame
        self._status: list[str] = []
        self._imu: list[np.ndarray] = []    # t, gyro xyz, accel xyz

    # --------------------------------------------------------------------------------------
    def begin(self, model, data, rig: RigInfo, free_map=None, plan_world: np.ndarray | None = None,
              T_start_cam0: np.ndarray | None = None, T_world_start: np.ndarray | None = None,
              follow_body: str | None = None) -> None:
        """Static content: the world's geometry, each moving body's geoms, the left camera's pinhole
        (rig: the calibration the images were rendered with), the scene's free-space grid and the
        task's route (world xy, m). data: after mj_forward. T_start_cam0: the first camera pose in the
        navigator's start frame as the robot believes it (harness/base_pose.py), to draw the navigator's
        map and plan where its online estimate puts them. T_world_start: the start frame (4x4), where
        the 3-D view first looks; follow_body: the body (name) it then follows, the robot's trunk."""
        import mujoco

        rec = self.rec
        rec.log(E.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rgba = geom_rgba(model)  # once: it averages every texture (about 0.2 s on a furnished scene)
        # the ceiling apart, so the blueprint can leave it out of the world view (it hides the rooms)
        log_geom_sets(rec, E.SCENE, static_geoms(model, data, name_lacks="ceiling", rgba=rgba), model)
        log_geom_sets(rec, E.CEILING, static_geoms(model, data, name_has="ceiling", rgba=rgba), model)
        self._body_ids = moving_bodies(model)
        self._body_names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}" for b in self._body_ids]
        for b, name in zip(self._body_ids, self._body_names):
            log_geom_sets(rec, f"{E.BODIES}/{name}", body_geoms(model, b, rgba=rgba), model)
        self._body_every = max(1, int(round(1.0 / (model.opt.timestep * self.body_rate_hz))))
        K = rig.cameras["left"].intrinsics
        rec.log(E.CAMERA, rr.Pinhole(image_from_camera=K.K, resolution=[K.width, K.height],
                                     camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=0.3), static=True)
        if free_map is not None:
            self.log_occupancy(free_map.free, free_map.origin_xy, free_map.resolution_m)
        if plan_world is not None and len(plan_world):
            self.log_plan(plan_world)
        if T_start_cam0 is not None:
            self._T_start_cam0 = np.asarray(T_start_cam0, dtype=float).reshape(4, 4)
        if T_world_start is not None:
            T = np.asarray(T_world_start, dtype=float)
            follow = f"{E.BODIES}/{follow_body}" if follow_body in self._body_names else None
            rec.send_blueprint(episode_blueprint(eye=eye_behind(T[:2, 3], math.atan2(T[1, 0], T[0, 0]), follow)))

    def log_occupancy(self, free: np.ndarray, origin_xy, resolution_m: float) -> None:
        """The scene's 2-D free-space grid (rows along world y, columns along x, cell (0, 0) centred on
        origin_xy; True = free) at floor height, static."""
        free = np.asarray(free, dtype=bool)
        img = np.where(free, 255, 60).astype(np.uint8)
        self.rec.log(E.OCCUPANCY, _grid_quad(np.repeat(img[:, :, None], 3, axis=2), origin_xy, resolution_m, 0.003),
                     static=True)

    def log_plan(self, plan_world: np.ndarray) -> None:
        """The route or plan, (M, 2) world xy in metres, drawn 5 cm above the floor."""
        xy = np.asarray(plan_world, dtype=float).reshape(-1, 2)
        pts = np.column_stack([xy, np.full(len(xy), 0.05)])
        self.rec.log(E.PLAN, rr.LineStrips3D([pts], colors=[[40, 160, 40, 255]], radii=0.02), static=True)

    def log_nav(self, t: float, display) -> None:
        """The navigator's own state at sim time t (s): a nav.interface.NavDisplay (start frame). Its plan
        is logged when it differs from the last one logged (cleared when it has none), its occupancy
        grid whenever it carries one, cropped to the known cells."""
        if display is None:
            return
        rec = self.rec
        path = display.path_xy
        changed = (path is None) != (self._plan_xy is None) or (
            path is not None and path is not self._plan_xy and not np.array_equal(path, self._plan_xy))
        if changed:
            rec.set_time(E.TIMELINE, duration=float(t))
            if path is None:
                rec.log(E.NAV_PLAN, rr.Clear(recursive=False))
            else:
                xy = np.asarray(path, dtype=float).reshape(-1, 2)
                pts = np.column_stack([xy, np.full(len(xy), 0.08)])
                rec.log(E.NAV_PLAN, rr.LineStrips3D([pts], colors=[[250, 200, 0, 255]], radii=0.025))
            self._plan_xy = path
        if display.occupancy is not None:
            occ = np.asarray(display.occupancy)
            known = occ >= 0
            if not known.any():
                return
            rows, cols = np.nonzero(known.any(axis=1))[0], np.nonzero(known.any(axis=0))[0]
            p = NAV_GRID_PAD_CELLS
            r0, r1 = max(rows[0] - p, 0), min(rows[-1] + p + 1, occ.shape[0])
            c0, c1 = max(cols[0] - p, 0), min(cols[-1] + p + 1, occ.shape[1])
            crop = occ[r0:r1, c0:c1]
            img = np.empty(crop.shape + (3,), dtype=np.uint8)
            img[:] = NAV_GRID_RGB["unknown"]
            img[crop == 0] = NAV_GRID_RGB["free"]
            img[crop >= 50] = NAV_GRID_RGB["occupied"]
            res = float(display.resolution_m)
            origin = np.asarray(display.origin_xy, dtype=float) + res * np.array([c0, r0])
            rec.set_time(E.TIMELINE, duration=float(t))
            rec.log(E.NAV_GRID, _grid_quad(img, origin, res, 0.01))

    # --------------------------------------------------------------------------------------
    def on_imu(self, t: float, gyro: np.ndarray, accel: np.ndarray) -> None:
        """One IMU sample (s, rad/s, m/s^2: the values imu.csv holds), buffered."""
        self._imu.append(np.concatenate([[t], gyro, accel]))

    def on_step(self, k: int, t: float, data) -> None:
        """After physics step k (sim time t, s): every body_every-th step, the moving bodies' poses."""
        if k % self._body_every:
            return
        ids = self._body_ids
        self._body_t.append(t)
        self._body_p.append(data.xpos[ids].copy())
        self._body_q.append(data.xquat[ids].copy())  # w, x, y, z

    def on_frame(self, frame, gt: dict, T_world_cam_est: np.ndarray, status: str) -> None:
        """One camera frame (gt: SensorSuite.capture_frame's ground truth; T_world_cam_est: the online
        estimate in the system's world): its poses and status (buffered), its images every
        image_every-th frame. RGB is the image the SLAM system saw; depth is the noise-free render on
        the sensor's 1 mm grid (gt["clean"]) when there is one: the sensor's depth noise does not
        compress (340 KB a 640x480 frame as PNG, against 10-60 KB noise-free)."""
        T_gt, T_est = np.asarray(gt["T_world_cam"], dtype=float), np.asarray(T_world_cam_est, dtype=float)
        if self._T_world_slam is None:
            self._place_estimates(T_gt, T_est)
        self._frame_t.append(float(frame.t))
        self._gt_T.append(T_gt)
        self._est_T.append(T_est)
        self._status.append(status)
        rec = self.rec
        if status != self._last_status:
            rec.set_time(E.TIMELINE, duration=float(frame.t))
            rec.log(E.EVENTS, rr.TextLog(f"frame {frame.index}: tracking {self._last_status} -> {status}",
                                         level="WARN" if status == "lost" else "INFO"))
            self._last_status = status
        rgb_due, depth_due = frame.index % self.image_every == 0, frame.index % self.depth_every == 0
        if not (rgb_due or depth_due):
            return
        rec.set_time(E.TIMELINE, duration=float(frame.t))
        if rgb_due and frame.left is not None:
            ok, jpg = cv2.imencode(".jpg", cv2.cvtColor(frame.left, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            if ok:
                # a numpy buffer, not bytes: rerun converts bytes element by element (2 ms vs 0.16 ms a frame)
                rec.log(E.CAMERA_RGB, rr.EncodedImage(contents=jpg.reshape(-1), media_type="image/jpeg"))
        depth = gt.get("clean", {}).get("depth", frame.depth)
        if depth_due and depth is not None:
            ok, png = cv2.imencode(".png", depth_to_mm_u16(depth), DEPTH_PNG)
            if ok:
                rec.log(E.CAMERA_DEPTH, rr.EncodedDepthImage(png.reshape(-1), media_type="image/png", meter=1000.0))

    def _place_estimates(self, T_world_cam0: np.ndarray, T_slam_cam0: np.ndarray) -> None:
        """The system's world is its first camera pose: place it on the first true pose (as
        slam.ate_online_rmse_m aligns), so the estimates are drawn where they claim to be; the
        navigator's start frame goes where that estimate puts it (level: the navigator's world is 2-D)."""
        self._T_world_slam = T_world_cam0 @ np.linalg.inv(T_slam_cam0)
        T = self._T_world_slam
        self.rec.log(E.SLAM, rr.Transform3D(translation=T[:3, 3], quaternion=rr.Quaternion(xyzw=_quat_xyzw(T))),
                     static=True)
        if self._T_start_cam0 is not None:
            T_world_start = T @ np.linalg.inv(self._T_start_cam0)
            yaw = math.atan2(T_world_start[1, 0], T_world_start[0, 0])
            self.rec.log(E.NAV, rr.Transform3D(translation=[T_world_start[0, 3], T_world_start[1, 3], 0.0],
                                               rotation_axis_angle=rr.RotationAxisAngle(axis=[0, 0, 1], angle=yaw)),
                         static=True)

    # --------------------------------------------------------------------------------------
    def flush(self) -> None:
        """Send what is buffered (camera and estimated poses, online errors, status, IMU, body poses)."""
        if self._frame_t:
            t = np.asarray(self._frame_t)
            gt = Trajectory.from_matrices(t, np.stack(self._gt_T))
            est = Trajectory.from_matrices(t, np.stack(self._est_T))
            self._send_poses(E.CAMERA, gt)
            self._send_poses(E.ONLINE, est)
            self._send_errors(np.stack(self._gt_T), self._T_world_slam @ np.stack(self._est_T), t)
            codes = np.array([STATUS_CODE.get(s, -1.0) for s in self._status])
            self.rec.send_columns(E.STATUS, indexes=self._time(t), columns=rr.Scalars.columns(scalars=codes))
        if self._imu:
            self._send_imu(np.stack(self._imu))
        self._send_bodies()
        self._clear_buffers()

    def end(self, gt: Trajectory, online: Trajectory, final: Trajectory, metrics: dict | None = None, slam=None,
            events_path: Path | None = None) -> None:
        """The rest of the buffered series; the final trajectory (est_final's poses) and the gt, online
        and final paths as lines; map points of `slam` when it exposes them, metrics as a document and
        the episode's events (events_path: its events.jsonl)."""
        rec = self.rec
        self.flush()
        rec.log(E.GT_PATH, rr.LineStrips3D([gt.xyz], colors=[[20, 20, 20, 255]], radii=0.01), static=True)
        self._send_poses(E.FINAL, final)
        for path, line, traj, rgb in ((E.ONLINE, E.ONLINE_PATH, online, [230, 120, 20, 255]),
                                      (E.FINAL, E.FINAL_PATH, final, [200, 30, 30, 255])):
            if len(traj):
                rec.log(path, rr.TransformAxes3D(axis_length=0.2), static=True)
                rec.log(line, rr.LineStrips3D([traj.xyz], colors=[rgb], radii=0.01), static=True)
        pts = map_points_of(slam)
        if pts is not None and len(pts):
            rec.log(E.MAP_POINTS, rr.Points3D(pts, radii=0.01, colors=[[60, 90, 220, 255]]), static=True)
        if metrics is not None:
            rec.log(E.METRICS, rr.TextDocument(metrics_markdown(metrics), media_type="text/markdown"), static=True)
        if events_path is not None and Path(events_path).is_file():
            self._send_events(Path(events_path))

    def close(self) -> None:
        """Send what is still buffered, finish the file and rename it to its final name (also after a crash)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
        finally:
            self.rec.flush()
            self.rec.disconnect()
        os.replace(self._partial, self.path)

    # --------------------------------------------------------------------------------------
    def _time(self, t) -> list:
        return [rr.TimeColumn(E.TIMELINE, duration=np.asarray(t, dtype=np.float64))]

    def _send_poses(self, path: str, traj: Trajectory) -> None:
        if not len(traj):
            return
        self.rec.send_columns(path, indexes=self._time(traj.t),
                              columns=rr.Transform3D.columns(translation=traj.xyz, quaternion=traj.quat_xyzw))

    def _send_bodies(self) -> None:
        if not self._body_t:
            return
        p, q = np.stack(self._body_p), np.stack(self._body_q)  # (T, B, 3), (T, B, 4) w,x,y,z
        for j, name in enumerate(self._body_names):
            self.rec.send_columns(f"{E.BODIES}/{name}", indexes=self._time(self._body_t),
                                  columns=rr.Transform3D.columns(translation=p[:, j], quaternion=q[:, j][:, [1, 2, 3, 0]]))

    def _send_errors(self, T_world_cam: np.ndarray, T_world_est: np.ndarray, t: np.ndarray) -> None:
        """Online position (m) and rotation (deg) error per frame, the estimates placed by their first pose."""
        from harness.metrics.so3 import rotation_angle

        if not self._series_named:
            # one plot, two units: colours apart (the viewer would pick two similar ones)
            self.rec.log(f"{E.ERROR}/online_position_m", rr.SeriesLines(names="online position error (m)",
                                                                        colors=[[30, 100, 220]]), static=True)
            self.rec.log(f"{E.ERROR}/online_rotation_deg", rr.SeriesLines(names="online rotation error (deg)",
                                                                          colors=[[230, 120, 20]]), static=True)
            self._series_named = True
        pos = np.linalg.norm(T_world_cam[:, :3, 3] - T_world_est[:, :3, 3], axis=1)
        rot = np.degrees(rotation_angle(np.einsum("nji,njk->nik", T_world_cam[:, :3, :3], T_world_est[:, :3, :3])))
        idx = self._time(t)
        self.rec.send_columns(f"{E.ERROR}/online_position_m", indexes=idx, columns=rr.Scalars.columns(scalars=pos))
        self.rec.send_columns(f"{E.ERROR}/online_rotation_deg", indexes=idx, columns=rr.Scalars.columns(scalars=rot))

    def _send_imu(self, rows: np.ndarray) -> None:
        for path, cols, label in ((E.IMU_GYRO, slice(1, 4), "gyro"), (E.IMU_ACCEL, slice(4, 7), "accel")):
            if not self._imu_named:
                self.rec.log(path, rr.SeriesLines(names=[f"{label} {a}" for a in "xyz"]), static=True)
            self.rec.send_columns(path, indexes=self._time(rows[:, 0]),
                                  columns=rr.Scalars.columns(scalars=rows[:, cols]))
        self._imu_named = True

    def _send_events(self, path: Path) -> None:
        for line in path.read_text().splitlines():
            ev = json.loads(line)
            if ev.get("type") in ("start", "end") or ev.get("t") is None:
                continue
            self.rec.set_time(E.TIMELINE, duration=float(ev["t"]))
            rest = {k: v for k, v in ev.items() if k not in ("t", "type", "traceback")}
            self.rec.log(E.EVENTS, rr.TextLog(f"{ev['type']}: {json.dumps(rest)}",
                                              level="ERROR" if ev["type"] in ("error", "fall") else "INFO"))


def _grid_quad(rgb: np.ndarray, origin_xy, resolution_m: float, z_m: float) -> rr.Mesh3D:
    """A floor-parallel quad at height z_m textured with an (H, W, 3) grid image whose rows run along y
    and columns along x, cell (0, 0) centred on origin_xy (m): so a grid reads as a map in the 3-D view."""
    h, w = rgb.shape[:2]
    x0, y0 = float(origin_xy[0]) - 0.5 * resolution_m, float(origin_xy[1]) - 0.5 * resolution_m  # cell corners
    x1, y1 = x0 + w * resolution_m, y0 + h * resolution_m
    verts = np.array([[x0, y0, z_m], [x1, y0, z_m], [x1, y1, z_m], [x0, y1, z_m]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return rr.Mesh3D(vertex_positions=verts, triangle_indices=[[0, 1, 2], [0, 2, 3]], vertex_texcoords=uv,
                     albedo_texture=rgb)


def map_points_of(slam) -> np.ndarray | None:
    """(N, 3) landmark positions (m, in the system's world) of a SLAM system that exposes them:
    `map_points_world()`, or a keyframe map's live landmarks (`map.pos_world`, `map.alive`). Read only."""
    if slam is None:
        return None
    getter = getattr(slam, "map_points_world", None)
    if callable(getter):
        return np.asarray(getter(), dtype=float).reshape(-1, 3)
    m = getattr(slam, "map", None)
    if m is not None and hasattr(m, "pos_world") and hasattr(m, "alive") and hasattr(m, "n_landmarks"):
        n = int(m.n_landmarks)
        return np.asarray(m.pos_world[:n][np.asarray(m.alive[:n], dtype=bool)], dtype=float).reshape(-1, 3)
    return None


def metrics_markdown(metrics: dict) -> str:
    """metrics.json as a two-column markdown table of dotted names (what the viewer's document shows)."""
    rows: list[tuple[str, object]] = []

    def walk(prefix: str, d: dict) -> None:
        for k, v in d.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(name, v)
            elif not isinstance(v, list):
                rows.append((name, v))

    walk("", metrics)
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
    return "| metric | value |\n|---|---|\n" + "\n".join(f"| {k} | {fmt(v)} |" for k, v in rows) + "\n"


class RerunObserver:
    """`hsb run --rerun`: the episode's observer (harness/episode.py Observer) that feeds a RerunRecorder
    writing <episode>/episode.rrd, with the navigator's own plan and grid (Navigator.display_state)."""

    def __init__(self, path: Path, recording_id: str) -> None:
        self.recorder = RerunRecorder(path, recording_id=recording_id)
        self._next_flush_t = SERIES_EVERY_S
        self._next_grid_t = 0.0
        self._nav_display = None

    def on_start(self, episode) -> None:
        self.recorder.begin(episode.model, episode.data, episode.sensors.rig_true, episode.scene.free_map,
                            episode.task.route_world_xy(), T_start_cam0=episode.base_pose.T_start_cam0,
                            T_world_start=episode.T_world_start, follow_body=episode.handle.trunk_body)
        # optional in the protocol: a third-party navigator without it (no QuietNavigator base) shows nothing
        self._nav_display = getattr(episode.nav, "display_state", None)

    def on_imu(self, sample, gt: dict) -> None:
        self.recorder.on_imu(sample.t, sample.gyro, sample.accel)

    def on_frame(self, frame, gt: dict, T_est: np.ndarray, status: str) -> None:
        self.recorder.on_frame(frame, gt, T_est, status)

    def on_step(self, episode, t: float) -> None:
        """100 Hz: body poses; the navigator's plan (looked at every call: it changes on camera ticks, so
        it is drawn at most 10 ms late) and its grid once a NAV_GRID_EVERY_S; a batch of series a second."""
        rec = self.recorder
        rec.on_step(int(round(t / episode.model.opt.timestep)), t, episode.data)
        grid_due = t >= self._next_grid_t
        if self._nav_display is not None:
            rec.log_nav(t, self._nav_display(grid=grid_due))
        if grid_due:
            self._next_grid_t += NAV_GRID_EVERY_S
        if t >= self._next_flush_t:
            rec.flush()
            self._next_flush_t += SERIES_EVERY_S

    def on_end(self, episode, metrics: dict) -> None:
        if self._nav_display is not None:  # the map it ended with
            self.recorder.log_nav(episode.trace.sim_time_s, self._nav_display(grid=True))
        self.recorder.end(episode.gt, episode.est_online, episode.est_final, metrics, episode.slam.system,
                          episode.dir / "events.jsonl")

    def close(self) -> None:
        self.recorder.close()
