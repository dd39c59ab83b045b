"""Frame-to-frame point-to-plane ICP on the depth image, with the motion prior as a soft constraint:
`rgbd`'s fallback where too few ORB features match (a plain wall a metre away, where ORB finds a
handful of corners but the depth image still sees the wall, the floor and any edge).

A depth image is reduced to a `DepthCloud` (every `stride`-th pixel: points in the camera frame and
normals from the neighbouring points). `align` finds T_ref_cur, the current camera in the reference
camera's frame, by Gauss-Newton on the point-to-plane distances of the current points to the reference
surface (projective association: a point meets the reference pixel it projects to), Huber-weighted by
the depth noise, plus a prior that keeps the pose near the prediction (gyro rotation, walking
velocity). The prior is what keeps the answer sane where the depth constrains only some directions:
one wall fixes the distance to it and two rotations, not the slide along it (FACTS.md: depth-only ICP
slides along a wall), and there the prediction stands.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class DepthCloud:
    """A reduced depth image: pts (h, w, 3) camera-frame points (m), NaN where no depth; normals
    (h, w, 3) unit, towards the camera, NaN where the surface is unknown; K (3x3) of the reduced image."""

    pts: np.ndarray
    normals: np.ndarray
    K: np.ndarray

    @property
    def n_valid(self) -> int:
        return int(np.isfinite(self.normals[..., 0]).sum())


@dataclass(frozen=True)
class IcpResult:
    """T_ref_cur (4x4), the inlier count, their rms point-to-plane distance (m), the smallest
    eigenvalue of the data term's information (1/m^2 units mixed: a degeneracy hint), and the inliers'
    rms distance in units of their depth noise sigma (coeff x z^2: a far wall's 2 cm is a near one's
    3 mm), with the fraction of associated points that are inliers."""

    T_ref_cur: np.ndarray
    n_inliers: int
    rms_m: float
    min_info: float
    rms_sigma: float = float("nan")
    inlier_frac: float = float("nan")


def make_cloud(depth_m: np.ndarray, K: np.ndarray, depth_range_m: tuple[float, float], stride: int = 4,
               max_edge_frac: float = 0.05) -> DepthCloud:
    """The DepthCloud of a planar z-depth image (m; 0 or out of range = no return). A normal needs its
    four neighbours, each within max_edge_frac x depth of the point (so none spans a depth edge)."""
    z = depth_m[::stride, ::stride].astype(np.float64)
    h, w = z.shape
    Ks = K.astype(np.float64).copy()
    Ks[0, :] /= stride
    Ks[1, :] /= stride
    Ks[0, 2] = (K[0, 2] - 0.5 * (stride - 1)) / stride  # pixel centres of the kept pixels
    Ks[1, 2] = (K[1, 2] - 0.5 * (stride - 1)) / stride
    z = np.where((z > depth_range_m[0]) & (z < depth_range_m[1]), z, np.nan)
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    pts = np.stack([(u - Ks[0, 2]) * z / Ks[0, 0], (v - Ks[1, 2]) * z / Ks[1, 1], z], axis=-1)
    normals = np.full_like(pts, np.nan)
    dx = pts[1:-1, 2:] - pts[1:-1, :-2]
    dy = pts[2:, 1:-1] - pts[:-2, 1:-1]
    n = np.cross(dx, dy)
    zc = z[1:-1, 1:-1]
    edge = max_edge_frac * 2.0 * zc
    ok = ((np.abs(dx[..., 2]) < edge) & (np.abs(dy[..., 2]) < edge) & np.isfinite(n).all(axis=-1))
    norm = np.linalg.norm(n, axis=-1)
    ok &= norm > 1e-12
    n = n / np.where(ok, norm, 1.0)[..., None]
    flip = np.einsum("ijk,ijk->ij", n, pts[1:-1, 1:-1]) > 0  # face the camera
    n = np.where(flip[..., None], -n, n)
    normals[1:-1, 1:-1] = np.where(ok[..., None], n, np.nan)
    return DepthCloud(pts, normals, Ks)


def _log_so3(R: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(R)[0].ravel()


def align(ref: DepthCloud, cur: DepthCloud, T_ref_cur_guess: np.ndarray, prior_sigmas: np.ndarray,
          iterations: int = 6, sample: int = 1, max_dist_m: float = 0.08, depth_sigma_coeff: float = 0.0015,
          min_sigma_m: float = 0.003) -> IcpResult | None:
    """T_ref_cur by point-to-plane ICP of cur's points (every `sample`-th of its reduced grid) onto ref,
    starting from and softly held to T_ref_cur_guess with prior_sigmas (6: rotation rad, then
    translation m). None when fewer than 50 points associate."""
    p_cur = cur.pts[::sample, ::sample].reshape(-1, 3)
    p_cur = p_cur[np.isfinite(p_cur[:, 2])]
    if len(p_cur) < 50:
        return None
    h, w = ref.pts.shape[:2]
    fx, fy, cx, cy = ref.K[0, 0], ref.K[1, 1], ref.K[0, 2], ref.K[1, 2]
    info_prior = np.diag(1.0 / np.asarray(prior_sigmas, float) ** 2)
    R_g, t_g = T_ref_cur_guess[:3, :3], T_ref_cur_guess[:3, 3]
    R, t = R_g.copy(), t_g.copy()
    sigma = np.maximum(depth_sigma_coeff * p_cur[:, 2] ** 2, min_sigma_m)
    result, converged = None, False
    for it in range(iterations + 1):  # the last pass only scores the final pose
        q = p_cur @ R.T + t  # current points in the reference frame
        zq = q[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            ui = np.rint(fx * q[:, 0] / zq + cx)
            vi = np.rint(fy * q[:, 1] / zq + cy)
        inside = (zq > 0.05) & (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
        idx = np.flatnonzero(inside)
        ui, vi = ui[idx].astype(int), vi[idx].astype(int)
        n_ref = ref.normals[vi, ui]
        p_ref = ref.pts[vi, ui]
        ok = np.isfinite(n_ref[:, 0]) & np.isfinite(p_ref[:, 2])
        idx, n_ref, p_ref = idx[ok], n_ref[ok], p_ref[ok]
        gap = q[idx] - p_ref
        ok = np.linalg.norm(gap, axis=1) < max_dist_m
        idx, n_ref, gap = idx[ok], n_ref[ok], gap[ok]
        if len(idx) < 50:
            return None
        dist = np.einsum("ij,ij->i", n_ref, gap)
        J = np.hstack([np.cross(q[idx], n_ref), n_ref]) / sigma[idx, None]
        H_data = J.T @ J
        if it == iterations or converged:
            inl = np.abs(dist) < 2.5 * sigma[idx]
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, t
            rms = float(np.sqrt(np.mean(dist[inl] ** 2))) if inl.any() else np.inf
            rms_sigma = float(np.sqrt(np.mean((dist[inl] / sigma[idx][inl]) ** 2))) if inl.any() else np.inf
            return IcpResult(T, int(inl.sum()), rms, float(np.linalg.eigvalsh(H_data)[0]), rms_sigma,
                             float(inl.mean()))
        r = dist / sigma[idx]
        huber = np.where(np.abs(r) <= 2.0, 1.0, 2.0 / np.maximum(np.abs(r), 1e-12))
        g = (J * huber[:, None]).T @ r
        # prior residual: the pose's offset from the guess, as a left twist (rotation, translation)
        dR = R @ R_g.T
        e = np.r_[_log_so3(dR), t - dR @ t_g]
        H = (J * huber[:, None]).T @ J + info_prior
        xi = -np.linalg.solve(H, g + info_prior @ e)
        dR_step = cv2.Rodrigues(xi[:3].reshape(3, 1))[0]
        R, t = dR_step @ R, dR_step @ t + xi[3:]
        converged = np.linalg.norm(xi) < 1e-6
    return result
