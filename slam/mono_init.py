"""Two-view geometry of `mono`: the map's first two keyframes from matched pixels, and the epipolar
matching + triangulation that makes new landmarks at later keyframes.

Initialization follows ORB-SLAM's model selection: a homography and an essential matrix are both
fitted by RANSAC and scored by their symmetric transfer / epipolar errors; R_H = S_H / (S_H + S_F) >
0.45 picks the homography (a plane or almost no translation: the essential matrix is then
ill-conditioned), otherwise the essential matrix. The chosen model's motion is accepted only when the
triangulated inliers are many, in front of both cameras, within the reprojection gate, and seen with
enough parallax (the median ray angle): with too little baseline the scene's depth is noise. Units:
pixels for image points, the first camera's frame for 3-D points, translation of unit length.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_CHI2_1DOF, _CHI2_2DOF = 3.841, 5.991  # 95 % gates (ORB-SLAM's scoring thresholds)


@dataclass(frozen=True)
class TwoView:
    """The accepted motion T_cam1_cam0 (x_cam1 = R x_cam0 + t, |t| = 1), the model ("H" or "E"), the
    indices of the matches that triangulated well, their points in cam0's frame and their parallax."""

    T_c1_c0: np.ndarray
    model: str
    good: np.ndarray
    p_c0: np.ndarray
    parallax_deg: np.ndarray


def _homog(uv: np.ndarray) -> np.ndarray:
    return np.hstack([uv, np.ones((len(uv), 1))])


def homography_score(H: np.ndarray, uv0: np.ndarray, uv1: np.ndarray, sigma_px: float = 1.0) -> float:
    """ORB-SLAM's S_H: sum over both transfer directions of (gate - e^2/sigma^2) where under the gate."""
    score = 0.0
    for A, a, b in ((H, uv0, uv1), (np.linalg.inv(H), uv1, uv0)):
        p = _homog(a) @ A.T
        e2 = ((p[:, :2] / p[:, 2:3] - b) ** 2).sum(1) / sigma_px ** 2
        score += float(np.where(e2 < _CHI2_2DOF, _CHI2_2DOF - e2, 0.0).sum())
    return score


def fundamental_score(F: np.ndarray, uv0: np.ndarray, uv1: np.ndarray, sigma_px: float = 1.0) -> float:
    """ORB-SLAM's S_F: point-to-epipolar-line errors in both images, gated at chi2(1), scored against
    chi2(2) so that it is comparable with S_H."""
    score = 0.0
    for A, a, b in ((F, uv0, uv1), (F.T, uv1, uv0)):
        lines = _homog(a) @ A.T  # epipolar lines in the other image
        e2 = (np.einsum("ij,ij->i", lines, _homog(b)) ** 2 / (lines[:, 0] ** 2 + lines[:, 1] ** 2)) / sigma_px ** 2
        score += float(np.where(e2 < _CHI2_1DOF, _CHI2_2DOF - e2, 0.0).sum())
    return score


def triangulate(T_c1_c0: np.ndarray, uv0: np.ndarray, uv1: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Linear (DLT) triangulation: points (N,3) in cam0's frame of the pixel pairs uv0, uv1."""
    P0 = K @ np.eye(3, 4)
    P1 = K @ T_c1_c0[:3, :]
    X = cv2.triangulatePoints(P0, P1, uv0.T.astype(np.float64), uv1.T.astype(np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        return (X[:3] / X[3]).T


def check_points(T_c1_c0: np.ndarray, p_c0: np.ndarray, uv0: np.ndarray, uv1: np.ndarray, K: np.ndarray,
                 max_err_px: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(mask of points in front of both cameras and within max_err_px in both images, parallax deg)."""
    p_c1 = p_c0 @ T_c1_c0[:3, :3].T + T_c1_c0[:3, 3]
    ok = np.isfinite(p_c0).all(1) & (p_c0[:, 2] > 0) & (p_c1[:, 2] > 0)
    for p, uv in ((p_c0, uv0), (p_c1, uv1)):
        z = np.where(ok, p[:, 2], 1.0)
        proj = np.stack([K[0, 0] * p[:, 0] / z + K[0, 2], K[1, 1] * p[:, 1] / z + K[1, 2]], 1)
        ok &= np.hypot(*(proj - uv).T) < max_err_px
    c1_in_c0 = -T_c1_c0[:3, :3].T @ T_c1_c0[:3, 3]
    r0, r1 = p_c0, p_c0 - c1_in_c0
    cos = np.einsum("ij,ij->i", r0, r1) / np.maximum(np.linalg.norm(r0, axis=1) * np.linalg.norm(r1, axis=1), 1e-12)
    return ok, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _motion_candidates(model: str, M: np.ndarray, K: np.ndarray) -> list[np.ndarray]:
    """T_c1_c0 hypotheses (|t| = 1) of a homography (its decompositions) or an essential matrix (the
    four (R, t) pairs; cheirality picks one below)."""
    out = []
    if model == "H":
        _, Rs, ts, _ = cv2.decomposeHomographyMat(M, K)
        pairs = [(R, t.ravel()) for R, t in zip(Rs, ts)]
    else:
        R1, R2, t = cv2.decomposeEssentialMat(M)
        t = t.ravel()
        pairs = [(R1, t), (R1, -t), (R2, t), (R2, -t)]
    for R, t in pairs:
        n = np.linalg.norm(t)
        if n < 1e-9:
            continue
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t / n
        out.append(T)
    return out


def initialize_two_view(uv0: np.ndarray, uv1: np.ndarray, K: np.ndarray, sigma_px: np.ndarray,
                        min_points: int = 100, min_parallax_deg: float = 1.0,
                        point_parallax_deg: float = 0.5, seed: int = 0) -> TwoView | None:
    """The first two keyframes' motion and points from matched pixels uv0 (N,2) -> uv1 (N,2), or None
    when the pair cannot initialize a map (too few matches or good points, too little parallax, or
    two motions explaining the data about equally well). sigma_px (N,): each match's pixel sigma."""
    if len(uv0) < min_points:
        return None
    cv2.setRNGSeed(seed)  # OpenCV's RANSACs draw from cv::theRNG: same input, same answer
    E, mask_e = cv2.findEssentialMat(uv0, uv1, K, cv2.RANSAC, 0.999, 1.0)
    H, mask_h = cv2.findHomography(uv0, uv1, cv2.RANSAC, 2.0)
    if E is None or E.shape != (3, 3) or H is None:
        return None
    Kinv = np.linalg.inv(K)
    F = Kinv.T @ E @ Kinv
    s_h, s_f = homography_score(H, uv0, uv1), fundamental_score(F, uv0, uv1)
    model, M, inl = ("H", H, mask_h.ravel() > 0) if s_h / max(s_h + s_f, 1e-9) > 0.45 else ("E", E, mask_e.ravel() > 0)
    idx = np.flatnonzero(inl)
    gate = 2.0 * np.sqrt(_CHI2_2DOF) * sigma_px[idx]
    results = []
    for T in _motion_candidates(model, M, K):
        p = triangulate(T, uv0[idx], uv1[idx], K)
        ok, par = check_points(T, p, uv0[idx], uv1[idx], K, gate)
        ok &= par > point_parallax_deg
        results.append((int(ok.sum()), T, ok, p, par))
    if not results:
        return None
    results.sort(key=lambda r: -r[0])
    n_best, T, ok, p, par = results[0]
    # ORB-SLAM's ambiguity test: the best motion must clearly beat the second
    if n_best < min_points or (len(results) > 1 and results[1][0] > 0.7 * n_best):
        return None
    if np.median(par[ok]) < min_parallax_deg:
        return None
    return TwoView(T, model, idx[ok], p[ok], par[ok])


def epipolar_mask(T_c1_c0: np.ndarray, uv0: np.ndarray, uv1: np.ndarray, K: np.ndarray,
                  max_px: np.ndarray) -> np.ndarray:
    """(N0, N1) uint8 mask of pairs whose uv1 lies within max_px (N1,) of uv0's epipolar line."""
    t = T_c1_c0[:3, 3]
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    Kinv = np.linalg.inv(K)
    F = Kinv.T @ tx @ T_c1_c0[:3, :3] @ Kinv
    lines = _homog(uv0) @ F.T  # (N0, 3) lines in image 1
    norm = np.maximum(np.hypot(lines[:, 0], lines[:, 1]), 1e-12)
    d = np.abs(lines @ _homog(uv1).T) / norm[:, None]
    return (d < max_px[None, :]).astype(np.uint8)


def rotation_between(uv0: np.ndarray, uv1: np.ndarray, K: np.ndarray, gate_px: float = 2.0,
                     iterations: int = 100, min_inliers: int = 30, seed: int = 0) -> tuple[np.ndarray, np.ndarray] | None:
    """The rotation R_c1_c0 (bearing_c1 = R bearing_c0) that best maps matched pixels uv0 -> uv1 (N,2)
    of a camera that turned without moving (far points, or a turn on the spot: no parallax to
    triangulate with), and its inlier mask; None with fewer than min_inliers within gate_px. RANSAC on
    pairs of bearings (Kabsch), refitted on the consensus set."""
    if len(uv0) < max(min_inliers, 2):
        return None
    Kinv = np.linalg.inv(K)
    b0, b1 = _homog(uv0) @ Kinv.T, _homog(uv1) @ Kinv.T
    b0 /= np.linalg.norm(b0, axis=1, keepdims=True)
    b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
    cos_gate = np.cos(gate_px / K[0, 0])

    def fit(sel):
        U, _, Vt = np.linalg.svd(b1[sel].T @ b0[sel])
        return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt

    rng = np.random.default_rng(seed)
    best = np.zeros(len(uv0), bool)
    for _ in range(iterations):
        R = fit(rng.choice(len(uv0), 2, replace=False))
        inl = np.einsum("ij,nj,ni->n", R, b0, b1) > cos_gate
        if inl.sum() > best.sum():
            best = inl
    if best.sum() < min_inliers:
        return None
    for _ in range(2):  # refit on the consensus set
        R = fit(best)
        best = np.einsum("ij,nj,ni->n", R, b0, b1) > cos_gate
    return (R, best) if best.sum() >= min_inliers else None
