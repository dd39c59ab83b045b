"""A SLAM system with one thing wrong, for the tests that show a broken system misses an ATE bound:
what it is told (alter_rig), what it is fed (alter_frame), or its answer inverted (how="inverted":
T_cam_world for T_world_cam). Subclasses override the two alter_ methods for their own faults."""

from __future__ import annotations

import numpy as np

from harness.types import Estimate, Trajectory
from slam.keyframe_slam import inv_T


class FaultySystem:
    def __init__(self, inner, how: str):
        self.inner, self.how = inner, how
        self.name, self.streams, self.oracle = inner.name, inner.streams, False

    def alter_rig(self, rig):
        return rig

    def alter_frame(self, f):
        return f

    def reset(self, rig):
        self.inner.reset(self.alter_rig(rig))

    def on_imu(self, s):
        self.inner.on_imu(s)

    def on_frame(self, f):
        e = self.inner.on_frame(self.alter_frame(f))
        return Estimate(inv_T(e.T_world_cam), e.status) if self.how == "inverted" else e

    def finish(self):
        traj = self.inner.finish()
        if self.how == "inverted":
            traj = Trajectory.from_matrices(traj.t, np.array([inv_T(T) for T in traj.matrices()]))
        return traj
