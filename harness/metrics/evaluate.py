"""One evaluation of an estimated trajectory against a reference: associate, align, score.

The same function serves `hsb eval` and the episode scorer (as evo's ape() serves its CLI and Python
callers). Arrays in, an EvalResult (numbers and per-pose series) out; no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from harness.metrics import alignment, trajectory
from harness.metrics.association import associate
from harness.metrics.errors import AssociationError
from harness.metrics.so3 import quat_xyzw_to_matrix

MIN_MATCHED = 3


@dataclass(frozen=True)
class Poses:
    """Timed poses T_world_cam as arrays: t (N,) s, R (N,3,3), p (N,3) m."""

    t: np.ndarray
    R: np.ndarray
    p: np.ndarray

    @staticmethod
    def from_trajectory(traj) -> "Poses":
        """From a harness.types.Trajectory (quaternions x,y,z,w; normalized here)."""
        return Poses(np.asarray(traj.t, float), quat_xyzw_to_matrix(traj.quat_xyzw), np.asarray(traj.xyz, float))

    def take(self, idx: np.ndarray) -> "Poses":
        return Poses(self.t[idx], self.R[idx], self.p[idx])

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class EvalOptions:
    """How to compare. Units: seconds for times, metres or frames for the RPE delta, metres for lengths.

    align: one of alignment.ALIGN_METHODS (se3 is the default here; evo's is none).
    n_align: align on the first n matched poses only (None: all).
    by_index: match pose k with pose k (KITTI files without times) instead of by timestamp.
    """

    align: str = "se3"
    n_align: int | None = None
    t_max_diff_s: float = 0.01
    t_offset_s: float = 0.0
    by_index: bool = False
    rpe_delta: float = 1.0
    rpe_unit: str = "frames"
    rpe_all_pairs: bool = False
    kitti_lengths_m: tuple[float, ...] = trajectory.DEFAULT_KITTI_LENGTHS_M
    drift_min_distance_m: float = 5.0


@dataclass
class EvalResult:
    """Everything one evaluation found; `summary()` is the JSON object `hsb eval --json` prints."""

    options: EvalOptions
    n_ref: int
    n_est: int
    i_ref: np.ndarray
    i_est: np.ndarray
    similarity: alignment.Similarity
    t: np.ndarray  # reference times of the matched poses, s
    ref: Poses  # matched reference poses
    est_aligned: Poses  # matched estimate poses after alignment (estimate's own times)
    ate_m: np.ndarray
    ate_rot_deg: np.ndarray
    rpe_i: np.ndarray
    rpe_j: np.ndarray
    rpe_trans_m: np.ndarray
    rpe_rot_deg: np.ndarray
    drift_pct: float | None
    kitti_t_err_pct: float | None
    kitti_r_err_deg_per_m: float | None
    extras: dict = field(default_factory=dict)

    @property
    def matched(self) -> int:
        return len(self.i_ref)

    @property
    def coverage(self) -> float:
        """Matched poses / reference poses (the reference has one pose per expected frame)."""
        return self.matched / self.n_ref

    def summary(self) -> dict:
        o = self.options
        return {
            "matched": self.matched,
            "ref_poses": self.n_ref,
            "est_poses": self.n_est,
            "coverage": self.coverage,
            "align": o.align,
            "n_align": o.n_align,
            "scale": float(self.similarity.scale),
            "ate": trajectory.statistics(self.ate_m),
            "ate_rot_deg": trajectory.statistics(self.ate_rot_deg),
            "rpe": {
                "trans": trajectory.statistics(self.rpe_trans_m),
                "rot_deg": trajectory.statistics(self.rpe_rot_deg),
                "delta": float(o.rpe_delta) if o.rpe_unit == "m" else int(o.rpe_delta),
                "unit": o.rpe_unit,
                "all_pairs": o.rpe_all_pairs,
                "pairs": int(len(self.rpe_i)),
            },
            "drift_pct": self.drift_pct,
            "kitti": {
                "t_err_pct": self.kitti_t_err_pct,
                "r_err_deg_per_m": self.kitti_r_err_deg_per_m,
                "lengths_m": [float(L) for L in o.kitti_lengths_m],
            },
            "t_max_diff_s": o.t_max_diff_s,
            "t_offset_s": o.t_offset_s,
        }


def match(ref: Poses, est: Poses, opts: EvalOptions) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i_ref, i_est) of matched poses: by time (evo's rule) or by index."""
    if opts.by_index:
        if len(ref) != len(est):
            raise AssociationError(
                f"poses without timestamps are matched by index, so the counts must be equal: "
                f"reference has {len(ref)} poses, estimate {len(est)} (give times files to match by time)"
            )
        k = np.arange(len(ref), dtype=np.intp)
        return k, k
    return associate(ref.t, est.t, opts.t_max_diff_s, opts.t_offset_s)


def evaluate(ref: Poses, est: Poses, opts: EvalOptions = EvalOptions()) -> EvalResult:
    """Associate, align (opts.align) and score est against ref; raises ScoringError subclasses.

    ATE, RPE and KITTI segment errors use the aligned estimate; drift uses the estimate aligned at its
    first matched pose ('origin', after scaling by the Sim3 scale when align is sim3), whatever
    opts.align says otherwise.
    """
    i_ref, i_est = match(ref, est, opts)
    if len(i_ref) < MIN_MATCHED:
        raise AssociationError(
            f"only {len(i_ref)} poses match (reference {len(ref)}, estimate {len(est)}); at least "
            f"{MIN_MATCHED} are needed: check --t-offset and --t-max-diff"
        )
    r, e = ref.take(i_ref), est.take(i_est)
    sim = alignment.fit(opts.align, r.R, r.p, e.R, e.p, opts.n_align)
    R_al, p_al = sim.apply(e.R, e.p)
    ate = trajectory.ape_translation(r.p, p_al)
    ate_rot = trajectory.ape_rotation_deg(r.R, R_al)
    pi, pj = trajectory.rpe_pairs(p_al, opts.rpe_delta, opts.rpe_unit, opts.rpe_all_pairs)
    rpe_t, rpe_r = trajectory.relative_errors(r.R, r.p, R_al, p_al, pi, pj)
    # drift: rigid alignment at the first pose; a Sim3 run keeps the fitted scale (else meaningless)
    p_scaled = e.p * sim.scale
    start = alignment.origin(r.R[0], r.p[0], e.R[0], p_scaled[0])
    _, p_start = start.apply(e.R, p_scaled)
    drift = trajectory.drift_pct(r.p, p_start, opts.drift_min_distance_m)
    kt, kr = trajectory.kitti_segment_errors(r.R, r.p, R_al, p_al, opts.kitti_lengths_m)
    return EvalResult(
        options=opts,
        n_ref=len(ref),
        n_est=len(est),
        i_ref=i_ref,
        i_est=i_est,
        similarity=sim,
        t=r.t,
        ref=r,
        est_aligned=Poses(e.t, R_al, p_al),
        ate_m=ate,
        ate_rot_deg=ate_rot,
        rpe_i=pi,
        rpe_j=pj,
        rpe_trans_m=rpe_t,
        rpe_rot_deg=rpe_r,
        drift_pct=drift,
        kitti_t_err_pct=kt,
        kitti_r_err_deg_per_m=kr,
    )
