"""Trajectory file formats: TUM, KITTI, EuRoC readers and writers; TrajectoryFileError names file and line."""
