"""Closed-form inverse kinematics of the hsb humanoid's 6-joint leg (pure maths, no MuJoCo).

The leg (robots/humanoid.py): hip yaw (z), roll (x), pitch (y) axes meet at the hip centre; thigh of
length A down to the knee (pitch, y); shank of length B down to the ankle point where the ankle pitch (y)
and roll (x) axes meet. All joints zero = straight vertical leg. This is the analytic solution for that
layout (as in Kajita et al., Introduction to Humanoid Robotics, ch. 2), written from the geometry.
"""

from __future__ import annotations

import math

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def leg_ik(p_hip: np.ndarray, R_pelvis: np.ndarray, p_ankle: np.ndarray, R_foot: np.ndarray,
           thigh_m: float, shank_m: float) -> np.ndarray:
    """Joint angles (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll) in rad.

    p_hip, p_ankle: hip centre and ankle point in one common frame (m); R_pelvis, R_foot: orientations
    of the pelvis and the foot in that frame. An out-of-reach target is met with a straight knee
    (the leg points at the target) rather than failing.
    """
    A, B = thigh_m, shank_m
    # Vector from the ankle to the hip in the foot frame.
    r = R_foot.T @ (p_hip - p_ankle)
    rx, ry, rz = float(r[0]), float(r[1]), float(r[2])
    C = math.sqrt(rx * rx + ry * ry + rz * rz)
    C = min(C, A + B - 1e-9)
    cos_knee = (C * C - A * A - B * B) / (2.0 * A * B)
    knee = math.acos(max(-1.0, min(1.0, cos_knee)))
    # Angle at the ankle between the shank and the ankle-to-hip line (law of sines).
    alpha = math.asin(max(-1.0, min(1.0, A * math.sin(math.pi - knee) / C)))
    ankle_pitch = -math.atan2(rx, math.copysign(math.sqrt(ry * ry + rz * rz), rz)) - alpha
    ankle_roll = math.atan2(ry, rz)
    # Remaining hip rotation: R_pelvis^T R_foot = Rz(yaw) Rx(roll) Ry(pitch) Ry(knee + ankle_pitch) Rx(ankle_roll).
    R = R_pelvis.T @ R_foot @ rot_x(-ankle_roll) @ rot_y(-(knee + ankle_pitch))
    hip_yaw = math.atan2(-R[0, 1], R[1, 1])
    cz, sz = math.cos(hip_yaw), math.sin(hip_yaw)
    hip_roll = math.atan2(R[2, 1], -R[0, 1] * sz + R[1, 1] * cz)
    hip_pitch = math.atan2(-R[2, 0], R[2, 2])
    return np.array([hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll])
