"""Rotation maths in plain numpy, vectorized over (N,3,3) stacks.

numpy only, on purpose: scipy's import costs about 0.4 s, which would dominate `hsb eval` on a
KITTI-size file. Quaternions are x, y, z, w (TUM order), as in harness.types.
"""

from __future__ import annotations

import math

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


# The polar iteration in nearest_rotation stops once max |X^T X - I| is below this (or after
# _POLAR_MAX_STEPS); each step squares the error, so a matrix 1e-3 off (the most a trajectory reader
# accepts) takes three steps, one printed with 7-9 digits one or two.
_POLAR_TOL = 1e-14
_POLAR_MAX_STEPS = 8


def _components(R: np.ndarray) -> np.ndarray:
    """(9, N) contiguous entries r00, r01, ..., r22 of an (..., 3, 3) stack: elementwise arithmetic on
    these is several times faster than numpy's batched 3x3 matmul."""
    return np.ascontiguousarray(np.asarray(R, dtype=np.float64).reshape(-1, 9).T)


def _polar_components(m: np.ndarray) -> np.ndarray:
    """The nearest rotations (orthogonal polar factors) of the matrices in components m (9, N), by the
    Newton-Schulz iteration X <- X (3 I - X^T X) / 2, applied only to the matrices not yet orthonormal."""
    todo = None  # None: all columns (no copy until one needs the iteration)
    for _ in range(_POLAR_MAX_STEPS + 1):
        x = m if todo is None else m[:, todo]
        x00, x01, x02, x10, x11, x12, x20, x21, x22 = x
        # G = X^T X (symmetric)
        g00 = x00 * x00 + x10 * x10 + x20 * x20
        g11 = x01 * x01 + x11 * x11 + x21 * x21
        g22 = x02 * x02 + x12 * x12 + x22 * x22
        g01 = x00 * x01 + x10 * x11 + x20 * x21
        g02 = x00 * x02 + x10 * x12 + x20 * x22
        g12 = x01 * x02 + x11 * x12 + x21 * x22
        dev = np.maximum.reduce([np.abs(g00 - 1.0), np.abs(g11 - 1.0), np.abs(g22 - 1.0),
                                 np.abs(g01), np.abs(g02), np.abs(g12)])
        off = dev > _POLAR_TOL
        if not off.any():
            break
        if todo is None:
            m, todo = m.copy(), np.arange(m.shape[1])
        todo, x = todo[off], x[:, off]
        x00, x01, x02, x10, x11, x12, x20, x21, x22 = x
        # H = (3 I - G) / 2, then X H
        h00, h11, h22 = 0.5 * (3.0 - g00[off]), 0.5 * (3.0 - g11[off]), 0.5 * (3.0 - g22[off])
        h01, h02, h12 = -0.5 * g01[off], -0.5 * g02[off], -0.5 * g12[off]
        m[:, todo] = np.stack([
            x00 * h00 + x01 * h01 + x02 * h02, x00 * h01 + x01 * h11 + x02 * h12, x00 * h02 + x01 * h12 + x02 * h22,
            x10 * h00 + x11 * h01 + x12 * h02, x10 * h01 + x11 * h11 + x12 * h12, x10 * h02 + x11 * h12 + x12 * h22,
            x20 * h00 + x21 * h01 + x22 * h02, x20 * h01 + x21 * h11 + x22 * h12, x20 * h02 + x21 * h12 + x22 * h22,
        ])
    return m


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation nearest each matrix of an (...,3,3) stack (its orthogonal polar factor, U V^T).

    What scipy's Rotation.from_matrix (and so evo) takes of a matrix that is not exactly
    orthonormal, as rotations printed with 6-9 digits are; computed without an SVD (Newton-Schulz, see
    _polar_components). Matrices already orthonormal to 1e-14 come back unchanged.
    """
    R = np.asarray(R, dtype=np.float64)
    return _polar_components(_components(R)).T.reshape(R.shape)


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle in radians, in [0, pi], of each rotation in an (N,3,3) stack.

    The angle of the nearest rotation (nearest_rotation), as evo and scipy measure it: the trace and
    skew part of a matrix 1e-7 off orthonormal would move a small angle by ~3e-8 relative.
    atan2 of the sine part (half the norm of the skew part) and the cosine part ((trace - 1) / 2):
    accurate near 0 and near pi, where arccos of the trace loses half the digits.
    """
    R = np.asarray(R, dtype=np.float64)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _polar_components(_components(R))
    sx, sy, sz = r21 - r12, r02 - r20, r10 - r01
    sin = 0.5 * np.sqrt(sx * sx + sy * sy + sz * sz)
    cos = 0.5 * (r00 + r11 + r22 - 1.0)
    return np.arctan2(sin, cos).reshape(R.shape[:-2])


def yaw_of(R: np.ndarray) -> float:
    """Heading (rad) of a body whose +x points forward, in a z-up frame: atan2 of its x axis in the xy plane."""
    return math.atan2(R[1, 0], R[0, 0])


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
