"""Sensor models of the head rig (IMU, camera noise) and the SensorSuite that the episode loop drives.

Timing convention. mj_step computes kinematics and sensors *before* it integrates, so after mj_step
everything MuJoCo derived (poses, sensordata, what the renderer draws) describes the state at
data.time - timestep. The rig carries a MuJoCo clock sensor that reads exactly that state's time, and
every sample and its ground truth are stamped with it: sensor data and ground truth always come from
one state, whether or not the caller ran mj_forward in between.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from harness.depth_grid import depth_on_mm_grid
from harness.sim.blur import image_motion_px, motion_blur
from harness.sim.exposure import AutoExposure
from harness.sim.rig import (
    RigMount,
    T_world_optical,
    T_world_site,
    _obj_id,
    intrinsics_of,
    nominal_rig_info,
    true_rig_info,
)
from harness.spec import PHYSICS_RATE_HZ, CameraNoiseConfig, ImuConfig, RigConfig
from harness.types import (
    ALL_STREAMS,
    STREAM_DEPTH,
    STREAM_IMU,
    STREAM_LEFT,
    STREAM_RIGHT,
    CameraIntrinsics,
    Frame,
    ImuSample,
)

# Fixed per-sensor stream ids: np.random.default_rng([seed, id]). Adding a sensor never shifts another's.
RNG_IMU, RNG_LEFT, RNG_RIGHT, RNG_DEPTH, RNG_CALIB = 101, 102, 103, 104, 105
RNG_EXPOSURE = 106


class ImuModel:
    """Discrete-time IMU noise as Kalibr/EuRoC define it, at the IMU rate.

    Each sample: measured = true + b_k + sigma_d * n, sigma_d = density * sqrt(rate); then the bias
    walks: b_{k+1} = b_k + sigma_b * n', sigma_b = random_walk * sqrt(1/rate). Initial biases are drawn
    once per episode with ImuConfig.initial_*_std. gyro rad/s, accel m/s^2 (specific force).
    """

    def __init__(self, cfg: ImuConfig, rng: np.random.Generator):
        self.cfg = cfg
        self._rng = rng
        dt = 1.0 / cfg.rate_hz
        self.sigma_gyro = cfg.gyro_noise_density * np.sqrt(cfg.rate_hz)
        self.sigma_accel = cfg.accel_noise_density * np.sqrt(cfg.rate_hz)
        self.sigma_bg = cfg.gyro_random_walk * np.sqrt(dt)
        self.sigma_ba = cfg.accel_random_walk * np.sqrt(dt)
        self.bg = rng.normal(0.0, cfg.initial_gyro_bias_std, 3)
        self.ba = rng.normal(0.0, cfg.initial_accel_bias_std, 3)

    def sample(self, t: float, gyro_true: np.ndarray, accel_true: np.ndarray) -> tuple[ImuSample, dict]:
        """One noisy reading at time t (s). Returns the sample and its truth:
        {"gyro_true", "accel_true", "bg", "ba"} (the biases contained in this reading)."""
        n = self._rng.standard_normal(12)  # one draw of fixed size per sample: a stable stream
        bg, ba = self.bg.copy(), self.ba.copy()
        gyro = np.asarray(gyro_true, dtype=np.float64) + bg + self.sigma_gyro * n[0:3]
        accel = np.asarray(accel_true, dtype=np.float64) + ba + self.sigma_accel * n[3:6]
        self.bg = bg + self.sigma_bg * n[6:9]
        self.ba = ba + self.sigma_ba * n[9:12]
        gt = {"gyro_true": np.array(gyro_true, dtype=np.float64), "accel_true": np.array(accel_true, dtype=np.float64),
              "bg": bg, "ba": ba}
        return ImuSample(float(t), gyro, accel), gt


class NoisePool:
    """Gaussian noise for whole images, cheaply: one pool of standard normals drawn once per episode
    from the stream's generator, and per frame a window of it at a random offset (one draw per frame).

    Drawing a fresh normal per pixel cost more than rendering the frame. A window of the pool is
    independent of the image content and, at a random offset, of the previous frames' windows unless
    two offsets coincide (1 in `spare` per pair); what it gives up is that two frames' noise can be
    shifted copies of each other, which no camera model here or SLAM system can use.
    """

    def __init__(self, rng: np.random.Generator, size: int, spare: int):
        self.size, self.spare = int(size), int(spare)
        self._rng = rng
        self._pool = rng.standard_normal(self.size + self.spare, dtype=np.float32)

    def window(self, shape) -> np.ndarray:
        """A read-only float32 view of `shape` (prod(shape) == size), standard normal values."""
        off = int(self._rng.integers(0, self.spare + 1))
        w = self._pool[off:off + self.size].reshape(shape)
        w.flags.writeable = False
        return w


def camera_noise_for(cfg: CameraNoiseConfig, intrinsics: CameraIntrinsics, seed: int,
                     camera_rate_hz: float = 15.0) -> "CameraNoiseModel":
    """The camera noise model with the rig's own per-stream generators for an episode seed: what
    SensorSuite uses live and what a sensor-log reader uses to re-create the same noise."""
    exposure = None
    if cfg.auto_exposure_tau_s > 0 or cfg.vignetting > 0:  # its own stream: changes no other noise
        exposure = AutoExposure(cfg.auto_exposure_tau_s, 1.0 / camera_rate_hz, cfg.vignetting,
                                np.random.default_rng([seed, RNG_EXPOSURE]))
    return CameraNoiseModel(
        cfg, intrinsics, *(np.random.default_rng([seed, i]) for i in (RNG_LEFT, RNG_RIGHT, RNG_DEPTH)),
        exposure=exposure,
    )


class CameraNoiseModel:
    """Image realism: rotational motion blur across the exposure, Gaussian read noise (8-bit levels),
    depth noise sigma = coeff * z^2 (m), depth range limits and random dropouts (0 = no return).

    Blur (harness/sim/blur.py): a line kernel as long as the image moves during the exposure at the
    head's measured angular rate, centred on the frame time (the frame's pose is the mid-exposure pose):
    a still head gets none and costs nothing. Translation blur is neglected (0.5 m/s * 8 ms = 4 mm).
    Depth is not blurred. cfg.blur_samples is not used (the kernel is continuous).
    Depth is first put on the sensor's 1 mm grid (depth_on_mm_grid), then corrupted; dropouts are
    round(depth_dropout_frac * pixels) pixels drawn per frame (with repeats, so slightly fewer).
    Gaussian noise comes from a NoisePool per stream, built on the stream's first frame.
    Each image stream has its own generator and draws a fixed amount per frame, so the noise of frame k
    is re-created exactly by applying a fresh model (same seed) to frames 0..k in order.
    """

    POOL_SPARE_FRAMES = 3  # pool = (1 + this) frames of noise per stream
    # Depth noise runs over bands of this many rows, each band start to finish: its float32 intermediates
    # (80 KB at 640 px) stay in cache instead of 1.2 MB frames going to memory and back between its nine
    # steps. Each step is one correctly rounded float32 operation or a compare, so the values are those of
    # whole-frame passes bit for bit. (Not for RGB: OpenCV's mixed-type multiply/addWeighted round a few
    # values differently where a band boundary moves its vector/scalar split: 2 of 921600 measured.)
    BAND_ROWS = 32

    def __init__(self, cfg: CameraNoiseConfig, intrinsics: CameraIntrinsics, rng_left, rng_right, rng_depth,
                 exposure: AutoExposure | None = None):
        self.cfg = cfg
        self.exposure = exposure  # auto-exposure and vignetting (harness/sim/exposure.py), None = off
        self.last_gain = 1.0  # the exposure gain of the last frame applied
        self.K = intrinsics.K
        self._rng = {STREAM_LEFT: rng_left, STREAM_RIGHT: rng_right, STREAM_DEPTH: rng_depth}
        self._pools: dict[str, NoisePool] = {}
        self._acc: dict[tuple, np.ndarray] = {}  # scratch buffers by (use, shape, dtype)
        self._fx, self._fy = float(intrinsics.fx), float(intrinsics.fy)

    def blur_motion_px(self, omega_cam: np.ndarray) -> np.ndarray:
        """Image motion (dx, dy) px of the principal point across the exposure at angular rate
        omega_cam (rad/s, left optical frame): the blur line."""
        return image_motion_px(omega_cam, self._fx, self._fy, self.cfg.exposure_s)

    def blur_extent_px(self, omega_cam: np.ndarray) -> float:
        """Length (px) of the blur line for angular rate omega_cam (rad/s); 0 for a still head."""
        return float(np.hypot(*self.blur_motion_px(omega_cam)))

    def _scratch(self, use: str, shape, dtype) -> np.ndarray:
        key = (use, tuple(shape), np.dtype(dtype).str)
        buf = self._acc.get(key)
        if buf is None:  # reused frame after frame: fresh multi-MB arrays cost page faults every frame
            buf = self._acc[key] = np.empty(shape, dtype=dtype)
        return buf

    def _noise(self, key: str, shape) -> np.ndarray:
        size = int(np.prod(shape))
        pool = self._pools.get(key)
        if pool is None or pool.size != size:
            pool = self._pools[key] = NoisePool(self._rng[key], size, self.POOL_SPARE_FRAMES * size)
        return pool.window(shape)

    def _blur(self, img: np.ndarray, omega_cam: np.ndarray) -> np.ndarray:
        """The blurred image as float32, or img itself when the line is shorter than MIN_BLUR_PX."""
        if self.cfg.exposure_s <= 0.0:
            return img
        blurred = motion_blur(img, self.blur_motion_px(omega_cam), dst=self._scratch("blur", img.shape, np.float32))
        return img if blurred is None else blurred

    def _rgb(self, key: str, img: np.ndarray, omega_cam: np.ndarray, gain: float = 1.0) -> np.ndarray:
        blurred = self._blur(img, omega_cam)
        if self.exposure is not None:  # exposure x vignette on the blurred light, before read noise
            blurred = cv2.multiply(blurred, self.exposure.vignette_map(img.shape),
                                   dst=self._scratch("exposed", img.shape, np.float32), scale=gain, dtype=cv2.CV_32F)
        noise = self._noise(key, img.shape)
        # one pass: round(blurred + std * noise), saturated to 0..255 (matches np.rint + clip)
        return cv2.addWeighted(blurred, 1.0, noise, float(self.cfg.pixel_noise_std), 0.0, dtype=cv2.CV_8U)

    def _depth(self, z: np.ndarray) -> np.ndarray:
        """1 mm grid -> + noise sigma = coeff * z^2 -> range limits -> dropouts, band by band (BAND_ROWS)."""
        c = self.cfg
        n = self._noise(STREAM_DEPTH, z.shape)
        n_drop = int(round(c.depth_dropout_frac * z.size))
        drop = self._rng[STREAM_DEPTH].integers(0, z.size, n_drop) if n_drop else None
        coeff, lo, hi = np.float32(c.depth_noise_coeff), float(c.depth_min_m), float(c.depth_max_m)
        out = np.zeros(z.shape, dtype=np.float32)  # zeros: the masked copy below leaves no return at 0
        band = self.BAND_ROWS
        noisy = self._scratch("depth_band", (band,) + z.shape[1:], np.float32)
        for r0 in range(0, z.shape[0], band):
            r1 = min(z.shape[0], r0 + band)
            zg = depth_on_mm_grid(z[r0:r1])  # the sensor measures on a 1 mm grid (the log stores exactly that)
            zn = np.multiply(zg, zg, out=noisy[:r1 - r0])
            zn *= coeff
            zn *= n[r0:r1]
            zn += zg
            # in range or no return; no return (zg = 0) stays 0 < depth_min_m, so it needs no test of its own
            cv2.copyTo(zn, cv2.inRange(zn, lo, hi), out[r0:r1])
        if drop is not None:
            out.reshape(-1)[drop] = 0.0
        return out

    def apply(self, images: dict, omega_cam: np.ndarray, gain: float | None = None) -> dict:
        """Noisy copies of the rendered images. omega_cam: angular velocity (rad/s) in the left optical
        frame (the right camera is rigidly parallel, so the same). Keys absent from images are skipped.
        gain: this frame's exposure gain when part of the frame was already applied (the stereo eyes
        share one exposure); None meters it here, on the left image (else the right), one step a frame."""
        out = {}
        if gain is None:
            metered = images.get(STREAM_LEFT, images.get(STREAM_RIGHT))
            gain = self.exposure.next_gain(metered) if self.exposure is not None and metered is not None else 1.0
        self.last_gain = gain
        for key in (STREAM_LEFT, STREAM_RIGHT):
            if key in images:
                out[key] = self._rgb(key, images[key], omega_cam, gain)
        if STREAM_DEPTH in images:
            out[STREAM_DEPTH] = self._depth(images[STREAM_DEPTH])
        return out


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
        self._acc_gyro = np.zeros(3)
        self._acc_accel = np.zeros(3)
        self._acc_n = 0
        self._bound = None  # (data, gyro view, accel view): sensordata slices made once, not every step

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
            self._bound = (data, s[self._gyro_adr:self._gyro_adr + 3], s[self._accel_adr:self._accel_adr + 3])
        _, gyro, accel = self._bound
        np.add(self._acc_gyro, gyro, out=self._acc_gyro)
        np.add(self._acc_accel, accel, out=self._acc_accel)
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
        gyro_true = self._acc_gyro / self._acc_n
        accel_true = self._acc_accel / self._acc_n
        n = self._acc_n
        self._acc_gyro = np.zeros(3)
        self._acc_accel = np.zeros(3)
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
