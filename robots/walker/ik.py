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
    # Plain floats: on 3x3 matrices this runs about twice as fast as numpy (it runs at 200 Hz).
    (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = R_pelvis.tolist()
    (f00, f01, f02), (f10, f11, f12), (f20, f21, f22) = R_foot.tolist()
    dx, dy, dz = (float(p_hip[0] - p_ankle[0]), float(p_hip[1] - p_ankle[1]), float(p_hip[2] - p_ankle[2]))
    # Vector from the ankle to the hip in the foot frame.
    rx = f00 * dx + f10 * dy + f20 * dz
    ry = f01 * dx + f11 * dy + f21 * dz
    rz = f02 * dx + f12 * dy + f22 * dz
    C = math.sqrt(rx * rx + ry * ry + rz * rz)
    C = min(C, A + B - 1e-9)
    cos_knee = (C * C - A * A - B * B) / (2.0 * A * B)
    knee = math.acos(max(-1.0, min(1.0, cos_knee)))
    # Angle at the ankle between the shank and the ankle-to-hip line (law of sines).
    alpha = math.asin(max(-1.0, min(1.0, A * math.sin(math.pi - knee) / C)))
    ankle_pitch = -math.atan2(rx, math.copysign(math.sqrt(ry * ry + rz * rz), rz)) - alpha
    ankle_roll = math.atan2(ry, rz)
    # Remaining hip rotation: R_pelvis^T R_foot = Rz(yaw) Rx(roll) Ry(pitch) Ry(knee + ankle_pitch) Rx(ankle_roll),
    # so R = R_pelvis^T R_foot Rx(-ankle_roll) Ry(-(knee + ankle_pitch)); only five entries are needed.
    m = [[p00 * f00 + p10 * f10 + p20 * f20, p00 * f01 + p10 * f11 + p20 * f21, p00 * f02 + p10 * f12 + p20 * f22],
         [p01 * f00 + p11 * f10 + p21 * f20, p01 * f01 + p11 * f11 + p21 * f21, p01 * f02 + p11 * f12 + p21 * f22],
         [p02 * f00 + p12 * f10 + p22 * f20, p02 * f01 + p12 * f11 + p22 * f21, p02 * f02 + p12 * f12 + p22 * f22]]
    ca, sa = math.cos(ankle_roll), math.sin(ankle_roll)
    b = knee + ankle_pitch
    cb, sb = math.cos(b), math.sin(b)
    # N = M Rx(-a): columns (m0, m1 c - m2 s, m1 s + m2 c); R = N Ry(-b): cols (n0 cb + n2 sb, n1, -n0 sb + n2 cb)
    r01 = m[0][1] * ca - m[0][2] * sa
    r11 = m[1][1] * ca - m[1][2] * sa
    r21 = m[2][1] * ca - m[2][2] * sa
    n20 = m[2][0]
    n22 = m[2][1] * sa + m[2][2] * ca
    r20 = n20 * cb + n22 * sb
    r22 = -n20 * sb + n22 * cb
    hip_yaw = math.atan2(-r01, r11)
    cz, sz = math.cos(hip_yaw), math.sin(hip_yaw)
    hip_roll = math.atan2(r21, -r01 * sz + r11 * cz)
    hip_pitch = math.atan2(-r20, r22)
    return np.array([hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll])
