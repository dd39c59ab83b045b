"""Local bundle adjustment in GTSAM: the recent keyframes and the landmarks they see, with the older
keyframes that also see those landmarks held fixed.

Every observation with a right-image coordinate (real stereo, or the virtual one an RGB-D system makes
from depth) is a GenericStereoFactor3D, so depth enters as a factor; the others are monocular
projection factors. Both with a Huber kernel (the 95 % chi-square gate, ORB-SLAM's choice). The pixel
sigma is scale**octave; the disparity (u - u_right) has its own, much smaller sigma (`disparity_sigma_px`:
for RGB-D fx * b * the depth noise coefficient, constant in z), so the (u, u_right, v) covariance is
full: u_right's error is u's error plus the disparity's. Depth then weighs what the sensor gives rather
than what a 1 px right-image error would. Observations still over the gate after the solve are removed.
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

    def __init__(self, K: np.ndarray, baseline_m: float, scale: float, disparity_sigma_px: float,
                 levels: int = 8, iterations: int = 5):
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        self.K_stereo = gtsam.Cal3_S2Stereo(fx, fy, 0.0, cx, cy, baseline_m)
        self.K_mono = gtsam.Cal3_S2(fx, fy, 0.0, cx, cy)
        self.iterations = iterations
        huber = gtsam.noiseModel.mEstimator.Huber
        self.cov_stereo = []
        for o in range(levels):
            s2, d2 = scale ** (2 * o), disparity_sigma_px ** 2
            self.cov_stereo.append(np.array([[s2, s2, 0.0], [s2, s2 + d2, 0.0], [0.0, 0.0, s2]]))
        self.info_stereo = np.array([np.linalg.inv(c) for c in self.cov_stereo])
        self.noise_stereo = [gtsam.noiseModel.Robust.Create(huber.Create(np.sqrt(_CHI2_STEREO)),
                                                            gtsam.noiseModel.Gaussian.Covariance(c))
                             for c in self.cov_stereo]
        self.noise_mono = [gtsam.noiseModel.Robust.Create(huber.Create(np.sqrt(_CHI2_MONO)),
                                                          gtsam.noiseModel.Isotropic.Sigma(2, scale ** o))
                           for o in range(levels)]
        self.fixed_noise = gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)
        self.sigma2 = np.array([scale ** (2 * o) for o in range(levels)])

    def run(self, m: Map, window: list[int], n_fixed: int = 4, max_landmarks: int = 1500) -> dict:
        """Optimize keyframes `window` and their landmarks (seen at least twice); keyframe 0 and up to
        n_fixed other covisible keyframes stay fixed. Returns counts for the stats."""
        win = set(window)
        lms = m.landmarks_of(window)
        if len(lms) > max_landmarks:  # the most observed first: they tie the most keyframes together
            n_obs = np.fromiter((len(m.obs[j]) for j in lms), int, len(lms))
            lms = np.sort(lms[np.argsort(-n_obs, kind="stable")[:max_landmarks]])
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
            return {"landmarks": 0, "factors": 0}
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.iterations)
        result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
        for k in win - fixed:
            m.keyframes[k].T_world_cam = result.atPose3(X(k)).matrix()
        for lm in used:
            m.pos_world[lm] = result.atPoint3(L(lm))
        self._remove_outliers(m, links)
        return {"landmarks": len(used), "factors": len(links)}

    def _remove_outliers(self, m: Map, links: list[tuple[int, int, bool]]) -> None:
        """Drop the observations whose squared error over sigma**2 is over the gate at the solution."""
        lm = np.array([a for a, _, _ in links])
        kf = np.array([b for _, b, _ in links])
        fi = np.array([m.obs[a][b] for a, b, _ in links])
        T_cw = np.array([np.linalg.inv(m.keyframes[k].T_world_cam) for k in range(max(kf) + 1)])[kf]
        p = np.einsum("nij,nj->ni", T_cw[:, :3, :3], m.pos_world[lm]) + T_cw[:, :3, 3]
        z = np.maximum(p[:, 2], 1e-6)
        fx, fy, cx, cy, b = self.K_stereo.fx(), self.K_stereo.fy(), self.K_stereo.px(), self.K_stereo.py(), self.K_stereo.baseline()
        u, v = fx * p[:, 0] / z + cx, fy * p[:, 1] / z + cy
        uv = np.array([m.keyframes[k].feats.uv[f] for k, f in zip(kf, fi)])
        ur_meas = np.array([m.keyframes[k].u_right[f] for k, f in zip(kf, fi)])
        octave = np.array([m.keyframes[k].feats.octave[f] for k, f in zip(kf, fi)])
        stereo = np.isfinite(ur_meas)
        e = np.stack([u - uv[:, 0], u - fx * b / z - np.where(stereo, ur_meas, 0.0), v - uv[:, 1]], axis=1)
        e2_stereo = np.einsum("ni,nij,nj->n", e, self.info_stereo[octave], e)
        e2_mono = (e[:, 0] ** 2 + e[:, 2] ** 2) / self.sigma2[octave]
        bad = np.where(stereo, e2_stereo > _CHI2_STEREO, e2_mono > _CHI2_MONO) | (p[:, 2] <= 0)
        for a, k, f in zip(lm[bad], kf[bad], fi[bad]):
            del m.obs[a][k]
            m.keyframes[k].lm_ids[f] = -1
            if not m.obs[a]:
                m.alive[a] = False
