"""Camera pose from 3-D points and their pixels: PnP RANSAC, then motion-only refinement on inliers
with an outlier pass (the refinement ORB-SLAM calls pose optimization, here with OpenCV's LM)."""

from __future__ import annotations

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


def refine_with_rotation_prior(T_cam_world: np.ndarray, p_world: np.ndarray, uv: np.ndarray, sigma_px: np.ndarray,
                               K: np.ndarray, R_cam_world_prior: np.ndarray, sigma_rot_rad: float,
                               iterations: int = 5, huber_px: float = 2.45) -> np.ndarray:
    """Motion-only Gauss-Newton on matched points (pixels weighted by 1/sigma_px, Huber beyond
    huber_px sigmas) plus a prior holding the rotation to R_cam_world_prior within sigma_rot_rad (the
    gyro's: a view of one plane a few metres off trades a turn for a slide, 0.5 deg for 2 cm, which
    the pixels alone cannot tell apart and the gyro can). Returns T_cam_world."""
    R, t = T_cam_world[:3, :3].copy(), T_cam_world[:3, 3].copy()
    fx, fy = K[0, 0], K[1, 1]
    w_prior = 1.0 / sigma_rot_rad ** 2
    for _ in range(iterations):
        pc = p_world @ R.T + t
        z = pc[:, 2]
        ok = z > 1e-3
        if ok.sum() < 6:
            break
        pc, zz, obs, s = pc[ok], z[ok], uv[ok], sigma_px[ok]
        u = fx * pc[:, 0] / zz + K[0, 2]
        v = fy * pc[:, 1] / zz + K[1, 2]
        r = np.concatenate([(u - obs[:, 0]) / s, (v - obs[:, 1]) / s])
        # d(pc)/d(xi) for the left perturbation R <- exp(w) R, t <- exp(w) t + dt: [-[pc]x | I]
        n = len(zz)
        du = np.stack([fx / zz, np.zeros(n), -fx * pc[:, 0] / zz ** 2], 1) / s[:, None]
        dv = np.stack([np.zeros(n), fy / zz, -fy * pc[:, 1] / zz ** 2], 1) / s[:, None]
        Ju = np.hstack([np.cross(pc, du), du])  # du . (w x pc) = w . (pc x du)
        Jv = np.hstack([np.cross(pc, dv), dv])
        J = np.vstack([Ju, Jv])
        a = np.abs(r)
        wt = np.where(a <= huber_px, 1.0, huber_px / np.maximum(a, 1e-12))
        H = (J * wt[:, None]).T @ J
        g = (J * wt[:, None]).T @ r
        e_rot = cv2.Rodrigues(R @ R_cam_world_prior.T)[0].ravel()  # the rotation's offset from the prior
        H[:3, :3] += w_prior * np.eye(3)
        g[:3] += w_prior * e_rot
        xi = -np.linalg.solve(H, g)
        if not np.isfinite(xi).all() or np.linalg.norm(xi) > 0.5:
            break  # diverging: keep the last pose (the caller checks how far it moved)
        dR = cv2.Rodrigues(xi[:3].reshape(3, 1))[0]
        R, t = dR @ R, dR @ t + xi[3:]
        if np.linalg.norm(xi) < 1e-8:
            break
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T
