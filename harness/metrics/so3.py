"""Rotation maths in plain numpy, vectorized over (N,3,3) stacks.

numpy only, on purpose: scipy's import costs about 0.4 s, which would dominate `hsb eval` on a
KITTI-size file. Quaternions are x, y, z, w (TUM order), as in harness.types.
"""

from __future__ import annotations

import numpy as np


def quat_xyzw_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """(N,4) quaternions x,y,z,w (any non-zero norm; normalized here) -> (N,3,3) rotation matrices.

    Same normalization as evo's `quaternion_matrix` (q * sqrt(2/|q|^2), then outer products), so a
    slightly non-unit quaternion read from a file gives the same matrix in both tools.
    Zero quaternions must be rejected by the caller (they have no rotation).
    """
    q = np.asarray(q_xyzw, dtype=np.float64).reshape(-1, 4)
    n = np.einsum("ij,ij->i", q, q)
    q = q * np.sqrt(2.0 / n)[:, None]
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1.0 - y * y - z * z
    R[:, 0, 1] = x * y - z * w
    R[:, 0, 2] = x * z + y * w
    R[:, 1, 0] = x * y + z * w
    R[:, 1, 1] = 1.0 - x * x - z * z
    R[:, 1, 2] = y * z - x * w
    R[:, 2, 0] = x * z - y * w
    R[:, 2, 1] = y * z + x * w
    R[:, 2, 2] = 1.0 - x * x - y * y
    return R


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """(N,3,3) rotation matrices -> (N,4) unit quaternions x,y,z,w with w >= 0.

    Shepperd's method: pick the largest of w, x, y, z as the pivot, which keeps the division
    well-conditioned for every rotation (half-turns included).
    """
    R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack([tr, m00, m11, m22], axis=1)
    pivot = np.argmax(cand, axis=1)
    q = np.empty((len(R), 4))
    # pivot 0: w largest
    s = np.sqrt(np.maximum(1.0 + cand[np.arange(len(R)), pivot] * 2.0 - tr, 0.0)) * 2.0  # 4*|pivot comp|
    i0 = pivot == 0
    q[i0, 3] = 0.25 * s[i0]
    q[i0, 0] = (R[i0, 2, 1] - R[i0, 1, 2]) / s[i0]
    q[i0, 1] = (R[i0, 0, 2] - R[i0, 2, 0]) / s[i0]
    q[i0, 2] = (R[i0, 1, 0] - R[i0, 0, 1]) / s[i0]
    i1 = pivot == 1
    q[i1, 0] = 0.25 * s[i1]
    q[i1, 3] = (R[i1, 2, 1] - R[i1, 1, 2]) / s[i1]
    q[i1, 1] = (R[i1, 0, 1] + R[i1, 1, 0]) / s[i1]
    q[i1, 2] = (R[i1, 0, 2] + R[i1, 2, 0]) / s[i1]
    i2 = pivot == 2
    q[i2, 1] = 0.25 * s[i2]
    q[i2, 3] = (R[i2, 0, 2] - R[i2, 2, 0]) / s[i2]
    q[i2, 0] = (R[i2, 0, 1] + R[i2, 1, 0]) / s[i2]
    q[i2, 2] = (R[i2, 1, 2] + R[i2, 2, 1]) / s[i2]
    i3 = pivot == 3
    q[i3, 2] = 0.25 * s[i3]
    q[i3, 3] = (R[i3, 1, 0] - R[i3, 0, 1]) / s[i3]
    q[i3, 0] = (R[i3, 0, 2] + R[i3, 2, 0]) / s[i3]
    q[i3, 1] = (R[i3, 1, 2] + R[i3, 2, 1]) / s[i3]
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[q[:, 3] < 0] *= -1.0
    return q


# Newton steps of the polar decomposition in nearest_rotation: the error squares each step, so a
# matrix 1e-3 off orthonormal (the most a trajectory reader accepts) is within 1e-16 after three.
_POLAR_STEPS = 3


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation nearest each matrix of an (...,3,3) stack (its orthogonal polar factor, U V^T).

    What scipy's Rotation.from_matrix (and so evo) takes of a matrix that is not exactly
    orthonormal, as rotations printed with 6-9 digits are. Newton's iteration X <- (X + X^-T) / 2,
    vectorized, in place of an SVD per matrix; X^-T is the cofactor matrix over the determinant
    (columns b x c, c x a, a x b of columns a, b, c). Matrices must have a positive determinant.
    """
    X = np.array(R, dtype=np.float64)
    for _ in range(_POLAR_STEPS):
        a, b, c = X[..., :, 0], X[..., :, 1], X[..., :, 2]
        bc, ca, ab = np.cross(b, c), np.cross(c, a), np.cross(a, b)
        det = np.einsum("...i,...i->...", a, bc)
        X = 0.5 * (X + np.stack([bc, ca, ab], axis=-1) / det[..., None, None])
    return X


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle in radians, in [0, pi], of each rotation in an (N,3,3) stack.

    The angle of the nearest rotation (nearest_rotation), as evo and scipy measure it: the trace and
    skew part of a matrix 1e-7 off orthonormal would move a small angle by ~3e-8 relative.
    atan2 of the sine part (half the norm of the skew part) and the cosine part ((trace - 1) / 2):
    accurate near 0 and near pi, where arccos of the trace loses half the digits.
    """
    R = nearest_rotation(R)
    sx = R[..., 2, 1] - R[..., 1, 2]
    sy = R[..., 0, 2] - R[..., 2, 0]
    sz = R[..., 1, 0] - R[..., 0, 1]
    sin = 0.5 * np.sqrt(sx * sx + sy * sy + sz * sz)
    cos = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    return np.arctan2(sin, cos)


def rot_z(yaw: np.ndarray | float) -> np.ndarray:
    """Rotation(s) about +z by yaw radians: (3,3) for a scalar, (N,3,3) for an array."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def exp_so3(rotvec: np.ndarray) -> np.ndarray:
    """(N,3) rotation vectors (axis * angle, radians) -> (N,3,3) rotation matrices (Rodrigues)."""
    v = np.asarray(rotvec, dtype=np.float64).reshape(-1, 3)
    theta = np.linalg.norm(v, axis=1)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(theta) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(theta)) / safe**2)
    K = np.zeros((len(v), 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -v[:, 2], v[:, 1]
    K[:, 1, 0], K[:, 1, 2] = v[:, 2], -v[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -v[:, 1], v[:, 0]
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)
