"""`mono`: the keyframe SLAM of slam.keyframe_slam on the left camera alone, scored after Sim3 alignment
(harness/metrics/episode.py: a system that takes the left camera only has no metric scale).

What differs from `rgbd` / `stereo` (tracking against the local map, keyframes, local BA, place
recognition and relocalization are theirs, unchanged):
- Initialization (slam.mono_init): the first frame with enough features is the reference; each next
  frame is matched to it in a pixel window and the pair's motion is found by homography-vs-essential
  model selection, accepted only with enough well-triangulated points and parallax. Until then every
  frame is answered `lost` at the reference pose. The map's unit is set by the first pair: the median
  depth of its points is `init_median_depth` (a room's typical depth in metres, so that the walking
  thresholds of keyframe_slam, in map units, keep their meaning).
- New landmarks: at a keyframe, features without a landmark are matched along epipolar lines with the
  unmatched features of its most covisible keyframes, the widest baselines first and none under
  `triangulate_min_baseline` x that keyframe's median depth, and triangulated (ray angle >=
  `min_parallax_deg`, in front of both, within the reprojection gate); each gets both observations, so
  local BA (GTSAM projection factors: no depth) can use it at once. A pair whose baseline barely
  clears the parallax gate keeps the points whose noise made them pass, which are too near: with
  keyframes 1-2 frames apart on apartment s1 (frames 160-180) the map shrank 4x in 15 frames.
  A landmark that fewer than `cull_min_obs` keyframes observe once 3 newer keyframes exist is erased
  (ORB-SLAM's culling of monocular points): a pair that no later keyframe tracks again was most
  likely a wrong match along the epipolar line, and such matches are biased near by the parallax gate.
  Measured on warehouse s1 (scenes 0.3.0), the Sim3 scale (m per map unit) of 90-frame windows of the
  online trajectory against the truth, first window -> last: version 2 (baseline >= 0.02 x depth,
  no such culling) 2.86 -> 10.9 with a step at every turn (new points' depth 40 % short of the pose
  chain's unit at frame 59, where pairs of B/D 0.025 were used); baseline >= 0.05 x depth 2.52 ->
  7.1; with the culling too 2.59 -> 4.31 (final ATE 1.859 -> 1.606 m); culling alone 2.52 -> 6.91;
  baseline 0.08 + culling 5.3 (first window) -> 8.0.
- Loop closure with scale: keyframe_slam verifies a loop (PnP, then the candidate's local map) and
  checks it against the odometry; here the closure (_close_loop_edge) measures the scale between the
  keyframe's map units and the old map's (the median ratio of the depths of the features that see a
  landmark in both, matched again at the loop pose), and the keyframes are corrected by a Sim3 pose
  graph (slam.mono_sim3); landmarks move with their first keyframe's similarity and every frame's
  offset from its keyframe is rescaled with it. A loop whose scale is off by more than
  `loop_max_scale` (`merge_max_scale` for a merge), or whose graph comes back degenerate, is not applied.
- Map merging: a loop candidate from before a restart cannot pass the odometry check (the restarted
  map began at a held pose, in a guessed unit), so it is accepted on the geometry alone with
  `merge_min_inliers` and closed the same way (ORB-SLAM Atlas's place recognition + Sim3 merge). The
  link of a restart's first keyframe, and of the first keyframe after a relocalization by place
  recognition, to the keyframe before is weak in the Sim3 graph.
- While lost (version 4) it turns with the rotation that the features matched to the previous frame
  give (rotation only: a turn on the spot or onto a new view leaves nothing to triangulate; no gyro)
  and moves with its last tracked frames' translation per frame, decaying by `lost_decay` a frame
  (matches searched within `lost_window_px` of where the last rotation puts the previous frame's
  features); each lost frame tries the local map at that pose, then the whole map by place
  recognition. (A search of the local map in that 60 px window, at the carried pose and at the last
  tracked one, relocalized no frame on office s1, apartment s1 and warehouse s3: deleted.) Measured
  on office s1 (frames 34-82 lost in a turn of 79 deg): the rotation since frame 22 is 2.1 deg off
  the truth at frame 82, where version 3's held pose is off by the whole turn; on warehouse s3 the
  map restarted after a loss in a turn lies 6.3 deg from the rest (version 3: 139.6 deg), final ATE
  1.577 -> 0.427 m. After `reinit_after_s` without a relocalization it initializes again from two
  views at least `init_min_frames` apart, at the pose carried to the reference frame, with the unit of
  the old map (the median depth of its last keyframe's landmarks), joined to it by a weak chain edge. finish() places the frames lost between two posed ones on the straight line
  between those (`bridge_lost`).
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from harness.types import Frame, RigInfo, TrackingStatus, Trajectory
from slam.frontend import Features, closest_per_train, match_in_window
from slam.keyframe_slam import KeyframeSlam, inv_T
from slam.map import Keyframe
from slam.mono_init import (_CHI2_1DOF, _CHI2_2DOF, check_points, epipolar_mask, initialize_two_view,
                            rotation_between, triangulate)
from slam.mono_sim3 import optimize_sim3_graph, sim3_inv, sim3_scale
from slam.pnp import draw_seed

# keyframe_slam's defaults that mean something else without metric depth (see each comment)
_MONO_DEFAULTS = {
    "max_depth_m": 20.0,  # triangulated points, gated by parallax, not by a sensor's range
    "reinit_after_s": 2.0,  # a two-view restart is costlier than relocalization: give it longer
    # triangulated landmarks are fewer than depth gives (about 110 tracked of 1000 features): on
    # apartment s1 frames 380-560 (a turn past plain walls) 20 held 8 frames longer than 30 (0.35 vs 0.44 m)
    "min_tracked": 20,
    # a loop pose whose inliers fix its rotation to worse than this (std, deg) is refused: measured on
    # session 10's rows (apartment and office s1-s3, 106 accepted loops, 15 of them > 5 deg or
    # > 0.3 m off the truth at the local scale) 0.2 refuses 10 wrong and 9 right ones, 0.3 5 and 1; on
    # apartment s1 (version 4 otherwise) 0.2 took the wrong ones from 6 to 2 of 35 and 33 accepted
    # (the bench's global-scale count 12 -> 6), final ATE 2.166 -> 2.173 m; 0.3 refused none there
    "loop_max_sigma_deg": 0.2,
}


class MonoSlam(KeyframeSlam):
    name = "mono"
    streams: frozenset[str] = frozenset({"left"})
    version = "4"
    map_defaults = _MONO_DEFAULTS

    def __init__(self, init_median_depth: float = 2.5, init_window_px: float = 80.0, init_max_age_s: float = 1.0,
                 init_min_points: int = 100, init_min_parallax_deg: float = 1.0, min_parallax_deg: float = 1.0,
                 triangulate_kfs: int = 20, triangulate_max_hamming: int = 50,
                 triangulate_min_baseline: float = 0.05, init_min_frames: int = 4,
                 merge_min_inliers: int = 100, bridge_lost: bool = True, weak_reloc_links: bool = True,
                 loop_max_scale: float = 3.0, merge_max_scale: float = 10.0, loop_scale_min_pairs: int = 20,
                 cull_min_obs: int = 3, lost_decay: float = 0.9, lost_window_px: float = 60.0, **options):
        super().__init__(**{**self.map_defaults, **options})
        self.options.update(init_median_depth=init_median_depth, init_window_px=init_window_px,
                            init_max_age_s=init_max_age_s, init_min_points=init_min_points,
                            init_min_parallax_deg=init_min_parallax_deg, min_parallax_deg=min_parallax_deg,
                            triangulate_kfs=triangulate_kfs, triangulate_max_hamming=triangulate_max_hamming,
                            triangulate_min_baseline=triangulate_min_baseline, init_min_frames=init_min_frames,
                            merge_min_inliers=merge_min_inliers,
                            bridge_lost=bridge_lost, weak_reloc_links=weak_reloc_links,
                            loop_max_scale=loop_max_scale, merge_max_scale=merge_max_scale,
                            loop_scale_min_pairs=loop_scale_min_pairs, cull_min_obs=cull_min_obs,
                            lost_decay=lost_decay, lost_window_px=lost_window_px)
        self.lost_decay, self.lost_window_px = lost_decay, lost_window_px
        self.cull_min_obs = cull_min_obs
        self.init_median_depth, self.init_window_px, self.init_max_age_s = init_median_depth, init_window_px, init_max_age_s
        self.init_min_points, self.init_min_parallax_deg = init_min_points, init_min_parallax_deg
        self.min_parallax_deg, self.triangulate_kfs = min_parallax_deg, triangulate_kfs
        self.triangulate_max_hamming, self.loop_scale_min_pairs = triangulate_max_hamming, loop_scale_min_pairs
        self.triangulate_min_baseline = triangulate_min_baseline
        self.init_min_frames = init_min_frames
        self.merge_min_inliers, self.bridge_lost = merge_min_inliers, bridge_lost
        self.weak_reloc_links = weak_reloc_links
        self.loop_max_scale, self.merge_max_scale = loop_max_scale, merge_max_scale
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)

    # ------------------------------------------------------------------ keyframe_slam's hooks
    def reset(self, rig: RigInfo) -> None:
        super().reset(rig)
        self.depth_range = (1e-3, np.inf)  # map units; _new_keyframe gates by max_depth_m
        self._init_ref: tuple[Frame, Features] | None = None  # the two-view reference frame
        self._init_frames: list[tuple[int, Features]] = []
        self._reinit_from: tuple[np.ndarray, float] | None = None  # (held T_world_cam, map unit) when restarting
        self._pairs: dict[int, tuple[int, int]] = {}  # new keyframe's feature -> (older keyframe, its feature)
        self._feat_lm_new = np.zeros(0, int)
        self._loop_pairs: list[tuple[int, int]] = []
        self._restart_kfs: set[int] = set()  # first keyframe of each restarted map not merged yet
        # keyframes whose link to the one before is weak in the Sim3 graph: a restart's first keyframe and
        # the first after a relocalization by place recognition (the relative pose across a loss is
        # the held pose's guess, and the map relocalized into may have another unit)
        self._weak_links: set[int] = set()
        self._link_weak = False  # the next keyframe follows a relocalization
        self._init_localized: set[int] = set()  # frames (lost online) that _localize_init_frames posed
        self._cull_from = 0  # landmarks below this id have had _cull_unconfirmed's check
        self._cv_rotvec, self._cv_trans = np.zeros(3), np.zeros(3)  # smoothed motion per frame (camera frame)
        self._dr_since: float | None = None  # the loss _dead_reckon is carrying the pose through
        self._dr_gain = 1.0
        self._prev_feats: Features | None = None  # the previous frame's and this frame's, for _frame_rotation
        self._cur_feats: Features | None = None
        self.stats.update(initializations=[], loop_scale=[], map_merges=0, loop_sim3_failed=0,
                          loop_scale_rejected=0, lost_rotation_frames=0)

    def finish(self) -> Trajectory:
        """keyframe_slam's final trajectory, with the frames lost between two posed ones (held at the
        last good pose online, having nothing to go on) placed between those two instead: positions
        linear in the frame index, rotations slerped."""
        traj = super().finish()
        if not self.bridge_lost:
            return traj
        T = traj.matrices().copy()
        lost = np.array([st == "lost" for _, st, *_ in self.frame_log], bool)
        lost[sorted(self._init_localized)] = False  # posed afterwards by _localize_init_frames
        i, n = 0, len(lost)
        while i < n:
            if not lost[i]:
                i += 1
                continue
            j = i
            while j < n and lost[j]:
                j += 1
            if i > 0 and j < n:
                w = (np.arange(i, j) - (i - 1)) / (j - (i - 1))
                rots = Slerp([0.0, 1.0], Rotation.from_matrix([T[i - 1, :3, :3], T[j, :3, :3]]))(w)
                T[i:j, :3, :3] = rots.as_matrix()
                T[i:j, :3, 3] = (1 - w)[:, None] * T[i - 1, :3, 3] + w[:, None] * T[j, :3, 3]
            i = j
        return Trajectory.from_matrices(traj.t, T)

    def _baseline(self, rig: RigInfo) -> float:
        return 0.0  # no right camera, real or virtual: every BA factor is a projection factor

    def _disparity_sigma_px(self) -> float:
        return 1.0  # unused: no observation has a right-image coordinate

    def feature_depths(self, frame: Frame, feats: Features) -> tuple[np.ndarray, np.ndarray]:
        """Depth (map units) of the features that triangulate with a covisible keyframe, NaN elsewhere;
        no right-image coordinate. The pairs are kept for _landmarks_created."""
        z = np.full(len(feats), np.nan)
        self._pairs = {}
        free = self._feat_lm_new < 0
        T_cw = inv_T(self._T)
        m = self.map
        ref = m.keyframes[self._ref_kf]
        near = [self._ref_kf] + [k for k, _ in sorted(ref.covis.items(), key=lambda kv: (-kv[1], kv[0]))]
        # the widest baselines first, and none under triangulate_min_baseline x the keyframe's median
        # depth: a point kept for passing a parallax gate that its baseline barely clears is kept for
        # its noise, which shortens it (apartment s1 frames 160-180, keyframes 1-2 frames apart: the
        # map shrank 4x in 15 frames; warehouse s1 frame 59: pairs of 0.025 gave points 40 % short)
        pairs = []
        for c in near[: self.triangulate_kfs]:
            T_cur_c = T_cw @ m.keyframes[c].T_world_cam
            depth = self._median_depth(c)
            base = float(np.linalg.norm(T_cur_c[:3, 3]))
            if np.isfinite(depth) and base >= self.triangulate_min_baseline * depth:
                pairs.append((-base / depth, c, T_cur_c))
        for _, c, T_cur_c in sorted(pairs, key=lambda p: (p[0], p[1])):
            kf = m.keyframes[c]
            ci = np.flatnonzero(kf.lm_ids < 0)
            fi = np.flatnonzero(free)
            if len(ci) < 2 or len(fi) < 2:
                break
            sigma = self.sigma_of_octave[feats.octave[fi]]
            mask = epipolar_mask(T_cur_c, kf.feats.uv[ci], feats.uv[fi], self.K, np.sqrt(_CHI2_1DOF) * sigma)
            a, b = self._match_masked(kf.feats.desc[ci], feats.desc[fi], mask)
            if len(a) == 0:
                continue
            ca, fb = ci[a], fi[b]
            p_c = triangulate(T_cur_c, kf.feats.uv[ca], feats.uv[fb], self.K)
            gate = np.sqrt(_CHI2_2DOF) * np.maximum(self.sigma_of_octave[kf.feats.octave[ca]], self.sigma_of_octave[feats.octave[fb]])
            ok, par = check_points(T_cur_c, p_c, kf.feats.uv[ca], feats.uv[fb], self.K, gate)
            ok &= par >= self.min_parallax_deg
            p_cur = p_c[ok] @ T_cur_c[:3, :3].T + T_cur_c[:3, 3]
            z[fb[ok]] = p_cur[:, 2]
            for f, cf in zip(fb[ok], ca[ok]):
                self._pairs[int(f)] = (c, int(cf))
            free[fb[ok]] = False
        return z, np.full(len(feats), np.nan)

    def _new_keyframe(self, frame: Frame, feats: Features, feat_lm: np.ndarray, min_new: int = 0) -> int | None:
        self._join_ba()  # the triangulation below reads keyframe poses: let the BA in flight land first
        self._feat_lm_new = feat_lm
        kf_id = super()._new_keyframe(frame, feats, feat_lm, min_new)
        if kf_id is not None and self._link_weak:
            self._weak_links.add(kf_id)
            self._link_weak = False
        return kf_id

    def _apply_ba(self, res) -> None:
        super()._apply_ba(res)
        if self.cull_min_obs > 2:
            self._cull_unconfirmed(np.asarray(res.bad_obs, int).reshape(-1, 3)[:, 0])

    def _cull_unconfirmed(self, lost_obs: np.ndarray, young_kfs: int = 3) -> None:
        """Erase the landmarks that fewer than cull_min_obs keyframes observe once young_kfs newer
        keyframes exist: a triangulated pair that no later keyframe tracks again was, most likely, a
        wrong match along the epipolar line. Incremental (it walked every old landmark after each BA):
        landmark ids follow their first keyframe, so those come of age since the last call are one id
        range; an older one, kept then, can fall short only by losing an observation to a BA's outlier
        gate (lost_obs: the landmarks of this BA's outlier observations)."""
        m = self.map
        n = m.n_landmarks
        end = int(np.searchsorted(m.first_kf[:n], len(m.keyframes) - 1 - young_kfs, side="right"))
        start = self._cull_from
        cand = np.union1d(np.arange(start, end), lost_obs[lost_obs < start])
        for lm in cand[m.alive[cand]]:
            if len(m.obs[lm]) < self.cull_min_obs:
                m.erase_landmark(int(lm))
        self._cull_from = max(start, end)

    def _landmarks_created(self, kf: Keyframe, feat_idx: np.ndarray, lm_ids: np.ndarray) -> None:
        for f, lm in zip(feat_idx, lm_ids):
            c, cf = self._pairs[int(f)]
            if self.map.keyframes[c].lm_ids[cf] < 0:
                self.map.add_observation(int(lm), c, cf)

    def _accept(self, T_world_cam: np.ndarray, walk: bool = True) -> None:
        super()._accept(T_world_cam, walk)
        # the camera's motion per frame, averaged over about 3 frames (the head's step jitter), for
        # the constant-velocity prediction while lost
        a = 0.3
        self._cv_rotvec += a * (Rotation.from_matrix(self._velocity[:3, :3]).as_rotvec() - self._cv_rotvec)
        self._cv_trans += a * (self._velocity[:3, 3] - self._cv_trans)

    def _dead_reckon(self) -> None:
        """No gyro: while lost the camera turns as the features matched to the previous frame say
        (rotation only, slam.mono_init.rotation_between: a turn on the spot or onto a far view, where
        nothing can be triangulated) or, without such matches, with the rotation of its last tracked
        frames; it moves with their translation per frame, decaying by lost_decay a frame."""
        if self.lost_decay <= 0:
            return
        if self._dr_since != self._lost_since:  # a new loss: self._T is the last tracked pose
            self._dr_since, self._dr_gain = self._lost_since, 1.0
        self._dr_gain *= self.lost_decay
        step = np.eye(4)
        R = self._frame_rotation()
        if R is not None:
            self._cv_rotvec = Rotation.from_matrix(R).as_rotvec()
            self.stats["lost_rotation_frames"] += 1
        step[:3, :3] = R if R is not None else Rotation.from_rotvec(self._dr_gain * self._cv_rotvec).as_matrix()
        step[:3, 3] = self._dr_gain * self._cv_trans
        self._T = self._T @ step

    def _frame_rotation(self) -> np.ndarray | None:
        """R_prev_cur of the camera from this frame's features matched to the previous frame's (in a
        window around where the last rotation puts them), or None."""
        prev, cur = self._prev_feats, self._cur_feats
        if prev is None or cur is None or len(prev) < 30 or len(cur) < 30:
            return None
        R_pc = Rotation.from_rotvec(self._cv_rotvec).as_matrix()
        ray = np.hstack([prev.uv, np.ones((len(prev), 1))]) @ np.linalg.inv(self.K).T @ R_pc  # R_pc^T ray
        px = ray @ self.K.T
        uv_pred = px[:, :2] / np.maximum(px, 1e-9)[:, 2:]
        pi, fi = match_in_window(cur, uv_pred, prev.desc, self.lost_window_px)
        res = rotation_between(prev.uv[pi], cur.uv[fi], self.K, seed=draw_seed(self.replay_draw, cur.uv[fi]))
        return None if res is None else res[0].T  # bearing_cur = R_cur_prev bearing_prev

    def _track_and_map(self, frame: Frame, feats: Features) -> TrackingStatus:
        self._cur_feats = feats
        status = super()._track_and_map(frame, feats)
        self._prev_feats = feats
        return status

    # ------------------------------------------------------------------------- initialization
    def _initialize(self, frame: Frame, feats: Features) -> TrackingStatus:
        ref = self._init_ref
        if ref is None or frame.t - ref[0].t > self.init_max_age_s or len(ref[1]) < self.init_min_points:
            self._start_init(frame, feats)
            return TrackingStatus.LOST
        if frame.index - ref[0].index < self.init_min_frames:
            # a pair a frame or two apart has too short a baseline: what parallax it shows is mostly the
            # rotation's error (apartment s1: a homography from frames 529-530 restarted the map 3.7x off)
            self._init_frames.append((len(self._frame_refs), feats))
            return TrackingStatus.LOST
        pi, fi = match_in_window(feats, ref[1].uv, ref[1].desc, self.init_window_px, ratio=0.9, k_nearest=20)
        if len(pi) < self.init_min_points:
            self._start_init(frame, feats)  # the view changed too much: start over from here
            return TrackingStatus.LOST
        sigma = self.sigma_of_octave[feats.octave[fi]]
        tv = initialize_two_view(ref[1].uv[pi], feats.uv[fi], self.K, sigma, min_points=self.init_min_points,
                                 min_parallax_deg=self.init_min_parallax_deg, point_parallax_deg=0.5 * self.min_parallax_deg)
        if tv is None:
            self._init_frames.append((len(self._frame_refs), feats))
            return TrackingStatus.LOST
        restart = self._reinit_from is not None
        self._make_initial_map(ref, frame, feats, pi[tv.good], fi[tv.good], tv)
        self._localize_init_frames()
        return TrackingStatus.RELOCALIZED if restart else TrackingStatus.TRACKING

    def _localize_init_frames(self) -> None:
        """finish() poses for the frames between the two initial keyframes (answered `lost` online):
        each tracked against the new map from the pose interpolated between the two."""
        m = self.map
        k1 = self._ref_kf
        T0, T1 = m.keyframes[k1 - 1].T_world_cam, m.keyframes[k1].T_world_cam
        lms = m.landmarks_of([k1 - 1, k1])
        n = len(self._init_frames) + 1
        for i, (entry, feats) in enumerate(self._init_frames):
            T_guess = T0.copy()
            T_guess[:3, 3] = T0[:3, 3] + (i + 1) / n * (T1[:3, 3] - T0[:3, 3])
            res = self._match_and_refine(feats, lms, T_guess, 2 * self.window_px, ransac=True)
            if res is not None:
                t, _, _ = self._frame_refs[entry]
                self._frame_refs[entry] = (t, k1 - 1, inv_T(T0) @ res[0])
                self._init_localized.add(entry)
        self._init_frames = []

    def _make_initial_map(self, ref: tuple[Frame, Features], frame: Frame, feats: Features, pi: np.ndarray,
                          fi: np.ndarray, tv) -> None:
        """Two keyframes and their landmarks from an accepted two-view motion: at the world origin for
        the first map, at the held pose (and the old map's unit) when restarting after a loss."""
        m = self.map
        T_world_c0, unit = self._reinit_from if self._reinit_from is not None else (np.eye(4), self.init_median_depth)
        scale = unit / float(np.median(tv.p_c0[:, 2]))
        T_c1_c0 = tv.T_c1_c0.copy()
        T_c1_c0[:3, 3] *= scale
        k0 = len(m.keyframes)
        kf0 = Keyframe(k0, ref[0].index, T_world_c0.copy(), ref[1], np.full(len(ref[1]), np.nan), np.full(len(ref[1]), -1))
        kf1 = Keyframe(k0 + 1, frame.index, T_world_c0 @ inv_T(T_c1_c0), feats, np.full(len(feats), np.nan),
                       np.full(len(feats), -1))
        for kf in (kf0, kf1):
            kf.bow = self.vocab.bow(kf.feats.desc)
        m.add_keyframe(kf0)
        p_world = (scale * tv.p_c0) @ T_world_c0[:3, :3].T + T_world_c0[:3, 3]
        ids = m.add_landmarks(kf0, pi, p_world)
        kf1.lm_ids[fi] = ids
        m.add_keyframe(kf1)
        # a first BA of the pair (synchronous: everything after builds on it), then the unit again:
        # with one keyframe fixed the scale is a free direction of the problem
        self._apply_initial_ba([k0, k0 + 1])
        self._rescale_pair(k0, unit)
        for kf in (kf0, kf1):
            self.db.add(kf.id, kf.bow)
        n = max(frame.index - ref[0].index, 1)
        step = inv_T(kf0.T_world_cam) @ kf1.T_world_cam
        self._velocity = np.eye(4)  # the pair's motion spread over its frames: the first prediction
        self._velocity[:3, :3] = Rotation.from_rotvec(Rotation.from_matrix(step[:3, :3]).as_rotvec() / n).as_matrix()
        self._velocity[:3, 3] = step[:3, 3] / n
        self._v_world = (kf1.T_world_cam[:3, 3] - kf0.T_world_cam[:3, 3]) / n
        self._T = kf1.T_world_cam.copy()
        self._ref_kf = kf1.id
        self._frames_since_kf = 0
        self._tracked_at_kf = len(ids)
        self._lost_since = None
        self._init_ref = None
        self.stats["initializations"].append({"frame": frame.index, "ref_frame": ref[0].index, "model": tv.model,
                                              "points": len(ids), "median_parallax_deg": float(np.median(tv.parallax_deg))})
        if self._reinit_from is not None:
            self._restart_kfs.add(k0)
            self._weak_links.add(k0)
            self.stats["reinitializations"] += 1
            self._reinit_from = None

    def _apply_initial_ba(self, window: list[int]) -> None:
        problem = self.ba.snapshot(self.map, window)
        # the first keyframe of the pair is the one held (keyframe 0, or the held pose on a restart)
        problem = dataclasses.replace(problem, fixed=frozenset({window[0]}), free=frozenset({window[1]}))
        res = self.ba.solve(problem)
        self.ba.apply(self.map, res)
        self.stats["ba_thread_cpu_s"] += res.cpu_s

    def _rescale_pair(self, k0: int, unit: float) -> None:
        """Scale the pair's map about keyframe k0 so that its landmarks' median depth there is `unit`."""
        m = self.map
        T0 = m.keyframes[k0].T_world_cam
        lms = m.landmarks_of([k0])
        depth = self._median_depth(k0)
        if not np.isfinite(depth) or depth <= 0:
            return
        f = unit / depth
        m.pos_world[lms] = T0[:3, 3] + f * (m.pos_world[lms] - T0[:3, 3])
        T1 = m.keyframes[k0 + 1].T_world_cam
        T1[:3, 3] = T0[:3, 3] + f * (T1[:3, 3] - T0[:3, 3])

    def _median_depth(self, kf_id: int) -> float:
        kf = self.map.keyframes[kf_id]
        lms = kf.lm_ids[kf.lm_ids >= 0]
        lms = lms[self.map.alive[lms]]
        if len(lms) == 0:
            return float("nan")
        T_cw = inv_T(kf.T_world_cam)
        return float(np.median(self.map.pos_world[lms] @ T_cw[2, :3] + T_cw[2, 3]))

    def _map_unit(self) -> float:
        """The median landmark depth (map units) of the reference keyframe, or of the newest keyframe that
        still has landmarks (culling can leave a keyframe with none), or init_median_depth."""
        for k in [self._ref_kf] + list(range(len(self.map.keyframes) - 1, -1, -1)):
            depth = self._median_depth(k)
            if np.isfinite(depth) and depth > 0:
                return depth
        return self.init_median_depth

    def _recover(self, frame: Frame, feats: Features) -> TrackingStatus:
        self._cur_feats = feats
        status = self._recover_mono(frame, feats)
        self._prev_feats = feats
        return status

    def _start_init(self, frame: Frame, feats: Features) -> None:
        self._init_ref = (frame, feats)
        self._init_frames = []  # (entry in _frame_refs, features) of the frames since the reference
        if self._reinit_from is not None:  # a restart's first keyframe is this frame, at the pose carried to it
            self._reinit_from = (self._T.copy(), self._reinit_from[1])

    def _recover_mono(self, frame: Frame, feats: Features) -> TrackingStatus:
        if self._reinit_from is not None:  # restarting: a relocalization into the old map still wins
            self._dead_reckon()
            res = self._relocalize(frame, feats)
            if res is None:
                return self._initialize(frame, feats)
            self._reinit_from, self._init_ref = None, None
            self.stats["relocalizations"] += 1
            self._lost_since, self._velocity, self._T, self._frames_since_kf = None, np.eye(4), res[0], 0
            self._link_weak = self.weak_reloc_links
            return TrackingStatus.RELOCALIZED
        lost_for = frame.t - self._lost_since
        reinit, self.reinit_after_s = self.reinit_after_s, np.inf  # keyframe_slam's restart needs depth
        try:
            status = super()._recover(frame, feats)
        finally:
            self.reinit_after_s = reinit
        if status == TrackingStatus.RELOCALIZED and self._via == "place" and self.weak_reloc_links:
            self._link_weak = True
        if status == TrackingStatus.LOST and lost_for >= self.reinit_after_s:
            self._reinit_from = (self._T.copy(), self._map_unit())
            self._start_init(frame, feats)
        return status

    # ------------------------------------------------------------------------------ loops
    def _match_masked(self, desc_a: np.ndarray, desc_b: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Matches a -> b allowed by mask (Na, Nb), ratio 0.8, at most triangulate_max_hamming bits;
        each b once (the closest)."""
        pairs = self._matcher.knnMatch(desc_a, desc_b, k=2, mask=mask)
        good = [(p[0].queryIdx, p[0].trainIdx, p[0].distance) for p in pairs
                if p and p[0].distance <= self.triangulate_max_hamming
                and (len(p) < 2 or p[0].distance < 0.8 * p[1].distance)]
        return closest_per_train(good)

    def _loop_query(self, kf: Keyframe, cand: int) -> dict:
        q = super()._loop_query(kf, cand)
        # a restart between the two: the chain's odometry says nothing of where the old map lies
        q["merge"] = any(cand < r <= kf.id for r in self._restart_kfs)
        return q

    def _verify_loops(self, queries: list[dict]) -> list[tuple[int, int, str, np.ndarray | None]]:
        """keyframe_slam's verification, except for a candidate in the map before a restart: there the
        odometry check cannot hold (the restarted map began at a held pose, in a guessed unit), so the
        loop is a map merge, accepted on the geometry alone with merge_min_inliers (ORB-SLAM's Atlas
        merges maps the same way: place recognition, then a Sim3 between them)."""
        out = []
        for q in queries:
            if not q["merge"]:
                res = super()._verify_loops([q])
            else:
                T_loop = self._verify_points(q["feats"], q["own_p"], q["own_desc"], q["local_p"], q["local_desc"],
                                             self.merge_min_inliers)
                res = [(q["kf"], q["cand"], "unverified", None) if T_loop is None
                       else (q["kf"], q["cand"], "accepted", inv_T(q["T_cand"]) @ T_loop)]
            out += res
            if res[-1][2] == "accepted":
                break
        return out

    def loop_scale(self, kf: Keyframe, T_world_cam_loop: np.ndarray, feat_lm_old: np.ndarray) -> tuple[float, int]:
        """(scale of kf's map units in the old map's, pairs used): the median ratio of the depths, at
        the loop pose and at kf's own pose, of the features that see a landmark in both maps."""
        m = self.map
        both = np.flatnonzero((feat_lm_old >= 0) & (kf.lm_ids >= 0) & (feat_lm_old != kf.lm_ids))
        both = both[m.alive[kf.lm_ids[both]]]
        if len(both) < self.loop_scale_min_pairs:
            return 1.0, len(both)
        T_old, T_cur = inv_T(T_world_cam_loop), inv_T(kf.T_world_cam)
        z_old = m.pos_world[feat_lm_old[both]] @ T_old[2, :3] + T_old[2, 3]
        z_cur = m.pos_world[kf.lm_ids[both]] @ T_cur[2, :3] + T_cur[2, 3]
        ok = (z_old > 0) & (z_cur > 0)
        if ok.sum() < self.loop_scale_min_pairs:
            return 1.0, int(ok.sum())
        return float(np.median(z_old[ok] / z_cur[ok])), int(ok.sum())

    def _close_loop_edge(self, kf_id: int, cand: int, T_cand_kf: np.ndarray, feat_lm: np.ndarray | None = None) -> None:
        """keyframe_slam's loop closure (a verified, odometry-consistent loop kf_id -> cand measured
        rigidly as T_cand_kf) made scale-aware: the scale between the two maps' units from the
        landmarks the loop keyframe sees in both, then the Sim3 pose graph. feat_lm (the worker's
        matches, for rgbd/stereo's loop fusion) is not used: mono matches again at the loop pose."""
        self._join_ba()
        m = self.map
        kf = m.keyframes[kf_id]
        T_world_cam_loop = m.keyframes[cand].T_world_cam @ T_cand_kf
        # which of kf's features see the old map's landmarks at the loop pose (the worker's matches were on copies)
        old_map = m.landmarks_of(m.local_keyframes(cand, n_recent=0))  # not the newest keyframes': those are kf's own
        res = self._match_and_refine(kf.feats, old_map, T_world_cam_loop, self.refine_window_px, ransac=False)
        feat_lm_old = res[1] if res is not None else np.full(len(kf.feats), -1)
        s, n_pairs = self.loop_scale(kf, T_world_cam_loop, feat_lm_old)
        merge = any(cand < r <= kf_id for r in self._restart_kfs)
        if not np.isfinite(s) or abs(np.log(s)) > np.log(self.merge_max_scale if merge else self.loop_max_scale):
            # more scale change than tracking drifts between two keyframes (or a restart's guessed unit
            # is off): a wrong match set (apartment s1: one loop at 0.05 blew the tour's end up 20x)
            self.stats["loop_closures_rejected"] += 1
            self.stats["loop_scale_rejected"] += 1
            return
        T_old = [k.T_world_cam.copy() for k in m.keyframes]
        S_loop = T_world_cam_loop.copy()
        S_loop[:3, :3] *= s  # kf's camera, in its own map units, expressed in the old map
        self._loop_edges.append((cand, kf.id, inv_T(T_old[cand]) @ T_world_cam_loop))
        # across a restart or a relocalization the link is the held pose's guess: a weak edge
        edges = [(i, i + 1) for i in range(len(T_old) - 1) if i + 1 not in self._weak_links]
        weak = [(i - 1, i) for i in sorted(self._weak_links)]
        edges += [(i, j) for i, k in enumerate(m.keyframes) for j, w in k.covis.items() if j > i + 1 and w >= 100]
        edges += self._loop_pairs  # earlier loops: held at the relative pose they were closed to
        S_new = optimize_sim3_graph(T_old, edges, [(cand, kf.id, sim3_inv(T_old[cand]) @ S_loop)], weak_edges=weak)
        scale = np.array([sim3_scale(S) for S in S_new])
        if not (np.isfinite(np.array(S_new)).all() and np.isfinite(s) and (scale > 0).all()):
            self.stats["loop_sim3_failed"] += 1  # a degenerate graph: keep the map as it was
            self._loop_edges.pop()
            return
        corr = np.array([S_new[i] @ inv_T(T_old[i]) for i in range(len(T_old))])  # world similarity per kf
        n = m.n_landmarks
        C = corr[m.first_kf[:n]]
        m.pos_world[:n] = np.einsum("nij,nj->ni", C[:, :3, :3], m.pos_world[:n]) + C[:, :3, 3]
        for k, S, sc in zip(m.keyframes, S_new, scale):
            T = S.copy()
            T[:3, :3] /= sc
            k.T_world_cam = T
        # every frame's offset from its keyframe was in that keyframe's old units
        for i, (t, r, T_kc) in enumerate(self._frame_refs):
            T_kc = T_kc.copy()
            T_kc[:3, 3] *= scale[r]
            self._frame_refs[i] = (t, r, T_kc)
        r = self._ref_kf
        T_rc = inv_T(T_old[r]) @ self._T
        T_rc[:3, 3] *= scale[r]
        self._T = m.keyframes[r].T_world_cam @ T_rc
        self._velocity[:3, 3] *= scale[r]
        self._v_world = corr[r][:3, :3] @ self._v_world  # rotated and rescaled with its keyframe
        self._loop_pairs.append((cand, kf.id))
        merged = {r for r in self._restart_kfs if cand < r <= kf.id}
        if merged:  # placed in the old map: later loops to it must pass the odometry check again
            self._restart_kfs -= merged
            self.stats["map_merges"] += 1
        self._last_loop_kf = kf.id
        self.stats["loop_closures"] += 1
        self.stats["loop_scale"].append({"scale": s, "pairs": n_pairs})
        self.stats["loop_closure_pairs"].append((m.keyframes[cand].frame_index, kf.frame_index,
                                                 self._loop_edges[-1][2].tolist()))
