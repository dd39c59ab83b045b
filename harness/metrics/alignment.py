"""Aligning an estimated trajectory to the reference before comparing them.

Poses are given as rotation stacks R (N,3,3) and positions p (N,3), T_world_cam, metres.
An alignment is a similarity (R_a, t_a, s): each estimated pose becomes
    R' = R_a R,   p' = s R_a p + t_a
which is what evo does for -a (s = 1), -as, and --align_origin.

Methods (ALIGN_METHODS):
  se3     Umeyama rotation + translation on positions (least squares), s = 1
  sim3    Umeyama with scale (monocular)
  origin  the first estimated pose onto the first reference pose (rotation too), s = 1
  posyaw  rotation about world z + translation, s = 1: for visual-inertial systems, whose roll and
          pitch are observable from gravity. Assumes both worlds have z up (gravity along -z).
  none    identity
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.metrics.errors import AlignmentError
from harness.metrics.so3 import rot_z

ALIGN_METHODS = ("se3", "sim3", "origin", "posyaw", "none")

# Second singular value of the position covariance, relative to the first, below which the
# positions are taken as collinear: then a rotation about their line is undetermined.
_COLLINEAR_REL = 1e-12


@dataclass(frozen=True)
class Similarity:
    """p' = scale * R p + t (R (3,3), t (3,) metres, scale dimensionless)."""

    R: np.ndarray
    t: np.ndarray
    scale: float = 1.0

    def apply(self, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Transform poses (R (N,3,3), p (N,3)) by this similarity; returns new arrays."""
        return self.R @ R, self.scale * (p @ self.R.T) + self.t

    def matrix(self) -> np.ndarray:
        """4x4 [[s R, t], [0, 1]], as evo's alignment_transformation_sim3."""
        M = np.eye(4)
        M[:3, :3] = self.scale * self.R
        M[:3, 3] = self.t
        return M


IDENTITY = Similarity(np.eye(3), np.zeros(3), 1.0)


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool) -> Similarity:
    """Least-squares similarity taking points src (N,3) onto dst (N,3) (Umeyama 1991).

    Same equations as evo's geometry.umeyama_alignment (population covariance, Kabsch sign fix).
    Raises AlignmentError for fewer than 3 points, coincident points, or collinear points.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    n = len(src)
    if n < 3:
        raise AlignmentError(f"need at least 3 matched poses to align, got {n}")
    mean_src = src.mean(axis=0)
    mean_dst = dst.mean(axis=0)
    xc = src - mean_src
    yc = dst - mean_dst
    sigma_src = float(np.sum(xc * xc)) / n
    cov = (yc.T @ xc) / n
    u, d, vh = np.linalg.svd(cov)
    if not d[0] > 0 or d[1] <= _COLLINEAR_REL * d[0]:
        what = "coincide" if not d[0] > 0 else "are collinear"
        raise AlignmentError(
            f"the {n} matched positions {what}, so a rotation about them is undetermined: "
            f"use --align origin or --align none"
        )
    S = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vh) < 0.0:
        S[2, 2] = -1.0  # keep a right-handed rotation (Kabsch)
    R = u @ S @ vh
    scale = float(np.sum(d * np.diag(S)) / sigma_src) if with_scale else 1.0
    t = mean_dst - scale * (R @ mean_src)
    return Similarity(R, t, scale)


def posyaw(src: np.ndarray, dst: np.ndarray) -> Similarity:
    """Least-squares yaw (about +z) and translation taking src (N,3) onto dst (N,3); scale 1.

    Closed form: with centred points, yaw = atan2(sum(x_c cross y_c)_z, sum(x_c . y_c)_xy);
    z is translated only. Raises AlignmentError when the horizontal spread is zero.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    n = len(src)
    if n < 2:
        raise AlignmentError(f"need at least 2 matched poses for posyaw alignment, got {n}")
    xc = src - src.mean(axis=0)
    yc = dst - dst.mean(axis=0)
    sin_part = float(np.sum(xc[:, 0] * yc[:, 1] - xc[:, 1] * yc[:, 0]))
    cos_part = float(np.sum(xc[:, 0] * yc[:, 0] + xc[:, 1] * yc[:, 1]))
    if sin_part == 0.0 and cos_part == 0.0:
        raise AlignmentError(
            f"the {n} matched positions have no horizontal spread, so yaw is undetermined: "
            f"use --align origin or --align none"
        )
    R = rot_z(np.arctan2(sin_part, cos_part))
    t = dst.mean(axis=0) - R @ src.mean(axis=0)
    return Similarity(R, t, 1.0)


def origin(R_ref0: np.ndarray, p_ref0: np.ndarray, R_est0: np.ndarray, p_est0: np.ndarray) -> Similarity:
    """The rigid transform taking the first estimated pose exactly onto the first reference pose."""
    R = R_ref0 @ R_est0.T
    return Similarity(R, p_ref0 - R @ p_est0, 1.0)


def fit(
    method: str,
    R_ref: np.ndarray,
    p_ref: np.ndarray,
    R_est: np.ndarray,
    p_est: np.ndarray,
    n_align: int | None = None,
) -> Similarity:
    """The alignment `method` (one of ALIGN_METHODS) of matched estimate poses onto reference poses.

    n_align: use only the first n matched poses (se3, sim3, posyaw); None or -1 means all.
    """
    if method not in ALIGN_METHODS:
        raise AlignmentError(f"unknown alignment {method!r}; choose one of {', '.join(ALIGN_METHODS)}")
    if method == "none":
        return IDENTITY
    if len(p_est) == 0:
        raise AlignmentError("no matched poses to align")
    if method == "origin":
        return origin(R_ref[0], p_ref[0], R_est[0], p_est[0])
    if n_align is not None and n_align != -1:
        if n_align < 1:
            raise AlignmentError(f"--n-align must be a positive number of poses, got {n_align}")
        p_ref, p_est = p_ref[:n_align], p_est[:n_align]
    if method == "posyaw":
        return posyaw(p_est, p_ref)
    return umeyama(p_est, p_ref, with_scale=(method == "sim3"))


def rotation_fit(R_ref: np.ndarray, R_est: np.ndarray) -> np.ndarray:
    """The rotation R_a (3,3) that best takes the estimated orientations onto the reference ones:
    argmin over SO(3) of sum_i ||R_ref_i - R_a R_est_i||_F^2 (chordal mean; closed form by SVD).

    Unlike the rotation of a position fit (se3/sim3), it is determined by the orientations themselves,
    so a nearly planar path, whose position fit leaves roll and pitch barely determined, still gets a
    well-defined rotation error.
    """
    M = np.einsum("nij,nkj->ik", np.asarray(R_ref, float), np.asarray(R_est, float))  # sum R_ref R_est^T
    u, _, vh = np.linalg.svd(M)
    S = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vh) < 0.0:
        S[2, 2] = -1.0
    return u @ S @ vh
