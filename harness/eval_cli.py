"""`hsb eval GT EST`: score a trajectory file against ground truth, as evo_ape and evo_rpe do in one go.

Kept light on purpose: argparse and numpy only (no scipy, MuJoCo, GTSAM or plotting unless --plot),
so the whole process starts in about the time numpy takes to import.
Bad input: one line on stderr ("FILE:LINE: problem"), exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from harness.formats.errors import TrajectoryFileError
from harness.metrics.alignment import ALIGN_METHODS
from harness.metrics.errors import ScoringError
from harness.metrics.evaluate import EvalOptions, EvalResult, Poses, evaluate
from harness.metrics.trajectory import DEFAULT_KITTI_LENGTHS_M, STAT_KEYS

FORMATS = ("tum", "kitti", "euroc")
EXIT_BAD_INPUT = 2


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="hsb eval",
        description=(
            "Score an estimated trajectory (EST) against ground truth (GT): ATE and RPE as evo_ape / "
            "evo_rpe compute them (translation_part and angle_deg), drift, and KITTI segment errors. "
            "Poses are matched by nearest timestamp (evo's rule), or by index when a file has no times "
            "(KITTI). coverage = matched poses / GT poses."
        ),
        epilog="Exit codes: 0 scored, 2 bad input (one line on stderr naming file, line and problem).",
    )
    p.add_argument("gt", metavar="GT", help="ground-truth trajectory file")
    p.add_argument("est", metavar="EST", help="estimated trajectory file")
    p.add_argument("--format", choices=FORMATS, default="tum",
                   help="format of GT (default tum; euroc = EuRoC ground-truth csv; kitti = 12 numbers a line, no times)")
    p.add_argument("--est-format", choices=FORMATS, default=None,
                   help="format of EST (default: kitti if --format kitti, else tum)")
    p.add_argument("--align", choices=ALIGN_METHODS, default="se3",
                   help="alignment of EST onto GT before ATE/RPE: se3 (default here; evo's default is none), "
                        "sim3 (with scale, monocular), origin (first pose), posyaw (yaw + translation, z up: VIO), none")
    p.add_argument("--n-align", type=int, default=None, metavar="N",
                   help="align on the first N matched poses only (default: all)")
    p.add_argument("--t-max-diff", type=float, default=0.01, metavar="S",
                   help="largest time difference of matched poses, seconds (default 0.01, as evo)")
    p.add_argument("--t-offset", type=float, default=0.0, metavar="S",
                   help="seconds added to EST's timestamps before matching (default 0)")
    p.add_argument("--rpe-delta", type=float, default=1.0, metavar="D",
                   help="RPE pose-pair distance, in --rpe-unit (default 1)")
    p.add_argument("--rpe-unit", choices=("frames", "m"), default="frames",
                   help="unit of --rpe-delta: frames or metres of path (default frames, as evo)")
    p.add_argument("--rpe-all-pairs", action="store_true",
                   help="RPE over all pose pairs at the delta, not only consecutive ones")
    p.add_argument("--kitti-lengths", type=float, nargs="+", default=list(DEFAULT_KITTI_LENGTHS_M), metavar="L",
                   help="KITTI segment lengths, metres (default 2 4 8 16: indoor scale)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help="draw the top-down trajectories coloured by error, and error over time")
    p.add_argument("--save-aligned", metavar="FILE", default=None,
                   help="write the aligned, matched estimate (in EST's format)")
    return p


def load(path: str, fmt: str) -> tuple[Poses, bool]:
    """Read a trajectory file as Poses; the flag says whether it has real timestamps."""
    if fmt == "kitti":
        from harness.formats.kitti import read_kitti_matrices

        M = read_kitti_matrices(path)
        # KITTI matrices are used as written (not through quaternions), as evo does.
        return Poses(np.arange(len(M), dtype=np.float64), np.ascontiguousarray(M[:, :, :3]),
                     np.ascontiguousarray(M[:, :, 3])), False
    if fmt == "euroc":
        from harness.formats.euroc import read_euroc

        return Poses.from_trajectory(read_euroc(path)), True
    from harness.formats.tum import read_tum

    return Poses.from_trajectory(read_tum(path)), True


def _table(res: EvalResult, gt: str, est: str) -> str:
    s = res.summary()
    o = res.options
    lines = [
        f"GT  {gt} ({res.n_ref} poses)",
        f"EST {est} ({res.n_est} poses)",
        f"matched {res.matched} poses, coverage {res.coverage:.3f}; align {o.align}"
        + (f" on the first {o.n_align}" if o.n_align else "")
        + f", scale {res.similarity.scale:.6f}",
        "",
        f"{'':<16}" + "".join(f"{k:>11}" for k in STAT_KEYS),
    ]
    rows = [("ATE (m)", s["ate"]), ("ATE rot (deg)", s["ate_rot_deg"]),
            ("RPE trans (m)", s["rpe"]["trans"]), ("RPE rot (deg)", s["rpe"]["rot_deg"])]
    for name, st in rows:
        lines.append(f"{name:<16}" + "".join(f"{st[k]:>11.6f}" for k in STAT_KEYS))
    unit = "frames" if o.rpe_unit == "frames" else "m"
    lines.append(f"RPE: delta {s['rpe']['delta']} {unit}, {s['rpe']['pairs']} "
                 + ("pairs (all pairs)" if o.rpe_all_pairs else "consecutive pairs"))
    drift = f"{res.drift_pct:.3f} %" if res.drift_pct is not None else f"n/a (path under {o.drift_min_distance_m:g} m)"
    lines.append(f"drift (start-aligned max error / distance): {drift}")
    lengths = ", ".join(f"{L:g}" for L in o.kitti_lengths_m)
    if res.kitti_t_err_pct is None:
        lines.append(f"KITTI segments ({lengths} m): n/a (path shorter than every length)")
    else:
        lines.append(f"KITTI segments ({lengths} m): t_err {res.kitti_t_err_pct:.3f} %, "
                     f"r_err {res.kitti_r_err_deg_per_m:.4f} deg/m")
    return "\n".join(lines)


def save_aligned(path: str, res: EvalResult, fmt: str) -> None:
    """Write the aligned, matched estimate in fmt."""
    e = res.est_aligned
    if fmt == "kitti":
        from harness.formats.kitti import write_kitti_matrices

        write_kitti_matrices(path, np.concatenate([e.R, e.p[:, :, None]], axis=2))
        return
    from harness.metrics.so3 import matrix_to_quat_xyzw
    from harness.types import Trajectory

    traj = Trajectory(e.t, e.p, matrix_to_quat_xyzw(e.R))
    if fmt == "euroc":
        from harness.formats.euroc import write_euroc

        write_euroc(path, traj)
    else:
        from harness.formats.tum import write_tum

        write_tum(path, traj, header=f"aligned ({res.options.align}, scale {res.similarity.scale!r}) by hsb eval")


def run(args: argparse.Namespace) -> int:
    est_format = args.est_format or ("kitti" if args.format == "kitti" else "tum")
    if args.t_max_diff < 0:
        raise ScoringError(f"--t-max-diff must be >= 0 s, got {args.t_max_diff}")
    if args.n_align is not None and args.n_align < 1:
        raise ScoringError(f"--n-align must be a positive number of poses, got {args.n_align}")
    ref, ref_timed = load(args.gt, args.format)
    est, est_timed = load(args.est, est_format)
    opts = EvalOptions(
        align=args.align,
        n_align=args.n_align,
        t_max_diff_s=args.t_max_diff,
        t_offset_s=args.t_offset,
        by_index=not (ref_timed and est_timed),
        rpe_delta=args.rpe_delta,
        rpe_unit=args.rpe_unit,
        rpe_all_pairs=args.rpe_all_pairs,
        kitti_lengths_m=tuple(args.kitti_lengths),
    )
    try:
        res = evaluate(ref, est, opts)
    except ScoringError as e:
        raise ScoringError(f"{args.gt} vs {args.est}: {e}") from None
    if args.save_aligned:
        save_aligned(args.save_aligned, res, est_format)
    if args.plot:
        from harness.plots import plot_eval

        plot_eval(args.plot, res, title=f"{args.est} vs {args.gt}")
    if args.json:
        out = res.summary()
        out["gt"], out["est"] = args.gt, args.est
        print(json.dumps(out, indent=2))
    else:
        print(_table(res, args.gt, args.est))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of `hsb eval`; returns the exit code (0 ok, 2 bad input)."""
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except (TrajectoryFileError, ScoringError) as e:
        print(f"hsb eval: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as e:  # e.g. --save-aligned into a missing folder
        print(f"hsb eval: {e.filename}: {e.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
