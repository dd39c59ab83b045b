"""The IMU terms of `vio`'s local bundle adjustment (ORB-SLAM3's local inertial BA, in GTSAM): the map
itself becomes visual-inertial.

Each keyframe after the IMU's initialization carries a velocity (m/s, world frame) and a bias
(accel m/s^2 then gyro rad/s, IMU frame; GTSAM's ConstantBias order), and the IMU samples between it and
the keyframe before it, preintegrated (a CombinedImuFactor: preintegration with bias random walk, the
rig's nominal noise in Kalibr units). In a local BA the consecutive keyframes of the problem are joined
by those factors; a keyframe's IMU pose T_world_imu is its camera pose times T_cam_imu (a separate
variable held to the camera by a stiff between factor, so the factor sees the IMU's own motion, lever
arm included, not the camera's). Gravity is the world's (the system's first camera frame) as
initialization found it: the factors hold the window's roll and pitch to it, and carry the pose across
keyframes that vision constrains weakly (a plain wall, a reinitialization after an outage).

slam.local_ba calls add() while it builds its graph (in the worker thread) and read() on the answer;
this module touches no map, and the caller copies what it reads.
"""

from __future__ import annotations

import gtsam
import numpy as np

_I = lambda k: gtsam.symbol("i", k)  # noqa: E731  T_world_imu of keyframe k
_V = lambda k: gtsam.symbol("v", k)  # noqa: E731  IMU velocity of keyframe k, world, m/s
_B = lambda k: gtsam.symbol("b", k)  # noqa: E731  bias of keyframe k

# the camera-IMU tie: the extrinsic is fixed (the rig's nominal one), so as stiff as LM allows
_RIGID = gtsam.noiseModel.Isotropic.Sigma(6, 1e-4)


class InertialTerms:
    """The IMU part of one local BA.

    chain: (i, j, pim) for consecutive keyframes i -> j of the problem (the preintegrated samples
    between their frames); v0, b0: initial velocity (3,) and bias (6,: accel, gyro) by keyframe;
    T_cam_imu 4x4; the first keyframe of each run of the chain gets priors on its velocity
    (v_sigma_mps) and bias (ba_sigma m/s^2, bg_sigma rad/s): its estimate from earlier windows."""

    def __init__(self, chain: list[tuple[int, int, gtsam.PreintegratedCombinedMeasurements]], poses: dict,
                 v0: dict, b0: dict, T_cam_imu: np.ndarray, v_sigma_mps: float = 0.1, ba_sigma: float = 0.05,
                 bg_sigma: float = 1e-3, accel_bias_sigma_mps2: float | None = None):
        self.chain, self.poses, self.v0, self.b0 = chain, poses, v0, b0
        self.T_cam_imu = gtsam.Pose3(T_cam_imu)
        self.v_prior = gtsam.noiseModel.Isotropic.Sigma(3, v_sigma_mps)
        self.b_prior = gtsam.noiseModel.Diagonal.Sigmas(np.r_[[ba_sigma] * 3, [bg_sigma] * 3])
        # zero-mean accel bias on every keyframe (see slam.imu_smoother): the heads' priors re-anchor
        # each window at the last estimate, so without it the bias walks by ba_sigma a window
        self.ba_abs = None if accel_bias_sigma_mps2 is None else gtsam.noiseModel.Diagonal.Sigmas(
            np.r_[[accel_bias_sigma_mps2] * 3, [1.0] * 3])
        self.kfs = sorted({k for i, j, _ in chain for k in (i, j)})

    def add(self, graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, pose_key) -> None:
        """The IMU variables and factors, into a graph whose camera poses are pose_key(k)."""
        heads = {i for i, _, _ in self.chain} - {j for _, j, _ in self.chain}
        for k in self.kfs:
            values.insert(_I(k), gtsam.Pose3(self.poses[k]).compose(self.T_cam_imu))
            values.insert(_V(k), np.asarray(self.v0[k], float))
            values.insert(_B(k), gtsam.imuBias.ConstantBias(self.b0[k][:3], self.b0[k][3:]))
            graph.add(gtsam.BetweenFactorPose3(pose_key(k), _I(k), self.T_cam_imu, _RIGID))
            if self.ba_abs is not None:
                graph.add(gtsam.PriorFactorConstantBias(_B(k), gtsam.imuBias.ConstantBias(), self.ba_abs))
            if k in heads:
                graph.add(gtsam.PriorFactorVector(_V(k), np.asarray(self.v0[k], float), self.v_prior))
                graph.add(gtsam.PriorFactorConstantBias(
                    _B(k), gtsam.imuBias.ConstantBias(self.b0[k][:3], self.b0[k][3:]), self.b_prior))
        for i, j, pim in self.chain:
            graph.add(gtsam.CombinedImuFactor(_I(i), _V(i), _I(j), _V(j), _B(i), _B(j), pim))

    def read(self, result: gtsam.Values) -> dict:
        """{keyframe: (velocity (3,) m/s world, bias (6,) accel then gyro)} at the solution."""
        out = {}
        for k in self.kfs:
            b = result.atConstantBias(_B(k))
            out[k] = (np.asarray(result.atVector(_V(k))), np.r_[b.accelerometer(), b.gyroscope()])
        return out
