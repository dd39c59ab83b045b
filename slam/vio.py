"""`vio`: the stereo keyframe SLAM (slam.stereo, slam.keyframe_slam: one front end, map, local BA, loop
closure and relocalization for every system) with the IMU in a GTSAM fixed-lag smoother
(slam.imu_smoother): preintegration between frames with bias estimation, the rig's nominal IMU noise
and camera-IMU extrinsics.

What the IMU changes against `stereo` (whose motion prior is the gyro's rotation alone):
- Prediction: every frame's 6-DoF step is the smoother's state (pose, velocity, bias) carried through
  the preintegrated samples, so tracking searches a small window at the right place during head shakes.
- Outages: when the frame cannot be tracked (a blank wall, a covered lens, a fast turn) the pose is the
  IMU's prediction and the status stays `tracking` for up to `max_blind_s` (then `lost`, dead-reckoned
  as stereo does); when vision returns, the local map is searched at that pose.
- Initialization: after `init_window_s` of tracked frames, gravity's direction (with the window's change
  of velocity taken out, slam.imu_init), the velocity and, from a static start, the gyro bias; before
  that vio runs as stereo does.
- Gravity-aware: stats["gravity_world"] is gravity in the system's world (its first camera frame) and
  stats["R_nav_world"] the rotation into its z-up nav frame;
  stats["bias_estimates"] the (t, gyro bias, accel bias) estimates once a second (IMU frame).
A loop closure (or a relocalization far from the IMU's prediction) moves the visual world: the smoother
restarts there, keeping its velocity and bias.

The map itself is visual-inertial (`inertial_ba`, slam.vio_inertial_ba): once initialized, every new
keyframe takes the smoother's velocity and bias, the IMU samples between it and the keyframe before are
preintegrated exactly (split at the keyframes' times), and stereo's local BA joins its consecutive
keyframes with those IMU factors, holding the window's roll and pitch to gravity and carrying it across
weakly seen keyframes; its answer (poses, velocities, biases) is applied as stereo's is. Without it the
stereo map's tilt drifted 4.5 deg over office s1 and the smoother's accel bias took it up (0.77 m/s^2).
The final trajectory is stereo's: loop-closed keyframes (now visual-inertial) and each frame relative
to its keyframe.

Version 3 (measured on the seed-1 60 m tours, scenes 0.3.0): a tracked step must land within
`imu_pred_dev_m` (10 cm) of the IMU's 6-DoF prediction (v2 checked none: on warehouse its map took
10-22 cm one-frame jumps from 21 s and broke at 24 s); landmarks up to the stereo range's 8 m (warehouse's aisles
left too few nearer than 6 m); zero-mean accel bias priors in the smoother and the inertial BA (the
bias took up the map's tilt: 0.48 m/s^2 against a true 0.03); and stereo's map settings (loop fusion,
the global BA in finish()) but its raw, unsmoothed map pose as the report (map_defaults). Warehouse
1.544 -> 0.387 m, apartment 0.115 -> 0.035 m, office 0.465 -> 0.352 m final ATE.

Version 4 (session 8; what the IMU-only stretches were, measured frame by frame on office s1 with v3:
206 frames carried by the IMU alone, in outages of which most ended only by the reinitialization
after stereo's 1 s, the view meanwhile holding 40-140 ORB features the map did not cover, and the IMU
alone drifting 0.5-1.9 m in 2.5-3 s there, its velocity running off):
- a lost frame that the local map and place recognition cannot place starts a new keyframe at once
  at the IMU's pose (`reinit_after_s` 0), so vision aids the next frames again; that frame reports
  `tracking` (its pose is the IMU's, as in an outage);
- while the IMU carries the pose alone, the smoother's horizontal velocity is held softly to the
  walking velocity vision last saw (`blind_walk_sigma_mps`, 0.3 m/s a state; slam.imu_smoother.add);
- loops across reinitializations: the drift gate widens by `loop_reinit_corr_m` (0.5 m) per
  reinitialization on the path, such a loop held until 3 keyframes find the same correction (as rgbd);
- a verified loop's rotation must agree with the gyro's between its keyframes (_verify_loops).

Version 5 (session 9; office s3, measured frame by frame with v4): a 4.8 s outage at 41.6-46.4 s (0-90
ORB features, too few for a reinitialization) was carried by the IMU for max_blind_s, then dead
reckoned; its reinitialization keyframe (0.67 m off the truth) had no landmark in common with the map
before, and the local BA's one IMU factor over the whole 4.8 s moved it to the IMU's own answer, 2.8 m
off, which the final map kept (1.318 m final ATE). Now:
- the IMU between keyframes joins them only when no outage beyond max_blind_s lies between them;
- while blind, the walking velocity prior turns with the camera's heading (the smoother's, so the
  gyro's): on that outage the walk turned 20-40 deg/s and the smoother's velocity, held to the one
  seen before, ran 0.3 m/s off.

Version 8 (session 10; corridor s3, frame by frame with v7): behind reinitializations, keyframes
made every frame or two (70-150 landmarks tracked down the corridor, far points) formed local BA
windows 0.5 s long tied to the keyframes before them by 2-195 observations; ten solves slid such a
window 0.6-1.8 m as a block, and the map pose with it (online error 1.0 -> 7.2 m at 96-101 s). A
local BA answer that moves a keyframe more than `ba_max_move_m` (0.5 m) is not applied
(stats["ba_refused"]); on corridor s3 the first such refusal kept the cascade from starting.

Version 9 (session 11): stereo 7's two-view loop gate (`loop_two_view_deg` 2.5 deg, slam.keyframe_slam
_two_view_pose: the candidate keyframe's own stereo points PnP'd to the loop keyframe's pixels). On
apartment s1 --dynamic 3 it refused vio 8's wrong loop 228 -> 3757 (two-view 7.0 deg from the map's
loop pose); the other (217 -> 3112, 6-8 deg off the truth) agrees with its two-view pose to 0.8 deg and
passes. Office s1 replays to vio 8's figures (its closing loop kept).

IMU samples with a non-finite value or a stamp not after the last accepted one are dropped and
counted in stats["imu_rejected"] (metrics.json slam.imu_rejected). Frame stamps are taken as the IMU's
clock plus `camera_imu_time_offset_s` (the offset, when known, is compensated).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import gtsam
import numpy as np

from harness.types import Estimate, Frame, ImuSample, RigInfo, TrackingStatus
from slam.imu_init import gravity_and_velocity, rotation_to_z_up, static_gyro_bias
from slam.imu_smoother import ImuSmoother, preintegration_params
from harness.metrics.so3 import rot_z, yaw_of
from slam.keyframe_slam import MAP_DEFAULTS, inv_T, rotation_angle_rad
from slam.stereo import StereoSlam
from slam.vio_inertial_ba import InertialTerms


# a body frame (x forward, y left, z up) in the optical frame (x right, y down, z forward)
_R_CAM_FORWARD = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


class VioSlam(StereoSlam):
    name = "vio"
    streams: frozenset[str] = frozenset({"left", "right", "imu"})
    version = "9"  # 2: the visual-inertial local BA; 3: steps held to the IMU, landmarks to 8 m, accel bias priors, MAP_DEFAULTS;
    # 4: reinitialization at once at the IMU's pose, the walking velocity while blind, loops across reinits, the gyro's loop check;
    # 5: no IMU factor between keyframes across an outage beyond max_blind_s, the blind walking velocity turned with the heading;
    # 6: a restart's pose snapped to a rotation once measurably non-rigid (5 wherever no snap happens);
    # 7: the smoother keeps the nearest rotation of every start pose itself (no snap gate), round-off;
    # 8: a local BA answer that moves a keyframe more than ba_max_move_m is not applied;
    # 9: stereo 7's two-view loop gate (loop_two_view_deg 2.5)
    # stereo's map settings (loop fusion, the global BA in finish()) but not its smoothed report: on
    # office/apartment/warehouse s1 the raw map pose had fewer bad frames (14.8/6.7/5.8 %) than the
    # smoothed one (28.8 % on office); landmarks to the stereo range's 8 m, not 6: warehouse s1's aisles
    # left 40-55 features nearer than 6 m at 24 s (200+ with depth) and vio v2 lost the map there
    # (version 4) a new keyframe at the IMU's pose as soon as a lost frame cannot be placed (stereo waits
    # 1 s, dead-reckoning), and loops across those reinitializations held for 3 agreeing keyframes:
    # office s1's closing loop (1.66 m of correction after 10 reinitializations, 2-6 cm off the truth);
    # (version 9) stereo's two-view loop gate: on --dynamic 3 it refused one of vio 8's two wrong loops
    map_defaults: ClassVar[dict] = {**MAP_DEFAULTS, "smooth_report": False, "max_depth_m": 8.0, "reinit_after_s": 0.0,
                                    "loop_reinit_corr_m": 0.5, "loop_reinit_confirm": 3,
                                    "loop_two_view_deg": 2.5}

    def __init__(self, init_window_s: float = 2.0, smoother_lag_s: float = 2.0, imu_noise_scale: float = 5.0,
                 visual_rot_sigma_deg: float = 0.3, visual_pos_sigma_m: float = 0.03, max_blind_s: float = 3.0,
                 restart_jump_m: float = 0.2, camera_imu_time_offset_s: float = 0.0,
                 vertical_speed_sigma_mps: float | None = 0.05, inertial_ba: bool = True,
                 ba_imu_noise_scale: float = 5.0, imu_pred_dev_m: float = 0.1,
                 accel_bias_sigma_mps2: float | None = 0.3, ba_accel_bias_sigma_mps2: float | None = 0.1,
                 visual_tilt_sigma_deg: float | None = None, blind_walk_sigma_mps: float | None = 0.3,
                 loop_gyro_max_deg: float | None = 2.0, loop_gyro_deg_per_s: float = 0.03,
                 blind_walk_turn: bool = True, ba_max_move_m: float | None = 0.5, **options):
        super().__init__(**options)
        self.options.update(init_window_s=init_window_s, smoother_lag_s=smoother_lag_s,
                            imu_noise_scale=imu_noise_scale, visual_rot_sigma_deg=visual_rot_sigma_deg,
                            visual_pos_sigma_m=visual_pos_sigma_m, max_blind_s=max_blind_s,
                            restart_jump_m=restart_jump_m, camera_imu_time_offset_s=camera_imu_time_offset_s,
                            vertical_speed_sigma_mps=vertical_speed_sigma_mps, inertial_ba=inertial_ba,
                            ba_imu_noise_scale=ba_imu_noise_scale, imu_pred_dev_m=imu_pred_dev_m,
                            accel_bias_sigma_mps2=accel_bias_sigma_mps2, ba_accel_bias_sigma_mps2=ba_accel_bias_sigma_mps2,
                            visual_tilt_sigma_deg=visual_tilt_sigma_deg, blind_walk_sigma_mps=blind_walk_sigma_mps,
                            loop_gyro_max_deg=loop_gyro_max_deg, loop_gyro_deg_per_s=loop_gyro_deg_per_s,
                            blind_walk_turn=blind_walk_turn, ba_max_move_m=ba_max_move_m)
        # a local BA answer that moves a keyframe further than this (m) is not applied (_apply_ba)
        self.ba_max_move_m = ba_max_move_m
        # a loop's measured rotation against the gyro's between its keyframes (_verify_loops): the
        # bias estimate's error (0.0002-0.001 rad/s at 30 s on the seed-1 tours) over the time between
        self.loop_gyro_max_rad = None if loop_gyro_max_deg is None else np.radians(loop_gyro_max_deg)
        self.loop_gyro_rad_per_s = np.radians(loop_gyro_deg_per_s)
        self.blind_walk_sigma_mps = blind_walk_sigma_mps
        # while blind the walking velocity turns with the camera's heading (the gyro's, through the
        # smoother): a walk that curves turns the head with it (office s3, vio 4: a 4.8 s outage on a
        # walk turning 20-40 deg/s, the velocity held to the one seen at its start ran 0.3 m/s off)
        self.blind_walk_turn = blind_walk_turn
        self.visual_tilt_sigma_rad = None if visual_tilt_sigma_deg is None else np.radians(visual_tilt_sigma_deg)
        self.accel_bias_sigma_mps2, self.ba_accel_bias_sigma_mps2 = accel_bias_sigma_mps2, ba_accel_bias_sigma_mps2
        # a tracked step must land within this of the IMU's 6-DoF prediction (stereo's max_pred_dev_m
        # about its constant-velocity guess): vio v2 checked no step at all (warehouse s1: 10-22 cm
        # one-frame jumps from 21 s on, broken at 24 s); 3 cm refused good steps in fast head turns
        # (apartment s1 --look-around 90: final ATE 5.19 m against 0.072 m at 10 cm; warehouse 0.387
        # against 0.361 m)
        self.imu_pred_dev_m = imu_pred_dev_m
        # the keyframe-to-keyframe factors integrate every sample exactly (_keyframe_imu), yet nearer
        # the nominal noise did worse on the 12 s office s1 walk (final ATE x5 25.9 mm, x2 29.6, x1
        # 33.5): the map and the IMU disagree by more than the sensor's noise (calibration errors, the
        # uncompensated 2 ms camera-IMU offset), so x5 as the smoother
        self.ba_imu_noise_scale = ba_imu_noise_scale
        self.inertial_ba = inertial_ba  # IMU factors between keyframes in the local BA (slam.vio_inertial_ba)
        self.vertical_speed_sigma_mps = vertical_speed_sigma_mps
        self.init_window_s, self.smoother_lag_s = init_window_s, smoother_lag_s
        # the nominal white noise x5: the 10 ms hold before each frame (imu_margin_s) and an unknown
        # camera-IMU offset of a few ms err by more than the sensor's own noise in a frame's 67 ms
        self.imu_noise_scale = imu_noise_scale
        self.visual_rot_sigma_rad, self.visual_pos_sigma_m = np.radians(visual_rot_sigma_deg), visual_pos_sigma_m
        self.max_blind_s, self.restart_jump_m = max_blind_s, restart_jump_m
        self.camera_imu_time_offset_s = camera_imu_time_offset_s

    # --------------------------------------------------------------------------------- contract
    def reset(self, rig: RigInfo) -> None:
        if not rig.has_imu:
            raise ValueError("vio needs the imu stream (RigInfo.has_imu is false)")
        super().reset(rig)
        self.T_imu_cam = rig.cameras["left"].T_imu_cam.copy()
        self.T_cam_imu = inv_T(self.T_imu_cam)
        self.smoother = ImuSmoother(rig.imu_noise, rig.gravity_mps2, self.smoother_lag_s, self.imu_noise_scale,
                                    self.visual_rot_sigma_rad, self.visual_pos_sigma_m,
                                    vertical_speed_sigma_mps=self.vertical_speed_sigma_mps,
                                    accel_bias_sigma_mps2=self.accel_bias_sigma_mps2,
                                    visual_tilt_sigma_rad=self.visual_tilt_sigma_rad)
        self.gravity_mps2 = rig.gravity_mps2
        self.rig_imu_noise = rig.imu_noise
        self._frame_rate_hz = rig.camera_rate_hz
        self.T_nav_world = np.eye(4)  # gravity-aligned nav frame (z up) of the visual world, set at init
        self._imu_buf = []  # (t, gyro rad/s, accel m/s^2) not integrated yet
        self._last_imu_t = -np.inf
        self._init_frames: list[tuple] = []  # (t IMU clock, T_world_cam, dp, dv since the last) tracked
        self._init_imu: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._pim = None
        self._kf_pim = None  # the IMU since the last keyframe (once initialized), world-gravity params
        self._kf_t: float | None = None  # the time of the last sample in it
        self._kf_cut = None  # (keyframe, its time on the IMU clock, bias, linked) waiting for the sample over it
        # an outage beyond max_blind_s since the last keyframe: the next one gets no IMU factor to it.
        # Office s3 (vio 4): a 4.8 s outage (0-90 features, no reinit possible) ended in a reinit keyframe
        # at the dead-reckoned pose (0.67 m off); the local BA's 4.8 s IMU factor, the only tie of that
        # landmark-free keyframe to the old map, moved it to the IMU's own drifted answer, 2.8 m off
        self._kf_unlinked = False
        self._kf_params = None
        self._seen_heading: float | None = None  # the camera's heading (nav) at the last tracked frame
        self._kf_imu: dict[int, tuple[int, object]] = {}  # keyframe -> (keyframe before, pim between)
        self._kf_state: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # keyframe -> (v_world, bias (6,))
        self._next_bias_t = 0.0
        self._t_frame = 0.0
        self._imu_step = False  # the last prediction was the smoother's IMU step
        self._R_gyro_now = np.eye(3)  # the gyro's rotation since the first frame (IMU frame), bias-corrected
        self._R_gyro: dict[int, tuple[float, np.ndarray]] = {}  # keyframe's frame index -> (t, that rotation)
        self.stats.update(imu_rejected=0, imu_only_frames=0, smoother_restarts=0, smoother_failures=0,
                          imu_steps_refused=0, ba_refused=0, bias_estimates=[],
                          gravity_world=None, R_nav_world=None, vio_initialized_t=None, inertial_ba_runs=0)

    def on_imu(self, sample: ImuSample) -> None:
        t = float(sample.t)
        gyro, accel = np.asarray(sample.gyro, float).reshape(-1), np.asarray(sample.accel, float).reshape(-1)
        if (gyro.shape != (3,) or accel.shape != (3,) or not np.isfinite(t) or not np.all(np.isfinite(gyro))
                or not np.all(np.isfinite(accel)) or t <= self._last_imu_t):
            self.stats["imu_rejected"] += 1  # NaN, malformed or not after the last sample: never integrated
            return
        self._last_imu_t = t
        # kept until a frame comes at least imu_margin_s after it (slam.keyframe_slam.on_imu: live == replay)
        self._imu_buf.append((t, gyro.copy(), accel.copy()))

    # ------------------------------------------------------------------------------- internals
    def _world_cam(self, T_nav_imu: np.ndarray) -> np.ndarray:
        return inv_T(self.T_nav_world) @ T_nav_imu @ self.T_imu_cam

    def _nav_imu(self, T_world_cam: np.ndarray) -> np.ndarray:
        return self.T_nav_world @ T_world_cam @ self.T_cam_imu

    def _predicted_step(self, t_frame: float) -> np.ndarray:
        """T_prev_cam^-1 T_cam for the frame at t_frame (camera clock): the IMU samples since the last
        frame preintegrated (each holds over the interval since the one before it; those within
        imu_margin_s of the frame wait for the next one, the newest used is held on to the frame), then
        the smoother's state carried through them; before initialization the gyro's rotation alone."""
        t_cut = t_frame - self.camera_imu_time_offset_s  # the frame's time on the IMU's clock
        pim = self.smoother.preintegration()
        self._imu_step = False
        n = sum(1 for t, _, _ in self._imu_buf if t <= t_cut - self.imu_margin_s)
        if n:
            for t, w, a in self._imu_buf[:n]:
                if self._t_imu is not None and t > self._t_imu:
                    pim.integrateMeasurement(a, w, t - self._t_imu)
                self._t_imu = t if self._t_imu is None else max(t, self._t_imu)
                if not self.smoother.started:
                    self._init_imu.append((t, w, a))
                self._keyframe_imu(t, w, a)
            if t_cut > self._t_imu:
                _, w, a = self._imu_buf[n - 1]
                pim.integrateMeasurement(a, w, t_cut - self._t_imu)
                self._t_imu = t_cut
            del self._imu_buf[:n]
        self._pim = pim if pim.deltaTij() > 0 else None
        if self._pim is not None:
            self._R_gyro_now = self._R_gyro_now @ pim.deltaRij().matrix()
        self._gyro_step = bool(n)  # the step is checked against this prediction (_agrees_with_gyro)
        step = self._velocity.copy()
        if self._pim is None:
            return step
        if self.smoother.started:
            T_nav_imu, _ = self.smoother.predict(pim)
            imu_step = inv_T(self._world_cam(self.smoother.T_nav_imu)) @ self._world_cam(T_nav_imu)
            # faster than walking: a diverged velocity, whose prediction tracking would follow
            if np.linalg.norm(imu_step[:3, 3]) <= self.walk_speed_mps * pim.deltaTij():
                self._imu_step = True
                return imu_step
            self.stats["imu_steps_refused"] += 1
        R_ci = self.T_cam_imu[:3, :3]
        step[:3, :3] = R_ci @ pim.deltaRij().matrix() @ R_ci.T
        return step

    def _agrees_with_gyro(self, T_new: np.ndarray, T_last: np.ndarray) -> bool:
        """Stereo's check, with the translation held to imu_pred_dev_m when the prediction is the
        IMU's 6-DoF step (the smoother's velocity and bias carried through the frame's samples)."""
        if not (self._gyro_step and self._imu_step):
            return super()._agrees_with_gyro(T_new, T_last)
        dev = inv_T(self._step_pred) @ inv_T(T_last) @ T_new
        return rotation_angle_rad(dev[:3, :3]) <= self.max_gyro_dev_rad and np.linalg.norm(dev[:3, 3]) <= self.imu_pred_dev_m

    def _dead_reckon(self) -> None:
        """While blind: the IMU's step (the smoother's prediction) for up to max_blind_s; before
        initialization and after that, stereo's gyro rotation and smoothed walking velocity (the IMU
        alone drifts quadratically: on office s1 a 6 s outage at the tour's end ran 12 m away)."""
        if self.smoother.started and self._pim is not None and not self._blind_too_long():
            self._T = self._T @ self._step_pred
        else:
            super()._dead_reckon()

    def _blind_too_long(self, lost_since: float | None = None) -> bool:
        """Blind (since lost_since, default the current loss) for longer than max_blind_s."""
        since = self._lost_since if lost_since is None else lost_since
        return since is not None and self._t_frame - since > self.max_blind_s

    def _on_frame(self, frame: Frame) -> Estimate:
        self._t_frame = frame.t
        loops_before = self.stats["loop_closures"]
        lost_since = self._lost_since
        est = super()._on_frame(frame)
        t = frame.t - self.camera_imu_time_offset_s
        seen = est.status != TrackingStatus.LOST
        status = est.status
        if not self.smoother.started:
            self._collect_init(t, seen)
        else:
            T_vis = self._nav_imu(self._T) if seen else None
            jumped = seen and self._pim is not None and self._far_from_prediction(T_vis)
            if self.stats["loop_closures"] != loops_before or jumped:
                self._restart(t)  # the visual world moved under the chain
            elif self._pim is not None:
                try:
                    if T_vis is None and self.blind_walk_sigma_mps is not None:  # blind: the walking velocity too
                        self.smoother.add(t, self._pim, None, self._blind_walk_velocity(), self.blind_walk_sigma_mps)
                    else:
                        self.smoother.add(t, self._pim, T_vis)
                except RuntimeError as e:
                    # iSAM2 throws gtsam's IndeterminateLinearSystemException (a RuntimeError here) on an
                    # ill-conditioned step instead of damping it (office s3 in the loop, t = 106 s, state
                    # x1358): start the smoother again at the visual pose, as after a jump, and count it
                    if "Indeterminate" not in str(e):
                        raise
                    self.stats["smoother_failures"] += 1
                    self._restart(t)
                if np.linalg.norm(self.smoother.v_nav) > self.walk_speed_mps:
                    self._restart(t, self.T_nav_world[:3, :3] @ self._v_world / self._pim.deltaTij())
            if seen:  # the smoother's own heading: a turn measured by the gyro alone, whatever vision says
                self._seen_heading = self._heading(self.smoother.T_nav_imu)
            # riding the outage on the IMU (a reinitialization's keyframe is placed at that pose too)
            lost_since = self._lost_since if self._lost_since is not None else lost_since
            if not seen and lost_since is not None and not self._blind_too_long(lost_since):
                status = TrackingStatus.TRACKING
                self.stats["imu_only_frames"] += 1
            elif not seen and lost_since is not None:
                self._kf_unlinked = True
            if t >= self._next_bias_t:
                self.stats["bias_estimates"].append((round(t, 6), self.smoother.gyro_bias.tolist(),
                                                     self.smoother.accel_bias.tolist()))
                self._next_bias_t = t + 1.0
        return Estimate(est.T_world_cam, status)

    def _blind_walk_velocity(self) -> np.ndarray:
        """The walking velocity (m/s, nav frame) vision last saw, turned (about gravity) by the
        camera's change of heading since then with blind_walk_turn."""
        v = self.T_nav_world[:3, :3] @ self._v_world * self._frame_rate_hz
        if not self.blind_walk_turn or self._seen_heading is None:
            return v
        return rot_z(self._heading(self.smoother.T_nav_imu) - self._seen_heading) @ v

    def _heading(self, T_nav_imu: np.ndarray) -> float:
        """The camera's heading in the nav frame (rad): its optical axis (z) about gravity, as the
        forward axis of yaw_of."""
        return yaw_of(T_nav_imu[:3, :3] @ self.T_imu_cam[:3, :3] @ _R_CAM_FORWARD)

    def _far_from_prediction(self, T_nav_imu_visual: np.ndarray) -> bool:
        T_pred, _ = self.smoother.predict(self._pim)
        d = inv_T(T_pred) @ T_nav_imu_visual
        return bool(np.linalg.norm(d[:3, 3]) > self.restart_jump_m or rotation_angle_rad(d[:3, :3]) > np.radians(10))

    def _collect_init(self, t: float, seen: bool) -> None:
        """Gather tracked frames with the IMU's preintegrated motion between them; once they span
        init_window_s, estimate gravity and velocity (slam.imu_init) and, from a static start, the
        gyro bias, and start the smoother at the newest frame. A loss restarts the window."""
        if not seen or (self._init_frames and self._pim is None):
            self._init_frames.clear()
            self._init_imu.clear()
            return
        dp, dv = (np.asarray(self._pim.deltaPij()), np.asarray(self._pim.deltaVij())) if self._pim else (None, None)
        self._init_frames.append((t, self._T.copy(), dp, dv))
        if t - self._init_frames[0][0] < self.init_window_s:
            return
        tf = np.array([f[0] for f in self._init_frames])
        T_wi = np.array([f[1] @ self.T_cam_imu for f in self._init_frames])
        dps, dvs = np.array([f[2] for f in self._init_frames[1:]]), np.array([f[3] for f in self._init_frames[1:]])
        g_world, v_world = gravity_and_velocity(tf, T_wi[:, :3, :3], T_wi[:, :3, 3], dps, dvs)
        self.T_nav_world = np.eye(4)
        self.T_nav_world[:3, :3] = rotation_to_z_up(-g_world)
        imu = [s for s in self._init_imu if tf[0] < s[0] <= tf[-1]]
        bg = static_gyro_bias(np.array([s[1] for s in imu]), np.array([s[2] for s in imu]), self.gravity_mps2)
        self.smoother.start(t, self._nav_imu(self._T), self.T_nav_world[:3, :3] @ v_world,
                            np.zeros(3) if bg is None else bg, np.zeros(3))
        if self.inertial_ba:
            self._kf_params = preintegration_params(self.rig_imu_noise, self.gravity_mps2, self.ba_imu_noise_scale,
                                                    n_gravity=self.gravity_mps2 * g_world / np.linalg.norm(g_world))
        self.stats["gravity_world"] = g_world.tolist()
        self.stats["R_nav_world"] = self.T_nav_world[:3, :3].tolist()
        self.stats["vio_initialized_t"] = round(t, 6)
        self._init_frames.clear()
        self._init_imu.clear()

    # --------------------------------------------------------------- the visual-inertial map
    def _landmarks_created(self, kf, feat_idx, lm_ids) -> None:
        """A new keyframe (before its local BA): once the IMU is initialized it takes the smoother's
        velocity and bias at this frame, and the IMU since the keyframe before as its factor."""
        super()._landmarks_created(kf, feat_idx, lm_ids)
        self._R_gyro[kf.frame_index] = (self._t_frame, self._R_gyro_now.copy())
        if self._kf_params is None or not self.smoother.started:
            return
        _, v_nav = self.smoother.predict(self._pim) if self._pim is not None else (None, self.smoother.v_nav)
        b = self.smoother.bias
        self._kf_state[kf.id] = (self.T_nav_world[:3, :3].T @ v_nav, np.r_[b.accelerometer(), b.gyroscope()])
        # the IMU between the keyframes is finished when the sample that covers this frame's time comes;
        # across an outage longer than max_blind_s it joins no keyframes (_kf_unlinked)
        linked = not (self._kf_unlinked or self._blind_too_long())
        self._kf_cut = (kf.id, self._t_frame - self.camera_imu_time_offset_s, b, linked)
        self._kf_unlinked = False

    def _keyframe_imu(self, t: float, gyro: np.ndarray, accel: np.ndarray) -> None:
        """One IMU sample (it holds over the interval since the sample before it) into the
        preintegration between keyframes, split exactly at a keyframe's time: unlike the frame-to-frame
        one, which must hold the newest sample on to the frame (the next comes after it), this one
        waits for the sample that covers the keyframe, so its only error is the sensor's."""
        t0, self._kf_t = self._kf_t, t
        if t0 is None or t <= t0:
            return
        if self._kf_cut is not None and self._kf_cut[1] <= t:
            j, t_cut, b, linked = self._kf_cut
            self._kf_cut = None
            if self._kf_pim is not None and t_cut > t0:
                self._kf_pim.integrateMeasurement(accel, gyro, t_cut - t0)
            prev = j - 1
            if linked and self._kf_pim is not None and prev in self._kf_state and self._kf_pim.deltaTij() > 0:
                self._kf_imu[j] = (prev, self._kf_pim)
            self._kf_pim = gtsam.PreintegratedCombinedMeasurements(self._kf_params, b)
            t0 = max(t0, t_cut)
        if self._kf_pim is not None and t > t0:
            self._kf_pim.integrateMeasurement(accel, gyro, t - t0)

    def _ba_problem(self, window: list[int]):
        pb = super()._ba_problem(window)
        chain = [(self._kf_imu[j][0], j, self._kf_imu[j][1]) for j in sorted(pb.poses)
                 if j in self._kf_imu and self._kf_imu[j][0] in pb.poses]
        if not chain:
            return pb
        kfs = {k for i, j, _ in chain for k in (i, j)}
        extra = InertialTerms(chain, {k: pb.poses[k] for k in kfs}, {k: self._kf_state[k][0].copy() for k in kfs},
                              {k: self._kf_state[k][1].copy() for k in kfs}, self.T_cam_imu,
                              accel_bias_sigma_mps2=self.ba_accel_bias_sigma_mps2)
        return dataclasses.replace(pb, extra=extra)

    def _apply_ba(self, res) -> None:
        kfs = self.map.keyframes
        move = max((np.linalg.norm(T[:3, 3] - kfs[k].T_world_cam[:3, 3]) for k, T in res.poses.items()), default=0.0)
        if self.ba_max_move_m is not None and move > self.ba_max_move_m:
            # corridor s3 (vio 7): behind reinitializations a window of keyframes 0.5 s long, seen down
            # the corridor (far points) and tied to the keyframes before by a few landmarks, slid 1-1.8 m
            # as a block in one solve (ten solves moved the current pose 0.59-1.78 m, the online error
            # 1.0 -> 7.2 m in 5 s); tracking had placed them consistently against the map a frame before
            self.stats["ba_refused"] += 1
            self.stats["ba_thread_cpu_s"] += res.cpu_s
            return
        super()._apply_ba(res)
        if res.extra:
            self._kf_state.update(res.extra)
            self.stats["inertial_ba_runs"] += 1

    def _loop_query(self, kf, cand: int) -> dict:
        # the gyro's rotation between the two keyframes' frames (IMU frame) and the time between them,
        # copied for the worker
        q = super()._loop_query(kf, cand)
        i, j = q["cand_frame"], q["kf_frame"]
        q["gyro"] = None
        if i in self._R_gyro and j in self._R_gyro:
            q["gyro"] = (self._R_gyro[i][1].T @ self._R_gyro[j][1], self._R_gyro[j][0] - self._R_gyro[i][0])
        return q

    def _verify_loops(self, queries: list[dict]) -> list[tuple]:
        """Stereo's verification, then the gyro's check: the rotation between the loop's two keyframes
        that the loop measured must agree with the gyro's, integrated sample by sample between their
        frames with the bias estimate of the time (whatever the map's own rotation drifted to), within
        loop_gyro_max_deg + loop_gyro_deg_per_s x the time between them (the bias estimate's error).
        Measured on apartment s1 (vio, scenes 0.3.0): the two accepted loops 6.1 and 5.2 deg off the
        truth tilted the map by 0.9 and 1.7 deg only (right loops: up to 1.6 deg): gravity alone
        could not tell them, the gyro (good to about 1 deg over their 28 s) does."""
        out = super()._verify_loops(queries)
        if self.loop_gyro_max_rad is None:
            return out
        by_pair = {(q["kf"], q["cand"]): q for q in queries}
        R_ic = self.T_imu_cam[:3, :3]
        checked = []
        for kf_id, cand, verdict, T_cand_kf, *rest in out:
            info = rest[0] if rest else {}
            gyro = by_pair[(kf_id, cand)].get("gyro")
            if "T_cand_kf" in info and gyro is not None:  # verified: the loop's relative pose is known
                R_loop = R_ic @ np.asarray(info["T_cand_kf"])[:3, :3] @ R_ic.T  # IMU frame cand -> kf
                info["gyro_dev_deg"] = float(np.degrees(rotation_angle_rad(gyro[0].T @ R_loop)))
                bound = self.loop_gyro_max_rad + self.loop_gyro_rad_per_s * gyro[1]
                if verdict in ("accepted", "held") and np.radians(info["gyro_dev_deg"]) > bound:
                    verdict, T_cand_kf = "rejected", None
                    info.pop("feat_lm", None)
                    info.pop("C_world", None)
            checked.append((kf_id, cand, verdict, T_cand_kf, info))
        return checked

    def _close_loop_edge(self, kf_id: int, cand: int, T_cand_kf: np.ndarray, feat_lm: np.ndarray | None = None) -> None:
        """A loop closure turns the keyframes: their velocities turn with them."""
        R_old = {k: self.map.keyframes[k].T_world_cam[:3, :3].copy() for k in self._kf_state}
        super()._close_loop_edge(kf_id, cand, T_cand_kf, feat_lm)
        for k, (v, b) in self._kf_state.items():
            self._kf_state[k] = (self.map.keyframes[k].T_world_cam[:3, :3] @ R_old[k].T @ v, b)

    def _restart(self, t: float, v_nav: np.ndarray | None = None) -> None:
        """Start the smoother again at the current visual pose, keeping its bias and its velocity (or
        v_nav m/s: the visual walking velocity, when the smoother's ran faster than walking): a loop
        closure, a relocalization that jumped, or a diverged velocity."""
        v, bias = (self.smoother.v_nav.copy() if v_nav is None else v_nav), self.smoother.bias
        self.smoother.start(t, self._nav_imu(self._T), v, np.asarray(bias.gyroscope()),
                            np.asarray(bias.accelerometer()), v_sigma_mps=0.1, bg_sigma=1e-3, ba_sigma=0.05)
        self.stats["smoother_restarts"] += 1

