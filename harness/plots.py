"""Plots of one evaluation; matplotlib is imported here only, so `hsb eval` without --plot never loads it."""

from __future__ import annotations

import os


def plot_eval(path: str | os.PathLike, res, title: str = "") -> None:
    """Write a PNG: top-down (x, y) trajectories, the estimate coloured by ATE (m); ATE and RPE over time.

    res: a harness.metrics.evaluate.EvalResult.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_xy, ax_t) = plt.subplots(1, 2, figsize=(12, 5))
    ref, est = res.ref.p, res.est_aligned.p
    ax_xy.plot(ref[:, 0], ref[:, 1], color="0.5", lw=1.0, label="ground truth")
    sc = ax_xy.scatter(est[:, 0], est[:, 1], c=res.ate_m, s=3, cmap="viridis", label=f"estimate ({res.options.align})")
    fig.colorbar(sc, ax=ax_xy, label="ATE (m)")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("y (m)")
    ax_xy.legend(loc="best")
    t0 = res.t[0]
    ax_t.plot(res.t - t0, res.ate_m, lw=1.0, label="ATE (m)")
    ax_t.plot(res.t[res.rpe_j] - t0, res.rpe_trans_m, lw=1.0,
              label=f"RPE trans (m), delta {res.options.rpe_delta:g} {res.options.rpe_unit}")
    ax_t.set_xlabel("t from start (s)")
    ax_t.set_ylabel("error (m)")
    ax_t.legend(loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
