"""Trajectory error metrics on matched, aligned poses: ATE, RPE, drift, KITTI segments, fractions.

Poses are rotation stacks R (N,3,3) and positions p (N,3) of T_world_cam, metres; index k of the
reference and of the estimate are the same instant (see association.py). ATE and RPE follow evo's
definitions exactly (metrics.APE / metrics.RPE, translation_part and rotation_angle_deg), so the
numbers equal evo_ape / evo_rpe to rounding:
  ATE_k      = || p_est_k - p_ref_k ||,  angle(R_est_k^T R_ref_k)
  RPE_(i,j)  = E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)  (Q reference, P estimate): ||t_E||, angle(R_E)
Pose pairs for RPE come from the (aligned) estimate, as evo does by default.
"""

from __future__ import annotations

import numpy as np

from harness.metrics.errors import PairingError
from harness.metrics.so3 import rotation_angle

STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max")

# RPE delta units, as in evo's --delta_unit f|m.
RPE_UNITS = ("frames", "m")

DEFAULT_KITTI_LENGTHS_M = (2.0, 4.0, 8.0, 16.0)  # indoor scale; KITTI's own are 100..800 m


def statistics(errors: np.ndarray) -> dict[str, float]:
    """rmse, mean, median, std (population, as evo), min, max of an error series, as Python floats."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        raise ValueError("statistics of an empty error series")
    return {
        "rmse": float(np.sqrt(np.mean(e * e))),
        "mean": float(np.mean(e)),
        "median": float(np.median(e)),
        "std": float(np.std(e)),
        "min": float(np.min(e)),
        "max": float(np.max(e)),
    }


def ape_translation(p_ref: np.ndarray, p_est: np.ndarray) -> np.ndarray:
    """Absolute position error per pose, metres: ||p_est - p_ref|| (evo APE translation_part)."""
    d = np.asarray(p_est) - np.asarray(p_ref)
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def ape_rotation_deg(R_ref: np.ndarray, R_est: np.ndarray) -> np.ndarray:
    """Absolute rotation error per pose, degrees: angle of R_est^T R_ref (evo APE angle_deg)."""
    return np.rad2deg(rotation_angle(np.swapaxes(R_est, -1, -2) @ R_ref))


def path_distances(p: np.ndarray) -> np.ndarray:
    """Distance travelled along positions p (N,3) up to each pose, metres, starting at 0."""
    p = np.asarray(p, dtype=np.float64)
    steps = np.linalg.norm(p[1:] - p[:-1], axis=1)
    return np.concatenate(([0.0], np.cumsum(steps)))


def _pairs_by_path_consecutive(p: np.ndarray, delta_m: float) -> tuple[np.ndarray, np.ndarray]:
    # evo's filter_pairs_by_path: the path is summed step by step and reset at each kept pose;
    # a running sum (not a difference of cumulative sums) keeps its rounding, hence the loop.
    steps = np.linalg.norm(p[1:] - p[:-1], axis=1).tolist()
    ids = [0]
    current = 0.0
    for k, step in enumerate(steps, start=1):
        current += step
        if current >= delta_m:
            ids.append(k)
            current = 0.0
    ids_arr = np.asarray(ids, dtype=np.intp)
    return ids_arr[:-1], ids_arr[1:]


def _pairs_by_path_all(p: np.ndarray, delta_m: float, tol_m: float) -> tuple[np.ndarray, np.ndarray]:
    # evo: for every i, the j > i whose path distance from i is nearest delta (first on a tie),
    # kept if within tol. evo searches all j (O(N^2)); since the distances do not decrease, the
    # nearest lies next to where d_i + delta would be inserted: evaluate evo's own expression
    # |(d_j - d_i) - delta| on a few neighbours there, each moved to the first pose of its run of
    # equal distances (a tie goes to the first index).
    d = path_distances(p)
    n = len(d)
    if n < 2:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    i = np.arange(n - 1)
    k0 = np.searchsorted(d, d[i] + delta_m, side="left")
    cand = k0[:, None] + np.arange(-3, 4)[None, :]
    cand = np.clip(cand, (i + 1)[:, None], n - 1)
    # first index of each candidate's run of equal distances, but not before i + 1
    cand = np.maximum(np.searchsorted(d, d[cand], side="left"), (i + 1)[:, None])
    f = np.abs((d[cand] - d[i][:, None]) - delta_m)
    fmin = f.min(axis=1)  # smallest |.|, then the smallest index among equals
    big = np.iinfo(np.intp).max
    j = np.where(f == fmin[:, None], cand, big).min(axis=1)
    keep = fmin <= tol_m
    return i[keep], j[keep]


def rpe_pairs(
    p_est: np.ndarray,
    delta: float,
    unit: str = "frames",
    all_pairs: bool = False,
    rel_tol: float = 0.1,
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) for RPE, chosen on the estimate's positions p_est (N,3), as evo does.

    unit "frames": j = i + delta; consecutive pairs step by delta (0, d, 2d, ...), all_pairs takes
    every i. unit "m": consecutive pairs cut the path each time the travelled distance since the
    last cut reaches delta metres; all_pairs takes, for every i, the j whose path distance is nearest
    delta, if within rel_tol * delta. Raises PairingError if no pair exists.
    """
    p_est = np.asarray(p_est, dtype=np.float64)
    n = len(p_est)
    if unit not in RPE_UNITS:
        raise PairingError(f"unknown RPE delta unit {unit!r}; choose frames or m")
    if not delta > 0:
        raise PairingError(f"RPE delta must be > 0, got {delta}")
    if unit == "frames":
        if float(delta) != int(delta):
            raise PairingError(f"RPE delta in frames must be a whole number, got {delta}")
        step = int(delta)
        if all_pairs:
            i = np.arange(max(n - step, 0))
            j = i + step
        else:
            ids = np.arange(0, n, step)
            i, j = ids[:-1], ids[1:]
    elif all_pairs:
        i, j = _pairs_by_path_all(p_est, float(delta), float(delta) * rel_tol)
    else:
        i, j = _pairs_by_path_consecutive(p_est, float(delta))
    if len(i) == 0:
        raise PairingError(
            f"RPE delta {delta:g} {unit} gives no pose pairs among {n} poses "
            f"(path {path_distances(p_est)[-1]:.3f} m): try a smaller --rpe-delta"
        )
    return i.astype(np.intp), j.astype(np.intp)


def relative_errors(
    R_ref: np.ndarray,
    p_ref: np.ndarray,
    R_est: np.ndarray,
    p_est: np.ndarray,
    i: np.ndarray,
    j: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """RPE per pair: (translation metres, rotation degrees) of E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)."""
    RqT_i = np.swapaxes(R_ref[i], 1, 2)
    RpT_i = np.swapaxes(R_est[i], 1, 2)
    Rq = RqT_i @ R_ref[j]
    tq = np.einsum("nab,nb->na", RqT_i, p_ref[j] - p_ref[i])
    Rp = RpT_i @ R_est[j]
    tp = np.einsum("nab,nb->na", RpT_i, p_est[j] - p_est[i])
    RqT = np.swapaxes(Rq, 1, 2)
    tE = np.einsum("nab,nb->na", RqT, tp - tq)
    RE = RqT @ Rp
    return np.sqrt(np.einsum("ij,ij->i", tE, tE)), np.rad2deg(rotation_angle(RE))


def drift_pct(p_ref: np.ndarray, p_est_start_aligned: np.ndarray, min_distance_m: float = 5.0) -> float | None:
    """Largest position error as a percentage of the distance walked so far, once min_distance_m walked.

    p_est_start_aligned: estimated positions already aligned at the first pose (align 'origin').
    Distance walked: the reference's 3-D path length up to each pose, metres.
    Returns None when the whole reference path is shorter than min_distance_m.
    """
    d = path_distances(p_ref)
    walked = d >= min_distance_m
    if not np.any(walked):
        return None
    err = ape_translation(p_ref, p_est_start_aligned)
    return float(100.0 * np.max(err[walked] / d[walked]))


def kitti_segment_errors(
    R_ref: np.ndarray,
    p_ref: np.ndarray,
    R_est: np.ndarray,
    p_est: np.ndarray,
    lengths_m: tuple[float, ...] = DEFAULT_KITTI_LENGTHS_M,
    step_frames: int = 10,
) -> tuple[float, float] | tuple[None, None]:
    """KITTI odometry segment errors: (translation %, rotation deg/m), averaged over all segments.

    As the KITTI devkit: segments start every step_frames poses; a segment of length L ends at the
    first pose whose reference path distance exceeds the start's by more than L; the error is
    (delta_est)^-1 delta_gt over the segment, its translation norm / L and its angle / L.
    Returns (None, None) when no segment fits in the path.
    """
    d = path_distances(p_ref)
    n = len(d)
    first_all = np.arange(0, n, step_frames)
    t_rel, r_rel = [], []
    for L in lengths_m:
        if not L > 0:
            raise ValueError(f"KITTI segment lengths must be > 0 m, got {L}")
        last = np.searchsorted(d, d[first_all] + L, side="right")
        ok = last < n
        if not np.any(ok):
            continue
        i, j = first_all[ok], last[ok]
        # pose_error = (P_i^-1 P_j)^-1 (Q_i^-1 Q_j): the same as RPE with the roles swapped
        t_err, r_err_deg = relative_errors(R_est, p_est, R_ref, p_ref, i, j)
        t_rel.append(t_err / L)
        r_rel.append(r_err_deg / L)
    if not t_rel:
        return None, None
    return float(100.0 * np.mean(np.concatenate(t_rel))), float(np.mean(np.concatenate(r_rel)))


def pairs_by_time(t: np.ndarray, dt_s: float, tol_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (i, j) with t_j - t_i nearest dt_s, one per j, kept if within tol_s of dt_s.

    tol_s defaults to half the median sample period. t in seconds, non-decreasing.
    """
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    if tol_s is None:
        tol_s = 0.5 * float(np.median(np.diff(t)))
    j = np.arange(len(t))
    target = t - dt_s
    k = np.clip(np.searchsorted(t, target), 0, len(t) - 1)
    km = np.maximum(k - 1, 0)
    i = np.where(np.abs(t[km] - target) <= np.abs(t[k] - target), km, k)
    keep = (np.abs(t[i] - target) <= tol_s) & (i < j)
    return i[keep].astype(np.intp), j[keep].astype(np.intp)


def fraction(mask: np.ndarray) -> float | None:
    """Share of True in a boolean array, or None for an empty one."""
    mask = np.asarray(mask, dtype=bool)
    return float(np.mean(mask)) if mask.size else None
