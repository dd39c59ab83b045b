"""TUM RGB-D trajectory files: one pose a line, `t tx ty tz qx qy qz qw` (seconds, metres, unit quaternion).

Lines starting with '#' are comments; blank lines are skipped; any whitespace separates columns.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from harness.formats.table import check_quaternions, check_times_increase, format_rows, read_table
from harness.types import Trajectory

TUM_COLUMNS = ("t", "tx", "ty", "tz", "qx", "qy", "qz", "qw")


def read_tum(path: str | os.PathLike) -> Trajectory:
    """Read a TUM file into a Trajectory (quaternions as in the file, x,y,z,w).

    Raises TrajectoryFileError (file, line, problem) for an empty file, a line without 8 columns,
    text in a number column, NaN or infinite values, a zero quaternion, or timestamps going backwards.
    """
    data, text = read_table(path, what="TUM", names=TUM_COLUMNS, ncols=8)
    check_quaternions(path, text, data[:, 4:8])
    check_times_increase(path, text, data[:, 0])
    return Trajectory(data[:, 0], data[:, 1:4], data[:, 4:8])


def write_tum(path: str | os.PathLike, traj: Trajectory, header: str | None = None) -> None:
    """Write a Trajectory as a TUM file (17 significant digits: it reads back bit for bit)."""
    data = np.column_stack([traj.t, traj.xyz, traj.quat_xyzw])
    head = "".join(f"# {h}\n" for h in header.splitlines()) if header else ""
    Path(path).write_text(head + format_rows(data))
