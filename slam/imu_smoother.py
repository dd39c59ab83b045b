"""The visual-inertial back end of `vio`: one state per frame (pose T_nav_imu, velocity v_nav m/s, IMU
bias) in GTSAM's IncrementalFixedLagSmoother (iSAM2 over the last `lag_s` seconds, older states
marginalized), joined by CombinedImuFactors (preintegration between frames with bias random walk, the
rig's nominal noise in Kalibr units) and tied to the visual map by pose factors.

The nav frame is gravity-aligned (z up, gravity -z: GTSAM's MakeSharedU); the caller keeps its rotation
to the visual world. A visual factor is the stereo front end's map-tracked pose of the frame (motion-only
refinement against landmarks the local BA keeps), Huber-robust, so a relocalization jump after a long
outage pulls the chain rather than breaking it.
"""

from __future__ import annotations

import gtsam
import numpy as np

from harness.metrics.so3 import nearest_rotation
from harness.types import ImuNoise

_X = lambda i: gtsam.symbol("x", i)  # noqa: E731  pose T_nav_imu of frame i
_V = lambda i: gtsam.symbol("v", i)  # noqa: E731  velocity in nav, m/s
_B = lambda i: gtsam.symbol("b", i)  # noqa: E731  accel then gyro bias (GTSAM's ConstantBias order)


def preintegration_params(noise: ImuNoise, gravity_mps2: float, noise_scale: float,
                          n_gravity: np.ndarray | None = None) -> gtsam.PreintegrationCombinedParams:
    """GTSAM's combined-IMU parameters from the rig's continuous-time noise: white-noise densities
    (rad/s/sqrt(Hz), m/s^2/sqrt(Hz)) times noise_scale, bias random walks (rad/s^2/sqrt(Hz),
    m/s^3/sqrt(Hz)) as given. Gravity -z of gravity_mps2 (a z-up nav frame), or the vector n_gravity
    (m/s^2) of another frame."""
    p = (gtsam.PreintegrationCombinedParams.MakeSharedU(gravity_mps2) if n_gravity is None
         else gtsam.PreintegrationCombinedParams(np.asarray(n_gravity, float)))
    I3 = np.eye(3)
    p.setGyroscopeCovariance(I3 * (noise_scale * noise.gyro_noise_density) ** 2)
    p.setAccelerometerCovariance(I3 * (noise_scale * noise.accel_noise_density) ** 2)
    p.setIntegrationCovariance(I3 * 1e-8)
    p.setBiasOmegaCovariance(I3 * noise.gyro_random_walk ** 2)
    p.setBiasAccCovariance(I3 * noise.accel_random_walk ** 2)
    return p


class ImuSmoother:
    """Fixed-lag visual-inertial smoothing, one state per frame. Call start() once, then for every
    frame preintegration() -> integrate its IMU samples -> predict() and add()."""

    def __init__(self, noise: ImuNoise, gravity_mps2: float, lag_s: float = 2.0, noise_scale: float = 5.0,
                 visual_rot_sigma_rad: float = 0.005, visual_pos_sigma_m: float = 0.01, visual_huber: float = 3.0,
                 vertical_speed_sigma_mps: float | None = None, accel_bias_sigma_mps2: float | None = None,
                 visual_tilt_sigma_rad: float | None = None):
        self.params = preintegration_params(noise, gravity_mps2, noise_scale)
        self.lag_s = lag_s
        # a walking head keeps its height (16 mm of bob): a soft prior on the vertical velocity
        # bounds the IMU's vertical drift while it alone carries the pose
        self._vertical = None if vertical_speed_sigma_mps is None else gtsam.noiseModel.Diagonal.Sigmas(
            np.array([1e3, 1e3, vertical_speed_sigma_mps]))
        # the accelerometer's bias is small (a calibrated IMU's turn-on range: about 0.1 m/s^2): a
        # zero-mean prior on every state (its weight shared over the lag's states), or a tilted visual
        # pose factor is taken up as accel bias instead of being corrected (warehouse s1: 0.48 m/s^2
        # against a true 0.03)
        self._accel_bias = None if accel_bias_sigma_mps2 is None else gtsam.noiseModel.Diagonal.Sigmas(
            np.r_[[accel_bias_sigma_mps2] * 3, [1.0] * 3])
        # visual_tilt_sigma_rad: the rotation about the IMU's x and y axes (roll and pitch for an upright
        # head), looser than about z, lets gravity rather than the map's tilt set them
        self._visual_noise = gtsam.noiseModel.Robust.Create(
            gtsam.noiseModel.mEstimator.Huber.Create(visual_huber),
            gtsam.noiseModel.Diagonal.Sigmas(np.r_[[visual_tilt_sigma_rad or visual_rot_sigma_rad] * 2, visual_rot_sigma_rad,
                                                   [visual_pos_sigma_m] * 3]))
        self.i = -1
        self.T_nav_imu = np.eye(4)
        self.v_nav = np.zeros(3)
        self.bias = gtsam.imuBias.ConstantBias()

    @property
    def started(self) -> bool:
        return self.i >= 0

    def start(self, t: float, T_nav_imu: np.ndarray, v_nav: np.ndarray, bg: np.ndarray, ba: np.ndarray,
              v_sigma_mps: float = 0.2, bg_sigma: float = 5e-3, ba_sigma: float = 0.1) -> None:
        """The first state at time t (s), with priors: the pose as given, its rotation block taken to the
        nearest rotation (its visual factor comes with add), velocity +- v_sigma_mps, biases (rad/s,
        m/s^2, IMU frame) +- bg_sigma, ba_sigma."""
        # each blind step is taken relative to the stored pose (inv_T assumes a rotation), so a
        # non-rigid pose grew restart by restart: office s5 in the loop (vio 5), det(R) 1 + 2e-11 at
        # t = 53 s, 36.5 at 57.5 s, then the smoother could not start
        T_nav_imu = np.asarray(T_nav_imu, float).copy()
        T_nav_imu[:3, :3] = nearest_rotation(T_nav_imu[:3, :3])
        isam = gtsam.ISAM2Params()
        isam.setRelinearizeThreshold(0.01)
        self._smoother = gtsam.IncrementalFixedLagSmoother(self.lag_s, isam)
        self.i = 0
        self.T_nav_imu, self.v_nav = T_nav_imu.copy(), np.asarray(v_nav, float).copy()
        self.bias = gtsam.imuBias.ConstantBias(np.asarray(ba, float), np.asarray(bg, float))
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        graph.add(gtsam.PriorFactorPose3(_X(0), gtsam.Pose3(T_nav_imu),
                                         gtsam.noiseModel.Diagonal.Sigmas(np.r_[[0.01] * 3, [0.02] * 3])))
        graph.add(gtsam.PriorFactorVector(_V(0), self.v_nav, gtsam.noiseModel.Isotropic.Sigma(3, v_sigma_mps)))
        graph.add(gtsam.PriorFactorConstantBias(_B(0), self.bias, gtsam.noiseModel.Diagonal.Sigmas(
            np.r_[[ba_sigma] * 3, [bg_sigma] * 3])))
        values.insert(_X(0), gtsam.Pose3(T_nav_imu))
        values.insert(_V(0), self.v_nav)
        values.insert(_B(0), self.bias)
        self._smoother.update(graph, values, {_X(0): t, _V(0): t, _B(0): t})

    def preintegration(self) -> gtsam.PreintegratedCombinedMeasurements:
        """An empty preintegration at the current bias estimate."""
        return gtsam.PreintegratedCombinedMeasurements(self.params, self.bias)

    def predict(self, pim: gtsam.PreintegratedCombinedMeasurements) -> tuple[np.ndarray, np.ndarray]:
        """(T_nav_imu 4x4, v_nav m/s) at the end of pim, from the current state."""
        nav = pim.predict(gtsam.NavState(gtsam.Pose3(self.T_nav_imu), self.v_nav), self.bias)
        return nav.pose().matrix(), np.asarray(nav.velocity())

    def add(self, t: float, pim: gtsam.PreintegratedCombinedMeasurements, T_nav_imu_visual: np.ndarray | None,
            v_walk_nav: np.ndarray | None = None, v_walk_sigma_mps: float = 0.1) -> None:
        """The next state at time t (s): an IMU factor from the last state over pim, a visual pose
        factor when the frame was tracked (None: the IMU alone carries it), then one smoother step.
        v_walk_nav (m/s, nav frame): a soft prior (+- v_walk_sigma_mps a state) on the horizontal
        velocity, the walking velocity vision last saw, for frames the IMU carries alone."""
        i, j = self.i, self.i + 1
        T_pred, v_pred = self.predict(pim)
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        graph.add(gtsam.CombinedImuFactor(_X(i), _V(i), _X(j), _V(j), _B(i), _B(j), pim))
        if T_nav_imu_visual is not None:
            graph.add(gtsam.PriorFactorPose3(_X(j), gtsam.Pose3(T_nav_imu_visual), self._visual_noise))
        if v_walk_nav is not None:  # horizontal: the vertical has its own prior
            graph.add(gtsam.PriorFactorVector(_V(j), np.r_[np.asarray(v_walk_nav, float)[:2], 0.0],
                                              gtsam.noiseModel.Diagonal.Sigmas(np.array([v_walk_sigma_mps] * 2 + [1e3]))))
        if self._vertical is not None:
            graph.add(gtsam.PriorFactorVector(_V(j), np.zeros(3), self._vertical))
        if self._accel_bias is not None:
            graph.add(gtsam.PriorFactorConstantBias(_B(j), gtsam.imuBias.ConstantBias(), self._accel_bias))
        values.insert(_X(j), gtsam.Pose3(T_pred))
        values.insert(_V(j), v_pred)
        values.insert(_B(j), self.bias)
        self._smoother.update(graph, values, {_X(j): t, _V(j): t, _B(j): t})
        est = self._smoother.calculateEstimate()
        self.i = j
        self.T_nav_imu = est.atPose3(_X(j)).matrix()
        self.v_nav = np.asarray(est.atVector(_V(j)))
        self.bias = est.atConstantBias(_B(j))

    @property
    def gyro_bias(self) -> np.ndarray:
        """rad/s, IMU frame."""
        return np.asarray(self.bias.gyroscope())

    @property
    def accel_bias(self) -> np.ndarray:
        """m/s^2, IMU frame."""
        return np.asarray(self.bias.accelerometer())
