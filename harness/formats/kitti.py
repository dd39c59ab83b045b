"""KITTI odometry pose files: one pose a line, the first 3 rows of T_world_cam, 12 numbers row-major.

KITTI files carry no time: an optional times file (one time in seconds a line, as KITTI's times.txt)
gives it. Without one, poses are matched by index. '#' comments and blank lines are skipped.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from harness.formats.errors import TrajectoryFileError
from harness.formats.table import check_times_increase, format_rows, line_of_row, read_table
from harness.metrics.so3 import matrix_to_quat_xyzw
from harness.types import Trajectory

KITTI_COLUMNS = ("r11", "r12", "r13", "tx", "r21", "r22", "r23", "ty", "r31", "r32", "r33", "tz")

# How far a 3x3 block may be from a rotation (max |R^T R - I|, det) and still count as one:
# files written with 6 significant digits are about 1e-6 off.
_ROTATION_TOL = 1e-3


def read_kitti_matrices(path: str | os.PathLike) -> np.ndarray:
    """Read a KITTI pose file as (N,3,4) [R | t] matrices, exactly as written.

    Raises TrajectoryFileError for an empty file, a line without 12 numbers, text, NaN or infinite
    values, or a 3x3 block that is not a rotation (zero, scaled or reflected).
    """
    data, text = read_table(path, what="KITTI", names=KITTI_COLUMNS, ncols=12)
    M = data.reshape(-1, 3, 4)
    R = M[:, :, :3]
    ortho = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.nonzero((ortho > _ROTATION_TOL) | (det < 0))[0]
    if len(bad):
        k = int(bad[0])
        raise TrajectoryFileError(
            path, line_of_row(text, k),
            f"the 3x3 block is not a rotation (max |R^T R - I| = {ortho[k]:.3g}, det = {det[k]:.3g})",
        )
    return M


def read_kitti_times(path: str | os.PathLike, n_poses: int | None = None) -> np.ndarray:
    """Read a KITTI times file (one time in seconds a line); check it has n_poses lines if given."""
    data, text = read_table(path, what="KITTI times", names=("t",), ncols=1)
    t = data[:, 0]
    check_times_increase(path, text, t)
    if n_poses is not None and len(t) != n_poses:
        raise TrajectoryFileError(path, None, f"{len(t)} times for {n_poses} poses: the counts must be equal")
    return t


def read_kitti(path: str | os.PathLike, times_path: str | os.PathLike | None = None) -> Trajectory:
    """Read a KITTI pose file into a Trajectory; t from times_path, or the frame index (0, 1, 2 ...)."""
    M = read_kitti_matrices(path)
    t = read_kitti_times(times_path, len(M)) if times_path is not None else np.arange(len(M), dtype=np.float64)
    return Trajectory(t, M[:, :, 3].copy(), matrix_to_quat_xyzw(M[:, :, :3]))


def write_kitti_matrices(path: str | os.PathLike, M: np.ndarray) -> None:
    """Write (N,3,4) or (N,4,4) pose matrices as a KITTI file (17 significant digits)."""
    M = np.asarray(M, dtype=np.float64)
    Path(path).write_text(format_rows(M[:, :3, :4].reshape(len(M), 12)))


def write_kitti(path: str | os.PathLike, traj: Trajectory, times_path: str | os.PathLike | None = None) -> None:
    """Write a Trajectory as a KITTI file, and its times as a times file if times_path is given."""
    from harness.metrics.so3 import quat_xyzw_to_matrix

    M = np.concatenate([quat_xyzw_to_matrix(traj.quat_xyzw), traj.xyz[:, :, None]], axis=2)
    write_kitti_matrices(path, M)
    if times_path is not None:
        Path(times_path).write_text(format_rows(traj.t[:, None]))
