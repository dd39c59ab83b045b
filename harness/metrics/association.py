"""Association of two timed trajectories: which pose of one goes with which pose of the other.

Same rule as evo's `sync.associate_trajectories` (nearest timestamp), so results equal evo's:
the trajectory with fewer poses is the base (on a tie, the estimate); each of its poses is matched
to the nearest timestamp of the other, if within `max_diff_s`; `offset_s` is added to the estimate's
timestamps before matching. On equal distance to two neighbours the earlier one wins, as in evo.
A pose of the longer trajectory may be matched twice, as in evo.
"""

from __future__ import annotations

import numpy as np

from harness.metrics.errors import AssociationError


def _nearest_within(stamps_short: np.ndarray, stamps_long: np.ndarray, max_diff: float):
    """Indices (short, long) of evo's nearest-time matches; stamps_long must be non-decreasing."""
    s = stamps_short
    L = stamps_long
    n = len(L)
    keep = (s >= L[0] - max_diff) & (s <= L[-1] + max_diff)
    idx = np.minimum(np.searchsorted(L, s, side="right"), n - 1)
    diff_ub = L[idx] - s
    prev = np.maximum(idx - 1, 0)
    diff_lb = np.where(idx > 0, s - L[prev], np.inf)
    take_ub = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    take_lb = ~take_ub & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    ok = keep & (take_ub | take_lb)
    best = np.where(take_ub, idx, idx - 1)
    return np.nonzero(ok)[0], best[ok]


def associate(
    t_ref: np.ndarray,
    t_est: np.ndarray,
    max_diff_s: float = 0.01,
    offset_s: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Match poses by time; returns (i_ref, i_est), integer index arrays of equal length, in order.

    t_ref, t_est: seconds, each non-decreasing (the file readers reject backward timestamps).
    max_diff_s: largest accepted |t_ref - (t_est + offset_s)|, seconds (evo's --t_max_diff).
    offset_s: added to the estimate's timestamps (evo's --t_offset).
    Raises AssociationError naming pose counts, both time ranges and the flags to try when nothing
    matches.
    """
    t_ref = np.asarray(t_ref, dtype=np.float64)
    t_est = np.asarray(t_est, dtype=np.float64)
    if max_diff_s < 0:
        raise AssociationError(f"--t-max-diff must be >= 0 s, got {max_diff_s}")
    if len(t_ref) == 0 or len(t_est) == 0:
        raise AssociationError(f"cannot associate: reference has {len(t_ref)} poses, estimate {len(t_est)}")
    est_longer = len(t_est) > len(t_ref)
    if est_longer:
        i_short, i_long = _nearest_within(t_ref, t_est + offset_s, max_diff_s)
        i_ref, i_est = i_short, i_long
    else:
        # evo shifts the longer trajectory, so here the reference moves by -offset (same float ops).
        i_short, i_long = _nearest_within(t_est, t_ref + (-offset_s), max_diff_s)
        i_ref, i_est = i_long, i_short
    if len(i_ref) == 0:
        raise AssociationError(no_match_message(t_ref, t_est, max_diff_s, offset_s))
    return i_ref.astype(np.intp), i_est.astype(np.intp)


def no_match_message(t_ref: np.ndarray, t_est: np.ndarray, max_diff_s: float, offset_s: float) -> str:
    """The explanation for 'no timestamps match': counts, ranges and what to try."""
    shifted = t_est + offset_s
    k = np.clip(np.searchsorted(t_ref, shifted), 0, len(t_ref) - 1)
    km = np.maximum(k - 1, 0)
    gap = float(np.min(np.minimum(np.abs(t_ref[k] - shifted), np.abs(t_ref[km] - shifted))))
    hint_gap = f"; the closest pair of stamps is {gap:.6g} s apart"
    return (
        f"no timestamps match within --t-max-diff {max_diff_s:g} s (with --t-offset {offset_s:g} s): "
        f"reference has {len(t_ref)} poses over [{t_ref[0]:.6f}, {t_ref[-1]:.6f}] s, "
        f"estimate has {len(t_est)} poses over [{t_est[0]:.6f}, {t_est[-1]:.6f}] s{hint_gap}; "
        f"if the clocks differ, pass --t-offset (added to the estimate's stamps), "
        f"or loosen --t-max-diff if the rates differ"
    )
