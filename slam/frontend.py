"""The feature front end of the map-based systems: ORB keypoints spread over the image by a grid,
Hamming distances, and descriptor matching inside a pixel window around predicted positions.

Pixel coordinates are (u right, v down) of the left optical frame at full resolution; `octave` is the
ORB pyramid level a keypoint was found at, and its localisation sigma is `scale ** octave` pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

# bits set in each byte value: Hamming distance between packed binary descriptors by table lookup
_POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.uint8)


def hamming(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamming distances between packed uint8 descriptors a (..., 32) and b (..., 32), broadcast."""
    return _POPCOUNT[np.bitwise_xor(a, b)].sum(axis=-1, dtype=np.int32)


@dataclass
class Features:
    """Keypoints of one image: uv (N,2) px float64, octave (N,) int, desc (N,32) uint8."""

    uv: np.ndarray
    octave: np.ndarray
    desc: np.ndarray
    _tree: cKDTree | None = None

    def __len__(self) -> int:
        return len(self.uv)

    @property
    def tree(self) -> cKDTree:
        """A k-d tree over uv, built once on first use."""
        if self._tree is None:
            self._tree = cKDTree(self.uv if len(self.uv) else np.zeros((0, 2)))
        return self._tree

    @staticmethod
    def empty() -> "Features":
        return Features(np.zeros((0, 2)), np.zeros(0, int), np.zeros((0, 32), np.uint8))


class OrbFrontend:
    """ORB with a grid: detect 1.5x the wanted count, keep the strongest per cell so that texture-rich
    corners of a room do not take every feature (the pose needs points spread over the view)."""

    def __init__(self, n_features: int = 1000, grid_cols: int = 8, grid_rows: int = 6,
                 scale: float = 1.2, levels: int = 8, fast_threshold: int = 20,
                 low_fast_threshold: int = 7):
        self.n_features, self.grid = n_features, (grid_cols, grid_rows)
        self.scale = scale
        self._orb = cv2.ORB_create(nfeatures=3 * n_features // 2, scaleFactor=scale, nlevels=levels,
                                   fastThreshold=fast_threshold)
        self._orb_low = cv2.ORB_create(nfeatures=3 * n_features // 2, scaleFactor=scale, nlevels=levels,
                                       fastThreshold=low_fast_threshold)

    def extract(self, rgb: np.ndarray) -> Features:
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) if rgb.ndim == 3 else rgb
        kps = self._orb.detect(grey, None)
        if len(kps) < self.n_features:
            # a plain wall: ORB-SLAM's second, lower FAST threshold where the first finds too few
            kps = self._orb_low.detect(grey, None)
        if not kps:
            return Features.empty()
        h, w = grey.shape
        cols, rows = self.grid
        uv = np.array([k.pt for k in kps])
        resp = np.array([k.response for k in kps])
        cell = (np.minimum((uv[:, 1] * rows / h).astype(int), rows - 1) * cols
                + np.minimum((uv[:, 0] * cols / w).astype(int), cols - 1))
        order = np.lexsort((-resp, cell))  # by cell, strongest first within a cell
        rank = np.empty(len(kps), int)
        sorted_cells = cell[order]
        starts = np.searchsorted(sorted_cells, sorted_cells, side="left")
        rank[order] = np.arange(len(kps)) - starts
        cap = max(2, int(np.ceil(1.5 * self.n_features / (cols * rows))))
        # within the per-cell cap, fill by rank (every cell's best first), then by response
        keep = np.flatnonzero(rank < cap)
        keep = keep[np.lexsort((-resp[keep], rank[keep]))][: self.n_features]
        kps, desc = self._orb.compute(grey, [kps[i] for i in keep])
        if desc is None or not kps:
            return Features.empty()
        return Features(np.array([k.pt for k in kps], dtype=np.float64),
                        np.array([k.octave for k in kps], dtype=int), desc)


def orb_uv_desc(orb, rgb: np.ndarray, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """ORB keypoints of an RGB image as pixel positions (N,2) of `dtype` and descriptors (N,32) uint8,
    with OpenCV's own detector (no grid): the seed systems' plain front end."""
    kps, desc = orb.detectAndCompute(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), None)
    if desc is None:
        return np.zeros((0, 2), dtype), np.zeros((0, 32), np.uint8)
    return np.array([k.pt for k in kps], dtype=dtype), desc


def match_in_window(feats: Features, uv_pred: np.ndarray, desc_pred: np.ndarray, radius_px: float,
                    max_hamming: int = 64, ratio: float = 0.8, k_nearest: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Match predicted points (uv_pred (M,2) px with descriptors (M,32)) to the frame's features:
    among the k_nearest features within radius_px, the best by Hamming distance if it passes the
    best-vs-second ratio test; each feature used once (best distance).
    Returns (pred_idx, feat_idx) int arrays."""
    none = (np.zeros(0, int), np.zeros(0, int))
    if len(uv_pred) == 0 or len(feats) < 2:
        return none
    k = min(k_nearest, len(feats))
    dist_px, f = feats.tree.query(uv_pred, k=k, distance_upper_bound=radius_px)
    near = np.isfinite(dist_px)  # missing neighbours come back as inf distance and index len(feats)
    rows, cols = np.nonzero(near)
    d = np.full(dist_px.shape, 256, np.int32)
    d[rows, cols] = hamming(desc_pred[rows], feats.desc[f[rows, cols]])
    order = np.argsort(d, axis=1, kind="stable")[:, :2]
    rows = np.arange(len(uv_pred))
    best, second = d[rows, order[:, 0]], d[rows, order[:, 1]] if k > 1 else np.full(len(rows), 256)
    ok = (best <= max_hamming) & (best < ratio * second)
    p, f, d = rows[ok], f[rows, order[:, 0]][ok], best[ok]
    if len(p) == 0:
        return none
    order = np.lexsort((d, f))  # one predicted point per feature: the closest in descriptor space
    p, f = p[order], f[order]
    first = np.r_[True, f[1:] != f[:-1]]
    return p[first], f[first]


def match_descriptors(desc_a: np.ndarray, desc_b: np.ndarray, ratio: float = 0.75,
                      max_hamming: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Brute-force matches a -> b with the ratio test (no geometry): (idx_a, idx_b), each b used once."""
    if len(desc_a) < 2 or len(desc_b) < 2:
        return np.zeros(0, int), np.zeros(0, int)
    pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(desc_a, desc_b, k=2)
    good = [(m[0].queryIdx, m[0].trainIdx, m[0].distance) for m in pairs
            if len(m) == 2 and m[0].distance < ratio * m[1].distance and m[0].distance <= max_hamming]
    return closest_per_train(good)


def closest_per_train(good: list[tuple[int, int, float]]) -> tuple[np.ndarray, np.ndarray]:
    """(idx_a, idx_b) of matches (query, train, distance), each train index kept once: its closest."""
    if not good:
        return np.zeros(0, int), np.zeros(0, int)
    a, b, d = (np.array(x) for x in zip(*good))
    order = np.lexsort((d, b))
    a, b = a[order].astype(int), b[order].astype(int)
    first = np.r_[True, b[1:] != b[:-1]]
    return a[first], b[first]
