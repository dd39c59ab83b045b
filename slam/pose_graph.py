"""Pose-graph optimization over keyframes in GTSAM after a loop closure.

Odometry edges join consecutive keyframes and strongly covisible pairs (their current relative poses,
Gaussian); loop edges carry the verified relative pose with a Cauchy kernel (FACTS.md: Cauchy held
against gross loop outliers where Huber failed). Keyframe 0 is fixed: it defines the world frame.
"""

from __future__ import annotations

import gtsam
import numpy as np

# sigmas of an edge, rotation (rad) then translation (m): GTSAM's Pose3 order
_ODOM_SIGMAS = np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02])
_LOOP_SIGMAS = np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02])
LOOP_SIGMAS = _LOOP_SIGMAS  # public: a global BA weighs the loop edges the same


def optimize_pose_graph(T_world_kf: list[np.ndarray], odom_edges: list[tuple[int, int]],
                        loop_edges: list[tuple[int, int, np.ndarray]], iterations: int = 20,
                        T_init: list[np.ndarray] | None = None) -> list[np.ndarray]:
    """New T_world_kf (4x4 each). odom_edges (i, j): keep the current T_i^-1 T_j; loop_edges (i, j, T_i_j);
    T_init: where the optimization starts (default T_world_kf)."""
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k, T in enumerate(T_world_kf if T_init is None else T_init):
        values.insert(k, gtsam.Pose3(T))
    graph.add(gtsam.PriorFactorPose3(0, gtsam.Pose3(T_world_kf[0]), gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)))
    odom = gtsam.noiseModel.Diagonal.Sigmas(_ODOM_SIGMAS)
    loop = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(1.0),
                                          gtsam.noiseModel.Diagonal.Sigmas(_LOOP_SIGMAS))
    for i, j in odom_edges:
        graph.add(gtsam.BetweenFactorPose3(i, j, gtsam.Pose3(np.linalg.inv(T_world_kf[i]) @ T_world_kf[j]), odom))
    for i, j, T_ij in loop_edges:
        graph.add(gtsam.BetweenFactorPose3(i, j, gtsam.Pose3(T_ij), loop))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(iterations)
    result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    return [result.atPose3(k).matrix() for k in range(len(T_world_kf))]
