"""ORB feature statistics of camera frames: how trackable a scene is, as the issue measures it.

Reference configuration: ORB with 2000 features, scale factor 1.2, 8 levels. A frame is "ok" when it
has >= 500 keypoints, spread over >= 12 cells of a 4x4 grid (a cell counts when it holds at least
MIN_PER_CELL keypoints), and >= 150 RANSAC-inlier matches to the previous frame.
Pure functions: grey uint8 images in, plain dicts out; the benchmark reuses them on real frames.
"""

from __future__ import annotations

import hashlib

import cv2
import numpy as np

N_FEATURES = 2000
SCALE_FACTOR = 1.2
N_LEVELS = 8
GRID = 4
MIN_PER_CELL = 5
RANSAC_PX = 1.0
RATIO = 0.8

MIN_KEYPOINTS = 500
MIN_CELLS = 12
MIN_INLIERS = 150
FEW_KEYPOINTS = 300  # the "frames below 300 keypoints"

# Nearly textureless: a 16x16 patch whose RMS central-difference gradient is below 1.0 grey level per
# pixel on the noise-free render (a painted wall under smooth shading is ~0.1-0.5; read noise of
# 2 levels alone would give ~2.0, hence the clean image).
PATCH_PX = 16
TEXTURELESS_RMS_GRAD = 1.0

_orb = None
_last: tuple[bytes, tuple, np.ndarray | None] | None = None  # (digest, keypoints, descriptors) of the last frame


def _detector() -> cv2.ORB:
    global _orb
    if _orb is None:
        _orb = cv2.ORB_create(nfeatures=N_FEATURES, scaleFactor=SCALE_FACTOR, nlevels=N_LEVELS)
    return _orb


def _detect(gray: np.ndarray):
    """ORB keypoints and descriptors; the last frame's are remembered (by content digest), so walking
    a sequence frame by frame detects each frame once."""
    global _last
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise ValueError(f"expected a grey uint8 image (H, W), got {gray.dtype} {gray.shape}")
    digest = hashlib.blake2b(np.ascontiguousarray(gray).data, digest_size=16).digest() + bytes(str(gray.shape), "ascii")
    if _last is not None and _last[0] == digest:
        return _last[1], _last[2]
    kp, des = _detector().detectAndCompute(gray, None)
    _last = (digest, kp, des)
    return kp, des


def frame_feature_stats(gray_prev: np.ndarray | None, gray: np.ndarray) -> dict:
    """ORB statistics of `gray` and its matches to `gray_prev`.

    Returns dict(keypoints: int, grid_cells: int of GRIDxGRID holding >= MIN_PER_CELL keypoints,
    inliers: int matches (Lowe ratio RATIO, mutual) consistent with a fundamental matrix by RANSAC at
    RANSAC_PX pixels; 0 when gray_prev is None or fewer than 8 matches)."""
    prev = _detect(gray_prev) if gray_prev is not None else None
    kp, des = _detect(gray)
    h, w = gray.shape
    pts = np.array([k.pt for k in kp], dtype=np.float32).reshape(-1, 2)
    if len(pts):
        cx = np.minimum((pts[:, 0] * GRID / w).astype(int), GRID - 1)
        cy = np.minimum((pts[:, 1] * GRID / h).astype(int), GRID - 1)
        counts = np.bincount(cy * GRID + cx, minlength=GRID * GRID)
        cells = int((counts >= MIN_PER_CELL).sum())
    else:
        cells = 0
    inliers = 0
    if gray_prev is not None and des is not None and len(kp) >= 8:
        kp0, des0 = prev
        if des0 is not None and len(kp0) >= 8:
            inliers = _ransac_inliers(kp0, des0, kp, des)
    return {"keypoints": int(len(kp)), "grid_cells": cells, "inliers": int(inliers)}


def _ransac_inliers(kp0, des0, kp1, des1) -> int:
    bf = cv2.BFMatcher(cv2.NORM_HAMMING)
    fwd = bf.knnMatch(des0, des1, k=2)
    bwd = {m.queryIdx: m.trainIdx for m in bf.match(des1, des0)}
    good = [p[0] for p in fwd if len(p) == 2 and p[0].distance < RATIO * p[1].distance and bwd.get(p[0].trainIdx) == p[0].queryIdx]
    if len(good) < 8:
        return 0
    p0 = np.float32([kp0[m.queryIdx].pt for m in good])
    p1 = np.float32([kp1[m.trainIdx].pt for m in good])
    _, mask = cv2.findFundamentalMat(p0, p1, cv2.FM_RANSAC, RANSAC_PX, 0.999)
    return int(mask.sum()) if mask is not None else 0


def textureless_fraction(gray: np.ndarray, patch_px: int = PATCH_PX, rms_grad: float = TEXTURELESS_RMS_GRAD) -> float:
    """Fraction of the image's patch_px x patch_px patches (whole patches only) whose RMS intensity
    gradient (central differences, grey levels per pixel) is below rms_grad. gray: (H, W) uint8."""
    g = np.asarray(gray, dtype=np.float32)
    if g.ndim != 2:
        raise ValueError(f"expected a grey image (H, W), got shape {g.shape}")
    gx = np.zeros_like(g)
    gy = np.zeros_like(g)
    gx[:, 1:-1] = 0.5 * (g[:, 2:] - g[:, :-2])
    gy[1:-1, :] = 0.5 * (g[2:, :] - g[:-2, :])
    e = gx * gx + gy * gy
    h, w = (g.shape[0] // patch_px) * patch_px, (g.shape[1] // patch_px) * patch_px
    if h == 0 or w == 0:
        raise ValueError(f"image {g.shape} is smaller than one {patch_px}x{patch_px} patch")
    per_patch = e[:h, :w].reshape(h // patch_px, patch_px, w // patch_px, patch_px).mean(axis=(1, 3))
    return float(np.mean(per_patch < rms_grad * rms_grad))


def frame_ok(stats: dict) -> bool:
    return stats["keypoints"] >= MIN_KEYPOINTS and stats["grid_cells"] >= MIN_CELLS and stats["inliers"] >= MIN_INLIERS


def summarize_feature_stats(stats: list[dict]) -> dict:
    """Fractions and 5th percentiles over frames. The first frame of a sequence (no previous frame,
    inliers 0) is left out of every figure. Returns dict(frac_ok, frac_keypoints, frac_cells,
    frac_inliers, keypoints_p5, keypoints_p50, keypoints_p95, frac_below_300, cells_p5, inliers_p5,
    frames, and textureless_mean when the frames carry a "textureless" fraction)."""
    s = [d for d in stats[1:]] if len(stats) > 1 else list(stats)
    if not s:
        raise ValueError("no frames to summarize")
    kp = np.array([d["keypoints"] for d in s])
    ce = np.array([d["grid_cells"] for d in s])
    inl = np.array([d["inliers"] for d in s])
    return {
        "frac_ok": float(np.mean([frame_ok(d) for d in s])),
        "frac_keypoints": float(np.mean(kp >= MIN_KEYPOINTS)),
        "frac_cells": float(np.mean(ce >= MIN_CELLS)),
        "frac_inliers": float(np.mean(inl >= MIN_INLIERS)),
        "keypoints_p5": float(np.percentile(kp, 5)),
        "keypoints_p50": float(np.percentile(kp, 50)),
        "keypoints_p95": float(np.percentile(kp, 95)),
        "frac_below_300": float(np.mean(kp < FEW_KEYPOINTS)),
        "cells_p5": float(np.percentile(ce, 5)),
        "inliers_p5": float(np.percentile(inl, 5)),
        "frames": int(len(s)),
    } | ({"textureless_mean": float(np.mean([d["textureless"] for d in s]))} if all("textureless" in d for d in s) else {})
