"""Camera exposure: auto-exposure with a lag, and lens vignetting. Pure numpy (no MuJoCo); the sensor model applies the
gain map with OpenCV.

A real camera meters the brightness of the frames it has already taken and moves its exposure (gain x
shutter) toward a target grey level over a few frames: stepping from a dim corridor into a bright room
over-exposes the first frames, and back again under-exposes them. The model:

    exposure for frame k:  g_k (applied to the render: out = render * g_k * vignette)
    metered brightness:    m_k = min(255, centre-weighted mean grey of render_k * g_k)   (it saturates)
    update:                log g_{k+1} = log g_k + a * log(target / m_k),   a = 1 - exp(-dt / tau)

i.e. a first-order lag of time constant tau_s on the log exposure, clamped to [MIN_GAIN, MAX_GAIN].
The first frame starts converged (the camera has been on before the episode). Each episode draws its
target grey level and its time constant from its own random stream, so the effect is seeded.

Vignetting: gain 1 - strength * (r / r_corner)^2 at radius r from the image centre (the corners get
1 - strength), the usual quadratic approximation of cos^4 fall-off of a wide lens.
"""

from __future__ import annotations

import numpy as np

MIN_GAIN, MAX_GAIN = 0.25, 4.0  # exposure range around the nominal render brightness
METER_STRIDE = 8  # the meter reads every 8th pixel of every 8th row
TARGET_GREY = (105.0, 125.0)  # per-episode target of the metered mean, 8-bit grey levels
TAU_RANGE = (0.6, 1.4)  # per-episode spread of tau_s around the configured value (factor)


def vignette_gain(height: int, width: int, strength: float) -> np.ndarray:
    """(height, width) float32 gain 1 - strength * (r / r_corner)^2, 1 at the centre."""
    if not 0.0 <= strength < 1.0:
        raise ValueError(f"vignetting strength must be in [0, 1), got {strength}")
    y = (np.arange(height, dtype=np.float32) - (height - 1) / 2.0)[:, None]
    x = (np.arange(width, dtype=np.float32) - (width - 1) / 2.0)[None, :]
    r2 = (x * x + y * y) / np.float32(((height - 1) / 2.0) ** 2 + ((width - 1) / 2.0) ** 2)
    return (1.0 - np.float32(strength) * r2).astype(np.float32)


def _meter_weights(h: int, w: int) -> np.ndarray:
    """Centre-weighted metering: a broad Gaussian (sigma = 0.35 of each side), summing to 1."""
    y = (np.arange(h) - (h - 1) / 2.0) / (0.35 * h)
    x = (np.arange(w) - (w - 1) / 2.0) / (0.35 * w)
    wgt = np.exp(-0.5 * (y[:, None] ** 2 + x[None, :] ** 2))
    return (wgt / wgt.sum()).astype(np.float32)


class AutoExposure:
    """Seeded auto-exposure with lag and vignetting for one camera (stereo: both eyes share it, as
    synchronised stereo heads do: meter the left image, apply the same gain to both).

    tau_s: nominal time constant (s) of the exposure loop; frame_dt_s: time between frames (s);
    vignetting: corner fall-off strength in [0, 1); rng: the episode's exposure stream (two draws)."""

    def __init__(self, tau_s: float, frame_dt_s: float, vignetting: float, rng: np.random.Generator):
        if tau_s < 0 or frame_dt_s <= 0:
            raise ValueError(f"auto-exposure needs tau_s >= 0 and frame_dt_s > 0, got {tau_s}, {frame_dt_s}")
        self.target_grey = float(rng.uniform(*TARGET_GREY))
        self.tau_s = float(tau_s) * float(rng.uniform(*TAU_RANGE))
        self.alpha = 1.0 - float(np.exp(-frame_dt_s / self.tau_s)) if self.tau_s > 0 else 1.0
        self.vignetting = float(vignetting)
        self.gain: float | None = None  # exposure of the next frame; None until the first frame
        self._maps: dict[tuple, np.ndarray] = {}
        self._meter: dict[tuple, np.ndarray] = {}

    def _metered(self, img: np.ndarray) -> float:
        """Centre-weighted mean grey level (0-255) of an RGB image, read on every METER_STRIDE-th pixel
        (a mean needs no detail, and a strided view costs nothing to make)."""
        small = img[::METER_STRIDE, ::METER_STRIDE]
        h, w = small.shape[:2]
        wgt = self._meter.get((h, w))
        if wgt is None:
            wgt = self._meter[(h, w)] = _meter_weights(h, w)
        grey = small.mean(axis=2, dtype=np.float32) if small.ndim == 3 else small.astype(np.float32)
        return float((grey * wgt).sum())

    def next_gain(self, render: np.ndarray) -> float:
        """The exposure gain of this frame (set by the frames before it), then update for the next.
        render: the frame as the renderer gave it (RGB, before exposure)."""
        m_render = max(self._metered(render), 1.0)
        if self.gain is None:  # converged at the start
            self.gain = float(np.clip(self.target_grey / m_render, MIN_GAIN, MAX_GAIN))
        g = self.gain
        m_seen = min(m_render * g, 255.0)  # what the camera metered: it saturates like the image
        step = self.alpha * float(np.log(self.target_grey / max(m_seen, 1.0)))
        self.gain = float(np.clip(g * np.exp(step), MIN_GAIN, MAX_GAIN))
        return g

    def vignette_map(self, shape: tuple[int, ...]) -> np.ndarray:
        """float32 vignette factor for an image of `shape` (H, W[, C]), computed once per shape."""
        key = tuple(shape)
        vmap = self._maps.get(key)
        if vmap is None:
            v = vignette_gain(shape[0], shape[1], self.vignetting)
            vmap = self._maps[key] = np.ascontiguousarray(np.repeat(v[..., None], shape[2], axis=2) if len(shape) == 3 else v)
        return vmap
