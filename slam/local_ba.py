"""Local bundle adjustment in GTSAM: the recent keyframes and the landmarks they see, with the older
keyframes that also see those landmarks held fixed.

Every observation with a right-image coordinate (real stereo, or the virtual one an RGB-D system makes
from depth) is a GenericStereoFactor3D, so depth enters as a factor; the others are monocular
projection factors. Both with a Huber kernel (the 95 % chi-square gate, ORB-SLAM's choice). The pixel
sigma is scale**octave; the disparity (u - u_right) has its own, much smaller sigma (`disparity_sigma_px`:
for RGB-D fx * b * the depth noise coefficient, constant in z), so the (u, u_right, v) covariance is
full: u_right's error is u's error plus the disparity's. Depth then weighs what the sensor gives rather
than what a 1 px right-image error would. Observations still over the gate after the solve are removed.

A run is three steps so that the solve can run in a worker thread: snapshot() copies what it reads out of
the map, solve() touches nothing shared, apply() writes the answer back where the caller decides.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gtsam
import numpy as np

from slam.map import Map

_CHI2_STEREO = 7.815  # 95 % gate, 3 dof
_CHI2_MONO = 5.991  # 95 % gate, 2 dof


def X(k: int) -> int:
    return gtsam.symbol("x", k)


def L(j: int) -> int:
    return gtsam.symbol("l", j)


@dataclass(frozen=True)
class BAProblem:
    """A copy of what one local BA reads: keyframe poses T_world_cam (fixed and free ids), landmark ids
    and world positions (m), and per observation (landmark, keyframe, feature index) with its
    measurement (u, v, u_right or NaN, octave)."""

    poses: dict
    fixed: frozenset
    free: frozenset
    landmarks: np.ndarray
    p_world: np.ndarray
    obs: np.ndarray
    meas: np.ndarray
    # relative-pose factors (i, j, T_i_j 4x4, sigmas rotation then translation) with a Cauchy kernel:
    # the loop closures, in a global BA
    between: tuple = ()
    # more factors a subclass adds (vio's IMU terms): an object with add(graph, values, pose_key) and
    # read(result) -> its part of the answer (BAResult.extra)
    extra: object | None = None


@dataclass(frozen=True)
class BAResult:
    """A solve's answer: new T_world_cam of the free keyframes, new landmark positions, the observations
    (landmark, keyframe, feature index) over the gate, and the worker's CPU seconds."""

    poses: dict
    landmarks: np.ndarray
    p_world: np.ndarray
    bad_obs: np.ndarray
    n_factors: int
    cpu_s: float
    extra: object | None = None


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
        """snapshot, solve and apply in one go (the synchronous form)."""
        return self.apply(m, self.solve(self.snapshot(m, window, n_fixed, max_landmarks)))

    def snapshot(self, m: Map, window: list[int], n_fixed: int = 4, max_landmarks: int = 1500) -> BAProblem:
        """What a solve of keyframes `window` and their landmarks (seen at least twice) needs, copied out
        of the map so that solve() may run in another thread while the map goes on changing; keyframe 0
        and up to n_fixed other covisible keyframes stay fixed."""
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
        rows = []  # (landmark, keyframe, feature index) per observation of a landmark seen twice
        for lm in lms:
            obs = [(k, fi) for k, fi in m.obs[lm].items() if k in kfs]
            if len(obs) >= 2:
                rows += [(int(lm), k, fi) for k, fi in obs]
        obs_arr = np.array(rows, int).reshape(-1, 3)
        meas = np.array([(*m.keyframes[k].feats.uv[fi], m.keyframes[k].u_right[fi], m.keyframes[k].feats.octave[fi])
                         for _, k, fi in rows], float).reshape(-1, 4)
        used = np.unique(obs_arr[:, 0])
        return BAProblem(poses={k: m.keyframes[k].T_world_cam.copy() for k in sorted(kfs)},
                         fixed=frozenset(fixed), free=frozenset(win - fixed), landmarks=used,
                         p_world=m.pos_world[used].copy(), obs=obs_arr, meas=meas)

    def solve(self, pb: BAProblem) -> BAResult:
        """Optimize a snapshot in GTSAM (no map access: safe in a worker thread). LM one iteration at a
        time so that the GIL, which GTSAM holds while it computes, is let go between iterations."""
        t0 = time.thread_time()
        if len(pb.landmarks) == 0:
            return BAResult({}, np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3), int), 0, time.thread_time() - t0)
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        for k, T in pb.poses.items():
            pose = gtsam.Pose3(T)
            values.insert(X(k), pose)
            if k in pb.fixed:
                graph.add(gtsam.PriorFactorPose3(X(k), pose, self.fixed_noise))
        for lm, p in zip(pb.landmarks, pb.p_world):
            values.insert(L(int(lm)), gtsam.Point3(*p))
        for i, j, T_ij, sigmas, *robust in pb.between:
            if i in pb.poses and j in pb.poses:
                noise = gtsam.noiseModel.Diagonal.Sigmas(np.asarray(sigmas, float))
                if not robust or robust[0]:
                    noise = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(1.0), noise)
                graph.add(gtsam.BetweenFactorPose3(X(int(i)), X(int(j)), gtsam.Pose3(T_ij), noise))
        for (lm, k, _), (u, v, ur, o) in zip(pb.obs, pb.meas):
            o = int(o)
            if np.isfinite(ur):
                graph.add(gtsam.GenericStereoFactor3D(gtsam.StereoPoint2(u, ur, v), self.noise_stereo[o],
                                                      X(int(k)), L(int(lm)), self.K_stereo))
            else:
                graph.add(gtsam.GenericProjectionFactorCal3_S2(gtsam.Point2(u, v), self.noise_mono[o],
                                                               X(int(k)), L(int(lm)), self.K_mono))
        if pb.extra is not None:
            pb.extra.add(graph, values, X)
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(self.iterations)
        opt = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        err = opt.error()
        for _ in range(self.iterations):
            opt.iterate()
            new = opt.error()
            if err - new <= 1e-5 * err:  # GTSAM's own relative-decrease stop
                break
            err = new
        result = opt.values()
        poses = {k: result.atPose3(X(k)).matrix() for k in sorted(pb.free)}
        pts = np.array([result.atPoint3(L(int(lm))) for lm in pb.landmarks]).reshape(-1, 3)
        T_all = {**pb.poses, **poses}
        bad = self._outliers(pb, T_all, dict(zip(pb.landmarks.tolist(), pts)))
        extra = pb.extra.read(result) if pb.extra is not None else None
        return BAResult(poses, pb.landmarks, pts, pb.obs[bad], len(pb.obs), time.thread_time() - t0, extra)

    def apply(self, m: Map, res: BAResult) -> dict:
        """Write a solve's poses and points into the map and drop its outlier observations (those
        still there). Returns counts for the stats."""
        for k, T in res.poses.items():
            m.keyframes[k].T_world_cam = T
        if len(res.landmarks):
            m.pos_world[res.landmarks] = res.p_world
        for a, k, f in res.bad_obs:
            if m.obs[a].get(k) == f:
                del m.obs[a][k]
                m.keyframes[k].lm_ids[f] = -1
                if not m.obs[a]:
                    m.alive[a] = False
        return {"landmarks": len(res.landmarks), "factors": res.n_factors}

    def _outliers(self, pb: BAProblem, T_world: dict, p_of: dict) -> np.ndarray:
        """Mask of the observations whose squared error over sigma**2 is over the gate at the solution."""
        lm, kf = pb.obs[:, 0], pb.obs[:, 1]
        T_cw = np.array([np.linalg.inv(T_world[int(k)]) for k in kf])
        pw = np.array([p_of[int(a)] for a in lm])
        p = np.einsum("nij,nj->ni", T_cw[:, :3, :3], pw) + T_cw[:, :3, 3]
        z = np.maximum(p[:, 2], 1e-6)
        fx, fy, cx, cy, b = self.K_stereo.fx(), self.K_stereo.fy(), self.K_stereo.px(), self.K_stereo.py(), self.K_stereo.baseline()
        u, v = fx * p[:, 0] / z + cx, fy * p[:, 1] / z + cy
        uv, ur_meas, octave = pb.meas[:, :2], pb.meas[:, 2], pb.meas[:, 3].astype(int)
        stereo = np.isfinite(ur_meas)
        e = np.stack([u - uv[:, 0], u - fx * b / z - np.where(stereo, ur_meas, 0.0), v - uv[:, 1]], axis=1)
        e2_stereo = np.einsum("ni,nij,nj->n", e, self.info_stereo[octave], e)
        e2_mono = (e[:, 0] ** 2 + e[:, 2] ** 2) / self.sigma2[octave]
        return np.where(stereo, e2_stereo > _CHI2_STEREO, e2_mono > _CHI2_MONO) | (p[:, 2] <= 0)
