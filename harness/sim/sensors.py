"""The SensorSuite that the episode loop drives: the head rig's MuJoCo side (sensors, clock, renderer),
with the noise models of harness/sensor_models/ (pure numpy / OpenCV, shared with the sensor-log reader).

Timing convention. mj_step computes kinematics and sensors *before* it integrates, so after mj_step
everything MuJoCo derived (poses, sensordata, what the renderer draws) describes the state at
data.time - timestep. The rig carries a MuJoCo clock sensor that reads exactly that state's time, and
every sample and its ground truth are stamped with it: sensor data and ground truth always come from
one state, whether or not the caller ran mj_forward in between.
"""

from __future__ import annotations

import mujoco
import numpy as np

from harness.sensor_models.camera import (  # noqa: F401  (CameraNoiseModel, NoisePool: re-exported for callers)
    RNG_CALIB,
    RNG_IMU,
    CameraNoiseModel,
    NoisePool,
    camera_noise_for,
)
from harness.sensor_models.imu import ImuModel
from harness.sim.rig import (
    RigMount,
    T_world_optical,
    T_world_site,
    _obj_id,
    intrinsics_of,
    nominal_rig_info,
    true_rig_info,
)
from harness.spec import PHYSICS_RATE_HZ, RigConfig
from harness.types import ALL_STREAMS, STREAM_DEPTH, STREAM_IMU, STREAM_LEFT, STREAM_RIGHT, Frame, ImuSample


class SensorSuite:
    """The rig's sensors as the episode loop drives them; owns the renderer, the noise models and their
    random streams (all derived from `seed`, one per sensor).

    Loop contract: after every mj_step call on_physics_step(data); with step_index = number of mj_step
    calls so far, sample_imu when imu_due(step_index) and capture_frame when frame_due(step_index):

        suite = SensorSuite(model, data, mount, rig, streams, seed)
        for step in range(1, n_steps + 1):
            mujoco.mj_step(model, data)
            suite.on_physics_step(data)
            if suite.imu_due(step):
                sample, imu_gt = suite.sample_imu(data)       # sample.t = imu_gt["t"]
            if suite.frame_due(step):
                frame, frame_gt = suite.capture_frame(data, index=n_frames)

    Samples are stamped with the time of the state they describe (the clock sensor: data.time - timestep
    right after mj_step); pass t only to override it. No frame or IMU sample is due at step 0.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, mount: RigMount, rig: RigConfig,
                 streams: frozenset[str], seed: int):
        streams = frozenset(streams)
        unknown = streams - ALL_STREAMS
        if unknown:
            raise ValueError(f"SensorSuite: unknown streams {sorted(unknown)}; valid: {sorted(ALL_STREAMS)}")
        dt = float(model.opt.timestep)
        if abs(dt * PHYSICS_RATE_HZ - 1.0) > 1e-9:
            raise ValueError(f"model timestep {dt:g} s is not 1/{PHYSICS_RATE_HZ:g} s (PHYSICS_RATE_HZ)")
        self.model, self.mount, self.rig, self.streams = model, mount, rig, streams
        self.imu_every_steps = int(round(PHYSICS_RATE_HZ / rig.imu.rate_hz))
        self.camera_every_steps = int(round(PHYSICS_RATE_HZ / rig.camera.rate_hz))

        def adr(name: str) -> int:
            return int(model.sensor_adr[_obj_id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])

        self._gyro_adr, self._accel_adr = adr(mount.gyro_sensor), adr(mount.accel_sensor)
        self._clock_adr = adr(mount.clock_sensor)
        self._imu_site = _obj_id(model, mujoco.mjtObj.mjOBJ_SITE, mount.imu_site)

        self.rig_true = true_rig_info(model, mount, rig, streams)
        self.rig_nominal = nominal_rig_info(self.rig_true, rig.calibration_error, np.random.default_rng([seed, RNG_CALIB]))
        self.imu = ImuModel(rig.imu, np.random.default_rng([seed, RNG_IMU]))
        K = intrinsics_of(model, mount.left_cam, rig.camera.width, rig.camera.height)
        self.seed = int(seed)
        self.noise = camera_noise_for(rig.camera_noise, K, seed, rig.camera.rate_hz)
        # What a sensor log needs to re-create this frame's noise from its noise-free render.
        self._noise_key = {"seed": self.seed, "camera_noise": rig.camera_noise.model_dump(mode="json")}
        self.renderer = None
        if streams & {STREAM_LEFT, STREAM_RIGHT, STREAM_DEPTH}:
            from harness.sim.render import RigRenderer

            self.renderer = RigRenderer(model, mount, rig, streams)
        # R_optical_imu for the blur's angular rate; the true extrinsics, as physics has them.
        self._R_leftopt_imu = self.rig_true.cameras["left"].T_imu_cam[:3, :3].T
        # gyro and accelerometer sums over the IMU interval, in one array: mount_rig adds the two sensors
        # one after the other, so their sensordata is one run of 6 and a step's accumulation is one add
        self._imu_run6 = self._accel_adr == self._gyro_adr + 3
        self._acc = np.zeros(6)
        self._acc_n = 0
        self._bound = None  # (data, view(s) to add): sensordata slices made once, not every step

    # -- timing -------------------------------------------------------------------------------------
    def state_time(self, data: mujoco.MjData) -> float:
        """Time (s) of the state that data's derived quantities describe (the rig's clock sensor)."""
        return float(data.sensordata[self._clock_adr])

    def imu_due(self, step_index: int) -> bool:
        return STREAM_IMU in self.streams and step_index > 0 and step_index % self.imu_every_steps == 0

    def frame_due(self, step_index: int) -> bool:
        has_cam = self.renderer is not None
        return has_cam and step_index > 0 and step_index % self.camera_every_steps == 0

    # -- IMU ----------------------------------------------------------------------------------------
    def on_physics_step(self, data: mujoco.MjData) -> None:
        """Accumulate the instantaneous gyro and accelerometer of this state: the IMU reports their box
        average over its interval, as an IMU's internal decimation filter does."""
        if self._bound is None or self._bound[0] is not data:
            s = data.sensordata
            g, a = self._gyro_adr, self._accel_adr
            self._bound = (data, s[g:g + 6]) if self._imu_run6 else (data, s[g:g + 3], s[a:a + 3])
        if self._imu_run6:
            np.add(self._acc, self._bound[1], out=self._acc)  # elementwise: the same sums as two adds of 3
        else:
            np.add(self._acc[:3], self._bound[1], out=self._acc[:3])
            np.add(self._acc[3:], self._bound[2], out=self._acc[3:])
        self._acc_n += 1

    def sample_imu(self, data: mujoco.MjData, t: float | None = None) -> tuple[ImuSample, dict]:
        """The IMU reading for the interval ending now, and its ground truth:
        {"t": s, "p": IMU position in world (m), "q_wxyz": IMU orientation R_world_imu, "v": IMU linear
        velocity in world (m/s), "omega": instantaneous angular velocity in the IMU frame (rad/s),
        "gyro_true", "accel_true": the noise-free box-averaged readings, "bg", "ba": the true biases
        contained in the reading (rad/s, m/s^2), "n_substeps"}. t: stamp (s), default the state time."""
        if self._acc_n == 0:
            raise RuntimeError("sample_imu: no physics step accumulated since the last sample "
                               "(call on_physics_step after every mj_step)")
        t = self.state_time(data) if t is None else float(t)
        gyro_true = self._acc[:3] / self._acc_n
        accel_true = self._acc[3:] / self._acc_n
        n = self._acc_n
        self._acc[:] = 0.0
        self._acc_n = 0
        sample, gt = self.imu.sample(t, gyro_true, accel_true)
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, data.site_xmat[self._imu_site])  # the site id is cached: no name look-up
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_SITE, self._imu_site, vel, 0)
        s = data.sensordata
        gt.update({"t": t, "p": data.site_xpos[self._imu_site].copy(), "q_wxyz": q, "v": vel[3:].copy(),
                   "omega": s[self._gyro_adr:self._gyro_adr + 3].copy(), "n_substeps": n})
        return sample, gt

    # -- cameras ------------------------------------------------------------------------------------
    def capture_frame(self, data: mujoco.MjData, t: float | None = None, index: int = 0) -> tuple[Frame, dict]:
        """Render and corrupt the camera streams (none when the suite has no camera stream). Frame.t = true time + the camera-IMU time offset.
        Ground truth: {"t_true": s, "T_world_left_optical" (alias "T_world_cam"): 4x4, "T_world_imu": 4x4,
        "omega_cam": angular velocity of the left optical frame (rad/s, that frame) used for blur,
        "clean": the noise-free renders, "noise_key": {"seed", "camera_noise"}, "exposure_gain"} (clean and
        noise_key let a sensor log store compact noise-free images and re-create the noise exactly on
        reading). The same as finish_frame(begin_frame(data, t, index))."""
        return self.finish_frame(self.begin_frame(data, t, index))

    def begin_frame(self, data: mujoco.MjData, t: float | None = None, index: int = 0) -> dict:
        """What capture_frame reads from data (the frame's time, ground truth and angular rate), and the
        render sent to GL: data may step on while it rasterizes. Pass the result to finish_frame, once,
        before the next begin_frame."""
        t_true = self.state_time(data) if t is None else float(t)
        s = data.sensordata
        omega_cam = self._R_leftopt_imu @ s[self._gyro_adr:self._gyro_adr + 3]
        if self.renderer is not None:
            self.renderer.submit(data)
        T_wc = T_world_optical(self.model, data, self.mount.left_cam)
        gt = {
            "t_true": t_true,
            "T_world_left_optical": T_wc,
            "T_world_cam": T_wc,  # the same: the scored camera is the left optical frame
            "T_world_imu": T_world_site(self.model, data, self.mount.imu_site),
            "omega_cam": omega_cam,
            "noise_key": self._noise_key,
        }
        return {"index": int(index), "gt": gt}

    def finish_frame(self, pending: dict) -> tuple[Frame, dict]:
        """The Frame and ground truth of a begin_frame (see capture_frame): reads the render back and
        applies the noise models (the left/depth noise while GL draws the right camera)."""
        gt = pending["gt"]
        omega_cam = gt["omega_cam"]
        images: dict = {}
        clean: dict = {}
        if self.renderer is not None:
            # With stereo the left/depth noise runs while GL draws the right camera; the right image then
            # takes the gain the left one metered (one exposure step per frame, both eyes alike).
            clean = self.renderer.collect(between=lambda part: images.update(self.noise.apply(part, omega_cam)))
            rest = {k: v for k, v in clean.items() if k not in images}
            if rest:
                images.update(self.noise.apply(rest, omega_cam, gain=self.noise.last_gain if images else None))
        frame = Frame(
            index=pending["index"],
            t=gt["t_true"] + self.rig.calibration_error.camera_imu_time_offset_s,
            left=images.get(STREAM_LEFT),
            right=images.get(STREAM_RIGHT),
            depth=images.get(STREAM_DEPTH),
        )
        return frame, {**gt, "clean": clean, "exposure_gain": self.noise.last_gain}  # 1 when exposure is off

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None
