"""The IMU's noise model: white noise and bias random walk in Kalibr / EuRoC units. Pure numpy."""

from __future__ import annotations

import numpy as np

from harness.spec import ImuConfig
from harness.types import ImuSample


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
