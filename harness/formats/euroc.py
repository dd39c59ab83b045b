"""EuRoC MAV ground truth csv (state_groundtruth_estimate0/data.csv).

Columns: timestamp in nanoseconds, p_RS_R x y z (metres), q_RS w x y z, then optional velocity and
bias columns (ignored). The header line starts with '#'. Estimates for EuRoC are usually TUM files.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from harness.formats.table import check_quaternions, check_times_increase, read_table
from harness.types import Trajectory

EUROC_COLUMNS = ("timestamp_ns", "p_x", "p_y", "p_z", "q_w", "q_x", "q_y", "q_z")


def read_euroc(path: str | os.PathLike) -> Trajectory:
    """Read an EuRoC ground-truth csv into a Trajectory (t seconds, quaternions reordered to x,y,z,w).

    Time is the nanosecond stamp as a float divided by 1e9, as evo reads it (float64 keeps about
    0.1 microseconds at EuRoC's 1.4e18 ns). Raises TrajectoryFileError for an empty file, fewer than 8
    columns, text, NaN or infinite values, a zero quaternion, or timestamps going backwards.
    """
    data, text = read_table(path, what="EuRoC csv", names=EUROC_COLUMNS, min_cols=8, delimiter=",")
    check_quaternions(path, text, data[:, 4:8], names="q_w q_x q_y q_z")
    t = data[:, 0] / 1e9
    check_times_increase(path, text, t)
    return Trajectory(t, data[:, 1:4], data[:, [5, 6, 7, 4]])


def write_euroc(path: str | os.PathLike, traj: Trajectory) -> None:
    """Write a Trajectory as an EuRoC csv (integer nanoseconds, position, w,x,y,z quaternion)."""
    ns = np.rint(traj.t * 1e9).astype(np.int64)
    q = traj.quat_xyzw
    lines = ["#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z []"]
    rows = np.column_stack([traj.xyz, q[:, [3, 0, 1, 2]]]).tolist()
    for k, row in enumerate(rows):
        lines.append(f"{ns[k]}," + ",".join("%.17g" % v for v in row))
    Path(path).write_text("\n".join(lines) + "\n")
