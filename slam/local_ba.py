"""Local bundle adjustment in GTSAM: the recent keyframes and the landmarks they see, with the older
keyframes that also see those landmarks held fixed.

Every observation with a right-image coordinate (real stereo, or the virtual one an RGB-D system makes
from depth) is a GenericStereoFactor3D, so depth enters as a factor; the others are monocular
projection factors. Both with a Huber kernel (the 95 % chi-square gate, ORB-SLAM's choice) and a sigma
of scale**octave pixels. Observations still over the gate after the solve are removed from the map.
"""

from __future__ import annotations

import gtsam
import numpy as np

from slam.map import Map

_CHI2_STEREO = 7.815  # 95 % gate, 3 dof
_CHI2_MONO = 5.991  # 95 % gate, 2 dof


def X(k: int) -> int:
    return gtsam.symbol("x", k)


def L(j: int) -> int:
    return gtsam.symbol("l", j)


class LocalBA:
    """Calibration and noise models built once; run() optimizes a window of the map in place."""

    def __init__(self, K: np.ndarray, baseline_m: float, scale: float, levels: int = 8, iterations: int = 5):
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        self.K_stereo = gtsam.Cal3_S2Stereo(fx, fy, 0.0, cx, cy, baseline_m)
        self.K_mono = gtsam.Cal3_S2(fx, fy, 0.0, cx, cy)
        self.iterations = iterations
        huber = gtsam.noiseModel.mEstimator.Huber
        self.noise_stereo = [gtsam.noiseModel.Robust.Create(huber.Create(np.sqrt(_CHI2_STEREO)),
                                                            gtsam.noiseModel.Isotropic.Sigma(3, scale ** o))
                             for o in range(levels)]
        self.noise_mono = [gtsam.noiseModel.Robust.Create(huber.Create(np.sqrt(_CHI2_MONO)),
                                                          gtsam.noiseModel.Isotropic.Sigma(2, scale ** o))
                           for o in range(levels)]
        self.fixed_noise = gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)
        self.sigma2 = np.array([scale ** (2 * o) for o in range(levels)])

    def run(self, m: Map, window: list[int], n_fixed: int = 6) -> dict:
        """Optimize keyframes `window` and their landmarks (seen at least twice); keyframe 0 and up to
        n_fixed other covisible keyframes stay fixed. Returns counts for the stats."""
        win = set(window)
        lms = m.landmarks_of(window)
        shared: dict[int, int] = {}
        for lm in lms:
            for k in m.obs[lm]:
                if k not in win:
                    shared[k] = shared.get(k, 0) + 1
        fixed = {k for k, _ in sorted(shared.items(), key=lambda kv: (-kv[1], kv[0]))[:n_fixed]}
        if 0 in win:
            fixed.add(0)
        elif not fixed:
            fixed.add(min(win))
        kfs = win | fixed
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        for k in sorted(kfs):
            pose = gtsam.Pose3(m.keyframes[k].T_world_cam)
            values.insert(X(k), pose)
            if k in fixed:
                graph.add(gtsam.PriorFactorPose3(X(k), pose, self.fixed_noise))
        links: list[tuple[int, int, bool]] = []  # (landmark, keyframe, stereo) per factor
        used = []
        for lm in lms:
            obs = [(k, fi) for k, fi in m.obs[lm].items() if k in kfs]
            if len(obs) < 2:
                continue
            lm = int(lm)
            used.append(lm)
            values.insert(L(lm), gtsam.Point3(*m.pos_world[lm]))
            for k, fi in obs:
                kf = m.keyframes[k]
                u, v = kf.feats.uv[fi]
                o = int(kf.feats.octave[fi])
                ur = kf.u_right[fi]
                if np.isfinite(ur):
                    graph.add(gtsam.GenericStereoFactor3D(gtsam.StereoPoint2(u, ur, v), self.noise_stereo[o],
                                                          X(k), L(lm), self.K_stereo))
                    links.append((lm, k, True))
                else:
                    graph.add(gtsam.GenericProjectionFactorCal3_S2(gtsam.Point2(u, v), self.noise_mono[o],
                                                                   X(k), L(lm), self.K_mono))
                    links.append((lm, k, False))
        if not used:
            return {"landmarks": 0, "factors": 0, "removed": 0}
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.iterations)
        result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
        for k in win - fixed:
            m.keyframes[k].T_world_cam = result.atPose3(X(k)).matrix()
        for lm in used:
            m.pos_world[lm] = result.atPoint3(L(lm))
        # observations over the gate: whitened squared error of the factor without its kernel
        removed = 0
        first_obs_factor = len(fixed)
        for i, (lm, k, stereo) in enumerate(links):
            f = graph.at(first_obs_factor + i)
            e2 = float(np.sum(f.unwhitenedError(result) ** 2)) / self.sigma2[
                int(m.keyframes[k].feats.octave[m.obs[lm][k]])] if k in m.obs[lm] else 0.0
            if e2 > (_CHI2_STEREO if stereo else _CHI2_MONO) and k in m.obs[lm]:
                fi = m.obs[lm].pop(k)
                m.keyframes[k].lm_ids[fi] = -1
                removed += 1
                if not m.obs[lm]:
                    m.alive[lm] = False
        return {"landmarks": len(used), "factors": len(links), "removed": removed}
