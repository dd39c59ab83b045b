"""Camera pose from 3-D points and their pixels: PnP RANSAC, then motion-only refinement on inliers
with an outlier pass (the refinement ORB-SLAM calls pose optimization, here with OpenCV's LM)."""

from __future__ import annotations

import zlib

import cv2
import numpy as np


def rotation_angle_rad(R: np.ndarray) -> float:
    """The angle (rad) of a 3x3 rotation matrix."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def T_from_rvec(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """T_cam_world from OpenCV's rvec/tvec (x_cam = R x_world + t)."""
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float))[0]
    T[:3, 3] = np.asarray(tvec, float).ravel()
    return T


def rvec_from_T(T_cam_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return cv2.Rodrigues(T_cam_world[:3, :3])[0], T_cam_world[:3, 3].reshape(3, 1).copy()


def reprojection_px(T_cam_world: np.ndarray, p_world: np.ndarray, uv: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixel distance between the projections of p_world (N,3) and uv (N,2); inf behind the camera."""
    p = p_world @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K[0, 0] * p[:, 0] / z + K[0, 2]
        v = K[1, 1] * p[:, 1] / z + K[1, 2]
    err = np.hypot(u - uv[:, 0], v - uv[:, 1])
    return np.where(z > 1e-3, err, np.inf)


def refine_pose(T_cam_world: np.ndarray, p_world: np.ndarray, uv: np.ndarray, sigma_px: np.ndarray,
                K: np.ndarray, chi_px: float = 2.45, rounds: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Motion-only LM on the points whose error is within chi_px * sigma_px, `rounds` times (each
    round re-selects the inliers at the refined pose). Returns (T_cam_world, inlier mask)."""
    T = T_cam_world
    inl = reprojection_px(T, p_world, uv, K) < chi_px * sigma_px
    for _ in range(rounds):
        if inl.sum() < 6:
            break
        rvec, tvec = rvec_from_T(T)
        rvec, tvec = cv2.solvePnPRefineLM(p_world[inl], uv[inl], K, None, rvec, tvec)
        T = T_from_rvec(rvec, tvec)
        inl = reprojection_px(T, p_world, uv, K) < chi_px * sigma_px
    return T, inl


def refine_from_prior(T_cam_world: np.ndarray, p_world: np.ndarray, uv: np.ndarray, sigma_px: np.ndarray,
                      K: np.ndarray, gates_px: tuple[float, ...] = (12.0, 6.0)) -> tuple[np.ndarray, np.ndarray]:
    """Motion-only refinement from a predicted pose (tracking's constant-velocity guess), no RANSAC:
    LM on the matches within each loose gate in turn (px, whatever the octave), then refine_pose's
    chi gate. With a prior a few pixels off this converges where a RANSAC from scratch can lock on a
    repeated pattern (measured on apartment s1: EPnP RANSAC returned 1 m / 44 deg jumps with 72
    "inliers" while the truth moved 2 cm). Returns (T_cam_world, inlier mask)."""
    T = T_cam_world
    for gate in gates_px:
        inl = reprojection_px(T, p_world, uv, K) < gate
        if inl.sum() < 6:
            return T, inl
        rvec, tvec = rvec_from_T(T)
        rvec, tvec = cv2.solvePnPRefineLM(p_world[inl], uv[inl], K, None, rvec, tvec)
        T = T_from_rvec(rvec, tvec)
    return refine_pose(T, p_world, uv, sigma_px, K)


def draw_seed(draw: int, uv: np.ndarray) -> int:
    """The RANSAC seed of one PnP call in replay draw `draw`: 0 for draw 0 (every call seeded alike, the
    systems' default), else a hash of the draw and the call's pixels, so each call of each draw gets
    its own random stream and the same draw of the same episode repeats byte for byte (a counter would
    depend on the order in which the tracking and loop-worker threads call)."""
    if draw == 0:
        return 0
    return zlib.crc32(np.ascontiguousarray(uv, np.float64).tobytes(), draw & 0xFFFFFFFF) & 0x7FFFFFFF


def pnp_ransac(p_world: np.ndarray, uv: np.ndarray, sigma_px: np.ndarray, K: np.ndarray,
               min_inliers: int, reproj_px: float = 3.0, iterations: int = 100,
               seed: int = 0) -> tuple[np.ndarray, np.ndarray] | None:
    """T_cam_world and the inlier mask from 2-D/3-D matches, or None with fewer than min_inliers.
    OpenCV's RANSAC draws from cv::theRNG, which is reseeded here so the same input gives the same pose."""
    if len(p_world) < max(min_inliers, 6):
        return None
    cv2.setRNGSeed(seed)
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(p_world, uv, K, None, iterationsCount=iterations,
                                                 reprojectionError=reproj_px, confidence=0.999,
                                                 flags=cv2.SOLVEPNP_EPNP)
    if not ok or inliers is None or len(inliers) < min_inliers:
        return None
    T, inl = refine_pose(T_from_rvec(rvec, tvec), p_world, uv, sigma_px, K)
    if inl.sum() < min_inliers:
        return None
    return T, inl


def pose_sigmas(T_cam_world: np.ndarray, p_world: np.ndarray, sigma_px: np.ndarray, K: np.ndarray) -> tuple[float, float]:
    """How well points p_world (N,3) seen at pixel sigmas sigma_px fix the pose T_cam_world: the
    largest standard deviations of its rotation (rad) and translation (m), camera frame, from the
    Gauss-Newton information of their reprojections. A view of far points leaves its distance to
    them loose: a loop pose on such a view can be decimetres off with every point an inlier."""
    p = p_world @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = p[:, 2]
    ok = z > 1e-3
    if ok.sum() < 6:
        return float("inf"), float("inf")
    p, z, s = p[ok], z[ok], np.asarray(sigma_px, float)[ok]
    n = len(z)
    du = np.stack([K[0, 0] / z, np.zeros(n), -K[0, 0] * p[:, 0] / z ** 2], 1) / s[:, None]
    dv = np.stack([np.zeros(n), K[1, 1] / z, -K[1, 1] * p[:, 1] / z ** 2], 1) / s[:, None]
    # d(pixel)/d(w, t) for the camera-frame perturbation p <- p + w x p + t: du . (w x p) = w . (p x du)
    J = np.vstack([np.hstack([np.cross(p, du), du]), np.hstack([np.cross(p, dv), dv])])
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return float("inf"), float("inf")
    return (float(np.sqrt(max(np.linalg.eigvalsh(cov[:3, :3])[-1], 0.0))),
            float(np.sqrt(max(np.linalg.eigvalsh(cov[3:, 3:])[-1], 0.0))))
