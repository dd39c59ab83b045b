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
        {"gyro_true", "accel_true", "bg", "ba"} (the biases contained in this reading).
        The reading is the list of steps `steps` applied to the true (gyro, accel), each with its slice of
        one fixed-size draw per sample (a stable stream); a new effect is one more step."""
        n = self._rng.standard_normal(12)
        bg, ba = self.bg.copy(), self.ba.copy()
        gyro, accel = np.asarray(gyro_true, dtype=np.float64), np.asarray(accel_true, dtype=np.float64)
        for step in self.steps:
            gyro, accel = step(gyro, accel, bg, ba, n)
        gt = {"gyro_true": np.array(gyro_true, dtype=np.float64), "accel_true": np.array(accel_true, dtype=np.float64),
              "bg": bg, "ba": ba}
        return ImuSample(float(t), gyro, accel), gt

    @property
    def steps(self):
        return (self._bias_step, self._white_noise_step, self._bias_walk_step)

    # each step: (gyro, accel, this reading's biases, the sample's 12 normals) -> (gyro, accel)
    def _bias_step(self, gyro, accel, bg, ba, n):
        """The biases this reading contains."""
        return gyro + bg, accel + ba

    def _white_noise_step(self, gyro, accel, bg, ba, n):
        """White noise, sigma_d = noise density * sqrt(rate): normals 0-5."""
        return gyro + self.sigma_gyro * n[0:3], accel + self.sigma_accel * n[3:6]

    def _bias_walk_step(self, gyro, accel, bg, ba, n):
        """The biases walk for the next reading, sigma_b = random walk * sqrt(1/rate): normals 6-11."""
        self.bg = bg + self.sigma_bg * n[6:9]
        self.ba = ba + self.sigma_ba * n[9:12]
        return gyro, accel
