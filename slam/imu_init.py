"""Initialization of a visual-inertial state from its first seconds: gravity direction, velocity and
gyro bias, from the visual poses of those frames and the IMU samples between them. Pure numpy.

Gravity from a moving start (VINS-Mono's visual-inertial alignment, without scale: stereo is metric):
the visual positions of the window's frames against the IMU's preintegrated motion between them give a
linear least-squares problem in the first velocity and gravity. Measured on office s1 with true poses:
rotating each accelerometer sample by its next frame's orientation and differencing the visual
positions for velocity erred by 0.12 m/s^2 (0.7 deg of tilt); a walking start accelerates by about
0.4 m/s^2 in its first second, so the velocity change cannot be left out either.
"""

from __future__ import annotations

import numpy as np


def gravity_and_velocity(t: np.ndarray, R_world_imu: np.ndarray, p_world_imu: np.ndarray,
                         dp_imu: np.ndarray, dv_imu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gravity's acceleration (m/s^2, world frame: it points down) and the IMU's velocity at the last
    frame (m/s, world), by linear least squares over frames k = 0..N stamped t (N+1,) with the IMU's
    visual orientation R_world_imu (N+1,3,3) and position p_world_imu (N+1,3), and the IMU's
    preintegrated position and velocity changes dp_imu, dv_imu (N,3: interval k -> k+1, in IMU frame k,
    zero bias, no gravity). Chaining v_k = v_0 + g tau_k + A_k, p_k = p_0 + v_0 tau_k + g tau_k^2 / 2 +
    B_k (tau_k = t_k - t_0) gives 3 equations per frame in (v_0, g)."""
    n = len(t)
    A, B = np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(n - 1):
        dt = t[k + 1] - t[k]
        B[k + 1] = B[k] + A[k] * dt + R_world_imu[k] @ dp_imu[k]
        A[k + 1] = A[k] + R_world_imu[k] @ dv_imu[k]
    tau = t - t[0]
    M = np.zeros((3 * (n - 1), 6))
    rhs = (p_world_imu[1:] - p_world_imu[0] - B[1:]).reshape(-1)
    for k in range(1, n):
        M[3 * (k - 1):3 * k, 0:3] = np.eye(3) * tau[k]
        M[3 * (k - 1):3 * k, 3:6] = np.eye(3) * 0.5 * tau[k] ** 2
    sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
    v0, g = sol[:3], sol[3:]
    return g, v0 + g * tau[-1] + A[-1]


def rotation_to_z_up(up: np.ndarray) -> np.ndarray:
    """The smallest rotation R (3x3) with R @ up/|up| = +z (no yaw added)."""
    u = up / np.linalg.norm(up)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(u, z)
    s, c = np.linalg.norm(axis), float(u @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    ang = np.arctan2(s, c)
    return np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K


def static_gyro_bias(gyro: np.ndarray, accel: np.ndarray, gravity_mps2: float,
                     max_rate: float = 0.02, max_accel_dev: float = 0.1) -> np.ndarray | None:
    """The mean gyro reading (rad/s, IMU frame) when the window (M,3 each) was static (every rate below
    max_rate rad/s, |f| within max_accel_dev m/s^2 of gravity), else None: a moving start starts from
    zero bias and lets the smoother find it."""
    if len(gyro) < 10:
        return None
    if np.abs(gyro).max() > max_rate or np.abs(np.linalg.norm(accel, axis=1) - gravity_mps2).max() > max_accel_dev:
        return None
    return gyro.mean(axis=0)
