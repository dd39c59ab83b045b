"""The camera's noise model as a list of steps, pure numpy / OpenCV (no MuJoCo): what the live sensor
suite applies to every render and what a sensor-log reader applies again to the recorded noise-free
images. RGB: motion blur, exposure x vignetting, read noise. Depth: the 1 mm grid, noise, range,
dropouts. Each stream draws from its own generator, keyed from the episode seed.
"""

from __future__ import annotations

import cv2
import numpy as np

from harness.depth_grid import depth_on_mm_grid
from harness.sensor_models.blur import image_motion_px, motion_blur
from harness.sensor_models.exposure import AutoExposure
from harness.spec import CameraNoiseConfig
from harness.types import STREAM_DEPTH, STREAM_LEFT, STREAM_RIGHT, CameraIntrinsics

# Fixed per-sensor stream ids: np.random.default_rng([seed, id]). Adding a sensor never shifts another's.
RNG_IMU, RNG_LEFT, RNG_RIGHT, RNG_DEPTH, RNG_CALIB = 101, 102, 103, 104, 105
RNG_EXPOSURE = 106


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

    Blur (harness/sensor_models/blur.py): a line kernel as long as the image moves during the exposure at the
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
        self.exposure = exposure  # auto-exposure and vignetting (harness/sensor_models/exposure.py), None = off
        self.last_gain = 1.0  # the exposure gain of the last frame applied
        self.K = intrinsics.K
        self._rng = {STREAM_LEFT: rng_left, STREAM_RIGHT: rng_right, STREAM_DEPTH: rng_depth}
        self._pools: dict[str, NoisePool] = {}
        self._acc: dict[tuple, np.ndarray] = {}  # scratch buffers by (use, shape, dtype)
        self._fx, self._fy = float(intrinsics.fx), float(intrinsics.fy)
        # RGB realism as a list of steps, each (key, image, omega_cam, gain) -> image: blur (a no-op at
        # exposure_s = 0), exposure x vignetting (only with an exposure model), read noise.
        self.rgb_steps = [self._blur_step] + ([self._exposure_step] if exposure is not None else []) \
            + [self._read_noise_step]
        # Depth realism likewise: band steps (cache-sized bands, bit-identical to whole-frame passes) and
        # whole-frame steps. A new effect is one more step here (and a sensors version bump).
        self.depth_band_steps = [self._depth_grid_step, self._depth_noise_step, self._depth_range_step]
        self.depth_frame_steps = [self._depth_dropout_step]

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
        for step in self.rgb_steps:
            img = step(key, img, omega_cam, gain)
        return img

    def _blur_step(self, key: str, img: np.ndarray, omega_cam: np.ndarray, gain: float) -> np.ndarray:
        """Motion blur along the head's motion across the exposure (float32, or img when too short)."""
        return self._blur(img, omega_cam)

    def _exposure_step(self, key: str, img: np.ndarray, omega_cam: np.ndarray, gain: float) -> np.ndarray:
        """Exposure gain x vignette on the (blurred) light, before read noise; float32."""
        return cv2.multiply(img, self.exposure.vignette_map(img.shape),
                            dst=self._scratch("exposed", img.shape, np.float32), scale=gain, dtype=cv2.CV_32F)

    def _read_noise_step(self, key: str, img: np.ndarray, omega_cam: np.ndarray, gain: float) -> np.ndarray:
        """Gaussian read noise from the stream's pool; uint8. One pass: round(img + std * noise),
        saturated to 0..255 (matches np.rint + clip)."""
        noise = self._noise(key, img.shape)
        return cv2.addWeighted(img, 1.0, noise, float(self.cfg.pixel_noise_std), 0.0, dtype=cv2.CV_8U)

    def _depth(self, z: np.ndarray) -> np.ndarray:
        """Depth realism as a list of steps: per band of BAND_ROWS rows, depth_band_steps (1 mm grid ->
        + noise sigma = coeff * z^2 -> range limits), then depth_frame_steps on the whole frame (dropouts)."""
        c = self.cfg
        n = self._noise(STREAM_DEPTH, z.shape)
        n_drop = int(round(c.depth_dropout_frac * z.size))
        drop = self._rng[STREAM_DEPTH].integers(0, z.size, n_drop) if n_drop else None
        out = np.zeros(z.shape, dtype=np.float32)  # zeros: the range step's masked copy leaves no return at 0
        band = self.BAND_ROWS
        scratch = self._scratch("depth_band", (band,) + z.shape[1:], np.float32)
        for r0 in range(0, z.shape[0], band):
            r1 = min(z.shape[0], r0 + band)
            zb = z[r0:r1]
            for step in self.depth_band_steps:
                zb = step(zb, n[r0:r1], scratch[:r1 - r0], out[r0:r1])
        for step in self.depth_frame_steps:
            out = step(out, drop)
        return out

    # each band step: (depth band, its noise window, a scratch band, the output band) -> depth band
    def _depth_grid_step(self, z, noise, scratch, out):
        """The sensor measures on a 1 mm grid (and the sensor log stores exactly that)."""
        return depth_on_mm_grid(z)

    def _depth_noise_step(self, zg, noise, scratch, out):
        """Axial noise sigma = coeff * z^2 (m) from the stream's pool, into the scratch band."""
        zn = np.multiply(zg, zg, out=scratch)
        zn *= np.float32(self.cfg.depth_noise_coeff)
        zn *= noise
        zn += zg
        return zn

    def _depth_range_step(self, zn, noise, scratch, out):
        """In range or no return (0): no return (zg = 0) stays 0 < depth_min_m, so needs no test of its own."""
        cv2.copyTo(zn, cv2.inRange(zn, float(self.cfg.depth_min_m), float(self.cfg.depth_max_m)), out)
        return out

    # each frame step: (depth frame, the frame's dropout pixels or None) -> depth frame
    def _depth_dropout_step(self, z, drop):
        """Random dropouts: round(depth_dropout_frac * pixels) pixels drawn per frame (with repeats) -> 0."""
        if drop is not None:
            z.reshape(-1)[drop] = 0.0
        return z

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
