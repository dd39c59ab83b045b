"""Initialization of a visual-inertial state from its first seconds: gravity direction, velocity and
gyro bias, from the visual poses of those frames and the IMU samples between them. Pure numpy.

Gravity from a moving start: the specific force f = R_world_imu^T (a - g) integrated over the window
gives sum(R f dt) = delta_v - g T, so g = (delta_v - sum(R f dt)) / T, with delta_v the change of the
IMU's velocity (finite differences of the visual positions) over the window. A walking start
accelerates by about 0.4 m/s^2 in its first second: left out, that would tilt gravity by 2 deg.
"""

from __future__ import annotations

import numpy as np


def velocity_world(t: np.ndarray, p_world: np.ndarray, i: int, half: int = 2) -> np.ndarray:
    """Velocity (m/s, world) at sample i of positions p_world (N,3) stamped t (N,) s: a central
    difference over +-half samples, one-sided at the ends."""
    a, b = max(0, i - half), min(len(t) - 1, i + half)
    if b == a:
        return np.zeros(3)
    return (p_world[b] - p_world[a]) / (t[b] - t[a])


def gravity_world(t_frames: np.ndarray, R_world_imu: np.ndarray, p_world_imu: np.ndarray,
                  t_imu: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Gravity's acceleration vector (m/s^2, world frame: it points down) over the window of the
    frames t_frames (N,) with the IMU's visual orientation R_world_imu (N,3,3) and position
    p_world_imu (N,3), from the accelerometer samples (t_imu (M,), accel (M,3) specific force, IMU
    frame) inside it; each sample is rotated by the orientation of the frame nearest it."""
    inside = (t_imu > t_frames[0]) & (t_imu <= t_frames[-1])
    ts, fs = t_imu[inside], accel[inside]
    if len(ts) < 2:
        raise ValueError("gravity_world: fewer than 2 IMU samples inside the window")
    dt = np.diff(np.concatenate([[t_frames[0]], ts]))
    nearest = np.clip(np.searchsorted(t_frames, ts), 0, len(t_frames) - 1)
    Rf = np.einsum("nij,nj->ni", R_world_imu[nearest], fs)
    T = float(t_frames[-1] - t_frames[0])
    dv = velocity_world(t_frames, p_world_imu, len(t_frames) - 1) - velocity_world(t_frames, p_world_imu, 0)
    return (dv - (Rf * dt[:, None]).sum(axis=0)) / T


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
