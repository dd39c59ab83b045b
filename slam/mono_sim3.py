"""The scale-aware pose graph of `mono`: keyframes as similarity transforms (Sim3) in GTSAM.

A monocular map drifts in scale as well as in pose, so a loop closure must correct scale: an SE3 pose
graph can only bend the path and leaves each segment's scale as it was (tests/test_slam_mono.py
measures both on one drifting loop). GTSAM 4.3 binds `Similarity3` with `BetweenFactorSimilarity3`,
so the graph is ORB-SLAM's essential-graph form: one Sim3 node per keyframe, edges between consecutive
and strongly covisible keyframes at their current relative pose, loop edges at their measured Sim3,
keyframe 0 fixed.

Convention here: a Sim3 is a 4x4 matrix S = [s R, t; 0, 1] acting as p' = s R p + t (scale s > 0).
GTSAM's own matrix is [R, t/s; 0, 1/s] (p' = s (R p + t/s)); the two helpers below convert.
"""

from __future__ import annotations

import gtsam
import numpy as np

# sigmas of an edge in GTSAM's Sim3 tangent order: rotation (rad), translation (map units), log-scale
_EDGE_SIGMAS = np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02, 0.01])
_LOOP_SIGMAS = np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02, 0.01])


def sim3(R: np.ndarray, t: np.ndarray, s: float) -> np.ndarray:
    """S = [s R, t; 0, 1] (4x4)."""
    S = np.eye(4)
    S[:3, :3], S[:3, 3] = s * R, t
    return S


def sim3_scale(S: np.ndarray) -> float:
    """The scale s of S = [s R, t; 0, 1]."""
    return float(np.cbrt(np.linalg.det(S[:3, :3])))


def sim3_inv(S: np.ndarray) -> np.ndarray:
    s = sim3_scale(S)
    R = S[:3, :3] / s
    return sim3(R.T, -R.T @ S[:3, 3] / s, 1.0 / s)


def to_gtsam(S: np.ndarray) -> gtsam.Similarity3:
    s = sim3_scale(S)
    return gtsam.Similarity3(gtsam.Rot3.ClosestTo(S[:3, :3] / s), S[:3, 3] / s, s)


def from_gtsam(S: gtsam.Similarity3) -> np.ndarray:
    return S.scale() * S.matrix()


def optimize_sim3_graph(T_world_kf: list[np.ndarray], edges: list[tuple[int, int]],
                        loops: list[tuple[int, int, np.ndarray]], weak_edges: list[tuple[int, int]] = (),
                        iterations: int = 50) -> list[np.ndarray]:
    """Sim3 of every keyframe after the loop closure: new S_world_kf (4x4, [s R, t; 0, 1]) from the
    current rigid T_world_kf (scale 1). edges (i, j) keep the current T_i^-1 T_j; loops (i, j, S_i_j)
    are measured similarities (kf j's map units expressed in kf i's). weak_edges (i, j): as edges with
    100x the sigmas (a map restarted at a held pose: its place and unit are guesses).

    The loop edges are Gaussian, not Cauchy as in the SE3 graph (slam.pose_graph): a scale drift puts
    the loop's error at tens of sigmas, where Cauchy(1) takes it for an outlier and down-weights it
    away (measured in tests/test_slam_mono.py: a 1.22x drift between the halves of a loop stayed
    1.21x with Cauchy, 1.001x without, even with the loop's neighbourhood moved first as ORB-SLAM
    does). Aliased places are rejected before this, by keyframe_slam's odometry-consistency check."""
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k, T in enumerate(T_world_kf):
        values.insert(k, to_gtsam(T))
    graph.add(gtsam.PriorFactorSimilarity3(0, to_gtsam(T_world_kf[0]), gtsam.noiseModel.Isotropic.Sigma(7, 1e-6)))
    edge = gtsam.noiseModel.Diagonal.Sigmas(_EDGE_SIGMAS)
    loop = gtsam.noiseModel.Diagonal.Sigmas(_LOOP_SIGMAS)
    for i, j in edges:
        graph.add(gtsam.BetweenFactorSimilarity3(i, j, to_gtsam(np.linalg.inv(T_world_kf[i]) @ T_world_kf[j]), edge))
    weak = gtsam.noiseModel.Diagonal.Sigmas(100 * _EDGE_SIGMAS)
    for i, j in weak_edges:
        graph.add(gtsam.BetweenFactorSimilarity3(i, j, to_gtsam(np.linalg.inv(T_world_kf[i]) @ T_world_kf[j]), weak))
    for i, j, S_ij in loops:
        graph.add(gtsam.BetweenFactorSimilarity3(i, j, to_gtsam(S_ij), loop))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(iterations)
    result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    return [from_gtsam(result.atSimilarity3(k)) for k in range(len(T_world_kf))]
